"""pinbal threshold under noise: each probe's trials, one noise seed each, the 95 % rule, and the
Wilson score interval against its formula."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from pinbal.control.sensing import Sensing
from pinbal.model.body import load_body
from pinbal.settings import DEFAULT
from pinbal.study.one_push import run_push, run_trials
from pinbal.study.threshold import BALANCED_SHARE, Rate, find_threshold

NOISY = Sensing(noise=(0.002, 0.02), seed=11)


@pytest.mark.parametrize("balanced, trials", [(19, 20), (0, 20), (20, 20), (7, 13)])
def test_the_wilson_interval_is_the_score_interval_s_formula(balanced, trials):
    z, p = 1.959963984540054, balanced / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z / (1 + z * z / trials) * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials))
    assert Rate(1.0, balanced, trials).interval == pytest.approx((centre - half, centre + half), abs=1e-12)


def test_the_trials_are_run_push_s_loops_of_consecutive_seeds():
    body = load_body("two_link")
    trials, plan = run_trials(body, 16.9, "lqr", DEFAULT, NOISY, 4)
    assert plan is None  # the LQR has no plan
    for k, summary in enumerate(trials):
        alone = run_push(body, 16.9, "lqr", sensing=Sensing(noise=NOISY.noise, seed=NOISY.seed + k)).summary
        assert (summary.noise_seed, summary.cost, summary.falls) == (alone.noise_seed, alone.cost, alone.falls)
    assert len({summary.cost for summary in trials}) == 4  # four different noises


def test_a_push_balances_when_95_percent_of_its_trials_do_and_the_same_seed_gives_the_same_threshold():
    body = load_body("two_link")
    found = find_threshold(body, "lqr", 1, tolerance=0.1, sensing=NOISY, trials=10)
    assert len(found.probes) == 10 * len(found.rates)
    for rate in found.rates:
        probes = [p for p in found.probes if p.push == rate.push]
        assert rate.balanced == sum(not p.falls for p in probes) and rate.trials == 10
        assert rate.balances is (rate.balanced >= BALANCED_SHARE * 10)
    assert found.rate_at(found.balanced).balances and not found.rate_at(found.falls).balances
    assert 0 < found.falls - found.balanced <= 0.1
    again = find_threshold(body, "lqr", 1, tolerance=0.1, sensing=NOISY, trials=10)
    assert (again.balanced, again.falls, again.rates) == (found.balanced, found.falls, found.rates)


def pinbal(*arguments):
    return subprocess.run([sys.executable, "-m", "pinbal.cli", *arguments], capture_output=True, text=True,
                          timeout=600)


def test_the_command_reports_each_probe_s_share_and_writes_its_interval(tmp_path):
    result = pinbal("threshold", "--body", "one_link", "--controller", "lqr", "--noise", "0.001,0.01",
                    "--trials", "5", "--tolerance", "0.5", "--json", str(tmp_path / "t.json"))
    assert result.returncode == 0, result.stderr
    data = json.loads((tmp_path / "t.json").read_text())
    assert len(data["probes"]) == 5 * len(data["rates"]) == 5 * len(result.stderr.splitlines())
    last = [rate for rate in data["rates"] if rate["push"] == data["balanced"]][0]
    assert last["wilson"] == pytest.approx(list(Rate(last["push"], last["balanced"], 5).interval))
    assert f"({last['balanced']} of 5 trials balance, Wilson 95 %: {last['wilson'][0]:.2f}-" in result.stdout


@pytest.mark.parametrize("arguments, words", [
    (("--trials", "0"), "--trials"),
    (("--trials", "5"), "--trials 5: at least 1, and more than 1 only with --noise"),
])
def test_bad_trials_are_one_line_and_status_2(arguments, words):
    result = pinbal("threshold", "--body", "one_link", *arguments)
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1 and words in result.stderr, result.stderr
