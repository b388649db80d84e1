"""A library is the same, to the bit, on every engine and worker count: in this process, on the
local process pool and on Ray (pinbal.engine); a Ray run interrupted and resumed ends with the
library of a run never interrupted."""
from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pinbal.control.optimize import lqr_guess
from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import falls
from pinbal.engine import SERIAL, PoolEngine
from pinbal.model.body import load_body
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.solvers.boxddp import solve
from pinbal.study.library import Entry, Library, build_library, exchange, grid_pushes

SMALL = BalanceSettings(horizon=1.0, grid_step=5.0, largest_push=10.0, random_starts=4, max_sweeps=1)
TWENTY = BalanceSettings(horizon=1.5, grid_step=5.0, largest_push=15.0, random_starts=20, max_sweeps=2)


def arrays(library: Library) -> dict:
    """Everything a library holds, by push."""
    entries = [library.entries[p] for p in sorted(library.entries)]
    return {"pushes": np.array(sorted(library.entries)), "xs": np.stack([e.solution.xs for e in entries]),
            "us": np.stack([e.solution.us for e in entries]), "K": np.stack([e.solution.K for e in entries]),
            "costs": np.array([e.solution.cost for e in entries]), "seeds": [e.seed for e in entries],
            "on_grid": [e.on_grid for e in entries], "log": library.log, "sweeps": library.sweeps,
            "solves": library.solves}


def assert_same(first: dict, second: dict) -> None:
    assert first.keys() == second.keys()
    for key, value in first.items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, second[key]), key  # to the bit
        else:
            assert value == second[key], key


def built(engine, settings: BalanceSettings, direction: int = 1, seed: int = 0) -> dict:
    body = load_body("two_link")
    return arrays(build_library(body, grid_pushes(direction, settings), settings, seed, engine=engine))


def cold_pair_exchanged(engine) -> dict:
    """test_reproduce's cold-started fall at 17.5 N s next to a balance at 15: the exchange adopts a candidate."""
    body = load_body("two_link")
    entries = {}
    for push, iterations in ((15.0, 300), (17.5, 30)):
        problem = BalanceProblem(body, push)
        entries[push] = Entry(push, problem, solve(problem, lqr_guess(problem), max_iterations=iterations), "cold", True)
    assert falls(body, entries[17.5].solution.xs)
    library = exchange(Library(body, 1, entries, settings=replace(DEFAULT, max_sweeps=2)), engine)
    assert library.log and library.log[0]["push"] == 17.5 and not library.log[0]["new_falls"]
    return arrays(library)


@pytest.fixture(scope="module")
def pool():
    engine = PoolEngine(2)
    yield engine
    engine.close()


@pytest.fixture(scope="module")
def pool_exchanged(pool):
    return cold_pair_exchanged(pool)


def test_the_pool_builds_the_library_of_a_serial_run(pool):
    result = built(pool, SMALL)
    assert len(result["pushes"]) > 2 and result["solves"]["random starts"] > 0
    assert_same(result, built(SERIAL, SMALL))
    other_seed = built(pool, SMALL, seed=1)
    assert not np.array_equal(other_seed["pushes"], result["pushes"])  # the seed matters


def test_the_pool_exchanges_as_a_serial_run(pool_exchanged):
    assert_same(pool_exchanged, cold_pair_exchanged(SERIAL))


# ---------------------------------------------------------------- Ray
@pytest.mark.slow
def test_ray_builds_the_library_of_the_local_pool(ray_engine, pool, pool_exchanged):
    on_ray = built(ray_engine, TWENTY)
    assert len(on_ray["pushes"]) > 10 and on_ray["solves"]["random starts"] >= 20
    assert_same(on_ray, built(pool, TWENTY))
    assert_same(cold_pair_exchanged(ray_engine), pool_exchanged)


def reproduced(engine, out: Path) -> list[dict]:
    """reproduce's tasks, one_link both directions on a small grid, on ``engine``: their rows
    (and their progress bar counted each grid push, from inside the tasks)."""
    from pinbal.study.reproduce import _run_on_engine, push_bar

    settings = replace(SMALL, largest_push=15.0)
    with push_bar(6, "reproduce", file=io.StringIO()) as bar:
        results = _run_on_engine([("one_link", 1.0, -1), ("one_link", 1.0, 1)], out, settings, engine, bar)
        assert bar.n == bar.total == 2 * len(grid_pushes(1, settings))
    return sorted((row for result in results for row in result["rows"]), key=lambda r: (r["controller"], r["push"]))


@pytest.mark.slow
def test_reproduce_on_ray_gives_the_rows_of_the_local_pool(ray_engine, tmp_path):
    on_ray = reproduced(ray_engine, tmp_path / "ray")
    assert len(on_ray) == 2 * 3 * 4 and {r["controller"] for r in on_ray} == {"ddp", "library", "library_loo", "lqr"}
    assert on_ray == reproduced(PoolEngine(2), tmp_path / "local")  # the summaries' every field, to the bit


LIBRARY = ["library", "two_link", "--quick", "--horizon", "1.0", "--starts", "4", "--direction", "both"]


def pinbal(arguments: list[str], stderr: Path) -> subprocess.Popen:
    """``pinbal ARGUMENTS`` in its own session, SIGINT at its default (see test_interruption)."""
    with open(stderr, "w") as stream:
        return subprocess.Popen([sys.executable, "-m", "pinbal.cli", *arguments], stdout=subprocess.DEVNULL,
                                stderr=stream, start_new_session=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def library_files(out: Path) -> dict[str, bytes]:
    """The libraries' arrays (the npz's bytes hold a zip's time stamps) and logs."""
    found = {}
    for path in sorted((out / "cache").rglob("*")):
        if path.suffix == ".npz":
            with np.load(path) as data:
                found.update({f"{path.relative_to(out)}:{key}": data[key].tobytes() for key in data.files})
        elif path.is_file():
            found[str(path.relative_to(out))] = path.read_bytes()
    return found


@pytest.mark.slow
def test_an_interrupted_ray_library_resumes_to_the_same_library(tmp_path):
    pytest.importorskip("ray")
    psutil = pytest.importorskip("psutil")
    reference, out = tmp_path / "reference", tmp_path / "out"
    process = pinbal([*LIBRARY, "--out", str(reference), "--jobs", "2"], tmp_path / "reference.stderr")
    assert process.wait(timeout=300) == 0, (tmp_path / "reference.stderr").read_text()

    process = pinbal([*LIBRARY, "--out", str(out), "--engine", "ray", "--jobs", "2"], tmp_path / "ray.stderr")
    deadline = time.monotonic() + 300
    while not list((out / "cache").rglob("library.npz")):  # the first direction is written
        assert process.poll() is None and time.monotonic() < deadline, (tmp_path / "ray.stderr").read_text()
        time.sleep(0.1)
    ray_processes = psutil.Process(process.pid).children(recursive=True)
    assert ray_processes  # Ray's own and its workers
    os.kill(process.pid, signal.SIGINT)
    assert process.wait(timeout=60) == 128 + signal.SIGINT
    message = (tmp_path / "ray.stderr").read_text()
    assert message.strip().splitlines()[-1] == "pinbal: interrupted" and "Traceback" not in message
    _, alive = psutil.wait_procs(ray_processes, timeout=20)
    assert not alive, f"Ray processes outlived pinbal: {[p.name() for p in alive]}"
    assert len(list((out / "cache").rglob("library.npz"))) == 1  # one direction written, the other not
    assert not [p for p in (out / "cache").rglob(".*")], "a temporary file was left"

    rerun = subprocess.run([sys.executable, "-m", "pinbal.cli", *LIBRARY, "--out", str(out), "--engine", "ray",
                            "--jobs", "2"], capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    lines = rerun.stdout.splitlines()
    assert len(lines) == 2 and sum(": cached," in line for line in lines) == 1  # the written one is reused
    assert library_files(out) == library_files(reference)
    assert json.loads(next((out / "cache").rglob("exchange_log.json")).read_text())["solves"]["random starts"] > 0


@pytest.mark.parametrize("arguments, message", [
    (["library", "two_link", "--address", "127.0.0.1:6379"], "--address needs --engine ray"),
    (["reproduce", "--address", "127.0.0.1:6379"], "--address needs --engine ray"),
    (["library", "two_link", "--jobs", "0"], "--jobs must be at least 1"),
    (["library", "nobody"], "unknown body 'nobody'"),
    (["library", "two_link", "--engine", "spark"], "'spark' is not one of 'local', 'ray'"),
    (["library", "two_link", "--starts", "-1"], "-1 is not in the range x>=0"),
])
def test_bad_library_and_engine_options_are_one_line_and_status_2(tmp_path, arguments, message):
    done = subprocess.run([sys.executable, "-m", "pinbal.cli", *arguments, "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.startswith("pinbal: error:") and len(done.stderr.strip().splitlines()) == 1
    assert message in done.stderr
    assert not (tmp_path / "cache").exists()


def _large_result(size: int) -> bytes:
    return bytes(size)


def test_stop_ends_the_pool_while_a_worker_sends_its_result():
    """A worker killed while it sends a large result leaves a half-sent message: the pool's manager
    thread would wait for its rest forever, and the interpreter's exit for the thread. stop_executor
    ends the result pipe then, so the thread ends (seen in CI: pinbal solve --jobs 2 hung at exit
    after Ctrl-C)."""
    from concurrent.futures import ProcessPoolExecutor

    from pinbal.engine import stop_executor

    pool = ProcessPoolExecutor(1)
    pool.submit(_large_result, 1).result()  # the worker started
    manager, results = pool._executor_manager_thread, pool._result_queue
    pool.submit(_large_result, 400_000_000)
    time.sleep(0.6)  # the worker pickles and writes 400 MB into a 64 kB pipe, read as it goes
    try:
        stop_executor(pool)
        assert not manager.is_alive()
    finally:
        results._writer.close()  # a failing test must not hang the test session
        manager.join(timeout=5)
