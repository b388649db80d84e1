"""pinbal.study.summary and pinbal.files: one summary with one fall rule, and the files' atomic writes."""
from __future__ import annotations

import json

import numpy as np

from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import linear_controller, simulate
from pinbal.control.strategy import strategy_of
from pinbal.files import write_json
from pinbal.model.body import load_body
from pinbal.settings import BalanceSettings
from pinbal.study.layout import direction_label
from pinbal.study.summary import SUMMARY_FIELDS, summarise


def test_a_closed_loop_that_diverges_to_nan_falls():
    problem = BalanceProblem(load_body("two_link"), 5.0, BalanceSettings(horizon=0.5))
    sim = simulate(problem.dynamics, problem.x0, lambda i, x: np.full(2, np.nan), problem.horizon)
    assert not np.all(np.isfinite(sim.xs))
    assert summarise(problem, "lqr", sim).falls


def test_a_summary_row_holds_every_field_and_only_the_details_given():
    problem = BalanceProblem(load_body("one_link"), 5.0, BalanceSettings(horizon=1.0))
    sim = simulate(problem.dynamics, problem.x0, linear_controller(problem.lqr.gain), problem.horizon)
    row = summarise(problem, "lqr", sim, seed="lqr").as_dict()
    assert list(row) == [*SUMMARY_FIELDS, "seed"]
    assert row["falls"] is False and row["horizon"] == 1.0 and row["controller"] == "lqr"
    assert json.loads(json.dumps(row)) == row  # plain JSON values


def test_write_json_leaves_no_temporary_file(tmp_path):
    write_json(tmp_path / "a" / "s.json", {"x": 1})
    assert json.loads((tmp_path / "a" / "s.json").read_text()) == {"x": 1}
    assert [p.name for p in (tmp_path / "a").iterdir()] == ["s.json"]


def test_direction_labels():
    assert (direction_label(1), direction_label(-17.5)) == ("fwd", "bwd")


def test_a_closed_loop_that_falls_is_labelled_fall_whatever_its_joints_did():
    """Four-link +25 N s: the LQR falls (its knee and hip bent as it went over); a balanced push
    keeps the label of its motion."""
    body = load_body("four_link")
    for push, fell in ((25.0, True), (5.0, False)):
        problem = BalanceProblem(body, push)
        sim = simulate(problem.dynamics, problem.x0, linear_controller(problem.lqr.gain), problem.horizon)
        summary = summarise(problem, "lqr", sim)
        assert summary.falls is fell
        motion = strategy_of(body.joint_roles, sim.q, push)
        assert summary.strategy == ("fall" if fell else motion)
        assert motion != "fall"
