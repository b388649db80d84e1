"""C1, C2: the LQR thresholds, one table row a claim (CLAIMS.md's words, the body, the numbers)."""
from __future__ import annotations

from pinbal.study.claims.registry import Claim, register
from pinbal.study.claims.sweep import Sweep, fmt

GRID_STEP_NOTE = ("a grid step off; the paper's LQR details (discretisation, terminal handling, clipping) "
                  "are not given")

# id, paper, body, foot, LQR saturates at, LQR falls at (None: not part of the claim)
LQR_THRESHOLDS = (
    ("C1", "one-link: LQR saturates the ankle torque at 10", "one_link", 1.0, 10.0, None),
    ("C2", "one-link: LQR falls at 17.5", "one_link", 1.0, None, 17.5),
)


def lqr_thresholds(saturates: float | None, falls: float | None):
    """The measure of 'the LQR saturates at ``saturates`` and falls at ``falls``' on the forward pushes."""
    def measure(sweep: Sweep):
        s, f, _ = sweep.thresholds("lqr+")
        ok = (saturates is None or s == saturates) and (falls is None or f == falls)
        note = "" if ok or s is None or f is None else GRID_STEP_NOTE
        return f"LQR saturates at {fmt(s)}, falls at {fmt(f)}", ok, note
    return measure


for cid, paper, body, foot, saturates, falls in LQR_THRESHOLDS:
    register(Claim(cid, paper, body, (foot,), ("lqr+",), lqr_thresholds(saturates, falls)))
