"""pinbal threshold: the bracket bisected to its tolerance, judged by the one-joint body's exact
bound (braking at the full ankle torque from the push on, on pinbal's own time step), and the
bound itself against the energy balance of the continuous limit."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from pinbal.model.body import load_body
from pinbal.model.one_joint_bound import one_joint_bound
from pinbal.model.perturbation import push_velocity
from pinbal.push_shape import PushShape
from pinbal.settings import BalanceSettings
from pinbal.study.threshold import find_threshold

BELOW_BOUND = 0.01  # the optimum's threshold within 1 % below the bound
# The fall rule judges the end of a finite horizon (more than 0.1 rad from upright at 4 s): a push a
# hair above the bound creeps past the balance point so slowly that it is still within 0.1 rad at
# the end (the LQR on the half foot: 8.72070 N s "balances", the bound 8.72063). The threshold may
# exceed the bound by that much, and no more.
FALL_RULE_SLACK = 1e-4


def energy_bound(body) -> float:
    """The continuous limit: I w0^2 / 2 = u phi* - m g l (1 - cos phi*), phi* = arcsin(u / m g l)."""
    model, data = body.model, body.model.createData()
    inertia = pin.crba(model, data, np.zeros(1))[0, 0]
    weight = body.total_mass * 9.81 * pin.centerOfMass(model, data, np.zeros(1))[2]
    stop = math.asin(body.tau_limit[0] / weight)
    energy = body.tau_limit[0] * stop - weight * (1 - math.cos(stop))
    return math.sqrt(2 * energy / inertia) / abs(push_velocity(body, 1.0)[0])


@pytest.mark.parametrize("foot", [1.0, 0.5])
def test_the_bound_tends_to_the_energy_balance_as_the_step_shrinks(foot):
    body = load_body("one_link", foot)
    assert one_joint_bound(body, 1, dt=1e-4) == pytest.approx(energy_bound(body), rel=2e-4)
    assert one_joint_bound(body, 1) > one_joint_bound(body, 1, dt=1e-3) > one_joint_bound(body, 1, dt=1e-4)
    assert one_joint_bound(body, -1) == one_joint_bound(body, 1)  # the ankle's bounds are far from the stop


@pytest.mark.parametrize("controller", ["ddp", "lqr"])
@pytest.mark.parametrize("foot", [1.0, 0.5])
def test_the_one_link_threshold_sits_just_below_its_exact_bound(foot, controller):
    body = load_body("one_link", foot)
    bound = one_joint_bound(body)
    found = find_threshold(body, controller, 1, tolerance=0.05)
    assert 0 < found.falls - found.balanced <= 0.05
    assert found.balanced <= bound * (1 + FALL_RULE_SLACK)  # no controller beats the physics
    assert found.balanced >= bound * (1 - BELOW_BOUND)
    pushes = [probe.push for probe in found.probes]
    assert pushes[:3] == [2.5, 5.0, 7.5]
    assert len(set(pushes)) >= len(pushes) - (1 if controller == "ddp" else 0)  # ddp: the fall again, from near
    assert all(probe.falls is (probe.push >= found.falls) for probe in found.probes)


def test_a_backward_threshold_is_negative_and_the_lqr_s_two_link_one_lies_in_its_grid_bracket():
    found = find_threshold(load_body("two_link"), "lqr", -1, BalanceSettings(), tolerance=0.5)
    assert -17.5 <= found.falls < found.balanced <= -15.0  # the grid: balances -15, falls -17.5
    assert found.falls - found.balanced >= -0.5


def pinbal(*arguments):
    return subprocess.run([sys.executable, "-m", "pinbal.cli", *arguments], capture_output=True, text=True,
                          timeout=600)


def test_the_command_prints_the_bracket_and_the_bound_and_writes_every_probe(tmp_path):
    result = pinbal("threshold", "--body", "one_link", "--foot-scale", "0.5", "--controller", "lqr",
                    "--json", str(tmp_path / "t.json"))
    assert result.returncode == 0, result.stderr
    data = json.loads((tmp_path / "t.json").read_text())
    assert data["one_joint_bound"] == pytest.approx(one_joint_bound(load_body("one_link", 0.5)))
    assert data["balanced"] < data["falls"] and len(data["probes"]) == len(result.stderr.splitlines())
    assert f"balances up to {data['balanced']:+.3f} N s, falls at {data['falls']:+.3f} N s" in result.stdout
    assert "the one-joint bound: 8.721 N s" in result.stdout


@pytest.mark.parametrize("arguments, words", [
    (("--tolerance", "0"), "--tolerance (0.0) and --largest (50.0) must be positive N s"),
    (("--body", "two_lnk"), "unknown body 'two_lnk'"),
])
def test_bad_input_is_one_line_and_status_2(arguments, words):
    result = pinbal("threshold", *arguments)
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1 and words in result.stderr, result.stderr


def test_a_body_of_two_joints_has_no_exact_bound():
    with pytest.raises(Exception, match="the exact bound is for a body of one joint"):
        one_joint_bound(load_body("two_link"))


RECTANGLES = [0.01, 0.1, 0.5, 1.0]  # s
SLOW_DDP = {0.5, 1.0}  # s: the ddp thresholds of the longest rectangles take 20-80 s each


@pytest.mark.parametrize("foot", [1.0, 0.5])
def test_a_rectangle_s_bound_is_exact_and_a_long_half_sine_s_is_bracketed(foot):
    """Full braking proves a push lost; braking then holding still balances it: for an impulse and
    a rectangle the two pushes are the same, for a long half-sine the known push can be leaned into."""
    body = load_body("one_link", foot)
    for duration in RECTANGLES:
        shape = PushShape(duration=duration)
        assert one_joint_bound(body, 1, shape=shape) == one_joint_bound(body, 1, shape=shape, braking="hold")
        assert one_joint_bound(body, -1, shape=shape) == one_joint_bound(body, 1, shape=shape)
    sine = PushShape(duration=1.0, profile="half-sine")
    assert one_joint_bound(body, 1, shape=sine, braking="hold") < 0.8 * one_joint_bound(body, 1, shape=sine)


def test_the_bound_grows_smoothly_with_the_duration_from_the_impulse_s():
    body = load_body("one_link")
    durations = np.linspace(0.0, 1.0, 21)
    bounds = np.array([one_joint_bound(body, 1, shape=PushShape(duration=d)) for d in durations])
    assert one_joint_bound(body, 1, shape=PushShape(duration=0.01)) == pytest.approx(bounds[0], rel=0.01)
    steps = np.diff(bounds)
    assert np.all(steps > 0) and np.all(np.abs(np.diff(steps)) < 0.5 * steps[1:])  # rising, no jump


def rectangle_cases():
    for foot in (1.0, 0.5):
        for duration in RECTANGLES:
            for controller in ("ddp", "lqr"):
                slow = controller == "ddp" and duration in SLOW_DDP
                yield pytest.param(foot, duration, controller, marks=[pytest.mark.slow] if slow else [])


@pytest.mark.parametrize("foot, duration, controller", list(rectangle_cases()))
def test_the_one_link_threshold_of_a_rectangle_push_sits_below_its_bound(foot, duration, controller):
    """No controller passes the bound; the known-push optimum comes within 1 % below it."""
    body, shape = load_body("one_link", foot), PushShape(duration=duration)
    bound = one_joint_bound(body, 1, shape=shape)
    found = find_threshold(body, controller, 1, BalanceSettings(push_shape=shape), tolerance=0.05, largest=60.0)
    assert found.balanced <= bound * (1 + FALL_RULE_SLACK)
    if controller == "ddp":
        assert found.balanced >= bound * (1 - BELOW_BOUND)


def test_a_10_ms_push_has_the_impulse_s_threshold_within_1_percent():
    body = load_body("one_link", 0.5)
    impulse = find_threshold(body, "ddp", 1, tolerance=0.05).balanced
    short = find_threshold(body, "ddp", 1, BalanceSettings(push_shape=PushShape(duration=0.01)), tolerance=0.05)
    assert short.balanced == pytest.approx(impulse, rel=0.01)


@pytest.mark.slow
def test_the_optimum_leans_into_a_known_half_sine_up_to_the_full_braking_bound():
    body, shape = load_body("one_link"), PushShape(duration=0.5, profile="half-sine")
    found = find_threshold(body, "ddp", 1, BalanceSettings(push_shape=shape), tolerance=0.05)
    assert one_joint_bound(body, 1, shape=shape, braking="hold") < found.balanced
    assert found.balanced == pytest.approx(one_joint_bound(body, 1, shape=shape), rel=BELOW_BOUND)


def test_a_fall_found_from_a_far_plan_is_probed_again_from_the_nearest_one(monkeypatch):
    """The search against a stand-in for run_push whose push balances up to 10.3 N s, but only
    climbing from a plan less than 1 N s below it (a strategy's basin narrowing near the limit):
    the grid's 12.5 falls from 10 and so does 10.625 from 10, yet the threshold is found at 10.3."""
    import types

    import pinbal.study.threshold as threshold

    def stand_in(body, push, controller, settings, report, jobs, sensing, true_body, start, library):
        below = 0.0 if start is None else start[0]
        falls = push > 10.3 or (push > 7.5 and push - below > 1.0)
        summary = types.SimpleNamespace(push=push, falls=falls)
        return types.SimpleNamespace(summary=summary, plan=types.SimpleNamespace(solution=f"plan {push}"))

    monkeypatch.setattr(threshold, "run_push", stand_in)
    found = threshold.find_threshold(load_body("one_link"), "ddp", 1, tolerance=0.05, largest=20.0)
    assert 10.25 <= found.balanced <= 10.3 < found.falls <= found.balanced + 0.05
    assert found.plan == f"plan {found.balanced}"
