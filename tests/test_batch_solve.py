"""Solves batched across trajectories (``solve_constrained_batch``, advanced in lockstep by
``pinbal.solvers.batch``) equal the same solves one by one (``solve_constrained``), to 1e-9 in
every array and exactly in iterations, stopping reasons and flags, whatever the other members
do: members that converge early, hit the iteration limit, fail their line search or start from
a non-finite trajectory, of one problem or of several."""
from dataclasses import fields

import numpy as np
import pytest
from test_augmented_lagrangian import BoundedLinearQuadratic

from pinbal.control.optimize import lqr_guess, lqr_plan_guess, pulse_guess, states_guess
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.solvers.augmented_lagrangian import ConstrainedSolution, solve_constrained, solve_constrained_batch
from pinbal.solvers.boxddp import Guess, solve
from pinbal.study.library import random_start_states


class ControlBoundedLinearQuadratic(BoundedLinearQuadratic):
    """BoundedLinearQuadratic with u_0 + x_1 <= cap too (a constraint with control terms)."""

    cap = 0.3

    def constraints(self, xs, us):
        mixed = np.full(len(xs), -np.inf)
        mixed[:-1] = us[:, 0] + xs[:-1, 1] - self.cap
        return np.column_stack((super().constraints(xs, us), mixed))

    def constraint_jacobians(self, xs, us):
        cx, _ = super().constraint_jacobians(xs, us)
        cx = np.concatenate((cx, np.zeros((len(xs), 1, len(self.x0)))), axis=1)
        cx[:-1, 2, 1] = 1.0
        cu = np.zeros((len(us), 3, len(self.u_lower)))
        cu[:, 2, 0] = 1.0
        return cx, cu


class Kinked(ControlBoundedLinearQuadratic):
    """The cost with a kink 1e5 sum |u| its derivatives leave out: from zero controls every trial
    climbs, so the line search fails until the regularisation overflows."""

    def cost(self, xs, us):
        return super().cost(xs, us) + 1e5 * float(np.sum(np.abs(us)))


def assert_same(batched: ConstrainedSolution, alone: ConstrainedSolution) -> None:
    for f in fields(ConstrainedSolution):
        a, b = getattr(batched, f.name), getattr(alone, f.name)
        if isinstance(b, (np.ndarray, list, float)) and b is not None:
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=f.name)
        else:
            assert a == b, f.name


def assert_batch_is_one_by_one(problems, guesses, multipliers=None, penalties=None, **options) -> list:
    """The batch against solve_constrained member by member (callbacks included); returns the stopping reasons."""
    count = len(problems)
    multipliers, penalties = multipliers or [None] * count, penalties or [None] * count
    seen_batched = [[] for _ in range(count)]
    batched = solve_constrained_batch(problems, guesses, multipliers, penalties,
                                      callbacks=[lambda i, c, s=s: s.append((i, c)) for s in seen_batched], **options)
    for b in range(count):
        seen = []
        warm = {} if penalties[b] is None else {"penalty": penalties[b]}
        alone = solve_constrained(problems[b], guesses[b], multipliers[b], callback=lambda i, c: seen.append((i, c)),
                                  **warm, **options)
        assert_same(batched[b], alone)
        assert seen_batched[b] == seen
    return [s.reason for s in batched]


def test_linear_quadratic_members_stop_apart():
    rng = np.random.default_rng(3)
    problem = ControlBoundedLinearQuadratic(rng, bound=0.4)
    kinked = Kinked(np.random.default_rng(3), bound=0.4)
    assert solve(kinked).reason == "line search failed at maximal regularisation"
    n, nu, nx = problem.horizon, len(problem.u_lower), len(problem.x0)
    gapped = Guess(us=rng.normal(size=(n, nu)), xs=rng.normal(size=(n + 1, nx)))  # multiple shooting, gaps open
    nan = Guess(us=np.full((n, nu), np.nan))
    guesses = [None, Guess(us=rng.normal(size=(n, nu))), gapped, nan, None, gapped]
    problems = [problem] * 4 + [kinked, kinked]
    reasons = assert_batch_is_one_by_one(problems, guesses, penalties=[None, 1e3, None, None, None, None])
    print(reasons)
    assert reasons[0] == "constraints met and inner solve converged"
    assert reasons[3].startswith("non-finite initial rollout")
    short = assert_batch_is_one_by_one([problem] * 3, guesses[:3], max_iterations=3)
    assert short == ["iteration limit"] * 3


@pytest.fixture(scope="module", params=["two_link", "four_link"])
def balance(request):
    body = load_body(request.param, 1.0)
    neighbour = BalanceProblem(body, 10.0)
    return BalanceProblem(body, 12.5), solve_constrained(neighbour, lqr_plan_guess(neighbour), max_iterations=60)


def test_balance_screens(balance):
    problem, neighbour = balance
    guesses = [lqr_guess(problem), lqr_plan_guess(problem), pulse_guess(problem, 1, 1.0), states_guess(neighbour),
               lqr_plan_guess(problem)]
    multipliers = [None, None, None, neighbour.multipliers, None]
    penalties = [None, None, None, neighbour.penalty, 1e3]
    reasons = assert_batch_is_one_by_one([problem] * 5, guesses, multipliers, penalties, max_iterations=15)
    print(reasons)
    assert "constraints met and inner solve converged" in reasons and "iteration limit" in reasons


def test_random_starts():
    body = load_body("two_link", 1.0)
    starts = random_start_states(body, [2.5, 5.0, 7.5, 10.0], 4, seed=1)
    problems = [BalanceProblem(body, push, DEFAULT, start=x0) for push, x0 in starts]
    assert_batch_is_one_by_one(problems, [lqr_guess(p) for p in problems], max_iterations=15)


def test_contact_support():
    body = load_body("two_link", 1.0)
    problem = BalanceProblem(body, 5.0, BalanceSettings(support="contact"))
    guesses = [lqr_guess(problem), lqr_plan_guess(problem), pulse_guess(problem, 0, -1.0)]
    assert_batch_is_one_by_one([problem] * 3, guesses, max_iterations=8)
