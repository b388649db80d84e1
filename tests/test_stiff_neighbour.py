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
