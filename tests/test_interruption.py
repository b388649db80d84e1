"""An interrupted ``pinbal reproduce`` (Ctrl-C or SIGTERM) stops its workers at once, leaves only
complete files, and its rerun ends with the same results as a run never interrupted."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pinbal.files import PARTIAL
from pinbal.study.library import grid_pushes
from pinbal.study.reproduce import CONTROLLERS, FEET

PUSHES = len(grid_pushes(1))  # the default settings' grid
SUMMARIES = len(FEET) * 2 * PUSHES * len(CONTROLLERS)  # one_link: feet x directions x pushes x controllers
TABLES = ("one_link_foot1.json", "one_link_foot0.5.json")
SAME_TEXT = ("one_link_foot1.csv", "one_link_foot0.5.csv", "claims.json", "exchange.json")


def start(out: Path, stderr: Path) -> subprocess.Popen:
    """``pinbal reproduce --body one_link`` in its own process group (as a shell runs a command), with
    SIGINT at its default: a shell without job control starts background commands ignoring it.
    Its stderr goes to a file, not to a pipe that orphaned workers would hold open."""
    with open(stderr, "w") as stream:
        return subprocess.Popen(
            [sys.executable, "-m", "pinbal.cli", "reproduce", "--body", "one_link", "--out", str(out), "--no-figures",
             "--jobs", "2"], stdout=subprocess.DEVNULL, stderr=stream, start_new_session=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def run(out: Path, stderr: Path) -> None:
    assert start(out, stderr).wait(timeout=300) == 0, stderr.read_text()


def summaries(out: Path) -> list[Path]:
    return sorted((out / "cache").glob("*/*/[+-]*.json"))


def start_and_wait_for_summaries(out: Path, stderr: Path) -> tuple[subprocess.Popen, list[int]]:
    """A run whose workers are writing summaries now, and the workers' pids."""
    process = start(out, stderr)
    deadline = time.monotonic() + 240
    while len(summaries(out)) < 20:
        assert process.poll() is None and time.monotonic() < deadline, "the run ended before it could be interrupted"
        time.sleep(0.1)
    workers = children(process.pid)
    assert len(workers) == 2
    return process, workers


def kill_survivors(workers: list[int]) -> list[int]:
    survivors = [pid for pid in workers if alive(pid)]
    for pid in survivors:
        os.kill(pid, signal.SIGKILL)
    return survivors


def _state(pid: int) -> str | None:
    """The process's state letter in /proc (Z: a zombie), None when it is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return None


def alive(pid: int) -> bool:
    return _state(pid) not in (None, "Z")


def children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat.read_text().rpartition(")")[2].split()[1])
        except OSError:  # gone meanwhile
            continue
        if parent == pid and alive(int(stat.parent.name)):
            found.append(int(stat.parent.name))
    return found


def snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*") if p.is_file()}


def table_rows(out: Path, name: str) -> list[dict]:
    return json.loads((out / name).read_text())["rows"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("uninterrupted")
    run(folder / "out", folder / "stderr")
    return folder / "out"


@pytest.mark.parametrize("signal_number, to_group", [
    pytest.param(signal.SIGTERM, False, id="SIGTERM to pinbal"),
    pytest.param(signal.SIGINT, True, id="SIGINT to its process group (Ctrl-C)", marks=pytest.mark.slow),
])
def test_an_interrupted_reproduction_resumes_to_the_same_results(reference, tmp_path, signal_number, to_group):
    out, stderr = tmp_path / "out", tmp_path / "interrupted.stderr"
    process, workers = start_and_wait_for_summaries(out, stderr)
    (os.killpg if to_group else os.kill)(process.pid, signal_number)
    signalled = time.monotonic()
    status = process.wait(timeout=300)
    stopped = time.monotonic() - signalled

    assert not kill_survivors(workers), "workers outlived pinbal"
    assert stopped < 10, f"pinbal took {stopped:.0f} s to stop: it waited for its workers instead of stopping them"
    assert status == 128 + signal_number
    message = stderr.read_text()
    assert message.strip().splitlines()[-1] == "pinbal: interrupted" and "Traceback" not in message
    before = snapshot(out)
    time.sleep(1.5)
    assert snapshot(out) == before, "files changed after pinbal exited"
    kept = summaries(out)
    assert 20 <= len(kept) < SUMMARIES
    for path in (p for p in (out / "cache").rglob("*") if p.is_file()):
        assert not path.name.startswith("."), f"temporary file left: {path}"
        if path.suffix == ".json":
            json.loads(path.read_text())
        else:
            with np.load(path) as arrays:
                [arrays[key] for key in arrays.files]

    partial = kept[0].with_name(f".{kept[0].name}{PARTIAL}killed.json")  # as a SIGKILL mid-write leaves
    partial.write_text('{"body": "one_')
    run(out, tmp_path / "rerun.stderr")
    assert not partial.exists()
    timing = json.loads((out / "timing.json").read_text())["tasks"]
    assert sum(t["cached"] for t in timing) == len(kept)  # every entry the interrupted run finished is reused
    assert sum(t["computed"] for t in timing) == SUMMARIES - len(kept)
    assert snapshot(out / "cache").keys() == snapshot(reference / "cache").keys()
    for name in TABLES:
        rows, expected = table_rows(out, name), table_rows(reference, name)
        keys = [(r["push"], r["controller"]) for r in rows]
        assert len(set(keys)) == len(keys) == SUMMARIES // len(FEET)
        assert set(keys) == {(r["push"], r["controller"]) for r in expected}
        assert rows == expected  # bit-identical: the computation is deterministic
    for name in SAME_TEXT:
        assert (out / name).read_text() == (reference / name).read_text(), name


def test_workers_exit_when_pinbal_is_killed(tmp_path):
    """SIGKILL cannot be handled: the workers notice their parent is gone and exit."""
    out = tmp_path / "out"
    process, workers = start_and_wait_for_summaries(out, tmp_path / "stderr")
    process.kill()
    process.wait(timeout=10)
    deadline = time.monotonic() + 5
    while any(alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not kill_survivors(workers), "workers outlived pinbal by 5 s"
    before = snapshot(out)
    time.sleep(1.5)
    assert snapshot(out) == before, "files changed after the workers exited"


def test_ctrl_c_stops_a_shared_solve_and_its_workers(tmp_path):
    """``pinbal solve --jobs 2`` (pinbal.control.solve_pool): Ctrl-C to the process group while a worker
    shares a rung's solves; pinbal says so, exits 130, and the worker is gone."""
    with open(tmp_path / "stderr", "w") as stream:
        process = subprocess.Popen(
            [sys.executable, "-m", "pinbal.cli", "solve", "--body", "two_link", "--foot-scale", "0.5", "--push", "-20",
             "--jobs", "2", "--quiet"], stdout=subprocess.DEVNULL, stderr=stream, start_new_session=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while not (workers := children(process.pid)):
        assert process.poll() is None and time.monotonic() < deadline, "the solve ended before it shared a batch"
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGINT)
    assert process.wait(timeout=30) == 128 + signal.SIGINT
    assert "pinbal: interrupted" in (tmp_path / "stderr").read_text()
    deadline = time.monotonic() + 5
    while any(alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not kill_survivors(workers), "a worker outlived the interrupted solve"


FORK_PAUSE = """
import sys, time
import multiprocessing.process
start = multiprocessing.process.BaseProcess.start

def start_and_pause(self):  # the window between a worker's fork and its pool's record of it, widened
    start(self)
    time.sleep(2.0)

multiprocessing.process.BaseProcess.start = start_and_pause
from pinbal.cli import main
sys.argv = ["pinbal", *sys.argv[1:]]
main()
"""


@pytest.mark.parametrize("command", [
    # pinbal.control.solve_pool
    ("solve", "--body", "two_link", "--foot-scale", "0.5", "--push", "-20", "--jobs", "2", "--quiet"),
    ("reproduce", "--body", "one_link", "--no-figures", "--jobs", "2"),  # pinbal.engine.PoolEngine
], ids=["solve", "reproduce"])
def test_ctrl_c_while_the_pool_forks_its_worker(tmp_path, command):
    """Ctrl-C after a pool has forked a worker and before it has recorded it (the parent paused
    there for 2 s): pinbal exits 130 and the workers are gone. Without ``engine.interrupts_held`` no
    stop reaches that worker, and pinbal waits for it at exit (once in CI, the test above timed
    out so)."""
    out = ("--out", str(tmp_path / "out")) if command[0] == "reproduce" else ()
    with open(tmp_path / "stderr", "w") as stream:
        process = subprocess.Popen([sys.executable, "-c", FORK_PAUSE, *command, *out], stdout=subprocess.DEVNULL, stderr=stream,
                                   start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while not (workers := children(process.pid)):
        assert process.poll() is None and time.monotonic() < deadline, "the solve ended before it forked a worker"
        time.sleep(0.05)
    time.sleep(0.5)  # within the pause
    os.killpg(process.pid, signal.SIGINT)
    try:
        status = process.wait(timeout=30)
    finally:
        kill_survivors([process.pid, *children(process.pid)])
    assert status == 128 + signal.SIGINT
    assert "pinbal: interrupted" in (tmp_path / "stderr").read_text()
    deadline = time.monotonic() + 5
    while any(alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not kill_survivors(workers), "a worker outlived the interrupted solve"
