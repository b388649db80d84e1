"""Every grid push of a ``pinbal reproduce`` run against the direct-transcription oracle
(pinbal/testing/transcription.py: CasADi + IPOPT, hard bounds), started from its own starts and from
pinbal's plan: does pinbal's plan balance where the oracle's does, and at what cost ratio.

    python bench/oracle_table.py OUT [--bodies four_link ...] [--json FILE]

Reads OUT/<body>_foot<f>.json (the ``ddp`` rows: ``optimized_cost`` is the plan's cost) and the
plans in OUT/cache/.../library.npz; prints one line per push and a summary per body, foot and
direction.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.study.layout import direction_label, task_dir
from pinbal.testing.transcription import oracle_cost

TOLERANCE = 0.005


def plans(out: Path, body: str, foot: float, direction: int) -> dict[float, tuple[np.ndarray, np.ndarray]]:
    with np.load(task_dir(out, body, foot, direction) / "library.npz") as data:
        return {round(float(p), 6): (data["xs"][i], data["us"][i]) for i, p in enumerate(data["pushes"])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--bodies", nargs="+", default=["one_link", "two_link", "four_link"])
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    records = []
    for name in args.bodies:
        for foot in (1.0, 0.5):
            table = args.out / f"{name}_foot{foot:g}.json"
            if not table.exists():
                continue
            rows = [r for r in json.loads(table.read_text())["rows"] if r["controller"] == "ddp"]
            body = load_body(name, foot)
            for direction in (1, -1):
                library = plans(args.out, name, foot, direction)
                for row in sorted((r for r in rows if np.sign(r["push"]) == direction), key=lambda r: abs(r["push"])):
                    problem = BalanceProblem(body, row["push"])
                    oracle = oracle_cost(problem, initial=library[round(row["push"], 6)])
                    record = {"body": name, "foot": foot, "push": row["push"], "pinbal_falls": row["falls"],
                              "pinbal_cost": row["optimized_cost"], "oracle_balances": oracle is not None,
                              "oracle_cost": None if oracle is None else oracle.cost}
                    record["ratio"] = (record["pinbal_cost"] / record["oracle_cost"]) if oracle is not None else None
                    records.append(record)
                    ratio = "" if record["ratio"] is None else f"{record['ratio']:.6f}"
                    print(f"{name:9} {foot:3g} {row['push']:+6.1f}  pinbal {'falls' if row['falls'] else 'balances'} "
                          f"{row['optimized_cost']:12.6f}  oracle {'balances' if oracle else 'no plan':8} "
                          f"{'' if oracle is None else f'{oracle.cost:12.6f}'}  ratio {ratio}", flush=True)
    print()
    groups = sorted({(r["body"], r["foot"], int(np.sign(r["push"]))) for r in records}, key=lambda g: (g[0], -g[1], -g[2]))
    for body, foot, direction in groups:
        group = [r for r in records if (r["body"], r["foot"], int(np.sign(r["push"]))) == (body, foot, direction)]
        missed = [r["push"] for r in group if r["oracle_balances"] and r["pinbal_falls"]]
        ratios = [r["ratio"] for r in group if r["oracle_balances"] and not r["pinbal_falls"]]
        within = sum(abs(x - 1.0) <= TOLERANCE for x in ratios)
        print(f"{body} foot {foot:g} {direction_label(direction)}: oracle balances "
              f"{sum(r['oracle_balances'] for r in group)}/{len(group)}, pinbal misses {missed or 'none'}, "
              f"cost within 0.5 % at {within}/{len(ratios)}, worst ratio {max(ratios, default=float('nan')):.4f}")
    if args.json:
        args.json.write_text(json.dumps({"records": records}, indent=2) + "\n")


if __name__ == "__main__":
    main()
