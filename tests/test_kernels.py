"""The gaps hook ``steps`` of a balance problem (``pinbal.solvers.boxddp``'s protocol): every knot's
f(x_i, u_i) equal to ``step``'s bit for bit, and a multiple-shooting solve with the hook the same
solve as through ``step`` per knot."""
import numpy as np
import pytest

from pinbal.control.optimize import lqr_plan_guess
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.settings import BUILT_IN_BODIES
from pinbal.solvers.boxddp import Problem, _start, solve


@pytest.mark.parametrize("name", BUILT_IN_BODIES)
def test_steps_are_the_step_at_every_knot(name):
    problem = BalanceProblem(load_body(name, 0.5), 12.5)
    rng, n = np.random.default_rng(3), problem.body.nq
    xs, us = rng.normal(0.0, 0.5, (41, 2 * n)), rng.normal(size=(40, n)) * problem.u_upper
    steps = problem.steps(xs, us)
    assert steps.shape == (40, 2 * n)
    assert np.array_equal(steps, np.array([problem.step(x, u) for x, u in zip(xs, us)]))


class _WithoutSteps(Problem):
    """The problem without its ``steps`` hook: box-DDP's default, ``step`` per knot."""

    def __init__(self, problem):
        self.x0, self.horizon, self.u_lower, self.u_upper = problem.x0, problem.horizon, problem.u_lower, problem.u_upper
        self.step, self.cost, self.derivatives = problem.step, problem.cost, problem.derivatives
        self.closed_loop_rollout = problem.closed_loop_rollout


def test_a_multiple_shooting_solve_with_the_hook_equals_the_solve_without_it():
    problem = BalanceProblem(load_body("two_link"), 15.0)
    guess, without = lqr_plan_guess(problem), _WithoutSteps(problem)
    assert type(without).steps is Problem.steps
    gaps, reference_gaps = _start(problem, guess)[2], _start(without, guess)[2]
    assert np.max(np.abs(gaps)) > 1e-6  # a start with gaps
    assert np.array_equal(gaps, reference_gaps)
    ours, theirs = solve(problem, guess, max_iterations=30), solve(without, guess, max_iterations=30)
    assert ours.iterations == theirs.iterations > 1
    assert ours.cost == theirs.cost and np.array_equal(ours.xs, theirs.xs) and np.array_equal(ours.K, theirs.K)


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
