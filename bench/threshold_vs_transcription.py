"""``pinbal threshold`` against the direct-transcription oracle's own threshold: the largest push
for which CasADi + IPOPT (pinbal/testing/transcription.py, hard bounds) finds a balanced plan,
bisected to the same tolerance, each probe warm-started from the last balanced plan as well as
from the oracle's own starts.

    python bench/threshold_vs_transcription.py [--body two_link] [--foot 1] [--direction -1]
                                               [--controller ddp] [--tolerance 0.05]

The oracle's bracket starts one grid step either side of pinbal's and widens until its ends are
a balance and a fall of the oracle's. Prints both brackets, their difference, and each oracle
probe (verdict, cost, wall time).
"""
from __future__ import annotations

import argparse
import time

from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.settings import DEFAULT
from pinbal.study.threshold import find_threshold
from pinbal.testing.transcription import oracle_cost


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--body", default="two_link")
    parser.add_argument("--foot", type=float, default=1.0)
    parser.add_argument("--direction", type=int, choices=(-1, 1), default=-1)
    parser.add_argument("--controller", default="ddp")
    parser.add_argument("--tolerance", type=float, default=0.05)
    args = parser.parse_args()
    body, sign = load_body(args.body, args.foot), args.direction
    began = time.perf_counter()
    found = find_threshold(body, args.controller, sign, tolerance=args.tolerance)
    print(f"pinbal {args.body} foot {args.foot:g} {args.controller}: balances {found.balanced}, "
          f"falls {found.falls} ({len(found.probes)} probes, {time.perf_counter() - began:.0f} s)", flush=True)
    plans = {}

    def balances(size: float) -> bool:
        started = time.perf_counter()
        warm = plans[max(plans)] if plans else None
        oracle = oracle_cost(BalanceProblem(body, sign * size), initial=warm)
        if oracle is not None:
            plans[size] = (oracle.xs, oracle.us)
        verdict = "no plan" if oracle is None else f"balances, cost {oracle.cost:.6f}"
        print(f"  oracle {sign * size:+.4f} N s: {verdict} ({time.perf_counter() - started:.1f} s)", flush=True)
        return oracle is not None

    low = max(abs(found.balanced or 0.0) - DEFAULT.grid_step, DEFAULT.grid_step)
    high = abs(found.falls or found.balanced) + DEFAULT.grid_step
    while not balances(low):
        low -= DEFAULT.grid_step
    while balances(high):
        low, high = high, high + DEFAULT.grid_step
    while high - low > args.tolerance:
        middle = (low + high) / 2
        low, high = (middle, high) if balances(middle) else (low, middle)
    print(f"oracle: balances {sign * low:+.4f}, no plan at {sign * high:+.4f} N s; pinbal's largest balanced "
          f"push {found.balanced:+.4f}: {abs(found.balanced) - low:+.4f} N s from the oracle's")


if __name__ == "__main__":
    main()
