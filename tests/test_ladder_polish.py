"""solve_push polishes only its last rung (pinbal.control.optimize.shift_polish): the rungs below pass on
their unpolished plans anyway, so its plan is, bit for bit, the last plan of the ladder that
polishes every rung (the library's), with fewer solves."""
import numpy as np
import pytest

from pinbal.control.optimize import ladder, ladder_solutions, solve_push
from pinbal.model.body import load_body


def polished_everywhere(body, push):
    """The ladder to ``push`` with every rung polished: its rungs as (push, solution, seed, solves)."""
    return [(rung, solution, seed, solves) for rung, _problem, solution, seed, solves in ladder_solutions(body, ladder(push))]


def assert_same_plan(optimum, rungs):
    _push, solution, seed, _solves = rungs[-1]
    assert np.array_equal(optimum.solution.xs, solution.xs) and np.array_equal(optimum.solution.us, solution.us)
    assert optimum.solution.cost == solution.cost and optimum.seed == seed


def test_the_plan_is_the_fully_polished_ladders_with_fewer_solves():
    """Four-link body, full foot, -10 N s: the three rungs below meet a bound, so the full ladder
    polishes them (6 solves, measured) and solve_push does not."""
    body = load_body("four_link")
    rungs = polished_everywhere(body, -10.0)
    optimum = solve_push(body, -10.0)
    assert_same_plan(optimum, rungs)
    assert optimum.solves < sum(solves for *_rest, solves in rungs)


@pytest.mark.slow
def test_the_plan_is_the_same_where_a_lower_rungs_polish_shifts_it():
    """Four-link body, half foot, -25 N s: the full ladder shifts the plans of rungs below the
    last (-22.5 N s by a knot, measured); solve_push, which leaves them unpolished, still ends with
    the same plan."""
    body = load_body("four_link", 0.5)
    rungs = polished_everywhere(body, -25.0)
    assert any("shifted" in seed for _push, _solution, seed, _solves in rungs[:-1])
    assert_same_plan(solve_push(body, -25.0), rungs)
