"""Compare two ``pinbal reproduce`` outputs: every CSV row and every JSON result file (claims,
per-task tables, exchange; not timing.json).

    python bench/compare_runs.py BEFORE AFTER [--tolerance 1e-6]

Numbers are compared by relative difference |a - b| / max(|a|, |b|) (0 for equal, inf and NaN
included); everything else (labels, booleans, strategies, claim texts, thresholds written as
text) must be equal. Prints the largest relative difference per numeric column, the largest over
the cost columns, and every differing label; exits 1 when a label differs or a cost differs by
more than the tolerance.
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
    gaps, labels = {}, []
    files = sorted(p.name for p in args.before.iterdir() if p.suffix in (".csv", ".json") and p.name != "timing.json")
    for name in files:
        if not (args.after / name).exists():
            labels.append(f"{name}: missing in {args.after}")
            continue
        compare(read(args.before / name), read(args.after / name), name, gaps, labels)
    print(f"compared {len(files)} files: {', '.join(files)}")
    for column, gap in sorted(gaps.items(), key=lambda item: -item[1]):
        print(f"  {column:<24} largest relative difference {gap:.3e}")
    cost_gap = max((gap for column, gap in gaps.items() if "cost" in column), default=0.0)
    print(f"largest relative cost difference: {cost_gap:.3e} (tolerance {args.tolerance:g})")
    print(f"differing labels: {len(labels)}")
    for line in labels:
        print(f"  {line}")
    return 0 if not labels and cost_gap <= args.tolerance else 1


if __name__ == "__main__":
    sys.exit(main())
