"""The largest push balanced against the push's duration: ``pinbal threshold`` for each duration and
controller, the same total impulse delivered by a force over the duration (known to ddp's plan).

    python bench/push_duration.py [--body two_link] [--foot 1] [--direction 1] [--profile rect]
                                  [--durations 0,0.1,0.2,0.5,1] [--controllers ddp,lqr]
                                  [--json out.json] [--figure out.png]

Prints a line per threshold (bracket, probes, wall time); the figure draws the threshold against
the duration, a line per controller, and for a body of one joint its bound (full braking).
"""
from __future__ import annotations

import argparse
import json
import time

from pinbal.model.body import load_body
from pinbal.model.one_joint_bound import one_joint_bound
from pinbal.push_shape import PushShape
from pinbal.settings import BalanceSettings
from pinbal.study.threshold import find_threshold


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--body", default="two_link")
    parser.add_argument("--foot", type=float, default=1.0)
    parser.add_argument("--direction", type=int, choices=(-1, 1), default=1)
    parser.add_argument("--profile", default="rect")
    parser.add_argument("--durations", default="0,0.1,0.2,0.5,1")
    parser.add_argument("--controllers", default="ddp,lqr")
    parser.add_argument("--tolerance", type=float, default=0.05)
    parser.add_argument("--json")
    parser.add_argument("--figure")
    args = parser.parse_args()
    body = load_body(args.body, args.foot)
    durations = [float(d) for d in args.durations.split(",")]
    rows = []
    for duration in durations:
        shape = PushShape(duration=duration, profile=args.profile)
        bound = one_joint_bound(body, args.direction, shape=shape) if body.nq == 1 else None
        for controller in args.controllers.split(","):
            began = time.perf_counter()
            found = find_threshold(body, controller, args.direction, BalanceSettings(push_shape=shape),
                                   tolerance=args.tolerance, largest=80.0)
            seconds = time.perf_counter() - began
            rows.append({"duration": duration, "controller": controller, "balanced": found.balanced,
                         "falls": found.falls, "probes": len(found.probes), "seconds": seconds, "bound": bound})
            print(f"{args.body} foot {args.foot:g} {args.profile} {duration:g} s {controller}: balances "
                  f"{found.balanced}, falls {found.falls} ({len(found.probes)} probes, {seconds:.0f} s)"
                  + ("" if bound is None else f"; bound {bound:.3f}"), flush=True)
    if args.json:
        with open(args.json, "w") as file:
            json.dump({"body": args.body, "foot": args.foot, "direction": args.direction, "profile": args.profile,
                       "rows": rows}, file, indent=2)
    if args.figure:
        draw(rows, f"{args.body}, foot x{args.foot:g}, {args.profile}, "
                   f"{'forward' if args.direction > 0 else 'backward'}", args.figure)


def draw(rows: list[dict], title: str, path: str) -> None:
    """Threshold against duration, a line per controller, the bound dashed where known."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6, 4))
    for controller in dict.fromkeys(row["controller"] for row in rows):
        mine = [row for row in rows if row["controller"] == controller and row["balanced"] is not None]
        axes.plot([r["duration"] for r in mine], [abs(r["balanced"]) for r in mine], "o-", label=controller)
    bounded = [row for row in rows if row["bound"] is not None]
    if bounded:
        axes.plot([r["duration"] for r in bounded], [r["bound"] for r in bounded], "k--", label="one-joint bound")
    axes.set_xlabel("push duration (s), the same total impulse")
    axes.set_ylabel("largest push balanced (N s)")
    axes.set_title(title)
    axes.grid(alpha=0.3)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
