"""pinbal's constrained optimum against the direct-transcription oracle (pinbal/testing/transcription.py:
CasADi + IPOPT, hand-written chain dynamics, hard state and torque bounds, the same criterion,
step and terminal value). Where the oracle balances, pinbal balances at a cost within 0.5 %;
where the oracle finds no plan from several starts, pinbal's plan falls too. Every plan keeps
its bounds (violation printed and asserted) and its own closed loop takes no stop impulse."""
from __future__ import annotations

import numpy as np
import pytest

from pinbal.control.optimize import ladder_solutions, rank, solve_push
from pinbal.control.simulate import feedback_controller, simulate
from pinbal.control.strategy import strategy_of
from pinbal.model.body import load_body
from pinbal.study.library import grid_pushes
from pinbal.testing.chain_urdf import chain_urdf
from pinbal.testing.transcription import oracle_cost

COST_TOLERANCE = 0.005  # relative, the 0.5 %
BOUND_TOLERANCE = 1e-6  # rad


def bound_violation(problem, xs) -> float:
    """Largest excursion of the plan past the URDF joint bounds (negative: strictly inside)."""
    q = xs[:, : problem.body.nq]
    return float(max(np.max(q - problem.body.q_upper), np.max(problem.body.q_lower - q)))


def compare(body, pushes):
    """Climb pinbal's ladder over ``pushes`` and compare each grid push with the oracle (started
    from its own starts and from pinbal's plan). Returns {push: (pinbal, oracle or None, problem)}."""
    results = {}
    for push, problem, solution, _seed, _solves in ladder_solutions(body, pushes):
        if round(push, 6) not in {round(p, 6) for p in pushes}:
            continue  # a halving rung
        oracle = oracle_cost(problem, initial=(solution.xs, solution.us))
        results[push] = (solution, oracle, problem)
        cost = "falls" if oracle is None else f"{oracle.cost:.6f}"
        excursion = bound_violation(problem, solution.xs)
        print(f"{body.name} foot {body.foot_scale:g} {push:+.2f}: pinbal {solution.cost:.6f} "
              f"(falls {rank(problem, solution)[0]}, largest excursion past a bound {excursion:+.1e} rad)"
              f", oracle {cost}")
    return results


def assert_agrees(results):
    for push, (solution, oracle, problem) in results.items():
        balanced = not any(rank(problem, solution)[:2])
        if oracle is None:
            assert not balanced, f"{push}: pinbal balances where the oracle finds no plan"
            continue
        assert balanced, f"{push}: the oracle balances (cost {oracle.cost:.6f}), pinbal does not"
        assert bound_violation(problem, solution.xs) <= BOUND_TOLERANCE
        assert solution.cost == pytest.approx(oracle.cost, rel=COST_TOLERANCE)
        sim = simulate(problem.dynamics, problem.x0, feedback_controller(solution.xs, solution.us, solution.K),
                       problem.horizon)
        assert sim.stop_impulse == 0.0 and not sim.falls


def test_two_link_forward_reaches_the_constrained_optimum_to_25():
    """Balanced to +25 at the oracle's cost; ankle strategy to 15, hip strategy from 17.5."""
    body = load_body("two_link")
    results = compare(body, grid_pushes(1))
    checked = {p: r for p, r in results.items() if p >= 15.0}
    assert sorted(checked) == [15.0, 17.5, 20.0, 22.5, 25.0]
    assert_agrees(checked)
    for push, (solution, _oracle, _problem) in checked.items():
        label = strategy_of(body.joint_roles, solution.xs[:, : body.nq], push)
        assert label == ("ankle" if push <= 15.0 else "hip"), (push, label)


def five_link_urdf(path):
    """A body written fresh for this test: five rods (shank, thigh, pelvis, chest, head-and-neck),
    72 kg, 1.75 m, pushed at the chest."""
    lengths, masses = [0.45, 0.45, 0.25, 0.35, 0.25], [8.0, 16.0, 14.0, 26.0, 8.0]
    limits = [(-0.4, 0.8), (-0.05, 2.3), (-1.6, 0.3), (-0.5, 0.5), (-0.6, 0.6)]
    path.write_text(chain_urdf(lengths, masses, 3, 0.15, limits, [80.0, 400.0, 400.0, 300.0, 100.0]))
    return path


@pytest.mark.slow
def test_an_unseen_five_link_body_reaches_the_oracle_cost(tmp_path):
    body = load_body(five_link_urdf(tmp_path / "five_link.urdf"))
    results = compare(body, [5.0, 10.0, 15.0])
    assert_agrees(results)


@pytest.mark.slow
def test_two_link_backward_falls_at_20_and_the_oracle_finds_no_plan():
    body = load_body("two_link")
    results = compare(body, [-17.5, -20.0])
    assert results[-20.0][1] is None
    assert_agrees(results)


@pytest.mark.slow
@pytest.mark.parametrize("foot, largest", [(1.0, 22.5), (0.5, 15.0), (0.5, -15.0)])
def test_four_link_balances_where_the_first_search_found_only_falls(foot, largest):
    """The ladder up to the pushes where the search before multiple shooting found only falls
    (full foot +22.5; half foot +12.5, +15 and -15): every grid push on the way balances at the
    oracle's cost. The whole grid of a full reproduction is compared by bench/oracle_table.py."""
    direction = int(np.sign(largest))
    pushes = [p for p in grid_pushes(direction) if abs(p) <= abs(largest) + 1e-9]
    assert_agrees(compare(load_body("four_link", foot), pushes))


@pytest.mark.slow
def test_four_link_half_foot_backward_25_reaches_the_oracle_cost():
    """Issue 9's push: the knee struck straight against its stop at one knot pins a plan to that
    knot (250.3239 at knot 26 where the search stopped before ``shift_polish``, the oracle's
    optimum at knot 25); the polished plan balances, keeps its bounds and costs at most 0.5 %
    more than the oracle's own optimum."""
    optimum = solve_push(load_body("four_link", 0.5), -25.0)
    oracle = oracle_cost(optimum.problem)
    print(f"four-link half foot -25: pinbal {optimum.solution.cost:.6f} ({optimum.seed}), oracle {oracle.cost:.6f}")
    assert not any(rank(optimum.problem, optimum.solution)[:2])
    assert bound_violation(optimum.problem, optimum.solution.xs) <= BOUND_TOLERANCE
    assert optimum.solution.cost <= oracle.cost * (1.0 + COST_TOLERANCE)
