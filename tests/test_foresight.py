"""What the controllers know of a push that lasts (``BalanceSettings.foresight``, pinbal.settings):
``known``, its force in ddp's plan and in the delay-aware prediction; ``reactive``, only what
they sense. Judged by the plan of a body that knows nothing (the standing one), by the loop's
torques replayed from their definitions, by the one-joint bound, and by the impulse, which both
foresights must treat alike."""
from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from pinbal.cli import cli
from pinbal.control.problem import BalanceProblem
from pinbal.control.sensing import Sensing, sensed
from pinbal.control.simulate import linear_controller, simulate
from pinbal.errors import InputError
from pinbal.model.body import load_body
from pinbal.model.one_joint_bound import one_joint_bound
from pinbal.model.push_force import PushForce
from pinbal.push_shape import PushShape
from pinbal.settings import BalanceSettings
from pinbal.study.one_push import run_push
from pinbal.study.threshold import find_threshold

RECT = PushShape(duration=0.3)


def settings(foresight: str, shape: PushShape = RECT) -> BalanceSettings:
    return BalanceSettings(push_shape=shape, foresight=foresight)


def test_a_reactive_plan_is_the_standing_one_and_the_push_still_acts():
    body = load_body("two_link")
    run = run_push(body, 10.0, "ddp", settings("reactive"))
    plan = run.plan.solution
    assert run.plan.problem.push_force is None
    assert not plan.us.any() and not plan.xs.any()  # upright at rest, no force known: stand still
    sim = run.simulation
    assert np.abs(sim.q).max() > 0.01  # the push moved the body all the same
    expected = np.clip(np.einsum("kij,kj->ki", plan.K, sim.xs[:-1]), -body.tau_limit, body.tau_limit)
    assert np.array_equal(sim.tau, expected)  # the plan's local law around standing: u = K x
    assert run.summary.push_foresight == "reactive"


def test_an_impulse_is_the_same_to_either_foresight():
    body = load_body("two_link")
    known, reactive = (run_push(body, 12.0, "ddp", settings(f, PushShape())) for f in ("known", "reactive"))
    assert np.array_equal(known.simulation.xs, reactive.simulation.xs)
    assert known.summary.cost == reactive.summary.cost


def test_a_reactive_prediction_leaves_the_force_out():
    """lqr behind a 100 ms delay, predicting: reactive, its prediction is the free model's."""
    body, d = load_body("two_link"), 10
    sensing = Sensing(delay=d * 0.01, predict=True)
    run = run_push(body, 12.0, "lqr", settings("reactive"), sensing=sensing)
    problem = BalanceProblem(body, 12.0, settings("known"))
    law = sensed(linear_controller(problem.lqr.gain), sensing, problem.dynamics, problem.horizon, problem.u_lower,
                 problem.u_upper, push=None)
    expected = simulate(problem.dynamics, problem.x0, law, problem.horizon,
                        push=PushForce.of(body, 12.0, RECT, problem.dt))
    assert np.array_equal(run.simulation.xs, expected.xs)
    known = run_push(body, 12.0, "lqr", settings("known"), sensing=sensing)
    assert not np.array_equal(known.simulation.xs, expected.xs)  # the known force does change the prediction


def test_knowing_the_push_is_worth_pushes_and_neither_beats_the_bound():
    """One link, a 0.5 s rectangle: the known-push optimum comes within 1 % below the exact bound;
    the reactive one, which only senses, balances less, and neither exceeds it."""
    body, shape = load_body("one_link"), PushShape(duration=0.5)
    bound = one_joint_bound(body, 1, shape=shape)
    known, reactive = (find_threshold(body, "ddp", 1, settings(f, shape), tolerance=0.05, largest=40.0).balanced
                       for f in ("known", "reactive"))
    assert 0.99 * bound <= known <= bound
    assert reactive <= known - 5.0


def test_foresight_is_checked_and_recorded():
    with pytest.raises(InputError, match="foresight 'psychic'"):
        BalanceSettings(foresight="psychic")
    result = CliRunner().invoke(cli, ["lqr", "--body", "one_link", "--push", "5", "--duration", "0.2", "--foresight",
                                      "reactive", "--horizon", "1", "--json", "-", "--quiet"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["push_foresight"] == "reactive"
