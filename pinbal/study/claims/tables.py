"""The results of a finished reproduction, rebuilt from OUT's tables: claims without a rerun.

``pinbal reproduce`` writes OUT/<body>_foot<f>.json (every row of both directions) and
OUT/exchange.json (every exchange improvement, with its body and foot, in task order). Split by
the push's sign they give back one result per task (body, foot, direction) with its rows and its
exchange log: all that :func:`pinbal.study.claims.write_claims` reads (the rows' order within a task is
the table's, which no claim depends on).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def results_from_tables(out: Path) -> list[dict]:
    """One result a task, ordered as ``reproduce`` orders them (body, full foot first, backward first)."""
    out = Path(out)
    improvements = json.loads((out / "exchange.json").read_text())["improvements"]
    results = []
    for table in sorted(out.glob("*_foot*.json")):
        data = json.loads(table.read_text())
        body, foot = data["body"], data["foot_scale"]
        for direction in (-1, 1):
            log = [{k: v for k, v in e.items() if k not in ("body", "foot")} for e in improvements
                   if e["body"] == body and e["foot"] == foot and np.sign(e["push"]) == direction]
            results.append({"body": body, "foot": foot, "direction": direction,
                            "rows": [r for r in data["rows"] if np.sign(r["push"]) == direction],
                            "log": {"improvements": log}})
    return sorted(results, key=lambda r: (r["body"], -r["foot"], r["direction"]))
