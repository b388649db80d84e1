"""The compiled gaps hook ``steps`` of a balance problem (``pinbal.solvers.boxddp``'s protocol): every
knot's f(x_i, u_i) equal to ``step``'s (Pinocchio's ABA) to rounding and bit for bit to the compiled
rollout's step, and a multiple-shooting solve with the hook equal to the same solve through ``step``
per knot to rounding."""
import numpy as np
import pytest

from pinbal.body import load_body
from pinbal.optimize import lqr_plan_guess
from pinbal.problem import BalanceProblem
from pinbal.settings import BUILT_IN_BODIES
from pinbal.solvers.boxddp import _start, solve


@pytest.mark.parametrize("name", BUILT_IN_BODIES)
def test_steps_are_the_step_at_every_knot(name):
    problem = BalanceProblem(load_body(name, 0.5), 12.5)
    rng, n = np.random.default_rng(3), problem.body.nq
    xs, us = rng.normal(0.0, 0.5, (41, 2 * n)), rng.normal(size=(40, n)) * problem.u_upper
    steps = problem.steps(xs, us)
    assert steps.shape == (40, 2 * n)
    zero_gains, zero = np.zeros((1, n, 2 * n)), np.zeros((1, 2 * n))
    for x, u, landed in zip(xs, us, steps):
        pinocchio = problem.step(x, u)
        assert np.max(np.abs(landed - pinocchio)) <= 1e-12 * (1.0 + np.max(np.abs(pinocchio)))
        rolled, _ = problem.dynamics.rollout(x, u[None], zero_gains, zero, zero, np.full(n, -np.inf), np.full(n, np.inf))
        assert np.array_equal(landed, rolled[1])


class _WithoutSteps:
    """The problem without its ``steps`` hook: box-DDP falls back to ``step`` per knot."""

    def __init__(self, problem):
        self.x0, self.horizon, self.u_lower, self.u_upper = problem.x0, problem.horizon, problem.u_lower, problem.u_upper
        self.step, self.cost, self.derivatives = problem.step, problem.cost, problem.derivatives
        self.closed_loop_rollout = problem.closed_loop_rollout


def test_a_multiple_shooting_solve_with_the_hook_equals_the_solve_without_it():
    problem = BalanceProblem(load_body("two_link"), 15.0)
    guess, without = lqr_plan_guess(problem), _WithoutSteps(problem)
    assert not hasattr(without, "steps")
    gaps, reference_gaps = _start(problem, guess)[2], _start(without, guess)[2]
    assert np.max(np.abs(gaps)) > 1e-6  # a start with gaps
    np.testing.assert_allclose(gaps, reference_gaps, rtol=0, atol=1e-13)
    ours, theirs = solve(problem, guess, max_iterations=30), solve(without, guess, max_iterations=30)
    assert ours.iterations == theirs.iterations > 1
    assert ours.cost == pytest.approx(theirs.cost, rel=1e-9)
    np.testing.assert_allclose(ours.xs, theirs.xs, rtol=0, atol=1e-8)


def test_the_constrained_solve_takes_the_gaps_from_the_hook():
    """The augmented Lagrangian's wrapper passes ``steps`` on: a multiple-shooting start's gaps never
    go through ``step`` knot by knot."""
    from pinbal.solvers.augmented_lagrangian import solve_constrained

    problem = BalanceProblem(load_body("two_link"), 15.0)
    calls = []

    def counted_step(x, u, step=problem.step):
        calls.append(1)
        return step(x, u)

    problem.step = counted_step
    solution = solve_constrained(problem, lqr_plan_guess(problem), max_iterations=30)
    assert solution.iterations > 1 and solution.outer_iterations >= 1
    assert calls == []
