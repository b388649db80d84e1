"""CPU time of the step's Jacobians (``Dynamics.jacobians``) compiled (``pinbal.model.compiled_derivatives``)
against ``computeABADerivatives`` called per knot, and of whole box-DDP solves on each, interleaved in
one process.

    python bench/derivatives.py [--repeats 7]

CPU time (``time.process_time``), the best of the repeats: on a shared machine the wall time of a
few milliseconds swings with the load more than the CPU time does. Both solves must take the same
iterations to costs equal to rounding (printed).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from pinbal.control.optimize import lqr_guess
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.model.dynamics import Dynamics
from pinbal.solvers.boxddp import solve

SOLVES = (("two_link", 1.0, 15.0), ("two_link", 1.0, 20.0), ("four_link", 1.0, 10.0), ("four_link", 0.5, 10.0))


def best_cpu(call, repeats: int) -> float:
    """The least CPU time of ``repeats`` calls, s."""
    times = []
    for _ in range(repeats):
        started = time.process_time()
        call()
        times.append(time.process_time() - started)
    return min(times)


def jacobians(repeats: int) -> None:
    """Per knot, 400 random knots."""
    for name in ("one_link", "two_link", "four_link"):
        dynamics, rng = Dynamics(load_body(name)), np.random.default_rng(0)
        xs, us = rng.normal(size=(401, 2 * dynamics.n)), 20.0 * rng.normal(size=(400, dynamics.n))
        best = {True: np.inf, False: np.inf}
        for _ in range(repeats):
            for compiled in best:
                dynamics.compiled_jacobians = compiled
                best[compiled] = min(best[compiled], best_cpu(lambda d=dynamics, x=xs, u=us: d.jacobians(x, u), 5) / 400)
        print(f"jacobians {name:9}: compiled {best[True] * 1e6:6.2f} us/knot, Pinocchio "
              f"{best[False] * 1e6:6.2f} us/knot, ratio {best[True] / best[False]:.2f}", flush=True)


def solves(repeats: int) -> None:
    """One box-DDP solve from the LQR rollout, tolerance 1e-9, on each."""
    for name, foot, push in SOLVES:
        problems = {compiled: BalanceProblem(load_body(name, foot), push) for compiled in (True, False)}
        best, results = {True: np.inf, False: np.inf}, {}
        for _ in range(repeats if push < 20 and foot == 1.0 else 1):
            for compiled, problem in problems.items():
                problem.dynamics.compiled_jacobians = compiled
                guess = lqr_guess(problem)
                started = time.process_time()
                results[compiled] = solve(problem, guess, tolerance=1e-9)
                best[compiled] = min(best[compiled], time.process_time() - started)
        ours, theirs = results[True], results[False]
        print(f"solve {name} foot {foot:g} {push:g} N s: iterations {ours.iterations}/{theirs.iterations}, cost gap "
              f"{abs(ours.cost - theirs.cost) / abs(theirs.cost):.1e}; CPU per iteration compiled "
              f"{best[True] / ours.iterations * 1e3:.2f} ms, Pinocchio {best[False] / theirs.iterations * 1e3:.2f} ms, "
              f"ratio {best[True] / ours.iterations / (best[False] / theirs.iterations):.2f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    jacobians(args.repeats)
    solves(args.repeats)


if __name__ == "__main__":
    main()
