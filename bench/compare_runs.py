"""Compare two ``pinbal reproduce`` outputs: every CSV row and every JSON result file (claims,
per-task tables, exchange; not timing.json).

    python bench/compare_runs.py BEFORE AFTER [--tolerance 1e-6]

Numbers are compared by relative difference |a - b| / max(|a|, |b|) (0 for equal, inf and NaN
included); everything else (labels, booleans, strategies, claim texts, thresholds written as
text) must be equal. Prints the largest relative difference per numeric column, the largest cost
difference over the rows that balance in both runs and over the rows that fall in both (pushes
without a plan: their plans stop at an iteration or stall limit somewhere in a penalty-dominated
valley, where a rounding-level change of the arithmetic moves the final iterate), and every
differing label; ``seed`` (which of several starts reached the optimum) is provenance, reported
apart: starts that reach the same optimum tie to rounding. Exits 1 when a result label differs
or a balancing row's cost differs by more than the tolerance.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path


def relative(a: float, b: float) -> float:
    """|a - b| / max(|a|, |b|); 0 for equal values (infinities, NaN with NaN)."""
    if a == b or (math.isnan(a) and math.isnan(b)):
        return 0.0
    scale = max(abs(a), abs(b))
    return abs(a - b) / scale if math.isfinite(scale) and scale > 0.0 else math.inf


def as_number(text):
    """The float of a CSV cell or JSON number, None for anything else (booleans included)."""
    if isinstance(text, bool):
        return None
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def compare(before, after, where: str, gaps: dict, labels: list) -> None:
    """Walk two JSON-like values alike: numbers into gaps[column] (largest relative difference), other
    differences into labels."""
    a, b = as_number(before), as_number(after)
    if a is not None and b is not None:
        column = where.rsplit(".", 1)[-1].split("[")[0]
        gaps[column] = max(gaps.get(column, 0.0), relative(a, b))
    elif isinstance(before, dict) and isinstance(after, dict) and before.keys() == after.keys():
        for key in before:
            compare(before[key], after[key], f"{where}.{key}", gaps, labels)
    elif isinstance(before, list) and isinstance(after, list) and len(before) == len(after):
        for i, (x, y) in enumerate(zip(before, after)):
            compare(x, y, f"{where}[{i}]", gaps, labels)
    elif before != after:
        labels.append(f"{where}: {before!r} -> {after!r}")


def cost_gaps(before: list[dict], after: list[dict]) -> dict[str, float]:
    """Largest relative difference of the cost columns of a CSV's rows, by whether the row
    balances in both runs ("balance"), falls in both ("fall") or in one only ("mixed")."""
    gaps = {}
    for row, other in zip(before, after):
        kind = {("False", "False"): "balance", ("True", "True"): "fall"}.get((row["falls"], other["falls"]), "mixed")
        for column in (c for c in row if "cost" in c and as_number(row[c]) is not None):
            gaps[kind] = max(gaps.get(kind, 0.0), relative(float(row[column]), float(other[column])))
    return gaps


def read(path: Path):
    if path.suffix == ".csv":
        with path.open() as file:
            return list(csv.DictReader(file))
    return json.loads(path.read_text())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--tolerance", type=float, default=1e-6)
    args = parser.parse_args(argv)
    gaps, labels, by_outcome = {}, [], {}
    files = sorted(p.name for p in args.before.iterdir() if p.suffix in (".csv", ".json") and p.name != "timing.json")
    for name in files:
        if not (args.after / name).exists():
            labels.append(f"{name}: missing in {args.after}")
            continue
        before, after = read(args.before / name), read(args.after / name)
        compare(before, after, name, gaps, labels)
        if name.endswith(".csv") and len(before) == len(after):
            for kind, gap in cost_gaps(before, after).items():
                by_outcome[kind] = max(by_outcome.get(kind, 0.0), gap)
    print(f"compared {len(files)} files: {', '.join(files)}")
    for column, gap in sorted(gaps.items(), key=lambda item: -item[1]):
        print(f"  {column:<24} largest relative difference {gap:.3e}")
    cost_gap = max((gap for column, gap in gaps.items() if "cost" in column), default=0.0)
    print(f"largest relative cost difference: {cost_gap:.3e} (tolerance {args.tolerance:g})")
    for kind, gap in sorted(by_outcome.items()):
        rows = f"{kind} in both runs" if kind != "mixed" else "fall in one run only"
        print(f"  CSV rows that {rows}: {gap:.3e}")
    results = [line for line in labels if ".seed:" not in line]
    print(f"differing labels: {len(results)} (and {len(labels) - len(results)} seeds)")
    for line in results + [line for line in labels if line not in results]:
        print(f"  {line}")
    return 0 if not results and by_outcome.get("balance", 0.0) <= args.tolerance and "mixed" not in by_outcome else 1


if __name__ == "__main__":
    sys.exit(main())
