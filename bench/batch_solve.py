"""CPU time of independent constrained solves batched (``solve_constrained_batch``, through
``optimize.warm_solves``) against the same solves one by one, on the three bodies:

- a rung's screens: ``best_of``'s guesses at PUSH with the neighbour's at PUSH - 2.5 N s (LQR,
  LQR plan, continuation, neighbour states, the LQR plan from the stiff penalty) and the pulses
  (2 a joint), ``screen_iterations`` each;
- an exchange start's candidates: a random start (``library.random_start_states``, seed 0) between
  PUSH - 2.5 and PUSH re-solved from two neighbours, the ladder's plans there, by the policy,
  controls and states guesses.

    python bench/batch_solve.py [--repeats 5]

CPU time (``time.process_time``), the best of the repeats, batched and one by one interleaved.
Every batched member must equal its solve alone bitwise (checked, printed).
"""
from __future__ import annotations

import argparse
import os
import time
from dataclasses import fields

import numpy as np

from pinbal.control.optimize import (
    NEIGHBOUR_GUESSES,
    STIFF_PENALTY,
    ladder_solutions,
    lqr_guess,
    lqr_plan_guess,
    pulse_seeds,
    warm_solves,
)
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.settings import DEFAULT
from pinbal.study.library import GUESSES, random_start_states

PUSHES = {"one_link": 7.5, "two_link": 12.5, "four_link": 12.5}


def screens(body, push: float, previous) -> tuple[BalanceProblem, list[tuple]]:
    """The rung's screening members (guess, start, first penalty)."""
    problem = BalanceProblem(body, push)
    guesses = {"lqr": lqr_guess(problem), "lqr plan": lqr_plan_guess(problem),
               **{name: make(previous) for name, make in NEIGHBOUR_GUESSES.items()}}
    members = [(guess, previous if name in NEIGHBOUR_GUESSES else None, None) for name, guess in guesses.items()]
    members.append((guesses["lqr plan"], None, STIFF_PENALTY))
    return problem, members + [(guess, None, None) for guess in pulse_seeds(problem).values()]


def candidates(body, push: float, neighbours) -> tuple[BalanceProblem, list[tuple]]:
    """An exchange start's screening members: each neighbour by each guess."""
    [(start_push, x0)] = random_start_states(body, [push - 2.5, push], 1, seed=0)
    problem = BalanceProblem(body, start_push, DEFAULT, start=x0)
    return problem, [(make(source), source, None) for source in neighbours for make in GUESSES.values()]


def solved(problem, members, batched: bool) -> list:
    guesses, starts, penalties = (list(column) for column in zip(*members))
    iterations = problem.settings.screen_iterations
    if batched:
        return warm_solves(problem, guesses, starts, iterations, penalties=penalties)
    return [warm_solves(problem, [g], [s], iterations, penalties=[p])[0] for g, s, p in members]


def identical(a: list, b: list) -> bool:
    """Whether two lists of solutions are equal field by field, bitwise (NaN equal to NaN)."""
    def same(u, v) -> bool:
        return np.array_equal(u, v, equal_nan=True) if isinstance(u, (np.ndarray, float)) else u == v
    return all(same(getattr(x, f.name), getattr(y, f.name)) for x, y in zip(a, b) for f in fields(x))


def cpu(call) -> tuple[float, list]:
    """The CPU time of a call, s, and its result."""
    started = time.process_time()
    result = call()
    return time.process_time() - started, result


def measure(label: str, problem, members, repeats: int) -> None:
    """One table row: the best CPU time of each way over the repeats, interleaved."""
    runs = [{batched: cpu(lambda b=batched: solved(problem, members, b)) for batched in (False, True)}
            for _ in range(repeats)]
    alone, together = (min(run[batched][0] for run in runs) for batched in (False, True))
    same = identical(runs[-1][True][1], runs[-1][False][1])
    iterations = sum(solution.iterations for solution in runs[-1][True][1])
    print(f"| {label} | {len(members)} | {iterations} | {alone * 1e3:.1f} ms | {together * 1e3:.1f} ms | "
          f"{together / alone:.3f} | {'yes' if same else 'NO'} | {os.getloadavg()[0]:.1f} |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("| solves | members | iterations | one by one | batched | ratio | bitwise equal | load |")
    print("|---|---|---|---|---|---|---|---|")
    for name, push in PUSHES.items():
        body = load_body(name)
        plans = {rung: solution for rung, _p, solution, _s, _n in ladder_solutions(body, [push - 2.5, push], DEFAULT)}
        measure(f"{name} screens at {push:+g} N s", *screens(body, push, plans[push - 2.5]), args.repeats)
        measure(f"{name} exchange candidates, a start in {push - 2.5:+g}..{push:+g} N s",
                *candidates(body, push, [plans[push - 2.5], plans[push]]), args.repeats)


if __name__ == "__main__":
    main()
