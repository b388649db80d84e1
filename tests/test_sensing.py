"""The closed loop's sensing (``pinbal.control.sensing``) and the simulated body's model error
(``pinbal.model.model_error``), judged by their definitions replayed by hand, by the exact
prediction of an exact model, by the one-joint body's delayed bound, and by the scaling laws of
the dynamics."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from pinbal.control.problem import BalanceProblem
from pinbal.control.sensing import IDEAL, Sensing, sensed
from pinbal.control.simulate import linear_controller, simulate
from pinbal.errors import InputError
from pinbal.model.body import load_body
from pinbal.model.model_error import parse_model_error, scaled_body
from pinbal.model.one_joint_bound import one_joint_bound
from pinbal.settings import BalanceSettings
from pinbal.study.one_push import run_push
from pinbal.study.threshold import find_threshold

BELOW_BOUND = 0.01  # the delay-aware optimum's threshold within 1 % below the delayed bound
FALL_RULE_SLACK = 1e-4  # tests/test_threshold.py: the fall rule's finite horizon


def lqr_loop(body_name: str, push: float, sensing: Sensing):
    """The LQR's closed loop behind ``sensing``, and its problem."""
    problem = BalanceProblem(load_body(body_name), push)
    law = linear_controller(problem.lqr.gain)
    controller = sensed(law, sensing, problem.dynamics, problem.horizon, problem.u_lower, problem.u_upper)
    return simulate(problem.dynamics, problem.x0, controller, problem.horizon), problem


def test_ideal_sensing_is_the_law_itself():
    problem = BalanceProblem(load_body("two_link"), 10.0)
    law = linear_controller(problem.lqr.gain)
    assert sensed(law, IDEAL, problem.dynamics, problem.horizon, problem.u_lower, problem.u_upper) is law
    assert sensed(law, Sensing(predict=True), problem.dynamics, 400, problem.u_lower, problem.u_upper) is law


def test_a_blind_delayed_loop_applies_the_torque_of_the_state_d_steps_before():
    sim, problem = lqr_loop("two_link", 8.0, Sensing(delay=0.08))
    d = 8
    assert not sim.falls
    assert np.all(sim.tau[:d] == 0.0)  # nothing acts on the push before it is sensed
    expected = [np.clip(-problem.lqr.gain @ x, problem.u_lower, problem.u_upper) for x in sim.xs[:-1 - d]]
    assert np.array_equal(sim.tau[d:], expected)


def test_an_aware_delayed_loop_on_an_exact_model_is_the_ideal_loop_that_starts_late():
    """With an exact model and no noise the prediction is the true state: the loop is the LQR's own,
    its first d torques zero."""
    d = 10
    sim, problem = lqr_loop("two_link", 8.0, Sensing(delay=d * 0.01, predict=True))
    law = linear_controller(problem.lqr.gain)
    late = simulate(problem.dynamics, problem.x0, lambda k, x: np.zeros(2) if k < d else law(k, x), problem.horizon)
    assert not sim.stops_reached and not late.stops_reached
    np.testing.assert_allclose(sim.xs, late.xs, rtol=0, atol=1e-12)
    blind, _ = lqr_loop("two_link", 8.0, Sensing(delay=d * 0.01))
    assert problem.cost(sim.xs, sim.tau) < problem.cost(blind.xs, blind.tau)  # prediction pays


def test_noise_is_gaussian_of_the_given_deviations_drawn_from_the_seed():
    noise = (0.002, 0.03)
    sim, problem = lqr_loop("two_link", 5.0, Sensing(noise=noise, seed=7))
    again, _ = lqr_loop("two_link", 5.0, Sensing(noise=noise, seed=7))
    other, _ = lqr_loop("two_link", 5.0, Sensing(noise=noise, seed=8))
    assert np.array_equal(sim.xs, again.xs) and not np.array_equal(sim.xs, other.xs)
    drawn = np.random.default_rng(7).standard_normal((problem.horizon, 4)) * np.repeat(noise, 2)
    expected = [np.clip(-problem.lqr.gain @ (x + e), problem.u_lower, problem.u_upper) for x, e in zip(sim.xs, drawn)]
    assert np.array_equal(sim.tau, expected)


@pytest.mark.parametrize("delay_ms", [50, 100, 200])
@pytest.mark.parametrize("foot", [1.0, 0.5])
def test_one_link_delayed_thresholds_sit_on_the_delayed_bound(delay_ms, foot):
    """No controller exceeds the bound (braking at full torque from step d on); the delay-aware
    optimum comes within 1 % below it."""
    body = load_body("one_link", foot)
    d = delay_ms // 10
    bound = one_joint_bound(body, 1, delay_steps=d)
    assert bound < one_joint_bound(body, 1, delay_steps=d - 1) < one_joint_bound(body, 1)
    aware = find_threshold(body, "ddp", 1, sensing=Sensing(delay=delay_ms / 1e3, predict=True))
    assert (1 - BELOW_BOUND) * bound <= aware.balanced <= bound + FALL_RULE_SLACK
    for sensing in (Sensing(delay=delay_ms / 1e3), Sensing(delay=delay_ms / 1e3, predict=True)):
        lqr = find_threshold(body, "lqr", 1, sensing=sensing)
        assert lqr.balanced is None or lqr.balanced <= bound + FALL_RULE_SLACK


def test_the_delay_aware_plan_starts_from_the_coasted_state_and_its_torques_keep_the_box():
    body = load_body("two_link")
    plan = BalanceProblem(body, 10.0, BalanceSettings(plan_delay=0.05))
    plain = BalanceProblem(body, 10.0)
    x = plain.x0
    for _ in range(5):
        x = plain.dynamics.step(x, np.zeros(2))
    assert np.array_equal(plan.x0, x) and plan.horizon == plain.horizon - 5
    run = run_push(body, 10.0, "ddp", sensing=Sensing(delay=0.05, predict=True))
    assert np.all(run.simulation.tau[:5] == 0.0) and not run.summary.falls
    assert np.all(np.abs(run.simulation.tau) <= body.tau_limit + 1e-12)
    assert run.summary.delay == 0.05 and run.summary.predict is True
    assert run.summary.horizon == plain.horizon * plain.dt  # the loop spans the push's horizon


def test_the_scaled_body_scales_inertia_by_m_l2_and_gravity_by_m_l():
    body = load_body("four_link")
    scaled = scaled_body(body, mass=1.1, length=0.95)
    q = np.array([0.1, -0.2, 0.15, 0.3])
    for original, factor in ((pin.crba, 1.1 * 0.95**2), (pin.computeGeneralizedGravity, 1.1 * 0.95)):
        expected = factor * original(body.model, body.model.createData(), q)
        np.testing.assert_allclose(original(scaled.model, scaled.model.createData(), q), expected, rtol=1e-12)
    assert scaled.total_mass == pytest.approx(1.1 * body.total_mass)


def test_an_unscaled_true_body_is_the_plain_loop():
    body = load_body("two_link")
    plain = run_push(body, 12.5, "lqr").summary.as_dict()
    unscaled = run_push(body, 12.5, "lqr", true_body=scaled_body(body)).summary.as_dict()
    assert unscaled.pop("true_body") == "two_link (mass x1, length x1)"
    plain.pop("seconds"), unscaled.pop("seconds")
    assert plain == unscaled


def test_a_heavier_true_body_changes_the_loop():
    body = load_body("two_link")
    plain = run_push(body, 12.5, "lqr").summary
    heavier = run_push(body, 12.5, "lqr", true_body=scaled_body(body, mass=1.2)).summary
    assert heavier.cost != plain.cost and heavier.q_min != plain.q_min


@pytest.mark.parametrize("text", ["weight=2", "mass=0", "mass=-1", "mass=x", "length"])
def test_a_bad_model_error_is_refused(text):
    with pytest.raises(InputError):
        parse_model_error(text)


@pytest.mark.parametrize("delay, noise", [(-0.01, (0.0, 0.0)), (float("nan"), (0.0, 0.0)), (0.0, (-1.0, 0.0))])
def test_bad_sensing_is_refused(delay, noise):
    with pytest.raises(InputError):
        Sensing(delay=delay, noise=noise)


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pinbal.cli", *args], capture_output=True, text=True, timeout=300,
                          cwd=cwd)


@pytest.mark.parametrize("options", [["--delay", "-5"], ["--delay", "4000"], ["--noise", "1"], ["--noise", "-1,0"],
                                     ["--model-error", "weight=2"], ["--true-body", "four_link"],
                                     ["--true-body", "one_link", "--model-error", "mass=1.1"]])
def test_bad_loop_options_get_one_line_and_nothing_written(options, tmp_path):
    result = cli("lqr", "--push", "10", "--quiet", "--out", str(tmp_path / "out"), *options)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("pinbal: error: ")
    assert not (tmp_path / "out").exists()


def test_the_json_and_the_trajectory_file_record_the_loop(tmp_path):
    result = cli("lqr", "--push", "10", "--quiet", "--delay", "50", "--predict", "--noise", "0.001,0.01",
                 "--seed", "3", "--model-error", "mass=1.1", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "sensing: delay 50 ms (delay-aware), noise 0.001 rad, 0.01 rad/s (seed 3)" in result.stdout
    summary = json.loads((tmp_path / "summary.json").read_text())
    loop = {"delay": 0.05, "noise": [0.001, 0.01], "noise_seed": 3, "predict": True,
            "true_body": "two_link (mass x1.1, length x1)"}
    assert {key: summary[key] for key in loop} == loop
    with np.load(tmp_path / "trajectory.npz") as data:
        assert json.loads(str(data["loop"])) == loop
