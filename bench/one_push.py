"""Wall time of one ``pinbal solve`` (``solve_push``: the whole ladder, from nothing) at every
grid push of the built-in bodies, full and half foot, both directions; prints the table and the
medians.

    python bench/one_push.py [--bodies one_link two_link four_link] [--step 2.5] [--largest 25] [--jobs 2]

Each push is solved from scratch (no library, no cache), one after another, in this process, or
with ``--jobs J`` on J processes (``pinbal.solve_pool``, as ``pinbal solve --jobs``; its workers
forked for each push, and counted); the compiled backward pass is loaded by one untimed solve
first. The cost and whether the plan falls are printed beside the time (``plan``: balances,
falls, or infeasible: no plan meets the bounds), so a faster run can be checked for the same
results; the summary adds each set's total time and solves (a count the machine's noise does not
move).
"""
from __future__ import annotations

import argparse
import statistics
import time

from pinbal.body import load_body
from pinbal.library import grid_pushes
from pinbal.optimize import rank, solve_push
from pinbal.settings import BalanceSettings


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bodies", nargs="+", default=["one_link", "two_link", "four_link"])
    parser.add_argument("--step", type=float, default=2.5)
    parser.add_argument("--largest", type=float, default=25.0)
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args()
    solve_push(load_body("two_link"), 2.5)  # numba's cache
    print(f"{'body':10} {'foot':>4} {'push':>7} {'seconds':>8} {'solves':>6} {'plan':>10} {'cost':>12}")
    medians = []
    for name in args.bodies:
        for foot in (1.0, 0.5):
            body, times, solves = load_body(name, foot), [], 0
            for direction in (1, -1):
                for push in grid_pushes(direction, BalanceSettings(grid_step=args.step, largest_push=args.largest)):
                    started = time.perf_counter()
                    optimum = solve_push(body, push, jobs=args.jobs)
                    times.append(time.perf_counter() - started)
                    solves += optimum.solves
                    falls, infeasible, _ = rank(optimum.problem, optimum.solution)
                    plan = "falls" if falls else ("infeasible" if infeasible else "balances")
                    print(f"{name:10} {foot:4g} {push:+7.2f} {times[-1]:8.2f} {optimum.solves:6d} {plan:>10} "
                          f"{optimum.solution.cost:12.6f}", flush=True)
            medians.append((name, foot, statistics.median(times), max(times), sum(times), solves))
    print()
    for name, foot, median, worst, total, solves in medians:
        print(f"{name} foot {foot:g}: median {median:.2f} s, slowest {worst:.2f} s, all {total:.1f} s, {solves} solves")


if __name__ == "__main__":
    main()
