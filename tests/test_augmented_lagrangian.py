"""The augmented-Lagrangian outer loop against an exact oracle: on a linear-quadratic problem
with state bounds the whole problem is one convex QP (states are affine in the controls), which
proxsuite solves directly; the constrained box-DDP must reach its optimum."""
import numpy as np
import proxsuite
import pytest
from test_boxddp import LinearQuadratic

from pinbal.solvers.augmented_lagrangian import ConstrainedProblem, solve_constrained, violation


class BoundedLinearQuadratic(LinearQuadratic, ConstrainedProblem):
    """LinearQuadratic with x_lower <= x_i <= x_upper on the first state, i = 1..N."""

    def __init__(self, rng, bound, **options):
        super().__init__(rng, **options)
        self.bound = bound

    def constraints(self, xs, us):
        c = np.stack((xs[:, 0] - self.bound, -self.bound - xs[:, 0]), axis=1)
        c[0] = -np.inf
        return c

    def constraint_jacobians(self, xs, us):
        cx = np.zeros((len(xs), 2, len(self.x0)))
        cx[:, 0, 0], cx[:, 1, 0] = 1.0, -1.0
        return cx, None


def condensed_qp_optimum(problem):
    """x = Phi x0 + Gamma u stacked over the knots; minimise the cost over u subject to the
    bounds, by proxsuite's dense QP: returns the optimal controls (N, nu)."""
    A, B, n, nx, nu = problem.A, problem.B, problem.horizon, len(problem.x0), problem.B.shape[1]
    Phi = np.zeros(((n + 1) * nx, nx))
    Gamma = np.zeros(((n + 1) * nx, n * nu))
    Phi[:nx] = np.eye(nx)
    for i in range(n):
        Phi[(i + 1) * nx:(i + 2) * nx] = A @ Phi[i * nx:(i + 1) * nx]
        Gamma[(i + 1) * nx:(i + 2) * nx] = A @ Gamma[i * nx:(i + 1) * nx]
        Gamma[(i + 1) * nx:(i + 2) * nx, i * nu:(i + 1) * nu] = B
    weights = np.zeros(((n + 1) * nx, (n + 1) * nx))
    for i in range(n):
        weights[i * nx:(i + 1) * nx, i * nx:(i + 1) * nx] = problem.Q
    weights[n * nx:, n * nx:] = problem.P
    H = 2 * (Gamma.T @ weights @ Gamma + np.kron(np.eye(n), problem.R))
    g = 2 * Gamma.T @ weights @ Phi @ problem.x0
    rows = [(i + 1) * nx for i in range(n)]  # the first state of x_1..x_N
    C = Gamma[rows]
    offset = Phi[rows] @ problem.x0
    qp = proxsuite.proxqp.dense.QP(n * nu, 0, n, False)
    qp.settings.eps_abs = 1e-10
    qp.settings.max_iter = 100000
    qp.settings.verbose = False
    qp.init(H, g, None, None, C, -problem.bound - offset, problem.bound - offset)
    qp.solve()
    assert qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    return qp.results.x.reshape(n, nu)


@pytest.mark.parametrize("seed", range(4))
def test_constrained_ddp_reaches_the_condensed_qp_optimum(seed):
    problem = BoundedLinearQuadratic(np.random.default_rng(seed), bound=np.inf)
    unconstrained = solve_constrained(problem)
    problem.bound = 0.5 * np.max(np.abs(unconstrained.xs[1:, 0]))  # cuts the free optimum in half
    us_star = condensed_qp_optimum(problem)
    xs_star = [problem.x0]
    for u in us_star:
        xs_star.append(problem.step(xs_star[-1], u))
    optimum = problem.cost(np.array(xs_star), us_star)
    solution = solve_constrained(problem)
    print(f"seed {seed}: AL {solution.cost:.10f} QP {optimum:.10f} violation {solution.violation:.2e} "
          f"outer {solution.outer_iterations} inner {solution.iterations}")
    assert solution.converged
    assert solution.violation <= 1e-7
    assert violation(problem, solution.xs, solution.us) == solution.violation
    assert solution.cost == pytest.approx(optimum, rel=1e-6)
    np.testing.assert_allclose(solution.us, us_star, atol=1e-3 * np.max(np.abs(us_star)))
    # KKT of the bounds: multipliers non-negative, zero where the bound is inactive
    c = problem.constraints(solution.xs, solution.us)[1:]
    multipliers = solution.multipliers[1:]
    assert np.all(multipliers >= 0.0) and multipliers.max() > 0.0
    assert np.all(multipliers[c < -1e-3] == 0.0)
    assert unconstrained.cost < solution.cost  # the bound costs something


def test_inactive_constraints_change_nothing():
    """Bounds the free optimum never reaches: one outer iteration, box-DDP's own optimum."""
    from pinbal.solvers.boxddp import solve

    problem = BoundedLinearQuadratic(np.random.default_rng(7), bound=1e3)
    free = solve(problem)
    constrained = solve_constrained(problem)
    assert constrained.outer_iterations == 1
    assert constrained.cost == pytest.approx(free.cost, rel=1e-12)
    assert not constrained.multipliers.any()


class CountedBounded(BoundedLinearQuadratic):
    """BoundedLinearQuadratic counting its derivative calls."""

    calls = 0

    def derivatives(self, xs, us):
        self.calls += 1
        return super().derivatives(xs, us)


def test_an_outer_iteration_restarts_with_the_derivatives_of_its_iterate(monkeypatch):
    """An inner solve that converges asked last for the derivatives at its final iterate; the next
    outer iteration restarts there and has them from that request (``_problem_derivatives``): the
    same solution as when every request is computed, one call fewer a restart."""
    import pinbal.solvers.augmented_lagrangian as augmented_lagrangian

    problem = CountedBounded(np.random.default_rng(0), bound=np.inf)
    problem.bound = 0.5 * np.max(np.abs(solve_constrained(problem).xs[1:, 0]))
    problem.calls = 0
    kept = solve_constrained(problem)
    kept_calls, problem.calls = problem.calls, 0
    monkeypatch.setattr(augmented_lagrangian, "_problem_derivatives",
                        lambda problem, members, xs, us: problem.batch_derivatives(xs, us))
    computed = solve_constrained(problem)
    for name in ("xs", "us", "multipliers"):
        assert np.array_equal(getattr(kept, name), getattr(computed, name))
    assert kept.cost == computed.cost and kept.converged and kept.outer_iterations >= 3
    assert kept_calls == problem.calls - (kept.outer_iterations - 1)
