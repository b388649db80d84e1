"""Crocoddyl as an oracle: the same balance problem built in Crocoddyl (pinbal/testing/crocoddyl_reference.py)
has the same dynamics and cost as pinbal's, and its SolverBoxFDDP reaches the cost pinbal's box-DDP
reaches."""
import numpy as np
import pytest

crocoddyl = pytest.importorskip("crocoddyl")

from pinbal.control.optimize import lqr_guess  # noqa: E402
from pinbal.control.problem import BalanceProblem  # noqa: E402
from pinbal.model.body import load_body  # noqa: E402
from pinbal.solvers.boxddp import rollout, solve  # noqa: E402
from pinbal.testing import crocoddyl_reference  # noqa: E402


@pytest.fixture(scope="module")
def two_link_10():
    problem = BalanceProblem(load_body("two_link"), push=10.0)
    return problem, crocoddyl_reference.build(problem)


@pytest.mark.parametrize("name", ["one_link", "two_link", "four_link"])
def test_one_crocoddyl_step_is_pinbals_step(name):
    """IntegratedActionModelEuler is the same semi-implicit Euler: v+ = v + dt a, q+ = q + dt v+,
    (pinbal's plan model, without the simulation's joint stops)."""
    problem = BalanceProblem(load_body(name), push=5.0)
    model = crocoddyl_reference.build(problem).running
    data = model.createData()
    rng = np.random.default_rng(1)
    n = problem.body.nq
    for _ in range(100):
        x = np.concatenate((rng.uniform(problem.body.q_lower, problem.body.q_upper), rng.normal(0.0, 3.0, n)))
        u = rng.uniform(problem.u_lower, problem.u_upper)
        model.calc(data, x, u)
        np.testing.assert_allclose(data.xnext, problem.step(x, u), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["two_link", "four_link"])
def test_crocoddyl_cost_is_pinbals_cost(name):
    """On a rollout and on wild trajectories far outside the joint limits (the bounds are
    constraints of pinbal's problem, not cost terms, and Crocoddyl has none)."""
    problem = BalanceProblem(load_body(name), push=10.0)
    shooting = crocoddyl_reference.build(problem).shooting
    rng = np.random.default_rng(2)
    n, steps = problem.body.nq, problem.horizon
    xs, us = rollout(problem, lqr_guess(problem))
    wild_xs = np.concatenate((rng.normal(0.0, 2.0, (steps + 1, n)), rng.normal(0.0, 5.0, (steps + 1, n))), axis=1)
    wild_us = rng.uniform(problem.u_lower, problem.u_upper, (steps, n))
    wild_xs[0] = problem.x0  # the shooting problem's x0; intermediate states are free (gaps)
    for trajectory in ((xs, us), (wild_xs, wild_us)):
        pinbal = problem.cost(*trajectory)
        assert shooting.calc(list(trajectory[0]), list(trajectory[1])) == pytest.approx(pinbal, rel=1e-12)


def test_crocoddyl_derivatives_are_pinbals(two_link_10):
    problem, reference = two_link_10
    xs, us = rollout(problem, lqr_guess(problem))
    xs = xs + np.random.default_rng(3).normal(0.0, 0.5, xs.shape)
    d = problem.derivatives(xs, us)
    model, data = reference.running, reference.running.createData()
    for i in range(0, problem.horizon, 7):
        model.calc(data, xs[i], us[i])
        model.calcDiff(data, xs[i], us[i])
        np.testing.assert_allclose(data.Fx, d.fx[i], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(data.Fu, d.fu[i], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(data.Lx, d.lx[i], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(data.Lu, d.lu[i], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(data.Lxx, d.lxx[i], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(data.Luu, d.luu[i], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(data.Lxu, 0.0, atol=0)
    terminal, terminal_data = reference.terminal, reference.terminal.createData()
    terminal.calc(terminal_data, xs[-1])
    terminal.calcDiff(terminal_data, xs[-1])
    assert terminal_data.cost == pytest.approx(problem.terminal_cost(xs[-1]), rel=1e-13)
    np.testing.assert_allclose(terminal_data.Lx, d.terminal_lx, rtol=1e-12)
    np.testing.assert_allclose(terminal_data.Lxx, d.terminal_lxx, rtol=1e-12)


def test_torque_box_is_pinbals():
    problem = BalanceProblem(load_body("two_link", foot_scale=0.5), push=5.0)  # half foot: ankle 35 N m
    reference = crocoddyl_reference.build(problem)
    for model in reference.shooting.runningModels:
        np.testing.assert_array_equal(model.u_lb, problem.u_lower)
        np.testing.assert_array_equal(model.u_ub, problem.u_upper)


def test_box_fddp_reaches_pinbals_cost(two_link_10):
    problem, reference = two_link_10
    guess = lqr_guess(problem)
    xs, us = rollout(problem, guess)
    ours = solve(problem, guess)
    theirs = crocoddyl_reference.solve(reference, xs, us)
    assert ours.converged and theirs.converged
    # Crocoddyl's own cost of its trajectory is pinbal's cost of it: the problems are the same
    assert theirs.cost == pytest.approx(problem.cost(theirs.xs, theirs.us), rel=1e-9)
    assert problem.cost(theirs.xs, theirs.us) == pytest.approx(ours.cost, rel=1e-6)
    assert problem.cost(ours.xs, ours.us) == ours.cost
    assert problem.cost(theirs.xs, theirs.us) < problem.cost(xs, us)  # both improved on the guess
    np.testing.assert_allclose(theirs.us, ours.us, atol=1e-3 * np.max(problem.u_upper))
