"""The figures read each row's trajectory from its own task folder: the contact support's results
are cached apart from the box's (``pinbal.results.task_dir``), and a contact reproduction's
figures must draw the contact's plans (a full ``reproduce --support contact`` once failed at its
figure step, looking for the box's files)."""
from __future__ import annotations

import numpy as np

from pinbal.results import task_dir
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
