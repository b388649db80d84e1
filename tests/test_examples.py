"""The scripts of examples/ run, and say what they should: each is a short program a newcomer
copies, so it must keep working."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name: str, *args: str) -> str:
    result = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_own_body_balances_and_the_optimum_beats_the_lqr(tmp_path):
    out = run_example("own_body.py", str(tmp_path))
    assert (tmp_path / "leg_and_torso.urdf").exists()
    assert "joints ankle, hip" in out
    costs = {c: float(cost) for c, cost in re.findall(r"^(lqr|ddp): push \+15 N s balances, \w+ strategy, cost ([\d.]+)$",
                                                       out, flags=re.M)}
    assert set(costs) == {"lqr", "ddp"}, out
    assert costs["ddp"] < costs["lqr"]  # the LQR clips its torques: the optimum is cheaper


@pytest.mark.slow
def test_library_policy_balances_a_push_off_its_grid_near_its_optimum():
    out = run_example("library_policy.py")
    assert re.findall(r"^library: \+(\S+) N s", out, flags=re.M) == ["5", "10", "15"]
    policy, optimum = map(float, re.search(r"policy at \+12.5 N s: balances, cost ([\d.]+), its own optimum ([\d.]+)",
                                           out).groups())
    assert optimum <= policy <= 1.05 * optimum


def test_replay_html_writes_a_self_contained_page(tmp_path):
    page = tmp_path / "replay.html"
    out = run_example("replay_html.py", str(page))
    assert f"hip strategy at +17.5 N s: wrote {page}" in out
    text = page.read_text()
    assert "<script" in text and "meshcat" in text.lower()
    assert not re.search(r"<script[^>]+src=[\"']https?://", text)  # opens offline: no script from the web
    assert "two_link: +17.5 N s, full foot, ddp: balances, hip strategy" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["replay.html"]  # in memory: nothing else written
