"""C3, C4: the one-link body on the full foot."""
from __future__ import annotations

import numpy as np

from pinbal.study.claims.registry import claim
from pinbal.study.claims.sweep import Sweep, fmt, peak

LINEAR_R2 = 0.98  # fixed before measuring


@claim("C3", "one-link: the optimized controller also falls at 17.5 (nothing beats the ankle)",
       "one_link", 1.0, reads=("ddp+",))
def optimized_falls_with_lqr(sweep: Sweep):
    _, f, h = sweep.thresholds("ddp+")
    return f"ddp falls at {fmt(f)}, handles {fmt(h)}", f == 17.5, "" if f == 17.5 else "see the one-link table"


@claim("C4", "one-link: peak ankle angle grows almost linearly with push size (Fig. 5)",
       "one_link", 1.0, reads=("ddp+",))
def ankle_peak_linear(sweep: Sweep):
    """R^2 of the least-squares line through (push, peak |ankle|) over the balanced pushes."""
    rows = sweep.balanced("ddp+")
    x = np.array([abs(r["push"]) for r in rows])
    y = np.array([peak(r, "ankle") for r in rows])
    r2 = float(np.corrcoef(x, y)[0, 1] ** 2) if len(x) > 2 else float("nan")
    ok = r2 > LINEAR_R2
    note = "" if ok else ("the criterion R^2 > 0.98 was fixed before measuring; the peak ankle angle bends upward "
                          "once the ankle torque saturates (from 10 N s), see the displacement figure")
    return f"R^2 of a line through peak |ankle| vs push over balanced pushes: {r2:.4f}", ok, note
