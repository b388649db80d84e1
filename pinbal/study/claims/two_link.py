"""C5-C12: the two-link body, full foot (C5-C10) and half foot (C11, C12)."""
from __future__ import annotations

from pinbal.study.claims.registry import claim
from pinbal.study.claims.sweep import Sweep, fmt, transition

ANKLE_LIMIT = 70.0  # N m, the full foot's ankle torque bound


@claim("C5", "two-link: ankle strategy up to 15, hip strategy from 17.5 (transition 15 -> 17.5)",
       "two_link", 1.0, reads=("ddp+",))
def ankle_then_hip(sweep: Sweep):
    rows = sweep.rows("ddp+")
    labels = {abs(r["push"]): r["strategy"] for r in rows}
    t = transition(rows)
    ok = all(labels[p] == "ankle" for p in labels if p <= 15.0) and t == 17.5
    return f"labels {labels}; transition at {fmt(t)}", ok, "" if ok else "the transition is at a different grid push"


@claim("C6", "two-link: hip torque small and first positive for small pushes; large and first negative for "
       "large ones", "two_link", 1.0, reads=("ddp+",))
def hip_torque_signs(sweep: Sweep):
    rows = sweep.balanced("ddp+")
    if not rows:
        return "no forward push balances", False, ""
    hip = rows[0]["joints"].index("hip")
    small, large = rows[0], rows[-1]
    ok = small["tau0"][hip] > 0 and large["tau0"][hip] < 0 and large["tau_peak"][hip] > small["tau_peak"][hip]
    measured = "; ".join(f"{r['tau0'][hip]:+.1f} (peak {r['tau_peak'][hip]:.1f}) at {abs(r['push']):g}"
                         for r in (small, large))
    return "first hip torque " + measured, ok, "" if ok else "the first hip torque's sign differs from the paper's"


@claim("C7", "two-link: ankle torque saturates at 70 when reached, then decreases smoothly to zero",
       "two_link", 1.0, reads=("ddp+",))
def ankle_saturates_at_limit(sweep: Sweep):
    rows = [r for r in sweep.balanced("ddp+") if r["ankle_saturated"]]
    if not rows:
        return "never saturates", False, ""
    ends = [r["tau_peak"][0] for r in rows]
    ok = all(abs(e - ANKLE_LIMIT) < 0.1 for e in ends)
    return (f"peak ankle torque {min(ends):.2f}..{max(ends):.2f} N m on the {len(rows)} saturated balanced pushes "
            "(the decay to zero is shown in the torque figure)", ok, "")


@claim("C8", "two-link: LQR and the optimized controller both saturate the ankle at 10",
       "two_link", 1.0, reads=("lqr+", "ddp+"))
def both_saturate_at_10(sweep: Sweep):
    sl, sd = sweep.thresholds("lqr+").saturates, sweep.thresholds("ddp+").saturates
    ok = sl == 10.0 and sd == 10.0
    return f"LQR saturates at {fmt(sl)}, ddp at {fmt(sd)}", ok, "" if ok else "a grid step off"


@claim("C9", "two-link: LQR falls at 20; the optimized controller handles 25 forward (Fig. 6)",
       "two_link", 1.0, reads=("lqr+", "ddp+"))
def lqr_falls_optimized_handles(sweep: Sweep):
    fl = sweep.thresholds("lqr+").falls
    _, fd, hd = sweep.thresholds("ddp+")
    ok = fl == 20.0 and fd is None and hd is not None and hd >= 25.0
    note = "" if fl == 20.0 else (f"the LQR falls one grid step earlier ({fmt(fl)}): the paper's LQR discretisation "
                                  "and how its simulation treats the joint limits are not given; not tuned")
    return f"LQR falls at {fmt(fl)}; ddp handles {fmt(hd)} (falls at {fmt(fd)})", ok, note


@claim("C10", "two-link: backward pushes fall at a smaller push than forward (hip limit 0.1 rad, Fig. 11)",
       "two_link", 1.0, reads=("ddp+", "ddp-"))
def backward_falls_first(sweep: Sweep):
    ff, fb = sweep.thresholds("ddp+").falls, sweep.thresholds("ddp-").falls
    ok = fb is not None and (ff is None or fb < ff)
    return f"ddp backward falls at {fmt(fb)}, forward at {fmt(ff)}", ok, ""


@claim("C11", "two-link half foot: small-push responses match the full foot; the transition comes at a smaller "
       "push", "two_link", 0.5, 1.0, reads=("ddp+",))
def half_foot_matches_then_switches(sweep: Sweep):
    """Smallest push: every angle extreme within 10 % of the full foot's largest; transition earlier."""
    full, half = sweep.rows("ddp+", foot=1.0), sweep.rows("ddp+")
    a, b = full[0], half[0]
    diff = max(abs(x - y) for x, y in zip(a["q_min"] + a["q_max"], b["q_min"] + b["q_max"]))
    size = max(abs(x) for x in a["q_min"] + a["q_max"])
    tf, th = transition(full), transition(half)
    ok = diff <= 0.1 * size and th is not None and (tf is None or th < tf)
    return (f"at {abs(a['push']):g} N s angle extremes differ by {diff:.4f} rad (of {size:.4f}); "
            f"transition full {fmt(tf)}, half {fmt(th)}", ok, "")


@claim("C12", "two-link half foot: LQR saturates at 5 and falls at 10; the optimized controller handles up to 15 "
       "forward", "two_link", 0.5, reads=("lqr+", "ddp+"))
def half_foot_thresholds(sweep: Sweep):
    s, f, _ = sweep.thresholds("lqr+")
    h = sweep.thresholds("ddp+").handles
    ok = s == 5.0 and f == 10.0 and h is not None and h >= 15.0
    return f"LQR saturates at {fmt(s)}, falls at {fmt(f)}; ddp handles {fmt(h)}", ok, ""
