"""The paper's figures from a ``pinbal reproduce`` output folder (matplotlib, PNG).

Per body (and foot): joint angles and torques against time for every forward push of the ddp
controller (small pushes, below the first non-ankle strategy, solid; larger ones dashed; colour
by push size), the maximum joint displacement against push for both directions and both feet
(the paper's Figs. 5, 11, 15, 16), the shoulder angle against time for every balanced push of
a body with a shoulder (Fig. 14: the largest backward push red dashed), and stick-figure strobes of the largest balanced push in
each direction with the foot drawn (Figs. 1, 6, 12, 13, 17).
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from pinbal.files import atomic_write  # noqa: E402
from pinbal.model.body import load_body  # noqa: E402
from pinbal.study.layout import body_label, task_dir  # noqa: E402
from pinbal.study.layout import push_name as _push_name  # noqa: E402
from pinbal.study.rows import select_rows  # noqa: E402
from pinbal.viz.strobe import write_strobe_html  # noqa: E402

STROBE_SECONDS = 0.25


def _suptitle(fig, text: str) -> None:
    """The figure's title, wrapped onto as many lines as keep each inside 95 % of the figure's
    width (a long title is not cut at the figure's edges); the constrained layout makes room."""
    title = fig.suptitle(text)
    renderer = fig.canvas.get_renderer()
    chars = len(text)
    while title.get_window_extent(renderer).width > 0.95 * fig.bbox.width and chars > 20:
        chars = int(0.9 * chars)
        title.set_text("\n".join(textwrap.wrap(text, chars)))


def _save(fig, path: Path) -> Path:
    """The figure as a PNG, written atomically (an interrupted run leaves no truncated image)."""
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=90))
    plt.close(fig)
    return path


def _plan_path(out: Path, body: str, foot: float, row: dict, controller: str = "ddp") -> Path:
    """The row's trajectory file in its task's cache folder (the contact's apart: its row says
    ``support`` and ``friction``)."""
    push, support, friction = row["push"], row.get("support") or "box", row.get("friction")
    folder = task_dir(out, body, foot, 1 if push > 0 else -1, support, 0.8 if friction is None else friction)
    return folder / f"{_push_name(push)}_{controller}.npz"


def _trajectory(out: Path, body: str, foot: float, row: dict, controller: str = "ddp"):
    """t, q, tau of the row's push (``_plan_path``)."""
    with np.load(_plan_path(out, body, foot, row, controller)) as data:
        return data["t"], data["q"], data["tau"]


def trajectories_figure(out: Path, results, body: str, foot: float) -> Path | None:
    """Joint angles (top) and torques (bottom) against time, one column a joint, every balanced
    forward push of the optimized controller; None when none balances."""
    rows = [r for r in select_rows(results, body, foot, "ddp", 1) if not r["falls"]]  # the paper plots balances
    if not rows:
        return None
    joints = rows[0]["joints"]
    switch = next((abs(r["push"]) for r in rows if r["strategy"] != "ankle" and not r["falls"]), np.inf)
    fig, axes = plt.subplots(2, len(joints), figsize=(4 * len(joints), 6.5), squeeze=False, sharex=True,
                             layout="constrained")
    cmap = plt.get_cmap("viridis")
    largest = max(abs(r["push"]) for r in rows)
    for row in rows:
        t, q, tau = _trajectory(out, body, foot, row)
        style = "-" if abs(row["push"]) < switch else "--"
        colour = cmap(abs(row["push"]) / largest)
        label = f"{row['push']:g} N s" + (" (falls)" if row["falls"] else "")
        for j in range(len(joints)):
            axes[0, j].plot(t, q[:, j], style, color=colour, label=label)
            axes[1, j].plot(t[:-1], tau[:, j], style, color=colour, label=label)
    for j, joint in enumerate(joints):
        axes[0, j].set_title(joint)
        axes[0, j].set_ylabel(f"{joint} angle (rad)")
        axes[1, j].set_ylabel(f"{joint} torque (N m)")
        axes[1, j].set_xlabel("time (s)")
    axes[0, -1].legend(fontsize=7, loc="best")
    _suptitle(fig, f"{body}, foot x{foot:g}, balanced forward pushes "
                   "(optimized; solid: below the first non-ankle strategy, dashed: from it)")
    return _save(fig, Path(out) / "figures" / f"{body_label(body)}_foot{foot:g}_trajectories.png")


def displacement_figure(out: Path, results, body: str) -> Path | None:
    """The signed peak displacement of each joint against push, both feet, optimized and LQR
    (the paper's Figs. 5, 11, 15, 16), falls marked; None for a body without rows."""
    feet = sorted({res["foot"] for res in results if res["body"] == body}, reverse=True)
    if not feet:
        return None
    rows0 = select_rows(results, body, feet[0], "ddp")
    joints = rows0[0]["joints"]
    fig, axes = plt.subplots(1, len(joints), figsize=(4 * len(joints), 3.8), squeeze=False, layout="constrained")
    for foot, marker in zip(feet, ("o", "s")):
        for controller, style in (("ddp", "-"), ("lqr", ":")):
            rows = select_rows(results, body, foot, controller)
            pushes = np.array([r["push"] for r in rows])
            for j in range(len(joints)):
                peak = np.array([r["q_max"][j] if abs(r["q_max"][j]) >= abs(r["q_min"][j]) else r["q_min"][j]
                                 for r in rows])
                fell = np.array([r["falls"] for r in rows])
                ax = axes[0, j]
                ax.plot(pushes, peak, style + marker, ms=4, label=f"{controller}, foot x{foot:g}")
                if fell.any():
                    ax.plot(pushes[fell], peak[fell], "x", color="red", ms=7)
    for j, joint in enumerate(joints):
        axes[0, j].set_title(joint)
        axes[0, j].set_xlabel("push (N s), + forward")
        axes[0, j].set_ylabel(f"max {joint} displacement (rad)")
        axes[0, j].axhline(0, color="grey", lw=0.5)
    axes[0, 0].legend(fontsize=7)
    _suptitle(fig, f"{body}: signed maximum joint displacement vs push (red x: falls)")
    return _save(fig, Path(out) / "figures" / f"{body_label(body)}_displacement.png")


def shoulder_figure(out: Path, results, body: str) -> Path | None:
    """Fig. 14: shoulder angle against time, balanced pushes of both directions, one panel per foot."""
    feet = sorted({res["foot"] for res in results if res["body"] == body}, reverse=True)
    rows_of = {foot: [r for r in select_rows(results, body, foot, "ddp") if not r["falls"]] for foot in feet}
    first = next((rows[0] for rows in rows_of.values() if rows), None)
    if first is None or "shoulder" not in first["joints"]:
        return None
    j = first["joints"].index("shoulder")
    fig, axes = plt.subplots(1, len(feet), figsize=(6 * len(feet), 4.2), squeeze=False, sharey=True,
                             layout="constrained")
    for ax, foot in zip(axes[0], feet):
        rows = rows_of[foot]
        largest = max((abs(r["push"]) for r in rows), default=1.0)
        backward = [r["push"] for r in rows if r["push"] < 0]
        for row in rows:
            t, q, _ = _trajectory(out, body, foot, row)
            forward = row["push"] > 0
            colour = plt.get_cmap("Blues" if forward else "Greens")(0.3 + 0.7 * abs(row["push"]) / largest)
            if backward and row["push"] == min(backward):
                colour = "red"
            ax.plot(t, q[:, j], "-" if forward else "--", color=colour, label=f"{row['push']:+g} N s")
        ax.set_title(f"foot x{foot:g}")
        ax.set_xlabel("time (s)")
        ax.legend(fontsize=6, ncol=2)
    axes[0, 0].set_ylabel("shoulder angle (rad), + arm forward")
    _suptitle(fig, f"{body}: shoulder, balanced pushes (solid forward, dashed backward, red: largest backward)")
    path = Path(out) / "figures" / f"{body_label(body)}_shoulder.png"
    return _save(fig, path)


def _segments(body, q):
    """(start, end) points in the x-z plane of every link, thin rods with the COM at the middle."""
    model = body.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    segments = []
    for j in range(1, model.njoints):
        start = data.oMi[j].translation
        end = data.oMi[j].act(2 * model.inertias[j].lever)
        segments.append(((start[0], start[2]), (end[0], end[2])))
    return segments


def strobe_figure(out: Path, results, body_name: str, foot: float) -> Path | None:
    """Stick-figure strobes of the largest balanced push in each direction, the foot drawn
    (Figs. 1, 6, 12, 13, 17), and each as an HTML strobe page beside it; None when no push balances."""
    panels = []
    for direction in (1, -1):
        rows = [r for r in select_rows(results, body_name, foot, "ddp", direction) if not r["falls"]]
        if rows:
            panels.append(max(rows, key=lambda r: abs(r["push"])))
    if not panels:
        return None
    body = load_body(body_name, foot)
    fig, axes = plt.subplots(1, len(panels), figsize=(max(5 * len(panels), 7.5), 5), squeeze=False,
                             layout="constrained")
    for ax, row in zip(axes[0], panels):
        t, q, _ = _trajectory(out, body_name, foot, row)
        names = [next((f.name for f in body.model.frames if f.parentJoint == j and f.type == pin.FrameType.BODY),
                      body.joint_names[j - 1]) for j in range(1, body.model.njoints)]
        every = max(1, int(round(STROBE_SECONDS / (t[1] - t[0]))))
        frames = list(range(0, len(t), every))
        for n, i in enumerate(frames):
            alpha = 0.15 + 0.85 * n / max(1, len(frames) - 1)
            for k, (a, b) in enumerate(_segments(body, q[i])):
                ax.plot([a[0], b[0]], [a[1], b[1]], "-", color=f"C{k}", alpha=alpha, lw=2,
                        label=names[k] if n == len(frames) - 1 else None)
        half = body.foot_length / 2
        ax.plot([-half, half], [0, 0], "k-", lw=5, label=f"foot ({body.foot_length:.2f} m)")
        data = body.model.createData()
        pin.framesForwardKinematics(body.model, data, np.zeros(body.nq))
        site = data.oMf[body.push_frame].translation
        ax.annotate(f"push {row['push']:+g} N s", xy=(site[0], site[2]),
                    xytext=(site[0] - 0.8 * np.sign(row["push"]), site[2] + 0.15),
                    arrowprops={"arrowstyle": "->", "color": "red"}, color="red", ha="center")
        ax.set_xlim(-1.3, 1.3)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m), forward")
        ax.set_ylabel("z (m)")
        ax.set_title(f"{row['push']:+g} N s, {row['strategy']} strategy, every {STROBE_SECONDS} s")
        ax.legend(fontsize=7, loc="lower left")
    _suptitle(fig, f"{body_name}, foot x{foot:g}: largest balanced pushes (later frames darker)")
    path = _save(fig, Path(out) / "figures" / f"{body_label(body_name)}_foot{foot:g}_strobe.png")
    for row in panels:  # the same strobes as pages to turn around in a browser, next to the PNG
        page = path.with_name(f"{body_label(body_name)}_foot{foot:g}_{_push_name(row['push'])}_strobe.html")
        write_strobe_html(_plan_path(out, body_name, foot, row), page, STROBE_SECONDS)
    return path


def write_figures(out: Path, results) -> list[Path]:
    """Every figure of the module docstring into out/figures; the paths written."""
    paths = []
    for body in sorted({r["body"] for r in results}):
        paths.append(displacement_figure(out, results, body))
        paths.append(shoulder_figure(out, results, body))
        for foot in sorted({r["foot"] for r in results if r["body"] == body}, reverse=True):
            paths.append(trajectories_figure(out, results, body, foot))
            paths.append(strobe_figure(out, results, body, foot))
    return [p for p in paths if p is not None]
