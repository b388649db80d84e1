"""claims.json and claims.md: the claims table, then the exchange, library and joint-stop tables."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pinbal.files import atomic_write, write_json
from pinbal.study.claims.registry import evaluate_all
from pinbal.study.layout import direction_label


def headline(claims: list[dict]) -> str:
    """"A agree, D disagree, M not measured of 21"."""
    unmeasured = sum(c["measured"] == "not measured" for c in claims)
    agree = sum(c["agrees"] for c in claims)
    return f"{agree} agree, {len(claims) - agree - unmeasured} disagree, {unmeasured} not measured of {len(claims)} claims."


def table(columns: list[str], rows: list[str]) -> list[str]:
    """A markdown table: the header line, the rule line, then ``rows`` (already formatted)."""
    return ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)] + rows


def section(title: str, text: str, columns: list[str], rows: list[str]) -> list[str]:
    return ["", f"## {title}", "", text, ""] + table(columns, rows)


def agreement(claim: dict) -> str:
    """The claims table's ``agrees`` cell: yes, no, or "not measured" (this run has none of its
    rows; claims.json's ``agrees`` is false then, which the table does not write as "no")."""
    if claim["measured"] == "not measured":
        return "not measured"
    return "yes" if claim["agrees"] else "no"


def claims_table(claims: list[dict]) -> list[str]:
    rows = []
    for c in claims:
        cells = [c["id"], c["paper"], c["measured"], agreement(c), c["note"]]
        rows.append("| " + " | ".join(str(x).replace("|", "/") for x in cells) + " |")
    return ["# Claims report", "", headline(claims), ""] + table(["id", "paper", "measured", "agrees", "note"], rows)


def exchange_table(results: list[dict]) -> list[str]:
    rows = [f"| {result['body']} | {result['foot']:g} | {e['push']:+g} | {e['neighbour']:+g} | {e['guess']} | "
            f"{e['sweep']} | {e['old_cost']:.6g} | {e['new_cost']:.6g} | {e['old_falls']} | {e['new_falls']} |"
            for result in results for e in result["log"]["improvements"]]
    return section("Exchange: pushes the exchange sweeps improved",
                   "Each row: a start whose trajectory a neighbour's warm start (`policy`: the closed-loop rollout "
                   "of its feedback law; `controls`: its controls open loop) improved over what the continuation "
                   "ladder (or a random start's own solve) had found.",
                   ["body", "foot", "push", "from neighbour", "guess", "sweep", "cost before", "cost after",
                    "fell before", "falls after"], rows)


def library_table(results: list[dict]) -> list[str]:
    lines = []
    for result in results:
        for policy in ("library", "library_loo"):
            rows = [r for r in result["rows"] if r["controller"] == policy and r.get("open_loop_cost", 0) > 0
                    and not r.get("open_loop_falls", r["open_loop_cost"] > 1e3)]
            if not rows:
                continue
            ratios = [r["cost"] / r["open_loop_cost"] for r in rows]
            lines.append(f"| {result['body']} | {result['foot']:g} | {direction_label(result['direction'])} | "
                         f"{policy} | {len(rows)} | {sum(not r['falls'] for r in rows)} | {np.median(ratios):.3f} | "
                         f"{max(ratios):.3g} |")
    return section("Library policy against the optimum",
                   "Closed-loop paper cost of the nearest-knot library policy over the optimized trajectory's "
                   "open-loop cost, on pushes whose optimized trajectory balances open loop. `library`: the push's "
                   "own trajectory is in the library; `library_loo`: it is left out.",
                   ["body", "foot", "direction", "policy", "pushes", "balanced", "median cost ratio",
                    "worst cost ratio"], lines)


def stops_table(results: list[dict]) -> list[str]:
    """Every closed loop that a joint stop caught, and whether the same controller falls without
    the stops (then the stop saved it)."""
    rows = [r for result in results for r in result["rows"] if r.get("stops_reached")]
    lines = [f"| {r['body']} | {r['foot_scale']:g} | {r['push']:+g} | {r['controller']} | "
             f"{', '.join(r['stops_reached'])} | {r['stop_impulse']:.4g} | {r['falls']} | "
             f"{r.get('falls_without_stops', '')} |"
             for r in sorted(rows, key=lambda r: (r["body"], -r["foot_scale"], r["controller"], r["push"]))]
    saved = [f"{r['body']} foot {r['foot_scale']:g} {r['push']:+g}" for r in rows
             if r["controller"] == "lqr" and not r["falls"] and r.get("falls_without_stops")]
    return section("Joint stops in the closed loops",
                   "Plans keep the joint bounds as constraints, so a plan's own closed loop (`ddp`) never needs a "
                   "stop. The stops are the body's physics in the simulation; these closed loops reached one. "
                   "`falls without stops`: the same controller on the model without stops.",
                   ["body", "foot", "push", "controller", "stops reached", "stop impulse (N m s)", "falls",
                    "falls without stops"], lines) + [
        "", "LQR results that a stop saved (balanced with the stops, falls without): "
        + (", ".join(saved) if saved else "none") + "."]


def write_claims(out: Path, results: list[dict]) -> list[dict]:
    """OUT/claims.json (the claims) and OUT/claims.md (the claims and the three tables)."""
    claims = evaluate_all(results)
    write_json(Path(out) / "claims.json", {"claims": claims})
    lines = claims_table(claims) + exchange_table(results) + library_table(results) + stops_table(results)
    text = "\n".join(lines) + "\n"
    atomic_write(Path(out) / "claims.md", lambda tmp: tmp.write_text(text))
    return claims
