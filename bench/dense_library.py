"""A denser library helps? The leave-one-out library policy at few and at many random starts.

    python bench/dense_library.py --body four_link --starts 3 --starts 20 --direction 1 --out /tmp/dense

For every number of starts, ``pinbal reproduce``'s tasks (body, foot, direction) are run into
OUT/starts<N> on a pool of --jobs workers (each task builds its library serially in its worker),
then, per foot, the rows of ``library_loo`` (the library's policy with the push's own trajectory
left out) are compared with ``ddp`` (the push's own optimum): the pushes where the left-out
policy falls (and where the optimum falls), and the median over the pushes where both balance of
cost(library_loo) / cost(ddp), closed-loop costs both.
"""
from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace
from pathlib import Path

from pinbal.engine import SERIAL, make_engine
from pinbal.settings import DEFAULT
from pinbal.study.reproduce import FEET, _run_task_star


def report(result: dict) -> str:
    rows = {(r["controller"], r["push"]): r for r in result["rows"]}
    pushes = sorted({push for _, push in rows}, key=abs)
    loo_falls = [p for p in pushes if rows["library_loo", p]["falls"]]
    ddp_falls = [p for p in pushes if rows["ddp", p]["falls"]]
    ratios = [rows["library_loo", p]["cost"] / rows["ddp", p]["cost"] for p in pushes
              if not rows["library_loo", p]["falls"] and not rows["ddp", p]["falls"]]
    trajectories = rows["library", pushes[0]]["library_trajectories"]
    median = f"{statistics.median(ratios):.4f}" if ratios else "-"
    return (f"foot {result['foot']:g} dir {result['direction']:+d}: {trajectories} trajectories; library_loo falls at "
            f"{len(loo_falls)}/{len(pushes)} pushes {loo_falls} (ddp falls at {ddp_falls}); median cost ratio "
            f"loo/ddp {median} over {len(ratios)} pushes; task {result['seconds']:.0f} s")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--body", default="four_link")
    parser.add_argument("--starts", type=int, action="append", required=True)
    parser.add_argument("--direction", type=int, action="append", default=None)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--jobs", type=int, default=2)
    options = parser.parse_args()
    directions = options.direction or [-1, 1]
    jobs = [((options.body, foot, direction), options.out / f"starts{n}", replace(DEFAULT, random_starts=n), SERIAL)
            for n in sorted(options.starts, reverse=True) for foot in FEET for direction in directions]
    engine = make_engine("local", options.jobs)
    started = time.perf_counter()
    results = engine.map(_run_task_star, jobs, lambda r: print(f"done {r['foot']} {r['direction']} "
                                                               f"{r['seconds']:.0f} s", flush=True))
    engine.close()
    for (_, _, settings, _), result in zip(jobs, results):
        print(f"{options.body} {settings.random_starts} starts, {report(result)}")
    print(f"{time.perf_counter() - started:.0f} s in all")


if __name__ == "__main__":
    main()
