"""docs/outputs.md lists every key pinbal writes, and none it does not write.

The names in the first column of its tables are compared, both ways, with the keys of the files
that cheap runs write: ``pinbal solve`` and ``pinbal lqr`` (the one- and two-link bodies, a 1 s
horizon; with the box support and with ``--support contact``), and a reproduction of the one-link
body on a two-push grid whose forward library holds an exchange improvement. The runs are chosen
so that every conditional key appears somewhere: a joint stop that catches the LQR
(``falls_without_stops``), a contact the LQR cannot keep (``contact_failure``)."""
from __future__ import annotations

import csv
import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from pinbal.cli import cli

DOC = Path(__file__).resolve().parent.parent / "docs" / "outputs.md"
RUNS = {  # name: the command line; each run writes --json NAME.json and --out NAME/
    "solve": ["solve", "--body", "one_link", "--push", "2.5"],
    "lqr_stopped": ["lqr", "--body", "two_link", "--push", "20"],  # the hip stop catches it
    "contact": ["solve", "--body", "one_link", "--push", "2.5", "--support", "contact"],
    "contact_fails": ["lqr", "--body", "one_link", "--push", "20", "--support", "contact", "--friction", "0.05"],
    "sensed": ["solve", "--body", "one_link", "--push", "2.5", "--delay", "50", "--predict", "--noise", "0.001,0.01",
               "--model-error", "mass=1.1"],  # the loop's keys
    "pushed": ["lqr", "--body", "one_link", "--push", "2.5", "--duration", "0.1", "--site", "body@0.8",
               "--angle", "10"],  # the push's shape
}


# ---------------------------------------------------------------- the document
def sections() -> dict[str, list[str]]:
    """The lines of each section of docs/outputs.md (## and ###), by heading."""
    found, heading = {}, ""
    for line in DOC.read_text().splitlines():
        if line.startswith("## ") or line.startswith("### "):
            heading = line.lstrip("#").strip()
            found[heading] = []
        elif heading:
            found[heading].append(line)
    return found


def section(title: str) -> list[str]:
    [lines] = [lines for heading, lines in sections().items() if heading.startswith(title)]
    return lines


def table(title: str, before: str) -> set[str]:
    """The names (in backquotes) of the first column of the table of section ``title`` whose
    preceding paragraph contains ``before``."""
    tables, paragraph, last, rows = [], [], "", None
    for line in section(title):
        if line.startswith("|"):
            if rows is None:
                rows = []
                tables.append((" ".join(paragraph) or last, rows))
                paragraph = []
            rows.append(line)
            continue
        rows = None
        if line.strip():
            paragraph.append(line)
        elif paragraph:
            last, paragraph = " ".join(paragraph), []
    [rows] = [rows for text, rows in tables if before in text]
    names = set()
    for row in rows[2:]:  # the header and the rule first
        first = re.split(r"(?<!\\)\|", row)[1]
        names |= set(re.findall(r"`([^`]+)`", first))
    return names


def paragraph_names(title: str, start: str) -> list[str]:
    """The names in backquotes of the paragraph of section ``title`` that begins with ``start``."""
    lines = section(title)
    first = next(i for i, line in enumerate(lines) if line.startswith(start))
    end = next((i for i in range(first, len(lines)) if not lines[i].strip()), len(lines))
    return re.findall(r"`([^`]+)`", " ".join(lines[first:end]))


def key_paths(value, prefix: str = "") -> set[str]:
    """The keys of a JSON value as the tables write them: ``tasks``, ``tasks[].body``, ``solves.ladder``."""
    paths = set()
    if isinstance(value, dict):
        for key, item in value.items():
            path = f"{prefix}.{key}" if prefix else key
            paths |= {path} | key_paths(item, path)
    elif isinstance(value, list):
        for item in value:
            paths |= key_paths(item, f"{prefix}[]")
    return paths


# ---------------------------------------------------------------- what the commands write
@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The files of the runs (module docstring), read back."""
    import pinbal.study.reproduce as reproduction
    from pinbal.control.optimize import lqr_guess
    from pinbal.control.problem import BalanceProblem
    from pinbal.model.body import load_body
    from pinbal.settings import QUICK
    from pinbal.solvers.boxddp import Guess, solve
    from pinbal.study import library_file
    from pinbal.study.layout import task_dir
    from pinbal.study.library import Entry, Library, exchange

    out = tmp_path_factory.mktemp("outputs")
    files = {}
    for name, args in RUNS.items():
        result = CliRunner().invoke(cli, [*args, "--horizon", "1", "--quiet", "--json", str(out / f"{name}.json"),
                                          "--out", str(out / name)])
        assert result.exit_code == 0, result.output
        files[name] = json.loads((out / f"{name}.json").read_text())
        assert json.loads((out / name / "summary.json").read_text()) == files[name]
    assert files["lqr_stopped"]["stops_reached"] and files["contact_fails"]["contact_failure"]

    # the reproduction: one-link, grid 5 and 10 N s, a 1 s horizon; its forward library is made
    # here, the 10 N s trajectory unsolved (the body falls) so that the exchange improves it
    tiny = replace(QUICK, grid_step=5.0, largest_push=10.0, extra_pushes=(), horizon=1.0)
    body = load_body("one_link")
    first, second = (BalanceProblem(body, push, tiny) for push in (5.0, 10.0))
    unsolved = solve(second, Guess(us=np.zeros((second.horizon, body.nq))), max_iterations=0)
    library = exchange(Library(body, 1, {5.0: Entry(5.0, first, solve(first, lqr_guess(first)), "lqr plan", True),
                                         10.0: Entry(10.0, second, unsolved, "unsolved", True)}, settings=tiny))
    assert library.log, "the exchange improved nothing: exchange_log.json's improvements go untested"
    library_file.save_library(task_dir(out / "rep", "one_link", 1.0, 1), library)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(reproduction, "QUICK", tiny)
        reproduction.reproduce(out / "rep", quick=True, jobs=1, progress_bar=False, figures=False,
                               bodies=("one_link",))
    # rows with the conditional keys, by the function that makes reproduce's rows
    extra_rows = [reproduction.closed_loop(BalanceProblem(load_body("two_link"), 20.0, tiny), "lqr", None)[0],
                  reproduction.closed_loop(BalanceProblem(body, 20.0, replace(tiny, support="contact", friction=0.05)),
                                           "lqr", None)[0]]
    assert extra_rows[0].get("falls_without_stops") is not None and extra_rows[1].get("contact_failure")
    return out, files, extra_rows


def npz_keys(path: Path) -> set[str]:
    with np.load(path) as data:
        return set(data.files)


# ---------------------------------------------------------------- solve and lqr
def test_the_summary_lists_every_key_of_solve_and_lqr(written):
    _, files, _ = written
    documented = table("The summary", "One JSON object") | table("The summary", "Only in the summary of")
    keys = set().union(*(set(summary) for summary in files.values()))
    assert keys - documented == set(), "written, not in docs/outputs.md"
    assert documented - keys == set(), "in docs/outputs.md, never written"


def test_the_trajectory_file_lists_every_key(written):
    out, _, _ = written
    documented = table("`trajectory.npz`", "Read it with")
    optional = {"loop": "sensed", "push_shape": "pushed"}  # only with the loop's options, the push's shape
    for name in RUNS:
        expected = documented - {key for key, run in optional.items() if run != name}
        assert npz_keys(out / name / "trajectory.npz") == expected, name
    for path in (out / "rep" / "cache").rglob("*_*.npz"):  # <push>_<controller>.npz: without K
        assert npz_keys(path) == documented - {"K", *optional}, path
    with np.load(out / "solve" / "trajectory.npz") as data:
        units = set(json.loads(str(data["units"])))
    assert units == set(paragraph_names("`trajectory.npz`", "The `units` object")) - {"units"}
    assert units <= documented


# ---------------------------------------------------------------- reproduce
def test_reproduce_rows_list_every_key(written):
    out, _, extra_rows = written
    tables = json.loads((out / "rep" / "one_link_foot1.json").read_text())
    assert set(tables) == table("Reproduce's tables", "The JSON is one object")
    cached = [json.loads(path.read_text()) for path in (out / "rep" / "cache").rglob("*_*.json")
              if path.name != "exchange_log.json"]
    assert len(cached) == len(tables["rows"]) == 16  # 2 pushes, 2 directions, 4 controllers
    keys = set().union(*(set(row) for row in tables["rows"] + cached + extra_rows))
    documented = table("The summary", "One JSON object") | table("Reproduce's tables", "A row has the keys")
    assert keys - documented == set(), "written, not in docs/outputs.md"
    assert documented - keys == set(), "in docs/outputs.md, never written"


def test_reproduce_csv_has_the_documented_columns_in_order(written):
    out, _, _ = written
    with open(out / "rep" / "one_link_foot1.csv", newline="") as stream:
        header = next(csv.reader(stream))
    names = paragraph_names("Reproduce's tables", "The CSV has")
    per_joint = [name for name in names if "<joint>" in name]
    columns = [name for name in names if "<joint>" not in name]
    assert header == columns + [name.replace("<joint>", joint) for name in per_joint for joint in ["ankle"]]


def test_reproduce_report_files_list_every_key(written):
    out, _, _ = written
    report = "Reproduce's report"
    claims = json.loads((out / "rep" / "claims.json").read_text())
    assert key_paths(claims) == table(report, "`OUT/claims.json` holds")
    assert key_paths(json.loads((out / "rep" / "timing.json").read_text())) == table(report, "`OUT/timing.json`")
    exchanged = json.loads((out / "rep" / "exchange.json").read_text())
    assert exchanged["improvements"], "no improvement in exchange.json: its keys go untested"
    improvement = {path for path in table("The cache", "`exchange_log.json`:") if path.startswith("improvements[].")}
    assert key_paths(exchanged) == table(report, "`OUT/exchange.json`") | improvement


def test_the_cache_files_list_every_key(written):
    out, _, _ = written
    folder = out / "rep" / "cache" / "one_link_foot1" / "forward"
    assert npz_keys(folder / "library.npz") == table("The cache", "`library.npz` holds")
    exchanged = json.loads((folder / "exchange_log.json").read_text())  # made by the test, improved
    built = json.loads((folder.parent / "backward" / "exchange_log.json").read_text())  # built by reproduce
    assert exchanged["improvements"] and set(built["solves"]) > set(exchanged["solves"])
    assert key_paths(exchanged) | key_paths(built) == table("The cache", "`exchange_log.json`:")


# ---------------------------------------------------------------- the Python API
def test_a_simulation_calls_its_torques_tau_as_the_trajectory_file_does(tmp_path):
    from pinbal.model.body import load_body
    from pinbal.settings import BalanceSettings
    from pinbal.study.one_push import run_push, save_run
    from pinbal.study.trajectory_file import read_trajectory

    run = run_push(load_body("two_link"), 10.0, "lqr", BalanceSettings(horizon=1.0))
    save_run(run, tmp_path)
    sim = run.simulation
    assert not hasattr(sim, "us")
    np.testing.assert_array_equal(sim.tau, read_trajectory(tmp_path / "trajectory.npz").tau)
    with np.load(tmp_path / "trajectory.npz") as data:
        np.testing.assert_array_equal(sim.tau, data["tau"])
    assert run.summary.tau0 == sim.tau[0].tolist()
