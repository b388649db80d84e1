"""pinbal sweep: each row the threshold of its value, controller and direction, the one-joint
bound beside it, the same rows on a pool as in series, reused from the cache, and bad input
refused before anything is written."""
from __future__ import annotations

import csv
import json
import re
import subprocess
import sys

import pytest

from pinbal.control.sensing import Sensing
from pinbal.model.body import load_body
from pinbal.model.model_error import scaled_body
from pinbal.model.one_joint_bound import one_joint_bound
from pinbal.push_shape import PushShape
from pinbal.settings import BalanceSettings
from pinbal.study.threshold import find_threshold


def pinbal(*arguments):
    return subprocess.run([sys.executable, "-m", "pinbal.cli", *arguments], capture_output=True, text=True,
                          timeout=900)


def rows_of(folder):
    return [{k: v for k, v in row.items() if k != "seconds"} for row in json.loads((folder / "sweep.json").read_text())["rows"]]


def test_a_duration_sweep_is_find_threshold_at_each_value_beside_the_bound(tmp_path):
    result = pinbal("sweep", "--body", "one_link", "--param", "duration", "--values", "0,0.2", "--controllers", "lqr",
                    "--direction", "forward", "--out", str(tmp_path / "s"), "--jobs", "1")
    assert result.returncode == 0, result.stderr
    body = load_body("one_link")
    rows = rows_of(tmp_path / "s")
    assert [(r["value"], r["controller"], r["direction"]) for r in rows] == [(0.0, "lqr", 1), (0.2, "lqr", 1)]
    for row in rows:
        shape = PushShape(duration=row["value"])
        found = find_threshold(body, "lqr", 1, BalanceSettings(push_shape=shape), largest=80.0)
        assert (row["balanced"], row["falls"]) == (found.balanced, found.falls)
        assert row["bound"] == one_joint_bound(body, 1, shape=shape)
    with open(tmp_path / "s" / "sweep.csv") as file:
        table = list(csv.DictReader(file))
    assert [float(r["balanced"]) for r in table] == [r["balanced"] for r in rows]
    assert (tmp_path / "s" / "sweep.png").stat().st_size > 10_000
    assert f"duration 0.2 lqr forward: balances up to {rows[1]['balanced']:+.3f} N s (bound {rows[1]['bound']:.3f})" \
        in result.stdout


def test_a_pool_gives_the_rows_of_a_series_and_a_rerun_takes_them_from_the_cache(tmp_path):
    arguments = ("sweep", "--body", "one_link", "--param", "noise", "--values", "0,0.003", "--controllers", "lqr",
                 "--direction", "both", "--trials", "4", "--tolerance", "0.5")
    assert pinbal(*arguments, "--out", str(tmp_path / "serial"), "--jobs", "1").returncode == 0
    assert pinbal(*arguments, "--out", str(tmp_path / "pool"), "--jobs", "2").returncode == 0
    assert rows_of(tmp_path / "serial") == rows_of(tmp_path / "pool")
    noisy = [r for r in rows_of(tmp_path / "pool") if r["value"] == 0.003]
    assert all(r["trials"] == 4 and r["balanced_share"] >= 0.95 for r in noisy)
    found = find_threshold(load_body("one_link"), "lqr", -1, tolerance=0.5, largest=80.0,
                           sensing=Sensing(noise=(0.003, 0.03)), trials=4)
    assert [r["balanced"] for r in noisy if r["direction"] == -1] == [found.balanced]
    cached = tmp_path / "pool" / "cache" / "noise=0.003_lqr_backward.json"
    row = json.loads(cached.read_text())
    cached.write_text(json.dumps({**row, "balanced": -1.0}))  # a rerun reads it, solves nothing
    assert pinbal(*arguments, "--out", str(tmp_path / "pool"), "--jobs", "2").returncode == 0
    assert [r["balanced"] for r in rows_of(tmp_path / "pool") if r["value"] == 0.003 and r["direction"] == -1] == [-1.0]


def test_a_heavier_simulated_body_is_judged_against_its_own_bound(tmp_path):
    result = pinbal("sweep", "--body", "one_link", "--param", "mass-scale", "--values", "1.2", "--controllers", "lqr",
                    "--direction", "forward", "--out", str(tmp_path / "m"), "--jobs", "1", "--tolerance", "0.2")
    assert result.returncode == 0, result.stderr
    [row] = rows_of(tmp_path / "m")
    heavy = scaled_body(load_body("one_link"), mass=1.2, length=1.0)
    assert row["bound"] == one_joint_bound(heavy, 1) < one_joint_bound(load_body("one_link"), 1)
    assert row["balanced"] <= row["bound"]


@pytest.mark.parametrize("arguments, words", [
    (("--param", "duration", "--values", "0,x"), "--values 0,x: give numbers"),
    (("--param", "duration", "--values", "0,-1"), "duration -1.0 s must be finite and non-negative"),
    (("--param", "delay", "--values", "5000"), "delay 5000 ms is not shorter than the horizon"),
    (("--param", "site-height", "--values", "0.5,3"), "within torso's extent"),
    (("--param", "angle", "--values", "95"), "angle 95.0 degrees is outside (-90, 90)"),
    (("--param", "mass-scale", "--values", "0"), "mass scale 0 must be positive"),
    (("--param", "duration", "--values", "0", "--controllers", "ddp,mpc"), "not mpc"),
    (("--param", "height", "--values", "1"), "'height' is not one of"),
])
def test_bad_input_is_one_line_status_2_and_nothing_written(tmp_path, arguments, words):
    result = pinbal("sweep", "--body", "two_link", *arguments, "--out", str(tmp_path / "s"))
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.splitlines()) == 1 and words in result.stderr, result.stderr
    assert not (tmp_path / "s").exists()


def test_the_outputs_page_documents_every_sweep_and_row_key(tmp_path):
    from pathlib import Path

    folder = tmp_path / "s"
    result = pinbal("sweep", "--body", "one_link", "--param", "delay", "--values", "0", "--controllers", "lqr",
                    "--direction", "forward", "--jobs", "1", "--out", str(folder), "--no-figure")
    assert result.returncode == 0, result.stderr
    written = json.loads((folder / "sweep.json").read_text())
    page = (Path(__file__).parents[1] / "docs" / "outputs.md").read_text()
    section = page[page.index("## A sweep"):]
    documented = set(re.findall(r"`([a-z_]+)`", section))
    assert set(written) - {"sweep", "unit", "rows"} == set()
    assert set(written["sweep"]) <= documented, set(written["sweep"]) - documented
    assert set(written["rows"][0]) <= documented, set(written["rows"][0]) - documented
