"""The direct-transcription oracle (pinbal/testing/transcription.py): its dynamics against Pinocchio's ABA,
its solutions' feasibility, and its optimum against the LQR value and against pinbal's solver."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pinbal.control.optimize import solve_push
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.testing.chain_urdf import chain_urdf, random_chain
from pinbal.testing.transcription import (
    ALL_STARTS,
    aba_error,
    criterion,
    forward_dynamics,
    oracle_cost,
    solve_transcription,
)

FEASIBILITY = 1e-8


def _random_model(tmp_path, seed: int, n_links: int) -> pin.Model:
    return load_body(random_chain(tmp_path / f"chain{n_links}.urdf", np.random.default_rng(seed), n_links)).model


def _mixed_chain(tmp_path) -> pin.Model:
    """Three links, the second about +y and the third's placement rotated 0.4 rad about y."""
    text = chain_urdf([0.8, 0.6, 0.7], [30.0, 20.0, 10.0], 1, 0.3, [(-1, 1)] * 3, [100.0] * 3)
    text = text.replace('<child link="l1"/><origin xyz="0 0 0.8"/><axis xyz="0 -1 0"/>',
                        '<child link="l1"/><origin xyz="0 0 0.8"/><axis xyz="0 1 0"/>')
    text = text.replace('<child link="l2"/><origin xyz="0 0 0.6"/>',
                        '<child link="l2"/><origin xyz="0.1 0 0.6" rpy="0 0.4 0"/>')
    path = tmp_path / "mixed.urdf"
    path.write_text(text)
    model = pin.buildModelFromUrdf(str(path))
    assert model.joints[2].shortname() == "JointModelRY"
    assert not np.allclose(model.jointPlacements[3].rotation, np.eye(3))
    return model


@pytest.mark.parametrize("body", ["one_link", "two_link", "four_link", "random3", "random5", "mixed"])
def test_forward_dynamics_match_aba(body, tmp_path):
    """The hand-written a = M^-1 (tau - b) equals pinocchio.aba at 25 random states and torques."""
    if body == "mixed":
        model = _mixed_chain(tmp_path)
    elif body.startswith("random"):
        model = _random_model(tmp_path, seed=len(body), n_links=int(body[-1]))
    else:
        model = load_body(body).model
    assert aba_error(model, np.random.default_rng(7), samples=25) < 1e-10


def test_rejects_a_joint_off_the_plane(tmp_path):
    text = chain_urdf([1.0, 1.0], [10.0, 10.0], 1, 0.5, [(-1, 1)] * 2, [100.0] * 2)
    path = tmp_path / "roll.urdf"
    path.write_text(text.replace('<child link="l1"/><origin xyz="0 0 1.0"/><axis xyz="0 -1 0"/>',
                                 '<child link="l1"/><origin xyz="0 0 1.0"/><axis xyz="1 0 0"/>'))
    with pytest.raises(ValueError, match="about"):
        forward_dynamics(pin.buildModelFromUrdf(str(path)))


@pytest.mark.parametrize("body,foot,push,start", [
    ("two_link", 1.0, 17.5, "lqr"),  # the ankle torque on its limit
    ("two_link", 1.0, -17.5, "zeros"),  # the hip on its upper limit
    ("four_link", 0.5, -15.0, "zeros"),  # ankle torque and hip angle on their limits
])
def test_solution_is_feasible_with_active_bounds(body, foot, push, start):
    problem = BalanceProblem(load_body(body, foot_scale=foot), push=push)
    result = solve_transcription(problem, start=start)
    assert result.success, result.status
    assert result.bound_violation <= FEASIBILITY
    assert result.defect <= FEASIBILITY
    assert not result.falls
    assert np.array_equal(result.xs[0], problem.x0)
    assert result.cost == pytest.approx(criterion(problem, result.xs, result.us), rel=1e-12)
    # the optimum really rests on a bound, so the test exercises them
    q = result.xs[1:, : problem.body.nq]
    on_torque = np.max(np.abs(result.us) - problem.u_upper) > -1e-6
    on_angle = np.min(np.minimum(q - problem.body.q_lower, problem.body.q_upper - q)) < 1e-6
    assert on_torque or on_angle
    if push < 0:
        assert on_angle


@pytest.mark.parametrize("body", ["two_link", "four_link"])
def test_small_push_costs_the_lqr_value(body):
    """At 0.1 N s the optimum is the LQ one: J = x0'P x0 (P solves the DARE of the same
    criterion, so the finite horizon with terminal P changes nothing). Measured: relative gap 4e-9
    (two-link) and 6e-9 (four-link), growing as push^2 with the nonlinearity."""
    problem = BalanceProblem(load_body(body), push=0.1)
    result = solve_transcription(problem, start="zeros")
    assert result.success
    assert result.cost == pytest.approx(problem.x0 @ problem.lqr.P @ problem.x0, rel=1e-7)


def test_agrees_with_pinbal_where_no_bound_is_active():
    """two-link 5 N s: nothing near a bound, so pinbal's optimum and the oracle's are the same
    problem's; their costs agree to 1e-6 relative either way, and the oracle started from
    pinbal's plan stays there."""
    body = load_body("two_link")
    optimum = solve_push(body, 5.0)
    pinbal_cost = optimum.problem.cost(optimum.solution.xs, optimum.solution.us)
    problem = BalanceProblem(body, push=5.0)
    result = solve_transcription(problem)
    assert result.success
    assert np.max(np.abs(result.us) / problem.u_upper) < 0.9
    assert result.cost == pytest.approx(pinbal_cost, rel=1e-6)
    warm = solve_transcription(problem, initial=(optimum.solution.xs, optimum.solution.us))
    assert warm.success and warm.start == "initial"
    assert warm.cost == pytest.approx(pinbal_cost, rel=1e-6)


def test_oracle_cost_balances_or_says_none():
    """two-link backward: -17.5 N s balances from every start; -20 N s is infeasible from every
    start (measured: also from the -18 N s optimum, which balances), so there is no plan."""
    balanced = oracle_cost(BalanceProblem(load_body("two_link"), push=-17.5), starts=ALL_STARTS)
    assert balanced is not None and balanced.success and not balanced.falls
    assert oracle_cost(BalanceProblem(load_body("two_link"), push=-20.0), starts=ALL_STARTS) is None
