"""Solver oracles: DDP equals Riccati on linear-quadratic problems; the box QP satisfies KKT;
multiple shooting closes the gaps of a state trajectory that is not a rollout. Every problem here
is written here (pinbal's balance problems: tests/test_balance_multiple_shooting.py)."""
import numpy as np
import proxsuite
import pytest

from pinbal.solvers.boxddp import Derivatives, Guess, Problem, rollout, solve
from pinbal.solvers.qp import InfeasibleQP, constrained_gain, solve_box_qp, solve_general_qp


class LinearQuadratic(Problem):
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


# --- multiple shooting: a guess of states that are not a rollout of the controls ---------------

def gaps_of(problem, xs, us):
    return np.array([problem.step(x, u) for x, u in zip(xs[:-1], us)]) - xs[1:]


@pytest.mark.parametrize("seed", range(5))
def test_gapped_guess_reaches_riccati_in_one_step(seed):
    """Linear dynamics: the first full step closes every gap and lands on the Riccati optimum."""
    problem = LinearQuadratic(np.random.default_rng(seed))
    us_star, _, S = riccati(problem)
    rng = np.random.default_rng(100 + seed)
    guess = Guess(us=rng.normal(size=us_star.shape), xs=rng.normal(size=(problem.horizon + 1, len(problem.x0))))
    start = solve(problem, guess, max_iterations=0)  # the first iterate: the states as given, x0 first
    np.testing.assert_array_equal(start.xs[1:], guess.xs[1:])
    np.testing.assert_array_equal(start.xs[0], problem.x0)
    assert start.gap == np.abs(gaps_of(problem, start.xs, start.us)).max() > 0.1
    assert not start.converged
    history = []
    solution = solve(problem, guess, callback=lambda i, cost: history.append((i, cost)))
    value = problem.x0 @ S @ problem.x0
    assert len(history) == 1 and history[0][1] == pytest.approx(value, rel=1e-10)  # one full step
    assert solution.converged and solution.gap == 0.0
    np.testing.assert_array_equal(gaps_of(problem, solution.xs, solution.us), 0.0)
    np.testing.assert_allclose(solution.us, us_star, rtol=1e-8, atol=1e-8)
    assert solution.cost == pytest.approx(value, rel=1e-10)


def test_a_rollout_given_as_states_is_the_feasible_start():
    """States that are the rollout of the controls have no gaps: the same solve as from the controls."""
    problem = LinearQuadratic(np.random.default_rng(8), bound=0.3)
    us = np.random.default_rng(9).uniform(-0.5, 0.5, (problem.horizon, 2))  # some outside the box: clipped
    xs, clipped = rollout(problem, Guess(us=us))
    feasible, gapped = solve(problem, Guess(us=us)), solve(problem, Guess(us=us, xs=xs))
    assert gapped.converged and gapped.gap == 0.0
    np.testing.assert_array_equal(gapped.us, feasible.us)
    assert gapped.cost_history == feasible.cost_history


def test_no_convergence_while_gaps_are_open():
    """Controls without effect (B = 0) are optimal at zero: the feed-forward step is zero from the
    start, yet the solve goes on until the gaps are closed."""
    problem = LinearQuadratic(np.random.default_rng(5))
    problem.B = np.zeros_like(problem.B)
    rng = np.random.default_rng(6)
    guess = Guess(us=np.zeros((problem.horizon, 2)), xs=rng.normal(size=(problem.horizon + 1, len(problem.x0))))
    solution = solve(problem, guess)
    assert solution.converged and solution.gap == 0.0 and solution.iterations == 2
    np.testing.assert_array_equal(solution.k, 0.0)
    np.testing.assert_array_equal(solution.xs, rollout(problem, guess)[0])  # the rollout of zero controls


class KinkedCounted(LinearQuadratic):
    """The cost with a kink 1e5 sum |u| its derivatives leave out (from zero controls every trial
    climbs, so every line search fails), counting the derivative calls."""

    calls = 0

    def cost(self, xs, us):
        return super().cost(xs, us) + 1e5 * float(np.sum(np.abs(us)))

    def derivatives(self, xs, us):
        self.calls += 1
        return super().derivatives(xs, us)


def test_a_failed_line_search_keeps_the_iterates_derivatives():
    """After a failed line search the iterate is the same, so are its derivatives: one derivative
    call an iterate (the start and each accepted step, counted by the cost history), while the
    failed searches raise the regularisation to its limit (measured: 26 iterations, 3 accepted)."""
    problem = KinkedCounted(np.random.default_rng(3), bound=0.4)
    solution = solve(problem)
    assert solution.reason == "line search failed at maximal regularisation"
    assert problem.calls == len(solution.cost_history) and solution.iterations >= problem.calls + 19


# --- general linear control constraints C u + D x <= e ---------------------------------------

@pytest.mark.parametrize("seed", range(20))
def test_general_qp_satisfies_kkt(seed):
    """The backward pass's QP with a box and general rows: feasible, stationary
    (H k + g + z + C'y = 0), multipliers of the right signs and complementary."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 6)), int(rng.integers(1, 5))
    M = rng.normal(size=(n, n))
    H, g = M @ M.T + 0.1 * np.eye(n), rng.normal(scale=3.0, size=n)
    lower, upper = -rng.uniform(0.2, 2.0, n), rng.uniform(0.2, 2.0, n)
    rows, bound = rng.normal(size=(m, n)), rng.uniform(0.0, 0.5, m)  # k = 0 is feasible
    sol = solve_general_qp(H, g, lower, upper, rows, bound)
    k, z, y = sol.k, sol.z, sol.y
    assert np.all(k >= lower - 1e-10) and np.all(k <= upper + 1e-10) and np.all(rows @ k <= bound + 1e-10)
    np.testing.assert_allclose(H @ k + g + z + rows.T @ y, 0.0, atol=1e-8)
    assert np.all(y >= 0.0)
    np.testing.assert_allclose(y * (rows @ k - bound), 0.0, atol=1e-8)
    at_upper, at_lower = np.isclose(k, upper, atol=1e-8), np.isclose(k, lower, atol=1e-8)
    assert np.all(z[at_upper] >= -1e-8) and np.all(z[at_lower] <= 1e-8)
    np.testing.assert_allclose(z[~at_upper & ~at_lower], 0.0, atol=1e-8)


def test_general_qp_reports_an_empty_feasible_set_and_nan_data():
    with pytest.raises(InfeasibleQP):
        solve_general_qp(np.eye(2), np.zeros(2), -np.ones(2), np.ones(2), np.array([[1.0, 0.0]]), np.array([-2.0]))
    with pytest.raises(ArithmeticError, match="non-finite"):  # proxsuite never returns on NaN data
        solve_general_qp(np.eye(2), np.zeros(2), -np.ones(2), np.ones(2), np.full((1, 2), np.nan), np.array([1.0]))


@pytest.mark.parametrize("seed", range(5))
def test_constrained_gain_is_the_sensitivity_of_the_qp_solution(seed):
    """The QP min 0.5 du'H du + (Qu + Qux dx)'du s.t. C du <= r - F dx: its solution moves as
    K dx for small dx (active set fixed), and K keeps the active rows: C_a K = -F_a."""
    rng = np.random.default_rng(seed)
    n, m, nx = 3, 2, 4
    M = rng.normal(size=(n, n))
    H, Qu, Qux = M @ M.T + np.eye(n), rng.normal(size=n), rng.normal(size=(n, nx))
    rows, F = rng.normal(size=(m, n)), rng.normal(size=(m, nx))
    free = -np.linalg.solve(H, Qu)
    bound = rows @ free - np.array([0.5, -0.5])  # the first row cuts the free minimum
    box = np.full(n, 1e3)

    def solution(dx):
        return solve_general_qp(H, Qu + Qux @ dx, -box, box, rows, bound - F @ dx)

    at_zero = solution(np.zeros(nx))
    assert list(at_zero.active) == [True, False]
    K = constrained_gain(H, Qux, rows[at_zero.active], F[at_zero.active])
    np.testing.assert_allclose(rows[at_zero.active] @ K, -F[at_zero.active], atol=1e-12)
    eps = 1e-6
    fd = np.array([(solution(eps * e).k - solution(-eps * e).k) / (2 * eps) for e in np.eye(nx)]).T
    np.testing.assert_allclose(K, fd, atol=1e-6)


class MixedConstrainedLQ(LinearQuadratic):
    """The linear-quadratic problem with constraints C u_i + D x_i <= e at every knot (the control
    constraints C(x) u <= d(x) = e - D x), active on part of the horizon."""

    def __init__(self, rng, m=2):
        super().__init__(rng, horizon=20)  # no box: C full rank, every state has a feasible control
        nx, nu = self.B.shape
        self.C, self.D = rng.normal(size=(m, nu)), 0.3 * rng.normal(size=(m, nx))
        us_free, _, _ = riccati(self)
        xs = [self.x0]
        for u in us_free:
            xs.append(self.step(xs[-1], u))
        xs = np.array(xs)
        slack = us_free @ self.C.T + xs[:-1] @ self.D.T
        self.e = np.quantile(slack, 0.6, axis=0)  # 40 % of the unconstrained knots violate each row

    def control_constraint(self, x):
        return self.C, self.e - self.D @ x

    def derivatives(self, xs, us):
        d = super().derivatives(xs, us)
        n = len(us)
        C = np.broadcast_to(self.C, (n,) + self.C.shape)
        constraints = (C, self.e - xs[:-1] @ self.D.T, np.broadcast_to(self.D, (n,) + self.D.shape))
        return Derivatives(**{**d.__dict__, "control_constraints": constraints})


def whole_horizon_qp(problem):
    """The same problem as one dense QP in the controls U (states eliminated, x_i = Phi_i x0 +
    Gamma_i U), by proxsuite: the controls, and the constraint rows and bounds in U."""
    nx, nu = problem.B.shape
    N = problem.horizon
    Phi, Gamma = [np.eye(nx)], [np.zeros((nx, N * nu))]
    for i in range(N):
        Phi.append(problem.A @ Phi[-1])
        G = problem.A @ Gamma[-1]
        G[:, i * nu:(i + 1) * nu] += problem.B
        Gamma.append(G)
    H, g = np.zeros((N * nu, N * nu)), np.zeros(N * nu)
    rows, bound = [], []
    for i in range(N + 1):
        weight = problem.P if i == N else problem.Q
        H += 2 * Gamma[i].T @ weight @ Gamma[i]
        g += 2 * Gamma[i].T @ weight @ Phi[i] @ problem.x0
        if i < N:
            select = np.zeros((nu, N * nu))
            select[:, i * nu:(i + 1) * nu] = np.eye(nu)
            H += 2 * select.T @ problem.R @ select
            rows.append(problem.C @ select + problem.D @ Gamma[i])
            bound.append(problem.e - problem.D @ Phi[i] @ problem.x0)
    rows, bound = np.vstack(rows), np.concatenate(bound)
    qp = proxsuite.proxqp.dense.QP(N * nu, 0, len(bound))
    qp.settings.eps_abs, qp.settings.eps_rel, qp.settings.verbose = 1e-11, 0.0, False
    qp.settings.max_iter = 10_000
    qp.init(H, g, None, None, rows, np.full(len(bound), -1e30), bound)
    qp.solve()
    assert qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    return qp.results.x.reshape(N, nu), rows, bound


@pytest.mark.parametrize("seed", range(4))  # seed 4: proxsuite's whole-horizon QP misses 1e-11
def test_ddp_with_general_constraints_equals_the_whole_horizon_qp(seed):
    problem = MixedConstrainedLQ(np.random.default_rng(seed))
    us_star, rows, bound = whole_horizon_qp(problem)
    assert np.sum(rows @ us_star.ravel() > bound - 1e-9) >= 3  # the constraints bind
    solution = solve(problem, tolerance=1e-14)
    assert solution.converged, solution.reason
    np.testing.assert_allclose(solution.us, us_star, atol=1e-8)
    violation = solution.us @ problem.C.T + solution.xs[:-1] @ problem.D.T - problem.e
    assert violation.max() <= 1e-9


class EmptyLinearisation(MixedConstrainedLQ):
    """The constrained problem with a box |u| <= 1 whose linearised rows (``derivatives``) add
    u_1 <= -2: the backward pass's QP at every knot is empty, while the rollouts' projection
    (``control_constraint``) still finds controls, as when rounding empties a nearly degenerate
    contact set at one knot."""

    def __init__(self, rng):
        super().__init__(rng)
        self.u_lower, self.u_upper = -np.ones(self.B.shape[1]), np.ones(self.B.shape[1])

    def derivatives(self, xs, us):
        d = super().derivatives(xs, us)
        C, bound, Cx = d.control_constraints
        n, nu = us.shape
        C = np.concatenate((C, np.broadcast_to(np.eye(nu)[:1], (n, 1, nu))), axis=1)
        bound = np.concatenate((bound, np.full((n, 1), -2.0)), axis=1)
        Cx = np.concatenate((Cx, np.zeros((n, 1, Cx.shape[2]))), axis=1)
        return Derivatives(**{**d.__dict__, "control_constraints": (C, bound, Cx)})


def test_a_knot_whose_qp_admits_no_control_ends_the_solve_with_the_reason():
    """The solve stops and says why, it does not raise (a contact reproduction once died of an
    InfeasibleQP in a random start's backward pass)."""
    solution = solve(EmptyLinearisation(np.random.default_rng(0)))
    assert not solution.converged and "infeasible" in solution.reason, solution.reason
