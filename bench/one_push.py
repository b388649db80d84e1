"""Wall time of one ``pinbal solve`` (``solve_push``: the whole ladder, from nothing) at every
grid push of the built-in bodies, full and half foot, both directions; prints the table and the
medians.

    python bench/one_push.py [--bodies one_link two_link four_link] [--step 2.5] [--largest 25] [--jobs 2] [--command]

Each push is solved from scratch (no library, no cache), one after another, in this process, or
with ``--jobs J`` on J processes (``pinbal.control.solve_pool``, as ``pinbal solve --jobs``; its workers
forked for each push, and counted); the compiled backward pass is loaded by one untimed solve
first. The cost and whether the plan falls are printed beside the time (``plan``: balances,
falls, or infeasible: no plan meets the bounds), so a faster run can be checked for the same
results; the summary adds each set's total time and solves (a count the machine's noise does not
move). ``--command`` adds the wall time of the command itself, ``pinbal solve ... --quiet --jobs
J`` run as a new process after the in-process solve: the ladder plus the start-up (imports,
numba's cached kernels loaded, the closed-loop simulation, the exit), as a user waits for it.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

from pinbal.control.optimize import rank, solve_push
from pinbal.model.body import load_body
from pinbal.settings import BalanceSettings
from pinbal.study.library import grid_pushes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bodies", nargs="+", default=["one_link", "two_link", "four_link"])
    parser.add_argument("--step", type=float, default=2.5)
    parser.add_argument("--largest", type=float, default=25.0)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--command", action="store_true", help="also time the command pinbal solve, start-up included")
    args = parser.parse_args()
    solve_push(load_body("two_link"), 2.5)  # numba's cache
    print(f"{'body':10} {'foot':>4} {'push':>7} {'seconds':>8} {'solves':>6} {'plan':>10} {'cost':>12}"
          + (f" {'command':>8}" if args.command else ""))
    medians = []
    for name in args.bodies:
        for foot in (1.0, 0.5):
            body, times, solves, commands = load_body(name, foot), [], 0, []
            for direction in (1, -1):
                for push in grid_pushes(direction, BalanceSettings(grid_step=args.step, largest_push=args.largest)):
                    started = time.perf_counter()
                    optimum = solve_push(body, push, jobs=args.jobs)
                    times.append(time.perf_counter() - started)
                    solves += optimum.solves
                    falls, infeasible, _ = rank(optimum.problem, optimum.solution)
                    plan = "falls" if falls else ("infeasible" if infeasible else "balances")
                    if args.command:
                        commands.append(command_seconds(name, foot, push, args.jobs))
                    print(f"{name:10} {foot:4g} {push:+7.2f} {times[-1]:8.2f} {optimum.solves:6d} {plan:>10} "
                          f"{optimum.solution.cost:12.6f}" + (f" {commands[-1]:8.2f}" if commands else ""), flush=True)
            medians.append((name, foot, statistics.median(times), max(times), sum(times), solves,
                            statistics.median(commands) if commands else None))
    print()
    for name, foot, median, worst, total, solves, command in medians:
        print(f"{name} foot {foot:g}: median {median:.2f} s, slowest {worst:.2f} s, all {total:.1f} s, {solves} solves"
              + (f"; the command's median {command:.2f} s" if command is not None else ""))


def command_seconds(name: str, foot: float, push: float, jobs: int) -> float:
    """Wall time of ``pinbal solve`` (the console script beside this interpreter) at one push."""
    pinbal = Path(sys.executable).with_name("pinbal")
    started = time.perf_counter()
    done = subprocess.run([str(pinbal), "solve", "--body", name, "--push", f"{push:g}", "--foot-scale", f"{foot:g}",
                           "--jobs", str(jobs), "--quiet"], capture_output=True, text=True)
    seconds = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"pinbal solve failed (status {done.returncode}): {done.stderr}")
    return seconds


if __name__ == "__main__":
    main()
