"""C13-C19: the four-link body, full foot (C13-C16) and half foot (C17-C19).

A four-link claim that disagrees without a note of its own is explained by the closed loops a joint
stop caught, so every claim here also reads the optimized rows of both directions."""
from __future__ import annotations

import numpy as np

from pinbal.study.claims.registry import claim
from pinbal.study.claims.sweep import Sweep, fmt, peak, transition

NOT_TUNED = ". Not tuned"


def stops_text(rows: list[dict]) -> str:
    """The closed loops that a joint stop caught (``stops_reached``, ``stop_impulse`` of the row)."""
    parts = [f"{r['push']:+g}: {', '.join(r['stops_reached'])} ({r['stop_impulse']:.3g} N m s)"
             for r in rows if r["stops_reached"]]
    return "; ".join(parts) if parts else "no closed loop reaches a stop"


def stops_note(sweep: Sweep) -> str:
    return "closed loops that reach a joint stop: " + stops_text(sweep.rows("ddp+") + sweep.rows("ddp-"))


def four_link_claim(cid: str, paper: str, foot: float, reads: tuple[str, ...] = ()):
    """``claim`` on the four-link body, reading the optimized rows of both directions as well."""
    return claim(cid, paper, "four_link", foot, reads=tuple(dict.fromkeys(reads + ("ddp+", "ddp-"))),
                 explain=stops_note)


def labels_text(rows: list[dict]) -> str:
    return ", ".join(f"{abs(r['push']):g}:{r['strategy']}" for r in rows)


@four_link_claim("C13", "four-link: peak joint deviations grow linearly up to about 15, then the strategy changes "
                 "(Fig. 15)", 1.0)
def strategy_changes_near_15(sweep: Sweep):
    rows = sweep.rows("ddp+")
    t = transition(rows)
    ok = t is not None and 12.5 <= t <= 17.5
    note = "" if ok or t is None else (
        f"the first non-ankle label is at {t:g} N s, one grid step past the paper's 'about 15': by the labelling "
        "rule fixed before measuring (the ankle counter-rotates by more than 0.01 rad) 17.5 is still the ankle "
        "strategy. Not tuned")
    return f"first non-ankle label at {fmt(t)} ({labels_text(rows)})", ok, note


@four_link_claim("C14", "four-link: the largest pushes handled are 22.5 forward and 22.5 backward (Figs. 12, 13)",
                 1.0)
def largest_pushes_handled(sweep: Sweep):
    hf, hb = sweep.thresholds("ddp+").handles, sweep.thresholds("ddp-").handles
    ok = hf == 22.5 and hb == 22.5
    large = [r for r in sweep.rows("ddp+") + sweep.rows("ddp-") if abs(r["push"]) >= 20.0]
    beyond = [f"{label} {h:g}" for label, h in (("forward", hf), ("backward", hb)) if (h or 0) > 22.5]
    note = "" if ok else (
        (f"the constrained optimum handles more than the paper reports ({', '.join(beyond)} N s; grid to 25). "
         if beyond else "")
        + "The plans keep the state bounds as constraints (no stop impulse); closed loops at the largest "
        "pushes that reach a stop: " + stops_text(large)
        + ". The paper does not say what failed beyond 22.5" + NOT_TUNED)
    return f"ddp handles {fmt(hf)} forward, {fmt(hb)} backward (grid to 25)", ok, note


def growth_text(rows: list[dict], peaks: list[float]) -> str:
    """Where the peak grows fastest, for the rule 'the largest push's peak is over twice the next'."""
    if len(peaks) < 3:
        return "too few balanced pushes to see a sudden growth. "
    ratios = [b / a if a > 0 else float("inf") for a, b in zip(peaks, peaks[1:])]
    k = int(np.argmax(ratios))
    return (f"by the rule fixed before measuring (largest push's peak over twice the next) no: the peak grows "
            f"fastest from {abs(rows[k]['push']):g} to {abs(rows[k + 1]['push']):g} N s (x{ratios[k]:.2f}) and keeps "
            f"growing to the largest push (x{ratios[-1]:.2f} on the last step), a sudden growth over the "
            f"{len(peaks) - 1 - k} largest pushes rather than the largest alone. ")


@four_link_claim("C15", "four-link: the shoulder grows suddenly only for the largest pushes; for the largest "
                 "backward push the arm first moves backward (Fig. 14)", 1.0)
def shoulder_sudden_and_backward(sweep: Sweep):
    rows = sweep.balanced("ddp-")
    shoulder = rows[0]["joints"].index("shoulder") if rows else 0
    peaks = [peak(r, "shoulder") for r in rows]
    sudden = len(peaks) > 2 and peaks[-1] > 2 * peaks[-2]
    first = rows[-1].get("first_motion", [0] * 4)[shoulder] if rows else 0
    lowest = min((r["q_min"][shoulder] for r in rows), default=0.0)
    note = "" if sudden and first < 0 else (
        ("" if sudden else growth_text(rows, peaks))
        + ("" if first < 0 else f"The arm first moves forward at the largest balanced backward push; the lowest "
           f"shoulder angle of any balanced backward push is {lowest:+.3f} rad. The paper soft-constrains the "
           "shoulder's -0.5 rad limit and says that constraint shapes its three largest pushes; how (weight, "
           "margin) is not given. Here the arm swings forward, away from that limit" + NOT_TUNED))
    measured = ("backward peak |shoulder| " + ", ".join(f"{abs(r['push']):g}:{p:.3f}" for r, p in zip(rows, peaks))
                + f"; first shoulder motion at the largest balanced backward push: {first:+d} (- is backward)")
    return measured, sudden and first < 0, note


@four_link_claim("C16", "four-link: LQR saturates at 12.5 and falls at 17.5; the optimized controller saturates "
                 "at 10 and handles more", 1.0, reads=("lqr+",))
def lqr_and_optimized_thresholds(sweep: Sweep):
    sl, fl, hl = sweep.thresholds("lqr+")
    sd, _, hd = sweep.thresholds("ddp+")
    ok = sl == 12.5 and fl == 17.5 and sd == 10.0 and hd is not None and hl is not None and hd > hl
    at_10 = sweep.at("ddp+", 10.0)
    note = ""
    if not ok and sd != 10.0 and at_10 is not None:
        note = (f"the optimized controller first saturates the ankle at {fmt(sd)}: at 10 N s its peak ankle "
                f"torque is {at_10['tau_peak'][0]:.1f} of 70 N m; one grid step, the paper's exact pushes and "
                "model details are not given" + NOT_TUNED)
    return f"LQR saturates {fmt(sl)}, falls {fmt(fl)}; ddp saturates {fmt(sd)}, handles {fmt(hd)}", ok, note


@four_link_claim("C17", "four-link half foot: hip strategy from 10; not effective for backward pushes (Fig. 16)", 0.5)
def half_foot_hip_forward_only(sweep: Sweep):
    t = transition(sweep.rows("ddp+"))
    hf, hb = sweep.thresholds("ddp+").handles, sweep.thresholds("ddp-").handles
    weaker_backward = (hb or 0) < (hf or 0)
    backward = [r for r in sweep.balanced("ddp-") if r["strategy"] != "ankle"]
    note = "" if t == 10.0 and weaker_backward else (
        ("" if t == 10.0 else f"the first non-ankle strategy is at {fmt(t)}. ")
        + ("" if weaker_backward else f"backward the optimum balances up to {fmt(hb)} N s (forward {fmt(hf)}), "
           f"keeping the 0.1 rad hip bound as a constraint, with these strategies: {labels_text(backward)} "
           f"(closed loops that reach a stop: {stops_text(backward)}); the paper finds the half foot not "
           "effective backward" + NOT_TUNED))
    return f"transition {fmt(t)}; handles {fmt(hf)} forward, {fmt(hb)} backward", t == 10.0 and weaker_backward, note


@four_link_claim("C18", "four-link half foot: the largest forward push (15) shows a squat (Fig. 17)", 0.5)
def half_foot_squat(sweep: Sweep):
    rows = sweep.balanced("ddp+")
    last = rows[-1] if rows else None
    ok = last is not None and abs(last["push"]) == 15.0 and last["strategy"] == "squat"
    fallen = [r for r in sweep.rows("ddp+") if r["falls"]]  # labelled fall (pinbal.control.strategy): no strategy to name
    if ok:
        note = ""
    elif last is not None and abs(last["push"]) > 15.0:
        note = (f"the constrained optimum handles more than the paper reports: the largest balanced forward "
                f"push on the half foot is {abs(last['push']):g} N s, the paper's is 15 (labels of the balanced "
                f"pushes: {labels_text(rows)})")
    else:
        note = (f"the best trajectories found from {fmt(abs(fallen[0]['push']) if fallen else None)} N s on fall. "
                "Searched: the ladder with step halving, multiple-shooting seeds, "
                "saturated pulses on every joint, random starts, exchange from neighbours" + NOT_TUNED)
    measured = f"largest balanced {abs(last['push']):g} labelled {last['strategy']}" if last else "none balanced"
    return measured, ok, note


@four_link_claim("C19", "four-link half foot: LQR saturates at 5 and falls at 10; the optimized controller handles "
                 "up to 15 forward", 0.5, reads=("lqr+",))
def half_foot_lqr_thresholds(sweep: Sweep):
    s, f, _ = sweep.thresholds("lqr+")
    h = sweep.thresholds("ddp+").handles
    handles_15 = h is not None and h >= 15.0
    ok = s == 5.0 and f == 10.0 and handles_15
    at_5 = sweep.at("lqr+", 5.0)
    parts = [f"the LQR first saturates at {fmt(s)}: at 5 N s its peak ankle torque is {at_5['tau_peak'][0]:.2f} of "
             "35 N m, a grid step" if s != 5.0 and at_5 is not None else "",
             "" if handles_15 else f"the optimized controller handles {fmt(h)}, not 15: see C18"]
    note = "" if ok else "; ".join(p for p in parts if p) + NOT_TUNED
    return f"LQR saturates {fmt(s)}, falls {fmt(f)}; ddp handles {fmt(h)}", ok, note
