"""Box against contact: the README's table from two ``pinbal reproduce`` output folders.

    python bench/support_table.py BOX_OUT CONTACT_OUT [CONTACT_OUT ...] [--friction 0.8]

Per body, foot and direction, from the cached closed-loop summaries of each support: the first
push whose ankle torque (box) or centre of pressure (contact) saturates (sat), the first balanced
push off the ankle strategy (trans), the largest balanced push (largest), for the optimum (ddp)
and the LQR, and for the contact the limits its balanced closed loops reach (binds: toe or heel,
the CoP at the foot's edge; friction, |Fx| = mu Fz; lifts, Fz = 0) and its peak ankle torque.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

BODIES, FEET = ("one_link", "two_link", "four_link"), ("1", "0.5")
FRICTION_BINDS = 0.999  # |Fx| / Fz at this fraction of mu counts as friction binding


def rows(folder: Path) -> dict:
    """{(|push|, controller): summary} of one task folder."""
    return {(abs(r["push"]), r["controller"]): r for r in map(json.loads, (p.read_text() for p in folder.glob("[+-]*.json")))}


def text(x) -> str:
    return "none" if x is None else f"{x:g}"


def controller_cells(task: dict, controller: str) -> dict:
    got = [task[key] for key in sorted(task) if key[1] == controller]
    balanced = [r for r in got if not r["falls"]]
    return {"sat": next((abs(r["push"]) for r in got if r["ankle_saturated"]), None),
            "trans": next((abs(r["push"]) for r in balanced if r["strategy"] != "ankle"), None),
            "largest": max((abs(r["push"]) for r in balanced), default=None), "balanced": balanced}


def binds(balanced: list[dict], friction: float) -> str:
    tags = set()
    for r in balanced:
        if r["ankle_saturated"]:
            tags.add("toe" if r["cop_peak"] > 0 else "heel")
        if r["friction_peak"] >= FRICTION_BINDS * friction:
            tags.add("friction")
        if r["fz_min"] <= 1e-6:
            tags.add("lifts")
    return "+".join(sorted(tags)) or "-"


def table(box: Path, contacts: list[Path], friction: float) -> list[str]:
    lines = [f"{'body':<9} {'foot':<4} dir  | box: ddp sat trans largest, lqr sat largest "
             f"| contact: ddp sat trans largest binds | lqr sat largest binds, peak ankle torque"]
    for body in BODIES:
        for foot in FEET:
            for direction in ("forward", "backward"):
                b = rows(box / "cache" / f"{body}_foot{foot}" / direction)
                folders = [c / "cache" / f"{body}_foot{foot}_contact_mu{friction:g}" / direction for c in contacts]
                found = next((f for f in folders if any(f.glob("*_ddp.json"))), None)
                bd, bl = controller_cells(b, "ddp"), controller_cells(b, "lqr")
                line = (f"{body:<9} {foot:<4} {direction[:3]}  | {text(bd['sat']):>4} {text(bd['trans']):>5} "
                        f"{text(bd['largest']):>5}, {text(bl['sat']):>4} {text(bl['largest']):>5} | ")
                if found is None:
                    lines.append(line + "(not run)")
                    continue
                c = rows(found)
                cd, cl = controller_cells(c, "ddp"), controller_cells(c, "lqr")
                torque = max((abs(r["tau_peak"][0]) for r in cl["balanced"]), default=0.0)
                lines.append(line + f"{text(cd['sat']):>4} {text(cd['trans']):>5} {text(cd['largest']):>5} "
                             f"{binds(cd['balanced'], friction):<14} | {text(cl['sat']):>4} {text(cl['largest']):>5} "
                             f"{binds(cl['balanced'], friction)}, {torque:.1f} N m")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("box", type=Path)
    parser.add_argument("contact", type=Path, nargs="+")
    parser.add_argument("--friction", type=float, default=0.8)
    args = parser.parse_args()
    print("\n".join(table(args.box, args.contact, args.friction)))


if __name__ == "__main__":
    main()
