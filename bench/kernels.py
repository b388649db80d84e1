"""CPU time per knot of each compiled kernel on the built-in bodies: the step's Jacobians, the
closed-loop rollout, the backward pass, the gaps f(x_i, u_i) of a multiple-shooting start, and, for
a contact problem, the contact rows, the constrained rollout and the backward pass with general rows.

    python bench/kernels.py [--repeats 7] [--push 10]

Each kernel runs at the knots of the problem's LQR rollout after ``push`` (the states a solve starts
from: controls on the box at the first knots), 400 knots; CPU time (``time.process_time``) per knot,
the best of ``repeats`` rounds of 20 calls. ``gaps`` times the problem's compiled ``steps`` where it
has one, else its ``step`` per knot (as ``boxddp._start``).
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from pinbal.control.optimize import lqr_guess
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.settings import DEFAULT
from pinbal.solvers.boxddp import _backward, rollout

CALLS = 20
BODIES = ("one_link", "two_link", "four_link")


def per_knot(call, knots: int, repeats: int) -> float:
    """The least CPU time of ``repeats`` rounds of CALLS calls, per call and knot, us."""
    call()  # compiled and cached before timing
    best = np.inf
    for _ in range(repeats):
        started = time.process_time()
        for _ in range(CALLS):
            call()
        best = min(best, time.process_time() - started)
    return best / CALLS / knots * 1e6


def gaps(problem: BalanceProblem):
    """f(x_i, u_i) at every knot as ``boxddp._start`` computes it."""
    steps = getattr(problem, "steps", None)
    if steps is not None:
        return lambda xs, us: steps(xs[:-1], us)
    return lambda xs, us: np.array([problem.step(x, u) for x, u in zip(xs[:-1], us)])


def kernels(problem: BalanceProblem, repeats: int) -> dict[str, float]:
    """us per knot of each kernel of this problem at its LQR rollout."""
    xs, us = rollout(problem, lqr_guess(problem))
    N, nx = us.shape[0], xs.shape[1]
    K, offsets = np.zeros((N, us.shape[1], nx)), np.zeros((N, nx))
    d = problem.derivatives(xs, us)
    zero_gaps, k_warm, steps = np.zeros((N, nx)), np.zeros_like(us), gaps(problem)
    times = {"jacobians": per_knot(lambda: problem.dynamics.jacobians(xs[:-1], us), N, repeats),
             "rollout": per_knot(lambda: problem.closed_loop_rollout(us, K, xs[:-1], offsets), N, repeats),
             "backward": per_knot(lambda: _backward(problem, d, us, zero_gaps, 1e-9, k_warm), N, repeats),
             "gaps": per_knot(lambda: steps(xs, us), N, repeats)}
    if problem.contact is not None:
        times["contact rows"] = per_knot(lambda: problem.contact.rows(xs[:-1], us), N, repeats)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--push", type=float, default=10.0)
    args = parser.parse_args()
    for support in ("box", "contact"):
        for name in BODIES:
            problem = BalanceProblem(load_body(name), args.push, dataclasses.replace(DEFAULT, support=support))
            cells = ", ".join(f"{kernel} {us:.3f}" for kernel, us in kernels(problem, args.repeats).items())
            print(f"{support:7} {name:9} us/knot: {cells}", flush=True)


if __name__ == "__main__":
    main()
