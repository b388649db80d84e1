"""The library's nearest-knot policies (``library``, ``library_loo``) as controllers of one push's
closed loop, behind the sensing and under a push that lasts, and as the controllers of a
threshold: judged by the policy's own torques replayed from the loop's states, by the one-joint
body's exact bound, and by the one-line errors of a library that is missing or not the body's."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from pinbal.cli import cli
from pinbal.control.sensing import Sensing
from pinbal.model.body import load_body
from pinbal.model.one_joint_bound import one_joint_bound
from pinbal.push_shape import PushShape
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.study.layout import task_dir
from pinbal.study.library import LibraryPolicy, ladder_library
from pinbal.study.library_file import find_library, save_library
from pinbal.study.one_push import run_push
from pinbal.study.threshold import find_threshold

GRID = [5.0, 10.0, 15.0]


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    """A folder as ``pinbal library one_link --out`` leaves it: the forward library of the pushes GRID."""
    out = tmp_path_factory.mktemp("libraries")
    body = load_body("one_link")
    save_library(task_dir(out, "one_link", 1.0, 1), ladder_library(body, GRID))
    return out


def replayed(run, policy: LibraryPolicy, d: int) -> np.ndarray:
    """The torques the policy gives the states of the loop ``run``, d steps late, clipped as sent."""
    problem = run.problem
    return np.array([np.clip(policy(0, x), problem.u_lower, problem.u_upper) for x in run.simulation.xs[:-1 - d]])


@pytest.mark.parametrize("shape", [PushShape(), PushShape(duration=0.3)], ids=["impulse", "rect 0.3 s"])
def test_a_delayed_library_loop_applies_the_policy_of_the_state_d_steps_before(out, shape):
    body, d = load_body("one_link"), 5
    run = run_push(body, 12.0, "library", BalanceSettings(push_shape=shape), sensing=Sensing(delay=d * 0.01),
                   library=out)
    policy = LibraryPolicy(body, [e.solution for e in find_library(out, body, 1).entries.values()])
    assert np.all(run.simulation.tau[:d] == 0.0)  # nothing acts on the push before it is sensed
    assert np.array_equal(run.simulation.tau[d:], replayed(run, policy, d))
    # the gains saved are those of the knots chosen, zero while nothing acts
    chosen = [policy.nearest(x) for x in run.simulation.xs[:-1 - d]]
    assert np.array_equal(run.gains[d:], policy.K[chosen]) and not run.gains[:d].any()
    assert run.summary.as_dict()["library_trajectories"] == len(GRID)


def test_the_left_out_policy_lacks_the_push_own_trajectory_only(out):
    body = load_body("one_link")
    on_grid = {c: run_push(body, 10.0, c, library=out).summary.as_dict() for c in ("library", "library_loo")}
    assert (on_grid["library"]["library_trajectories"], on_grid["library_loo"]["library_trajectories"]) == (3, 2)
    off_grid = [run_push(body, 12.0, c, library=out).simulation for c in ("library", "library_loo")]
    assert np.array_equal(off_grid[0].xs, off_grid[1].xs)  # nothing of 12 N s to leave out


def test_no_library_threshold_exceeds_the_one_joint_bound(out):
    body = load_body("one_link")
    for controller in ("library", "library_loo"):
        found = find_threshold(body, controller, 1, DEFAULT, tolerance=0.1, largest=25.0, library=out)
        assert found.balanced is not None and 5.0 <= found.balanced <= one_joint_bound(body, 1)


def test_threshold_takes_the_library_and_says_it_in_its_json(out):
    result = CliRunner().invoke(cli, ["threshold", "--body", "one_link", "--controller", "library", "--library",
                                      str(out), "--delay", "30", "--tolerance", "0.2", "--json", "-", "--quiet"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["controller"] == "library" and data["delay"] == 0.03 and data["library"] == str(out.resolve())
    assert data["balanced"] <= data["one_joint_bound"]
    assert all(p["library_trajectories"] == 3 and p["delay"] == 0.03 for p in data["probes"])


def misplaced(out, tmp_path):
    """A two-link library where the one-link body's is looked for."""
    wrong = tmp_path / "wrong"
    target = task_dir(wrong, "one_link", 1.0, 1)
    save_library(task_dir(wrong, "two_link", 1.0, 1), ladder_library(load_body("two_link"), [5.0]))
    shutil.copytree(task_dir(wrong, "two_link", 1.0, 1), target)
    return wrong


@pytest.mark.parametrize("case", ["no --library", "a folder without it", "ddp with --library", "another body's",
                                  "a corrupt file"])
def test_a_library_that_is_not_there_or_not_the_body_is_one_line_and_nothing_written(out, tmp_path, case):
    args = ["--controller", "library", "--library", str(out)]
    if case == "no --library":
        args = ["--controller", "library"]
    elif case == "a folder without it":
        args[3] = str(tmp_path / "empty")
    elif case == "ddp with --library":
        args[1] = "ddp"
    elif case == "another body's":
        args[3] = str(misplaced(out, tmp_path))
    else:
        broken = tmp_path / "broken"
        shutil.copytree(out, broken)
        (task_dir(broken, "one_link", 1.0, 1) / "library.npz").write_bytes(b"not a library")
        args[3] = str(broken)
    written = tmp_path / "found.json"
    result = CliRunner().invoke(cli, ["threshold", "--body", "one_link", *args, "--json", str(written)])
    assert result.exit_code == 2 and not written.exists()
    [line] = result.stderr.strip().splitlines()
    assert line.startswith("pinbal: error:") and "--library" in line, line
    if case == "a folder without it":
        assert "pinbal library one_link" in line
    if case == "another body's":
        assert "its states have 4 numbers, one_link's 2" in line


def test_a_sweep_of_library_controllers_needs_the_library(tmp_path):
    result = CliRunner().invoke(cli, ["sweep", "--body", "one_link", "--param", "delay", "--values", "0,50",
                                      "--controllers", "library,lqr", "--out", str(tmp_path / "s")])
    assert result.exit_code == 2 and not (tmp_path / "s").exists()
    assert "--library" in result.stderr
