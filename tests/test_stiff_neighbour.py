"""Near a strategy's limit the ladder's last seed, the neighbour's states from a stiff first
penalty (``pinbal.control.optimize.best_of``), finds the plan the transcription oracle finds.

The case is the one where the search used to stop: four-link body, half foot, +34.75 N s, climbed
to from pinbal's own plan at +34.70 N s (tests/data, the plan ``pinbal threshold`` balanced there).
From it the usual seeds leave the joint bounds for a cheaper plan that violates them; IPOPT,
warm-started from the same plan, finds a feasible one."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pinbal.control.optimize import _best_seed, best_of, rank
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.solvers.boxddp import Solution
from pinbal.testing.transcription import solve_transcription

PLAN = Path(__file__).parent / "data" / "four_link_half_plan_34.70.npz"


@pytest.mark.slow
def test_the_stiff_neighbour_seed_reaches_the_oracle_where_the_others_leave_the_bounds():
    body = load_body("four_link", 0.5)
    with np.load(PLAN) as data:
        xs, us, K = data["xs"], data["us"], data["K"]
    previous = Solution(xs=xs, us=us, k=np.zeros_like(us), K=K, Vx=np.empty(0), Vxx=np.empty(0), cost=0.0,
                        iterations=0, converged=True, reason="tests/data")
    problem = BalanceProblem(body, 34.75)
    _, usual, _ = _best_seed(problem, previous, True, None, None, None)
    assert any(rank(problem, usual)[:2])  # the usual seeds: a fall or the bounds broken
    seed, found, _ = best_of(problem, previous, True)
    oracle = solve_transcription(problem, initial=(xs, us))
    assert oracle.success and not oracle.falls
    assert seed == "neighbour states, stiff" and not any(rank(problem, found)[:2])
    assert found.cost == pytest.approx(oracle.cost, rel=1e-4)


def test_the_stiff_seed_is_tried_on_a_plan_that_stands_outside_the_bounds_and_taken_within_them(monkeypatch):
    """The stiff seed is solved only when the seeds' best stands but breaks the bounds (not when it
    falls: beyond a limit it would only cost time), and an infeasible stiff plan, cheaper or not,
    never replaces that best: its closed loop may balance (the violation caught by a stop) where
    the cheaper one's falls."""
    import pinbal.control.optimize as optimize

    problem = BalanceProblem(load_body("two_link"), 10.0)
    horizon, n = problem.horizon, 2
    upright = Solution(xs=np.zeros((horizon + 1, 2 * n)), us=np.zeros((horizon, n)), k=np.zeros((horizon, n)),
                       K=np.zeros((horizon, n, 2 * n)), Vx=np.empty(0), Vxx=np.empty(0), cost=5.0, iterations=1,
                       converged=True, reason="stand-in")
    seeds = Solution(**{**upright.__dict__, "gap": 0.1})  # standing, infeasible (a gap left)
    monkeypatch.setattr(optimize, "_best_seed", lambda *args: ("lqr plan", seeds, 4))
    assert rank(problem, seeds)[:2] == (False, True)
    for stiff_cost, stiff_gap, taken in ((1.0, 0.1, False), (9.0, 0.0, True)):
        stiff = Solution(**{**upright.__dict__, "gap": stiff_gap, "cost": stiff_cost})
        monkeypatch.setattr(optimize, "warm_solves", lambda *args, stiff=stiff: [stiff, stiff])
        name, found, solves = best_of(problem, upright, True)
        assert (name == "neighbour states, stiff") is taken and (found is stiff) is taken and solves == 6
    fallen = upright.xs.copy()
    fallen[1:, 0] = 1.5  # the ankle at 1.5 rad: the body falls
    fell = Solution(**{**upright.__dict__, "xs": fallen, "gap": 0.1})
    assert rank(problem, fell)[0]
    monkeypatch.setattr(optimize, "_best_seed", lambda *args: ("lqr", fell, 4))
    name, _, solves = best_of(problem, upright, True)
    assert (name, solves) == ("lqr", 4)  # no stiff solve
