"""The documentation says what pinbal does: the API page documents every public name, and the
README's Python example runs and prints what the README says it prints. (CI also builds the site
with ``mkdocs build --strict``: no dead link, no missing reference.)"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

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
