"""The figures read each row's trajectory from its own task folder: the contact support's results
are cached apart from the box's (``pinbal.study.layout.task_dir``), and a contact reproduction's
figures must draw the contact's plans (a full ``reproduce --support contact`` once failed at its
figure step, looking for the box's files)."""
from __future__ import annotations

import io

import numpy as np
from matplotlib.text import Text

from pinbal.model.body import load_body
from pinbal.study.layout import task_dir
from pinbal.viz import figures
from pinbal.viz.figures import _trajectory, trajectories_figure


def write_plan(folder, push: float, angle: float) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    t = np.linspace(0.0, 1.0, 11)
    np.savez(folder / f"{push:+07.3f}_ddp.npz", t=t, q=np.full((11, 2), angle), tau=np.zeros((10, 2)))


def row(push: float, support: str | None, friction: float | None) -> dict:
    return {"body": "two_link", "foot_scale": 1.0, "controller": "ddp", "push": push, "falls": False,
            "strategy": "ankle", "joints": ["ankle", "hip"], "support": support, "friction": friction}


def test_each_row_reads_the_plan_of_its_own_support(tmp_path):
    write_plan(task_dir(tmp_path, "two_link", 1.0, 1), 5.0, 0.1)
    write_plan(task_dir(tmp_path, "two_link", 1.0, 1, "contact", 0.5), 5.0, 0.2)
    _, q_box, _ = _trajectory(tmp_path, "two_link", 1.0, row(5.0, None, None))
    _, q_contact, _ = _trajectory(tmp_path, "two_link", 1.0, row(5.0, "contact", 0.5))
    assert q_box[0, 0] == 0.1 and q_contact[0, 0] == 0.2


def test_a_contact_reproduction_draws_its_trajectories(tmp_path):
    write_plan(task_dir(tmp_path, "two_link", 1.0, 1, "contact", 0.8), 5.0, 0.2)
    path = trajectories_figure(tmp_path, [{"rows": [row(5.0, "contact", 0.8)]}], "two_link", 1.0)
    assert path is not None and path.stat().st_size > 1000


FEET = {"one_link": (1.0,), "two_link": (1.0, 0.5), "four_link": (0.5,)}


def reproduction(out, feet_of: dict[str, tuple[float, ...]] = FEET) -> list[dict]:
    """A small reproduction's results, of each body on its feet: ddp and lqr rows of pushes 5 to 20
    N s both ways (the largest backward push falls, the forward ones from 15 N s use the hip), each
    ddp row's closed loop a lean and return in its task folder."""
    results = []
    for body, feet in feet_of.items():
        joints = list(load_body(body).joint_names)
        n = len(joints)
        for foot in feet:
            for direction in (1, -1):
                rows = []
                for size in (5.0, 10.0, 15.0, 20.0):
                    push = direction * size
                    falls = direction < 0 and size == 20.0
                    lean = -0.01 * push * np.linspace(1.0, 2.0, n)
                    for controller in ("ddp", "lqr"):
                        rows.append({"body": body, "foot_scale": foot, "controller": controller, "push": push,
                                     "falls": falls, "strategy": "fall" if falls else "ankle" if size < 15 else "hip",
                                     "joints": joints, "q_min": list(np.minimum(lean, 0)),
                                     "q_max": list(np.maximum(lean, 0)), "support": None, "friction": None})
                    folder = task_dir(out, body, foot, direction)
                    folder.mkdir(parents=True, exist_ok=True)
                    t = np.linspace(0.0, 4.0, 81)
                    np.savez(folder / f"{push:+07.3f}_ddp.npz", t=t, q=np.outer(np.sin(np.pi * t / 4), lean),
                             tau=np.zeros((80, n)))
                results.append({"body": body, "foot": foot, "direction": direction, "rows": rows})
    return results


def test_no_figure_text_is_clipped(tmp_path, monkeypatch):
    """Every text drawn on every figure (titles, labels, ticks, legends) lies inside the figure as
    saved: a long title is wrapped, not cut at the figure's edge."""
    drawn, checked = [], []
    draw = Text.draw

    def recorded(text, renderer):  # the texts Agg draws, where it draws them
        draw(text, renderer)
        if text.get_visible() and text.get_text():
            drawn.append((text.get_text(), text.get_window_extent(renderer), renderer.width, renderer.height))

    save = figures._save

    def checked_save(fig, path):
        drawn.clear()
        fig.savefig(io.BytesIO(), dpi=90, format="png")
        outside = {(words, tuple(np.round(extent.bounds)), (width, height)) for words, extent, width, height in drawn
                   if extent.x0 < -1 or extent.y0 < -1 or extent.x1 > width + 1 or extent.y1 > height + 1}
        assert drawn and not outside, f"{path.name}: texts beyond the figure (its size in px last): {outside}"
        checked.append(path)
        return save(fig, path)

    monkeypatch.setattr(Text, "draw", recorded)
    monkeypatch.setattr(figures, "_save", checked_save)
    monkeypatch.setattr(figures, "write_strobe_html", lambda plan, page, dt: page)  # the pages are not figures
    paths = figures.write_figures(tmp_path, reproduction(tmp_path))
    names = {path.name for path in paths}
    assert {"two_link_foot1_trajectories.png", "one_link_displacement.png", "four_link_shoulder.png",
            "four_link_foot0.5_strobe.png"} <= names, names
    assert sorted(checked) == sorted(paths)  # every figure written was checked
    assert all(path.stat().st_size > 1000 for path in paths)
