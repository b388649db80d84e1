"""Finite-difference oracles for every analytic derivative: dynamics and criterion."""
import numpy as np
import pytest

from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.settings import BalanceSettings
from pinbal.testing.chain_urdf import random_chain

STEP = 1e-6
TOLERANCE = 1e-5  # about the error of central differences at this step, relative


def central_difference(f, x, step=STEP):
    columns = []
    for j in range(len(x)):
        e = np.zeros_like(x)
        e[j] = step
        columns.append((f(x + e) - f(x - e)) / (2 * step))
    return np.stack(columns, axis=-1)


def random_knot(problem, rng):
    n = problem.body.nq
    q = rng.uniform(problem.body.q_lower, problem.body.q_upper)
    v = rng.normal(0.0, 1.0, n)
    u = rng.uniform(problem.u_lower, problem.u_upper)
    return np.concatenate((q, v)), u


def assert_dynamics_derivatives(problem, rng, knots=5):
    n = problem.body.nq
    for _ in range(knots):
        x, u = random_knot(problem, rng)
        fx, fu = problem.dynamics.jacobians(x[None], u[None])
        fx_fd = central_difference(lambda x_: problem.step(x_, u), x)
        fu_fd = central_difference(lambda u_: problem.step(x, u_), u)
        scale = 1.0 + np.abs(fx_fd).max()
        np.testing.assert_allclose(fx[0], fx_fd, atol=TOLERANCE * scale)
        np.testing.assert_allclose(fu[0], fu_fd, atol=TOLERANCE * max(1e-3, np.abs(fu_fd).max()))
        assert fx.shape == (1, 2 * n, 2 * n)


@pytest.mark.parametrize("name", ["one_link", "two_link", "four_link"])
def test_dynamics_jacobians_match_finite_differences(name):
    problem = BalanceProblem(load_body(name), 10.0, BalanceSettings(horizon=0.5))
    assert_dynamics_derivatives(problem, np.random.default_rng(1))


@pytest.mark.parametrize("n_links", [2, 3, 5])
def test_random_chain_jacobians_match_finite_differences(tmp_path, n_links):
    rng = np.random.default_rng(n_links)
    body = load_body(random_chain(tmp_path / "chain.urdf", rng, n_links))
    assert_dynamics_derivatives(BalanceProblem(body, 5.0, BalanceSettings(horizon=0.5)), rng)


@pytest.mark.parametrize("name", ["two_link", "four_link"])
def test_criterion_derivatives_match_finite_differences(name):
    body = load_body(name)
    problem = BalanceProblem(body, 10.0, BalanceSettings(horizon=0.5, velocity_weight=0.7))
    criterion, rng = problem.criterion, np.random.default_rng(2)
    for _ in range(5):
        x, u = random_knot(problem, rng)
        lx, lu, lxx, luu = criterion.derivatives(x[None], u[None])
        cost_x = lambda x_: criterion.running_cost(x_[None], u[None])[0]
        cost_u = lambda u_: criterion.running_cost(x[None], u_[None])[0]
        np.testing.assert_allclose(lx[0], central_difference(cost_x, x), rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(lu[0], central_difference(cost_u, u), rtol=1e-6, atol=1e-7)
        grad_x = lambda x_: criterion.derivatives(x_[None], u[None])[0][0]
        grad_u = lambda u_: criterion.derivatives(x[None], u_[None])[1][0]
        np.testing.assert_allclose(lxx[0], central_difference(grad_x, x, 1e-7), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(luu[0], central_difference(grad_u, u, 1e-7), rtol=1e-5, atol=1e-6)


def test_terminal_value_gradient_matches_finite_differences():
    problem = BalanceProblem(load_body("two_link"), 10.0, BalanceSettings(horizon=0.5))
    rng = np.random.default_rng(3)
    xs = rng.normal(0.0, 0.1, (problem.horizon + 1, 4))
    us = rng.normal(0.0, 10.0, (problem.horizon, 2))
    d = problem.derivatives(xs, us)
    np.testing.assert_allclose(
        d.terminal_lx, central_difference(problem.terminal_cost, xs[-1]), rtol=1e-6, atol=1e-8
    )


def test_push_velocity_matches_impulse_momentum():
    """Eq. 1 on the one-link rod: dv = p * 1.5 / (m L^2 / 3), a forward push tips it forward (-)."""
    from pinbal.model.perturbation import push_velocity

    dv = push_velocity(load_body("one_link"), 10.0)
    assert dv.shape == (1,)
    assert dv[0] == pytest.approx(-10.0 * 1.5 / (70.0 * 4.0 / 3.0), rel=1e-12)
