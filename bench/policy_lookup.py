"""The library policy's cost per control step at 1e4 and 1e5 knots: the k-d tree of
``LibraryPolicy`` against the linear scan it replaced.

    python bench/policy_lookup.py

Knots: trajectories of the four-link body (8 states) with random states (a library of 25 or 250
trajectories of 400 knots); queries: random states. Per control step = one ``policy(i, x)`` call
(the nearest knot, then u_i + K_i (x - x_i), clipped), the median of 5 repeats of 2000 calls.
"""
from __future__ import annotations

import statistics
import time
from types import SimpleNamespace

import numpy as np

from pinbal.model.body import load_body
from pinbal.study.library import LibraryPolicy


def linear_scan(policy: LibraryPolicy, x: np.ndarray) -> int:
    return int(np.argmin(np.sum((policy.xs * policy.weights - x * policy.weights) ** 2, axis=1)))


def per_step(call, states: np.ndarray) -> float:
    times = []
    for _ in range(5):
        started = time.perf_counter()
        for x in states:
            call(x)
        times.append((time.perf_counter() - started) / len(states))
    return statistics.median(times)


def main() -> None:
    body = load_body("four_link")
    rng = np.random.default_rng(0)
    n, nx = body.nq, 2 * body.nq
    states = rng.normal(0.0, 0.3, (2000, nx))
    for trajectories in (25, 250):
        solutions = [SimpleNamespace(xs=rng.normal(0.0, 0.3, (401, nx)), us=rng.normal(size=(400, n)),
                                     K=rng.normal(size=(400, n, nx))) for _ in range(trajectories)]
        started = time.perf_counter()
        policy = LibraryPolicy(body, solutions)
        build = time.perf_counter() - started
        assert all(policy.nearest(x) == linear_scan(policy, x) for x in states[:200])
        tree = per_step(lambda x, policy=policy: policy(0, x), states)
        scan = per_step(lambda x, policy=policy: linear_scan(policy, x), states[:200])
        print(f"{len(policy.xs):.0e} knots: k-d tree {1e6 * tree:.0f} us per control step (tree built in "
              f"{1e3 * build:.0f} ms); linear scan {1e6 * scan:.0f} us per lookup")


if __name__ == "__main__":
    main()
