"""Randomized oracles (hypothesis), derandomized so CI sees the same examples every run.

- random planar chains (2-6 links): analytic dynamics derivatives equal central differences;
- random linear-quadratic problems: box-DDP equals the finite-horizon Riccati solution;
- random box QPs: the result satisfies the KKT conditions;
- random pushes on the paper's bodies (1 s horizon): the cost never increases across accepted
  DDP iterations;
- box-DDP's numerical guards: NaN/inf anywhere gives a non-converged Solution with the reason.

The default run is bounded (the file takes well under 60 s). For a larger, random run:

    PINBAL_HYPOTHESIS_EXAMPLES=500 PINBAL_HYPOTHESIS_RANDOM=1 pytest tests/test_randomized.py -q

PINBAL_HYPOTHESIS_EXAMPLES sets the number of examples of every test here (not a multiplier);
PINBAL_HYPOTHESIS_RANDOM=1 turns derandomization off (a failing example is printed by hypothesis,
with a ``@reproduce_failure`` line to paste).
"""
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_boxddp import LinearQuadratic, riccati
from test_derivatives import assert_dynamics_derivatives

from pinbal.control.optimize import lqr_guess
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.settings import BalanceSettings
from pinbal.solvers.boxddp import Derivatives, Guess, solve
from pinbal.solvers.qp import solve_box_qp
from pinbal.testing.chain_urdf import chain_urdf

EXAMPLES = os.environ.get("PINBAL_HYPOTHESIS_EXAMPLES")
RANDOM = os.environ.get("PINBAL_HYPOTHESIS_RANDOM") == "1"


def bounded(default: int):
    """Settings of one test: ``default`` examples unless PINBAL_HYPOTHESIS_EXAMPLES says otherwise."""
    return settings(
        derandomize=not RANDOM, max_examples=int(EXAMPLES) if EXAMPLES else default, deadline=None,
        suppress_health_check=[HealthCheck.too_slow], database=None,
    )


seeds = st.integers(0, 2**32 - 1)


# --- random planar chains: analytic derivatives equal finite differences -------------------------

@st.composite
def chains(draw):
    n = draw(st.integers(2, 6))
    floats = lambda lo, hi: st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    lengths = draw(st.lists(floats(0.3, 1.2), min_size=n, max_size=n))
    masses = draw(st.lists(floats(2.0, 40.0), min_size=n, max_size=n))
    limits = draw(st.lists(st.tuples(floats(-1.5, -0.2), floats(0.1, 1.5)), min_size=n, max_size=n))
    efforts = draw(st.lists(floats(50.0, 500.0), min_size=n, max_size=n))
    push_link = draw(st.integers(0, n - 1))
    push_height = draw(floats(0.0, 1.0)) * lengths[push_link]
    foot = draw(floats(0.1, 0.4))
    return chain_urdf(lengths, masses, push_link, push_height, limits, efforts, foot_length=foot)


@bounded(40)
@given(urdf=chains(), push=st.floats(-30.0, 30.0), seed=seeds)
def test_random_chain_derivatives_match_finite_differences(urdf, push, seed):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "chain.urdf"
        path.write_text(urdf)
        body = load_body(path)
    problem = BalanceProblem(body, push, BalanceSettings(horizon=0.2))
    assert np.all(np.isfinite(problem.x0))
    assert_dynamics_derivatives(problem, np.random.default_rng(seed), knots=2)


# --- random linear-quadratic problems: DDP equals Riccati -----------------------------------------

@bounded(100)
@given(seed=seeds, nx=st.integers(1, 6), nu=st.integers(1, 3), horizon=st.integers(1, 40))
def test_random_lq_ddp_equals_riccati(seed, nx, nu, horizon):
    problem = LinearQuadratic(np.random.default_rng(seed), nx=nx, nu=nu, horizon=horizon)
    us_star, gains, S = riccati(problem)
    solution = solve(problem)
    assert solution.converged, solution.reason
    scale = 1.0 + np.abs(us_star).max()
    np.testing.assert_allclose(solution.us, us_star, rtol=1e-7, atol=1e-8 * scale)
    np.testing.assert_allclose(solution.K, -gains, rtol=1e-6, atol=1e-8 * (1.0 + np.abs(gains).max()))
    value = problem.x0 @ S @ problem.x0
    assert solution.cost == pytest.approx(value, rel=1e-8, abs=1e-12)


# --- random box QPs: KKT ---------------------------------------------------------------------------

@bounded(200)
@given(seed=seeds, n=st.integers(1, 6), damping=st.floats(1e-3, 1.0), g_scale=st.floats(0.01, 100.0),
       box=st.floats(0.01, 10.0), warm=st.booleans())
def test_random_box_qp_satisfies_kkt(seed, n, damping, g_scale, box, warm):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    H = M @ M.T + damping * np.eye(n)
    g = rng.normal(scale=g_scale, size=n)
    lower, upper = -box * rng.uniform(0.0, 1.0, n), box * rng.uniform(0.0, 1.0, n)
    sol = solve_box_qp(H, g, lower, upper, warm_start=rng.normal(size=n) if warm else None)
    k, z = sol.k, sol.z
    tol = 1e-7 * (1.0 + np.abs(g).max() + np.abs(H).max() * box)
    assert np.all(k >= lower) and np.all(k <= upper)  # primal feasibility (exactly: clipped)
    np.testing.assert_allclose(H @ k + g + z, 0.0, atol=tol)  # stationarity
    at_upper, at_lower = np.isclose(k, upper, rtol=0, atol=1e-9), np.isclose(k, lower, rtol=0, atol=1e-9)
    assert np.all(z[at_upper & ~at_lower] >= -tol) and np.all(z[at_lower & ~at_upper] <= tol)  # dual signs
    np.testing.assert_allclose(z[~at_upper & ~at_lower], 0.0, atol=tol)  # complementarity
    # optimality: no feasible random point does better
    trial = rng.uniform(lower, upper, (20, n))
    objective = lambda x: 0.5 * np.einsum("...i,ij,...j->...", x, H, x) + x @ g
    assert np.all(objective(trial) >= objective(k) - tol * (1.0 + box))


# --- random pushes on the paper's bodies: the cost never increases --------------------------------

BODIES = {name: load_body(name) for name in ("one_link", "two_link", "four_link")}


@bounded(30)
@given(name=st.sampled_from(sorted(BODIES)), push=st.floats(-25.0, 25.0), cold=st.booleans())
def test_cost_never_increases_across_accepted_iterations(name, push, cold):
    problem = BalanceProblem(BODIES[name], push, BalanceSettings(horizon=1.0))
    accepted = []
    guess = None if cold else lqr_guess(problem)
    solution = solve(problem, guess, max_iterations=25, callback=lambda i, cost: accepted.append((i, cost)))
    costs = [solution.cost_history[0]] + [cost for _, cost in accepted]
    assert all(np.isfinite(costs))
    assert all(later <= earlier for earlier, later in zip(costs, costs[1:])), costs
    assert [i for i, _ in accepted] == sorted({i for i, _ in accepted})  # increasing iterations
    assert solution.cost_history == costs and solution.cost == costs[-1]
    assert np.all(solution.us <= problem.u_upper) and np.all(solution.us >= problem.u_lower)


# --- numerical guards: NaN/inf is reported, never returned as a normal result --------------------

class Poisoned(LinearQuadratic):
    """A linear-quadratic problem whose derivatives turn non-finite from the ``bad_call``-th call."""

    def __init__(self, rng, bad_call, field, value, **kwargs):
        super().__init__(rng, **kwargs)
        self.calls, self.bad_call, self.field, self.value = 0, bad_call, field, value

    def derivatives(self, xs, us):
        self.calls += 1
        d = super().derivatives(xs, us)
        if self.calls < self.bad_call:
            return d
        poisoned = np.array(getattr(d, self.field), dtype=float)
        poisoned.flat[0] = self.value
        return Derivatives(**{**d.__dict__, self.field: poisoned})


@bounded(40)
@given(seed=seeds, field=st.sampled_from(["fx", "fu", "lx", "lu", "lxx", "luu", "terminal_lx", "terminal_lxx"]),
       value=st.sampled_from([np.nan, np.inf, -np.inf]), bound=st.sampled_from([np.inf, 0.3]))
def test_non_finite_derivatives_give_a_non_converged_solution(seed, field, value, bound):
    # an LQ problem converges in one step, so poison the first derivatives (bad_call=1) or, with a
    # box, often the second
    bad_call = 1 if bound == np.inf else 2
    problem = Poisoned(np.random.default_rng(seed), bad_call, field, value, bound=bound)
    solution = solve(problem)
    if problem.calls < bad_call:  # stopped before the poison (converged, or a reported QP failure)
        assert not solution.reason.startswith("non-finite")
        return
    assert not solution.converged
    assert solution.reason.startswith(f"non-finite derivatives ({field})")
    assert np.all(np.isfinite(solution.xs)) and np.all(np.isfinite(solution.us))
    assert np.isfinite(solution.cost) and solution.cost == solution.cost_history[-1]


@bounded(20)
@given(seed=seeds, value=st.sampled_from([np.nan, np.inf]), at=st.integers(0, 29))
def test_a_non_finite_initial_rollout_is_reported(seed, value, at):
    problem = LinearQuadratic(np.random.default_rng(seed))
    us = np.zeros((problem.horizon, 2))
    us[at, 0] = value
    with np.errstate(invalid="ignore", over="ignore"):
        solution = solve(problem, Guess(us=us))
    assert not solution.converged and solution.iterations == 0
    assert solution.reason.startswith("non-finite initial rollout")
    assert solution.cost == np.inf


def test_non_finite_trial_steps_are_never_accepted():
    """A step function that returns NaN far from the start: the line search backs off, and every
    accepted iterate stays finite."""

    class Cliff(LinearQuadratic):
        def step(self, x, u):
            x_next = super().step(x, u)
            return np.full_like(x_next, np.nan) if np.abs(u).max() > 0.5 else x_next

    problem = Cliff(np.random.default_rng(4))
    solution = solve(problem, max_iterations=50)
    assert np.all(np.isfinite(solution.xs)) and np.isfinite(solution.cost)
    assert np.all(np.abs(solution.us) <= 0.5)
    assert all(later <= earlier for earlier, later in zip(solution.cost_history, solution.cost_history[1:]))


# --- found by the randomized LQ oracle ------------------------------------------------------------

QP_640867 = dict(
    H=np.array([[30471.77995179677, 17318.309043884485], [17318.30904388448, 10859.706145195378]]),
    g=np.array([2298130.240749421, 1340319.4299340108]), lower=np.full(2, -0.3), upper=np.full(2, 0.3),
)


def test_a_failed_box_qp_is_a_non_converged_solution():
    """LinearQuadratic(seed 640867, bound 0.3): proxsuite hits its iteration cap in the backward
    pass. box-DDP reports it (converged False, the reason) instead of raising out of the solve."""
    problem = LinearQuadratic(np.random.default_rng(640867), bound=0.3)
    solution = solve(problem)
    if solution.converged:  # solvers/qp.py fixed: nothing left to report
        return
    assert solution.reason.startswith("box QP not solved: QPSolverOutput.PROXQP_MAX_ITER_REACHED")
    assert np.all(np.isfinite(solution.xs)) and np.isfinite(solution.cost)


def test_box_qp_with_large_gradients():
    """Found by hypothesis (seed 640867): gradients ~1e6 need a tolerance scaled to them."""
    sol = solve_box_qp(QP_640867["H"], QP_640867["g"], QP_640867["lower"], QP_640867["upper"])
    np.testing.assert_array_equal(sol.k, QP_640867["lower"])
