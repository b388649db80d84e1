"""The pinbal command line: JSON fields, saved trajectories, and bad input as one line, status 2."""
import json
import subprocess
import sys

import numpy as np
import pytest

from pinbal.testing.chain_urdf import chain_urdf

FIELDS = {"body", "push", "foot_scale", "controller", "cost", "falls", "ankle_saturated", "strategy",
          "joints", "q_min", "q_max", "tau_peak", "tau0", "iterations", "seconds"}


def pinbal(*args):
    return subprocess.run([sys.executable, "-m", "pinbal.cli", *args], capture_output=True, text=True, timeout=300)


def test_solve_writes_json_and_trajectory(tmp_path):
    result = pinbal("solve", "--body", "two_link", "--push", "10", "--json", str(tmp_path / "s.json"),
                    "--out", str(tmp_path / "out"), "--quiet")
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "s.json").read_text())
    assert FIELDS <= summary.keys()
    assert summary["controller"] == "ddp" and summary["joints"] == ["ankle", "hip"]
    assert summary["falls"] is False and summary["ankle_saturated"] is True
    data = np.load(tmp_path / "out" / "trajectory.npz")
    n_steps = data["tau"].shape[0]
    assert data["q"].shape == (n_steps + 1, 2) and data["K"].shape == (n_steps, 2, 4)
    assert data["t"][-1] == pytest.approx(4.0)
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["cost"] == summary["cost"]


def test_lqr_half_foot_halves_the_ankle_limit(tmp_path):
    result = pinbal("lqr", "--body", "one_link", "--push", "10", "--foot-scale", "0.5",
                    "--json", str(tmp_path / "s.json"))
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["controller"] == "lqr" and summary["iterations"] == 0
    assert summary["tau_peak"][0] == pytest.approx(35.0)


def test_a_user_urdf_runs(tmp_path):
    urdf = tmp_path / "chain.urdf"
    urdf.write_text(chain_urdf([0.8, 0.8, 0.6], [30, 25, 15], 1, 0.4, [(-0.5, 0.8)] * 3, [80, 400, 300]))
    result = pinbal("lqr", "--body", str(urdf), "--push", "5", "--json", str(tmp_path / "s.json"))
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "s.json").read_text())["joints"] == ["j0", "j1", "j2"]


@pytest.mark.parametrize("args, message", [
    (["--body", "nobody"], "unknown body 'nobody'"),
    (["--body", ""], "the body is empty: give a body's name"),
    (["--friction", "0.5"], "--friction applies to the foot's contact: add --support contact"),
    (["--push", "abc"], "'abc' is not a valid float"),
    (["--push", "nan"], "not a finite number"),
    (["--push", "1e6"], "not a finite number within"),
    (["--foot-scale", "0"], "foot scale 0.0 is outside"),
    (["--horizon", "0"], "horizon 0.0 s is outside (0.1, 120] s"),
])
def test_bad_input_is_one_line_and_status_2(args, message):
    result = pinbal("solve", *args)
    assert result.returncode == 2
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr


@pytest.mark.parametrize("mutate, message", [
    (lambda s: s[:-20], "malformed XML"),
    (lambda s: s.replace('name="foot"', 'name="sole"'), "no link named 'foot'"),
    (lambda s: s.replace('<link name="push"/>', '<link name="hand"/>').replace('child link="push"', 'child link="hand"'),
     "no link named 'push'"),
    (lambda s: s.replace('<axis xyz="0 -1 0"/>', '<axis xyz="1 0 0"/>', 1), "turns about [1.0, 0.0, 0.0]"),
    (lambda s: s.replace('type="revolute"', 'type="prismatic"', 1), "is prismatic"),
    (lambda s: s.replace('mass value="35"', 'mass value="0"', 1), "mass 0.0"),
    (lambda s: s.replace('lower="-1.5" upper="0.1"', 'lower="0.5" upper="0.1"'), "lower limit 0.5 above upper 0.1"),
    (lambda s: s.replace('<collision>', '<collision_removed>').replace('</collision>', '</collision_removed>'),
     "no box collision"),
])
def test_non_conforming_urdf_is_named(tmp_path, mutate, message):
    from pinbal.model.body import urdf_path_of

    urdf = tmp_path / "body.urdf"
    urdf.write_text(mutate(urdf_path_of("two_link").read_text()))
    result = pinbal("lqr", "--body", str(urdf))
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and str(urdf) in result.stderr
    assert "Traceback" not in result.stderr


def test_version_and_bare_pinbal_show_help_and_succeed():
    version = pinbal("--version")
    assert version.returncode == 0 and "pinbal, version" in version.stdout
    bare = pinbal()
    assert bare.returncode == 0 and "Usage:" in bare.stdout and "solve" in bare.stdout


def test_json_dash_prints_pure_json_on_stdout():
    result = pinbal("lqr", "--body", "two_link", "--push", "5", "--json", "-", "--quiet")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)  # the human summary went to stderr
    assert summary["controller"] == "lqr" and summary["stops_reached"] == [] and summary["stop_impulse"] == 0.0
    assert "balances" in result.stderr


@pytest.mark.parametrize("option, value, words", [
    ("--velocity-weight", "-1", "non-negative"),
    ("--velocity-weight", "inf", "finite"),
    ("--horizon", "1e6", "outside"),
    ("--horizon", "0.05", "outside"),
])
def test_option_bounds_are_one_line_and_status_2(option, value, words):
    result = pinbal("lqr", "--push", "5", option, value)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("pinbal: error:") and words in result.stderr


def test_outputs_follow_the_umask(tmp_path):
    result = subprocess.run(["sh", "-c", f"umask 022 && {sys.executable} -m pinbal.cli lqr --push 5 --quiet "
                                         f"--json {tmp_path / 's.json'} --out {tmp_path / 'out'}"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    for path in (tmp_path / "s.json", tmp_path / "out" / "trajectory.npz", tmp_path / "out" / "summary.json"):
        assert path.stat().st_mode & 0o777 == 0o644, path


def test_solve_jobs_below_one_is_one_line_and_status_2():
    result = pinbal("solve", "--push", "5", "--jobs", "0")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "--jobs must be at least 1" in result.stderr


def test_solve_on_two_processes_reports_the_serial_summary():
    """The half-foot two-link hip strategy, whose larger rungs the pool shares (pinbal.control.solve_pool)."""
    summaries = []
    for jobs in ("1", "2"):
        result = pinbal("solve", "--body", "two_link", "--foot-scale", "0.5", "--push", "17.5", "--jobs", jobs,
                        "--json", "-", "--quiet")
        assert result.returncode == 0, result.stderr
        summary = json.loads(result.stdout)
        summary.pop("seconds")
        summaries.append(summary)
    assert summaries[0] == summaries[1]


def summary_dict(**change):
    """A summary as ``pinbal solve`` prints it (``pinbal.study.summary.Summary.as_dict``), two joints."""
    summary = {"body": "two_link", "controller": "ddp", "push": 25.0, "foot_scale": 1.0, "cost": 8.2588,
               "falls": False, "ankle_saturated": True, "strategy": "hip", "stop_impulse": 0.0,
               "stops_reached": [], "joints": ["ankle", "hip"], "q_min": [-0.4, -1.2], "q_max": [0.01, 0.0],
               "tau_peak": [70.0, 300.0], "iterations": 12, "seconds": 1.5, "optimized_cost": 8.25}
    return {**summary, **change}


def test_a_fall_leads_its_summary_and_its_cost_is_not_comparable():
    from pinbal.cli import _human_summary

    fell = _human_summary(summary_dict(falls=True, strategy="fall")).splitlines()[0]
    assert fell.startswith("FALLS: two_link (ddp), push +25 N s")
    assert "cost 8.2588 not comparable: the body fell" in fell
    assert "strategy" not in fell and "balances" not in fell
    balanced = _human_summary(summary_dict()).splitlines()[0]
    assert not balanced.startswith("FALLS") and "balances, hip strategy, cost 8.2588" in balanced


def test_an_lqr_summary_names_no_ddp_iterations():
    from pinbal.cli import _human_summary

    assert _human_summary(summary_dict()).splitlines()[-1] == "  12 DDP iterations, 1.5 s"
    lqr = _human_summary(summary_dict(controller="lqr", iterations=0))
    assert "DDP iterations" not in lqr and lqr.splitlines()[-1] == "  1.5 s"


def test_pinbal_lqr_of_a_push_that_falls_says_falls_and_labels_it_fall(tmp_path):
    """Two-link +25 N s: the LQR falls (it falls from 20, README); its summary leads with FALLS,
    and the JSON's strategy is ``fall``."""
    from click.testing import CliRunner

    import pinbal.cli

    result = CliRunner().invoke(pinbal.cli.cli, ["lqr", "--body", "two_link", "--push", "25", "--quiet",
                                                 "--json", str(tmp_path / "s.json")])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["falls"] is True and summary["strategy"] == "fall"
    assert result.stdout.startswith("FALLS: two_link (lqr)") and "not comparable" in result.stdout.splitlines()[0]
    assert "DDP iterations" not in result.stdout


def sweep_row(controller, push, falls=False, saturated=False, strategy="ankle"):
    return {"controller": controller, "push": push, "falls": falls, "ankle_saturated": saturated,
            "strategy": "fall" if falls else strategy, "stops_reached": []}


def test_reproduce_lines_say_none_for_a_threshold_off_the_grid(monkeypatch, tmp_path):
    from click.testing import CliRunner

    import pinbal.cli
    import pinbal.study.reproduce

    rows = [sweep_row("ddp", p, saturated=p >= 10) for p in (5.0, 10.0, 15.0)]
    rows += [sweep_row("lqr", p, falls=p >= 15, saturated=p >= 10) for p in (5.0, 10.0, 15.0)]
    result = {"body": "two_link", "foot": 1.0, "direction": 1, "rows": rows, "log": {"improvements": []}}
    monkeypatch.setattr(pinbal.study.reproduce, "reproduce",
                        lambda *args, **kwargs: {"results": [result], "claims": [], "timing": {"seconds": 1.0}})
    run = CliRunner().invoke(pinbal.cli.cli, ["reproduce", "--out", str(tmp_path), "--no-figures"])
    assert run.exit_code == 0, run.output
    assert "two_link foot 1 fwd ddp: saturates: 10, falls: none; 5:a 10:a 15:a" in run.stdout
    assert "two_link foot 1 fwd lqr: saturates: 10, falls: 15; 5:a 10:a 15:F" in run.stdout
    assert "None" not in run.stdout


@pytest.mark.parametrize("count, words", [(1, "1 trajectory, 1 round, 1 improvement"),
                                          (2, "2 trajectories, 2 rounds, 2 improvements")])
def test_pinbal_library_counts_in_the_singular_and_the_plural(monkeypatch, tmp_path, count, words):
    from click.testing import CliRunner

    import pinbal.cli
    import pinbal.study.library_command

    summary = {"body": "one_link", "foot": 1.0, "direction": 1, "folder": str(tmp_path), "cached": True,
               "trajectories": count, "sweeps": count, "improvements": count, "solves": {"ladder": 3},
               "seconds": 0.1, "peak_memory_mb": 100.0}
    monkeypatch.setattr(pinbal.study.library_command, "write_libraries", lambda *args, **kwargs: [summary])
    run = CliRunner().invoke(pinbal.cli.cli, ["library", "one_link", "--out", str(tmp_path), "--jobs", "1"])
    assert run.exit_code == 0, run.output
    assert f"one_link foot 1 fwd: cached, {words}; solves: ladder 3;" in run.stdout
