"""The engines' overhead per task: an empty task (returns its argument) mapped over many arguments.

    python bench/engine_overhead.py --tasks 400 --jobs 2

Prints, per engine, the start-up time (a Ray started here; the pool's first tasks start its
workers) and the wall time per task of a map of --tasks empty tasks, after a warm-up map.
"""
from __future__ import annotations

import argparse
import time

from pinbal.engine import make_engine


def empty(value: int) -> int:
    return value


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--tasks", type=int, default=400)
    parser.add_argument("--jobs", type=int, default=2)
    options = parser.parse_args()
    for name in ("local", "ray"):
        started = time.perf_counter()
        engine = make_engine(name, options.jobs)
        engine.map(empty, [(i,) for i in range(2 * options.jobs)])  # warm-up: the workers started
        startup = time.perf_counter() - started
        started = time.perf_counter()
        results = engine.map(empty, [(i,) for i in range(options.tasks)])
        per_task = (time.perf_counter() - started) / options.tasks
        assert results == list(range(options.tasks))
        engine.close()
        print(f"{name}: start-up {startup:.1f} s, {1e3 * per_task:.2f} ms per empty task ({options.tasks} tasks, "
              f"{options.jobs} workers)")


if __name__ == "__main__":
    main()
