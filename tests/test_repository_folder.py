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


def test_a_pool_of_two_solves_from_the_repository_root():
    solved = pinbal_in_root("solve", "--body", "two_link", "--push", "12.5", "--jobs", "2", "--quiet")
    assert solved.returncode == 0, solved.stderr
    assert "balances" in solved.stdout


@pytest.mark.slow
def test_reproduce_quick_draws_its_figures_from_the_repository_root(tmp_path):
    reproduced = pinbal_in_root("reproduce", "--quick", "--body", "one_link", "--jobs", "2", "--out", str(tmp_path))
    assert reproduced.returncode == 0, reproduced.stderr
    assert list((tmp_path / "figures").glob("one_link_*.png")) and (tmp_path / "claims.md").is_file()


@pytest.mark.slow
def test_ray_workers_import_the_installed_pinbal_from_the_repository_root(tmp_path):
    pytest.importorskip("ray")
    built = pinbal_in_root("library", "one_link", "--quick", "--starts", "0", "--direction", "forward",
                           "--engine", "ray", "--jobs", "2", "--out", str(tmp_path))
    assert built.returncode == 0, built.stderr
    assert list(tmp_path.glob("cache/one_link_foot1/forward/library.npz"))
