"""C20, C21: claims on every body and foot of the run (they read ``sweep.results``)."""
from __future__ import annotations

from pinbal.study.claims.registry import claim
from pinbal.study.claims.sweep import Sweep, handles
from pinbal.study.layout import direction_label
from pinbal.study.rows import select_rows


@claim("C20", "one criterion for all push sizes: the same optimizer and cost produce every strategy",
       reads=("ddp+", "ddp-"))
def one_criterion_every_strategy(sweep: Sweep):
    seen = sorted({r["strategy"] for result in sweep.results for r in result["rows"]
                   if r["controller"] == "ddp" and not r["falls"]})
    ok = len(seen) >= 2
    return (f"strategies of balanced ddp runs, one criterion and optimizer, no push recognition: {seen}", ok,
            "" if ok else "only one strategy appeared")


@claim("C21", "a nonlinear controller outperforms LQR with clipped outputs (falls later)", reads=("ddp+", "ddp-", "lqr+", "lqr-"))
def optimized_outlasts_lqr(sweep: Sweep):
    """Per task (body, foot, direction): the largest push handled by ddp and by LQR (0 if none)."""
    handled = []
    for result in sweep.results:
        task = (result["body"], result["foot"])
        largest = [handles(select_rows(sweep.results, *task, controller, result["direction"])) or 0.0
                   for controller in ("ddp", "lqr")]
        handled.append((task, result["direction"], *largest))
    ok = bool(handled) and all(d >= q for *_, d, q in handled) and any(d > q for *_, d, q in handled)
    measured = "; ".join(f"{b} foot {f:g} {direction_label(s)}: ddp handles {d:g}, LQR {q:g}"
                         for (b, f), s, d, q in handled)
    return measured or "not measured", ok, ""
