"""The documentation says what pinbal does: the API page documents every public name, and the
Python examples of the README and of the docs run and print what they say they print. (CI also
builds the site with ``mkdocs build --strict``: no dead link, no missing reference.)"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import pinbal

ROOT = Path(__file__).resolve().parent.parent
SOURCE_OF = {"pinbal.viz": "viz"}  # installed package: its source folder, as docs/api.md names it


def documented_name(module: str, name: str) -> str:
    for installed, folder in SOURCE_OF.items():
        module = re.sub(rf"^{re.escape(installed)}\b", folder, module)
    return f"{module}.{name}"


def test_the_api_page_documents_every_public_name():
    page = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    entries = re.findall(r"^::: (\S+)(?:\n    options:\n(?:      .*\n)*?      members: \[([^\]]*)\])?", page, re.M)
    documented = {entry for entry, _ in entries} | {f"{entry}.{member.strip()}" for entry, members in entries
                                                     for member in members.split(",") if members}
    public = [name for name in pinbal.__all__ if name != "__version__"]
    missing = [name for name in public if name not in pinbal._MODULES
               and documented_name(pinbal._API[name], name) not in documented]
    missing += [name for name in pinbal._MODULES if pinbal._MODULES[name] not in documented]
    assert not missing


def test_the_readme_python_example_prints_what_the_readme_says(tmp_path):
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    example = re.search(r"## Python\n.*?```python\n(.*?)```", readme, re.S).group(1)
    said = re.search(r"It prints `([^`]*)`", readme).group(1)
    result = subprocess.run([sys.executable, "-c", example + "\nreplay.close()\n"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[0] == said
    assert "two_link: +20 N s, full foot, ddp: balances, hip strategy" in (tmp_path / "two20.html").read_text()


SETUP = {  # a page: the shell commands its Python example follows, in the same folder
    "getting-started.md": [], "api.md": [], "replay.md": [],
    "your-own-body.md": [["template"]],  # pinbal template > body.urdf
    "outputs.md": [["solve", "--body", "two_link", "--push", "22", "--out", "two22", "--quiet"]],
}


def python_examples(page: str) -> list[tuple[str, str | None]]:
    """The page's Python blocks, each with the output the page says it prints (a plain block after
    "prints"), or None."""
    text = (ROOT / "docs" / page).read_text(encoding="utf-8")
    found = re.findall(r"```python\n(.*?)```(?:\n\nprints\n\n```\n(.*?)```)?", text, re.S)
    return [(code, printed or None) for code, printed in found]


def test_every_page_with_python_is_listed():
    assert {page.name for page in (ROOT / "docs").glob("*.md") if "```python" in page.read_text()} == set(SETUP)


@pytest.mark.parametrize("page", sorted(SETUP))
def test_the_python_examples_of_the_docs_run_and_print_what_they_say(page, tmp_path):
    for arguments in SETUP[page]:
        result = subprocess.run([sys.executable, "-m", "pinbal.cli", *arguments], cwd=tmp_path, capture_output=True,
                                text=True, timeout=1200)
        assert result.returncode == 0, result.stderr
        if arguments == ["template"]:
            (tmp_path / "body.urdf").write_text(result.stdout)
    examples = python_examples(page)
    assert examples
    for code, printed in examples:
        closing = "\nreplay.close()\n" if "pinbal.show(" in code and "replay.close()" not in code else ""
        result = subprocess.run([sys.executable, "-c", code + closing], cwd=tmp_path, capture_output=True, text=True,
                                timeout=1200)
        assert result.returncode == 0, f"{page}: {result.stderr}"
        if printed is not None:
            assert result.stdout == printed, page
