"""A push that the ladder solves again after a halving reuses the screens and refines that do not
depend on the neighbour (pinbal.control.optimize.best_of's memo): the plan is, bit for bit, the one of
the ladder that solves them again, with fewer solves."""
import numpy as np

import pinbal.control.optimize as optimize
from pinbal.control.optimize import solve_push
from pinbal.model.body import load_body


def test_a_push_solved_again_after_a_halving_keeps_its_plan_with_fewer_solves(monkeypatch):
    """One-link body, half foot, +10 N s: +8.75 N s falls three times (halved to +8.125 and
    +8.4375 in between, measured) and +10 twice, each time from another neighbour; the LQR's
    three screens of each attempt but the first are the memo's."""
    body = load_body("one_link", 0.5)
    rungs = []
    memoized = solve_push(body, 10.0, report=optimize.Report(line=rungs.append))
    assert sum("halving the step" in line for line in rungs) == 3
    best_of = optimize.best_of
    monkeypatch.setattr(optimize, "best_of", lambda *args, memo=None, **options: best_of(*args, **options))
    unmemoized = solve_push(body, 10.0)
    assert np.array_equal(memoized.solution.xs, unmemoized.solution.xs)
    assert np.array_equal(memoized.solution.us, unmemoized.solution.us)
    assert memoized.solution.cost == unmemoized.solution.cost and memoized.seed == unmemoized.seed
    assert memoized.solves == unmemoized.solves - 3 * 3
