"""pinbal reproduce: library exchange, resume, the two-link transition, the claims schema."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from dataclasses import replace

import pytest

from pinbal.control.optimize import lqr_guess
from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import falls
from pinbal.files import write_json
from pinbal.model.body import load_body, urdf_path_of
from pinbal.settings import DEFAULT, QUICK, BalanceSettings
from pinbal.solvers.boxddp import solve
from pinbal.study.claims import evaluate, results_from_tables, write_claims
from pinbal.study.claims.sweep import handles
from pinbal.study.layout import task_dir
from pinbal.study.library import Entry, Library, exchange
from pinbal.study.reproduce import CONTROLLERS, run_task, write_tables
from pinbal.study.rows import select_rows


@pytest.fixture(scope="module")
def quick_forward(tmp_path_factory):
    """The forward task of ``pinbal reproduce --quick`` (two-link, full foot)."""
    out = tmp_path_factory.mktemp("quick")
    return out, run_task("two_link", 1.0, 1, out, QUICK)


def test_two_link_forward_transition(quick_forward):
    _, result = quick_forward
    ddp = {r["push"]: r for r in result["rows"] if r["controller"] == "ddp"}
    assert 15.0 in ddp and 17.5 in ddp
    assert not ddp[15.0]["falls"] and not ddp[17.5]["falls"]
    assert ddp[15.0]["strategy"] == "ankle"
    assert ddp[17.5]["strategy"] == "hip"
    assert all(ddp[p]["strategy"] == "ankle" for p in ddp if p <= 15.0)


def test_library_policy_is_close_to_the_optimum(quick_forward):
    _, result = quick_forward
    ddp = {r["push"]: r for r in result["rows"] if r["controller"] == "ddp"}
    for row in result["rows"]:
        if row["controller"] == "library" and not ddp[row["push"]]["falls"]:
            assert not row["falls"]
            assert row["cost"] <= 1.05 * row["open_loop_cost"]


def test_claims_schema(quick_forward, tmp_path):
    _, result = quick_forward
    claims = write_claims(tmp_path, [result])
    data = json.loads((tmp_path / "claims.json").read_text())["claims"]
    assert [c["id"] for c in data] == [f"C{i}" for i in range(1, 22)]
    for claim in data:
        assert set(claim) == {"id", "paper", "measured", "agrees", "note"}
        assert isinstance(claim["agrees"], bool)
        assert claim["paper"] and claim["measured"]
        if not claim["agrees"]:
            assert claim["note"]
    assert claims == data
    text = (tmp_path / "claims.md").read_text()
    assert all(re.search(rf"\| C{i} \|", text) for i in range(1, 22))
    # the two-link claims measured on this data are not reported as "not measured"
    by_id = {c["id"]: c for c in data}
    assert by_id["C5"]["measured"] != "not measured" and by_id["C5"]["agrees"]
    assert by_id["C1"]["measured"] == "not measured" and not by_id["C1"]["agrees"]


def test_resume_after_interruption(tmp_path):
    settings = BalanceSettings(grid_step=5.0, largest_push=10.0)
    first = run_task("one_link", 1.0, 1, tmp_path, settings)
    assert len(first["computed"]) == 2 * len(CONTROLLERS) and not first["cached"]
    folder = task_dir(tmp_path, "one_link", 1.0, 1)
    deleted = folder / "+10.000_ddp.json"
    corrupt = folder / "+05.000_lqr.json"
    deleted.unlink()
    corrupt.write_text('{"body": "one_li')  # an interrupted write
    second = run_task("one_link", 1.0, 1, tmp_path, settings)
    assert sorted(second["computed"]) == sorted([deleted.name, corrupt.name])
    assert len(second["cached"]) == 2 * len(CONTROLLERS) - 2
    assert len(second["rows"]) == len(first["rows"])
    key = lambda r: (r["push"], r["controller"])  # noqa: E731
    assert len({key(r) for r in second["rows"]}) == len(second["rows"])
    assert sorted(first["rows"], key=key) == sorted(second["rows"], key=key)
    assert json.loads(corrupt.read_text())["controller"] == "lqr"
    third = run_task("one_link", 1.0, 1, tmp_path, settings)
    assert not third["computed"]


def test_a_urdf_body_named_by_a_relative_path_has_its_rows_found_by_the_claims(tmp_path, monkeypatch):
    """The task's body is its rows' body (the URDF's absolute path), so C21 and the tables select
    its rows; the files are named by the URDF's file name."""
    shutil.copy(urdf_path_of("one_link"), tmp_path / "mybody.urdf")
    monkeypatch.chdir(tmp_path)
    settings = BalanceSettings(grid_step=5.0, largest_push=10.0, random_starts=0)
    result = run_task("mybody.urdf", 1.0, 1, tmp_path / "out", settings)
    assert result["body"] == str((tmp_path / "mybody.urdf").resolve())
    assert {r["body"] for r in result["rows"]} == {result["body"]}
    assert len(list((tmp_path / "out" / "cache").glob("mybody.urdf-*_foot1/forward/+05.000_ddp.json"))) == 1
    largest = {}
    for controller in ("ddp", "lqr"):
        rows = sorted((r for r in result["rows"] if r["controller"] == controller), key=lambda r: r["push"])
        assert len(rows) == 2
        largest[controller] = handles(rows)
        assert select_rows([result], result["body"], 1.0, controller, 1) == rows
    assert largest["ddp"] > 0
    c21 = next(c for c in evaluate([result]) if c["id"] == "C21")
    assert f"ddp handles {largest['ddp']:g}, LQR {largest['lqr']:g}" in c21["measured"]
    write_tables(tmp_path / "out", [result])
    write_json(tmp_path / "out" / "exchange.json", {"improvements": []})
    assert (tmp_path / "out" / "mybody.urdf_foot1.json").exists()
    rebuilt = results_from_tables(tmp_path / "out")
    assert [(r["body"], r["direction"]) for r in rebuilt] == [(result["body"], -1), (result["body"], 1)]
    assert next(c for c in evaluate(rebuilt[1:]) if c["id"] == "C21")["measured"] == c21["measured"]


def test_a_urdf_edited_or_replaced_has_a_cache_folder_of_its_own(tmp_path):
    """The reproduction's cache never hands an edited URDF (or another file of the same name) the
    results of the old one: the folder carries the file's digest."""
    urdf = tmp_path / "a" / "mybody.urdf"
    urdf.parent.mkdir()
    shutil.copy(urdf_path_of("one_link"), urdf)
    first = task_dir(tmp_path / "out", str(urdf), 1.0, 1)
    assert task_dir(tmp_path / "out", str(urdf), 1.0, 1) == first
    urdf.write_text(urdf.read_text().replace('effort="', 'effort="1'))  # stronger joints
    assert task_dir(tmp_path / "out", str(urdf), 1.0, 1) != first
    other = tmp_path / "b" / "mybody.urdf"
    other.parent.mkdir()
    shutil.copy(urdf_path_of("two_link"), other)
    assert task_dir(tmp_path / "out", str(other), 1.0, 1) not in (first, task_dir(tmp_path / "out", str(urdf), 1.0, 1))
    assert task_dir(tmp_path / "out", "one_link", 1.0, 1).parent.name == "one_link_foot1"


@pytest.mark.slow
def test_quick_reproduction_of_a_urdf_body_measures_its_claims(tmp_path):
    """``pinbal reproduce --quick --body mybody.urdf`` (the two-link body's URDF): C21 reads the
    largest pushes each controller handles off the body's own table; the figures are written."""
    shutil.copy(urdf_path_of("two_link"), tmp_path / "mybody.urdf")
    run = subprocess.run([sys.executable, "-m", "pinbal.cli", "reproduce", "--quick", "--body", "mybody.urdf",
                          "--out", "out", "--jobs", "2"], cwd=tmp_path, capture_output=True, text=True, timeout=1200)
    assert run.returncode == 0, run.stderr[-2000:]
    out = tmp_path / "out"
    rows = json.loads((out / "mybody.urdf_foot1.json").read_text())["rows"]
    c21 = next(c for c in json.loads((out / "claims.json").read_text())["claims"] if c["id"] == "C21")
    for direction in (-1, 1):
        largest = {controller: handles(sorted((r for r in rows if r["controller"] == controller
                                               and r["push"] * direction > 0), key=lambda r: abs(r["push"]))) or 0
                   for controller in ("ddp", "lqr")}
        assert largest["ddp"] >= 5.0
        assert (f"foot 1 {'fwd' if direction > 0 else 'bwd'}: ddp handles {largest['ddp']:g}, "
                f"LQR {largest['lqr']:g}") in c21["measured"]
    assert (out / "figures" / "mybody.urdf_displacement.png").exists()


def test_exchange_log_records_a_fall_turned_into_a_balance():
    body = load_body("two_link")
    entries = {}
    for push, iterations in ((15.0, 300), (17.5, 30)):
        problem = BalanceProblem(body, push)
        entries[push] = Entry(push, problem, solve(problem, lqr_guess(problem), max_iterations=iterations), "cold", True)
    assert falls(body, entries[17.5].solution.xs)  # a cold start falls at 17.5 N s
    cold_cost = entries[17.5].solution.cost
    library = exchange(Library(body, 1, entries, settings=replace(DEFAULT, max_sweeps=2)))
    improved = [e for e in library.log if e["push"] == 17.5]
    assert improved and improved[0]["neighbour"] == 15.0
    assert improved[0]["old_falls"] and not improved[0]["new_falls"]
    assert improved[0]["old_cost"] == pytest.approx(cold_cost)
    assert improved[0]["new_cost"] < cold_cost
    assert not falls(body, library.entries[17.5].solution.xs)
    assert library.entries[17.5].solution.cost == pytest.approx(improved[-1]["new_cost"])


def test_claims_evaluate_without_data_lists_every_claim():
    assert [c["id"] for c in evaluate([])] == [f"C{i}" for i in range(1, 22)]


@pytest.mark.slow
def test_thresholds_and_strategies_do_not_depend_on_the_horizon(quick_forward, tmp_path):
    _, four = quick_forward
    six = run_task("two_link", 1.0, 1, tmp_path, replace(QUICK, horizon=6.0))
    label = lambda result: {(r["push"], r["controller"]): (r["falls"], r["strategy"])  # noqa: E731
                            for r in result["rows"] if r["controller"] in ("ddp", "lqr")}
    assert label(four) == label(six)
    assert all(r["horizon"] == pytest.approx(6.0) for r in six["rows"])


def test_a_diverged_trajectory_ranks_as_falling():
    import numpy as np

    from pinbal.control.optimize import rank

    body = load_body("two_link")
    problem = BalanceProblem(body, 5.0)
    good = solve(problem, lqr_guess(problem), max_iterations=5)
    bad = solve(problem, lqr_guess(problem), max_iterations=5)
    bad.xs = bad.xs.copy()
    bad.xs[200:] = np.nan
    assert rank(problem, bad) == (True, True, float("inf"))
    assert rank(problem, good) < rank(problem, bad)
