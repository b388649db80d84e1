"""Solver oracles: DDP equals Riccati on linear-quadratic problems; the box QP satisfies KKT."""
import numpy as np
import pytest

from solvers.boxddp import Derivatives, solve
from solvers.qp import solve_box_qp


class LinearQuadratic:
    """x+ = A x + B u, cost sum x'Qx + u'Ru + x_N' P x_N, box on u."""

    def __init__(self, rng, nx=4, nu=2, horizon=30, bound=np.inf):
        self.A = np.eye(nx) + 0.1 * rng.normal(size=(nx, nx))
        self.B = rng.normal(size=(nx, nu))
        self.Q = np.diag(rng.uniform(0.1, 2.0, nx))
        self.R = np.diag(rng.uniform(0.1, 1.0, nu))
        self.P = np.diag(rng.uniform(1.0, 5.0, nx))
        self.x0 = rng.normal(size=nx)
        self.horizon = horizon
        self.u_lower, self.u_upper = -bound * np.ones(nu), bound * np.ones(nu)

    def step(self, x, u):
        return self.A @ x + self.B @ u

    def cost(self, xs, us):
        return float(np.einsum("ij,jk,ik->", xs[:-1], self.Q, xs[:-1])
                     + np.einsum("ij,jk,ik->", us, self.R, us) + xs[-1] @ self.P @ xs[-1])

    def derivatives(self, xs, us):
        n = len(us)
        return Derivatives(
            fx=np.broadcast_to(self.A, (n,) + self.A.shape), fu=np.broadcast_to(self.B, (n,) + self.B.shape),
            lx=2 * xs[:-1] @ self.Q, lu=2 * us @ self.R,
            lxx=np.broadcast_to(2 * self.Q, (n,) + self.Q.shape), luu=np.broadcast_to(2 * self.R, (n,) + self.R.shape),
            lux=None, terminal_lx=2 * self.P @ xs[-1], terminal_lxx=2 * self.P,
        )


def riccati(problem):
    """Finite-horizon discrete Riccati recursion: the optimal u_i = -G_i x_i and value x0'S0x0."""
    A, B, Q, R, S = problem.A, problem.B, problem.Q, problem.R, problem.P
    gains = []
    for _ in range(problem.horizon):
        G = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
        S = Q + A.T @ S @ (A - B @ G)
        gains.append(G)
    gains.reverse()
    x, us = problem.x0, []
    for G in gains:
        us.append(-G @ x)
        x = problem.step(x, us[-1])
    return np.array(us), np.array(gains), S


@pytest.mark.parametrize("seed", range(5))
def test_ddp_equals_riccati_in_one_iteration(seed):
    problem = LinearQuadratic(np.random.default_rng(seed))
    us_star, gains, S = riccati(problem)
    value = problem.x0 @ S @ problem.x0
    history = []
    solution = solve(problem, callback=lambda i, cost: history.append((i, cost)))
    assert history[0][0] == 1 and len(history) == 1  # one accepted full step, then converged
    assert solution.converged
    np.testing.assert_allclose(solution.us, us_star, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(solution.K, -gains, rtol=1e-7, atol=1e-9)
    assert solution.cost == pytest.approx(value, rel=1e-10)


def test_value_function_is_the_riccati_value():
    """V(x) = x'S0x at the first knot: Vx = 2 S0 x0, Vxx = 2 S0."""
    problem = LinearQuadratic(np.random.default_rng(7))
    _, _, S = riccati(problem)
    solution = solve(problem)
    np.testing.assert_allclose(solution.Vxx[0], 2 * S, rtol=1e-9)
    np.testing.assert_allclose(solution.Vx[0], 2 * S @ problem.x0, rtol=1e-8, atol=1e-10)


def test_clamped_controls_stay_in_the_box_and_beat_clipped_riccati():
    problem = LinearQuadratic(np.random.default_rng(3), bound=0.3)
    solution = solve(problem)
    assert solution.converged
    assert np.all(solution.us <= 0.3 + 1e-12) and np.all(solution.us >= -0.3 - 1e-12)
    assert np.any(np.isclose(np.abs(solution.us), 0.3))  # the bound is active somewhere
    _, gains, _ = riccati(problem)
    xs, clipped = [problem.x0], []
    for G in gains:
        clipped.append(np.clip(-G @ xs[-1], -0.3, 0.3))
        xs.append(problem.step(xs[-1], clipped[-1]))
    assert solution.cost < problem.cost(np.array(xs), np.array(clipped))


@pytest.mark.parametrize("seed", range(20))
def test_box_qp_satisfies_kkt(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 6))
    M = rng.normal(size=(n, n))
    H = M @ M.T + 0.1 * np.eye(n)
    g = rng.normal(scale=3.0, size=n)
    lower, upper = -rng.uniform(0.0, 1.0, n), rng.uniform(0.0, 1.0, n)
    sol = solve_box_qp(H, g, lower, upper)
    k, z = sol.k, sol.z
    assert np.all(k >= lower - 1e-12) and np.all(k <= upper + 1e-12)
    np.testing.assert_allclose(H @ k + g + z, 0.0, atol=1e-7)  # stationarity
    at_upper, at_lower = np.isclose(k, upper, atol=1e-7), np.isclose(k, lower, atol=1e-7)
    assert np.all(z[at_upper & ~at_lower] >= -1e-7) and np.all(z[at_lower & ~at_upper] <= 1e-7)
    np.testing.assert_allclose(z[~at_upper & ~at_lower], 0.0, atol=1e-7)  # complementarity
    assert np.array_equal(sol.clamped, at_upper | at_lower)
