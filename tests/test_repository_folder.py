"""Commands run from the repository's root, as the README leaves a user after its install,
without PYTHONSAFEPATH (which conftest.py sets for the other tests): the children pinbal starts
(the meshcat server) must import the installed pinbal, not the checkout's pinbal/ folder, which
lacks pinbal.viz and pinbal.solvers."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = Path(sys.executable).parent / "pinbal"  # the console script pip installed beside this Python


def pinbal_in_root(*args):
    if not SCRIPT.is_file():
        pytest.skip(f"no pinbal script beside {sys.executable}")
    env = {key: value for key, value in os.environ.items() if key != "PYTHONSAFEPATH"}
    return subprocess.run([str(SCRIPT), *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)


def test_replay_writes_its_page_from_the_repository_root(tmp_path):
    solved = pinbal_in_root("lqr", "--body", "one_link", "--push", "2.5", "--horizon", "1", "--quiet",
                            "--out", str(tmp_path / "r"))
    assert solved.returncode == 0, solved.stderr
    replayed = pinbal_in_root("replay", str(tmp_path / "r"), "--html", str(tmp_path / "page.html"))
    assert replayed.returncode == 0, replayed.stderr
    assert "<html" in (tmp_path / "page.html").read_text()[:2000].lower()
