"""Multiple shooting on pinbal's balance problems (``pinbal.solvers.boxddp`` with a body: the
generic oracles are tests/test_boxddp.py): box-DDP closes the gaps of state trajectories that are
not rollouts, noisy, stretched in time or a neighbour's, and reaches the optimum."""
import numpy as np
import pytest
from test_boxddp import gaps_of

from pinbal.control.optimize import lqr_guess
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.solvers.boxddp import DEFAULTS, Guess, rollout, solve


@pytest.fixture(scope="module")
def two_link_10_optimum():
    """Two-link 10 N s: a balance whose joints stay far from their bounds."""
    problem = BalanceProblem(load_body("two_link"), 10.0)
    solution = solve(problem, lqr_guess(problem))
    assert solution.converged and solution.gap == 0.0
    return problem, solution


def assert_closes_to(problem, guess, optimum):
    """The solve starts from the guess's states, closes the gaps and reaches the optimum's cost;
    its states are the rollout of its controls."""
    start_xs = np.array(guess.xs, dtype=float)
    start_xs[0] = problem.x0
    start_us = np.clip(guess.us, problem.u_lower, problem.u_upper)
    assert np.abs(gaps_of(problem, start_xs, start_us)).max() > 1e-3
    solution = solve(problem, guess)
    assert solution.cost_history[0] == problem.cost(start_xs, start_us)
    assert solution.converged, solution.reason
    assert solution.gap == 0.0
    np.testing.assert_array_equal(rollout(problem, Guess(us=solution.us))[0], solution.xs)
    assert solution.cost == pytest.approx(optimum.cost, rel=1e-6)
    return solution


@pytest.mark.parametrize("controls", ["zero", "perturbed"])
def test_noisy_states_of_the_optimum_close_to_the_optimum(two_link_10_optimum, controls):
    problem, optimum = two_link_10_optimum
    rng = np.random.default_rng(11)
    scale = np.abs(optimum.xs).max(axis=0)
    xs = optimum.xs + 0.05 * scale * rng.normal(size=optimum.xs.shape)
    us = np.zeros_like(optimum.us)
    if controls == "perturbed":
        us = optimum.us * (1.0 + 0.2 * rng.normal(size=optimum.us.shape))
    assert_closes_to(problem, Guess(us=us, xs=xs), optimum)


def test_time_stretched_states_of_the_optimum_close_to_the_optimum(two_link_10_optimum):
    problem, optimum = two_link_10_optimum
    t = np.linspace(0.0, 1.0, len(optimum.xs))
    stretched = np.stack([np.interp(t / 1.2, t, column) for column in optimum.xs.T], axis=1)  # 20 % slower
    assert_closes_to(problem, Guess(us=np.zeros_like(optimum.us), xs=stretched), optimum)


@pytest.mark.parametrize("controls", ["neighbour", "zero"])
def test_a_neighbours_trajectory_seeds_the_solve(two_link_10_optimum, controls):
    """The optimum at 12.5 N s, states (and controls) as the guess at 10 N s."""
    problem, optimum = two_link_10_optimum
    neighbour_problem = BalanceProblem(problem.body, 12.5)
    neighbour = solve(neighbour_problem, lqr_guess(neighbour_problem))
    assert neighbour.converged
    us = neighbour.us if controls == "neighbour" else np.zeros_like(neighbour.us)
    assert_closes_to(problem, Guess(us=us, xs=neighbour.xs), optimum)


def test_an_accepted_step_scales_the_gaps_by_one_minus_its_length(two_link_10_optimum):
    """Large noise: the first step is short (the gaps stay open, not converged); whatever its length
    alpha, the new trajectory's gaps are (1 - alpha) times the old ones, and Solution.gap is their max."""
    problem, optimum = two_link_10_optimum
    rng = np.random.default_rng(1)
    xs = optimum.xs + 3.0 * np.abs(optimum.xs).max(axis=0) * rng.normal(size=optimum.xs.shape)
    guess = Guess(us=np.zeros_like(optimum.us), xs=xs)
    start, step = solve(problem, guess, max_iterations=0), solve(problem, guess, max_iterations=1)
    assert step.iterations == 1 and len(step.cost_history) == 2  # one accepted step
    before, after = gaps_of(problem, start.xs, start.us), gaps_of(problem, step.xs, step.us)
    alphas = [alpha for alpha in DEFAULTS.step_sizes
              if np.allclose(after, (1.0 - alpha) * before, rtol=0, atol=1e-9 * start.gap)]
    assert len(alphas) == 1
    assert step.gap == pytest.approx(np.abs(after).max(), rel=1e-9, abs=1e-12)
    assert alphas[0] < 1.0 and step.gap > 0.0 and not step.converged
