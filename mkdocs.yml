site_name: pinbal
site_description: Optimal-control balance of jointed bodies (Atkeson & Stephens 2007) with Pinocchio and box-DDP
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model: model.md
  - The solver: solver.md
  - A body of your own: your-own-body.md
  - Replay: replay.md
  - The reproduction: reproduction.md
  - Thresholds: thresholds.md
  - Pushes that last, land elsewhere, or tilt: pushes.md
  - Delay, noise and model error: sensing.md
  - The foot as a real support: contact.md
  - Humanoids: humanoids.md
  - Libraries, engines and Ray: libraries.md
  - Performance: performance.md
  - Testing: testing.md
  - Outputs: outputs.md
  - Bad input: bad_input.md
  - Architecture: architecture.md
  - Python API: api.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            docstring_style: null
            heading_level: 2
