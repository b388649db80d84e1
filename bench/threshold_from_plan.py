"""``pinbal threshold`` against the transcription's limit found from pinbal's own plan: IPOPT warm-
started from the plan at pinbal's largest balanced push, then bisected upward to the oracle's own
limit (each probe warm-started from the oracle's last feasible plan), and pinbal's first fall
solved again from its last plan with a larger iteration budget.

    python bench/threshold_from_plan.py [--body four_link] [--foot 0.5] [--direction 1] [--above 0.5]

``--above``: the oracle's bracket spans pinbal's largest balanced push to that much above it (N s),
widened until its top has no plan.
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace

from pinbal.control.optimize import solve_push
from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import falls
from pinbal.model.body import load_body
from pinbal.settings import DEFAULT
from pinbal.solvers.augmented_lagrangian import violation
from pinbal.study.threshold import find_threshold
from pinbal.testing.transcription import solve_transcription


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--body", default="four_link")
    parser.add_argument("--foot", type=float, default=0.5)
    parser.add_argument("--direction", type=int, choices=(-1, 1), default=1)
    parser.add_argument("--above", type=float, default=0.5)
    parser.add_argument("--tolerance", type=float, default=0.05)
    args = parser.parse_args()
    body, sign = load_body(args.body, args.foot), args.direction
    began = time.perf_counter()
    found = find_threshold(body, "ddp", sign, tolerance=args.tolerance)
    print(f"pinbal: balances {found.balanced}, falls {found.falls} ({len(found.probes)} probes, "
          f"{time.perf_counter() - began:.0f} s); plan cost {found.plan.cost:.3f}", flush=True)

    def oracle(push, initial):
        started = time.perf_counter()
        result = solve_transcription(BalanceProblem(body, push, DEFAULT), initial=initial)
        ok = result.success and not result.falls
        print(f"  oracle {push:+.4f} N s: {'balances' if ok else 'no plan'} ({result.status}), cost "
              f"{result.cost:.3f}, {time.perf_counter() - started:.0f} s", flush=True)
        return ok, (result.xs, result.us)

    low = found.balanced
    ok, last = oracle(low, (found.plan.xs, found.plan.us))
    high = low + sign * args.above
    while ok:
        ok, plan = oracle(high, last)
        if ok:
            low, last, high = high, plan, high + sign * args.above
    while abs(high - low) > args.tolerance:
        middle = (low + high) / 2
        ok, plan = oracle(middle, last)
        low, high, last = (middle, high, plan) if ok else (low, middle, last)
    print(f"oracle: balances {low:+.4f}, no plan at {high:+.4f}; pinbal's largest balanced push "
          f"{abs(low - found.balanced):.3f} N s below", flush=True)
    for iterations in (DEFAULT.refine_iterations, 4 * DEFAULT.refine_iterations):
        started = time.perf_counter()
        again = solve_push(body, found.falls, replace(DEFAULT, refine_iterations=iterations),
                           start=(found.balanced, found.plan))
        problem = BalanceProblem(body, found.falls, DEFAULT)
        print(f"pinbal {found.falls:+.3f} from its {found.balanced:+.3f} plan, {iterations} iterations: "
              f"{'falls' if falls(body, again.solution.xs) else 'stands'}, {again.solution.reason}, cost "
              f"{again.solution.cost:.3f}, bound violation {violation(problem, again.solution.xs, again.solution.us):.2e}, "
              f"{time.perf_counter() - started:.0f} s", flush=True)


if __name__ == "__main__":
    main()
