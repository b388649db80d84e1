"""``pinbal reproduce``'s progress: one step per grid push, sent from inside the tasks through the
engine's events channel (pinbal.engine), each before its task's result, on the serial engine, the
process pool and Ray; a cached task's pushes all at once; the bar's final count is its total."""
from __future__ import annotations

import re
from collections import Counter

import numpy as np
import pytest

from pinbal.engine import SERIAL, PoolEngine
from pinbal.settings import QUICK, BalanceSettings
from pinbal.study.library import Step, grid_pushes, solve_ladder
from pinbal.study.library_command import write_libraries
from pinbal.study.reproduce import _run_task_star, reproduce

TINY = BalanceSettings(horizon=1.0, grid_step=5.0, largest_push=15.0, random_starts=1, max_sweeps=1)
TASKS = [("one_link", 1.0, -1), ("one_link", 1.0, 1)]
PHASES = ["random starts", "exchange round 1", "closed loops"]  # after its ladder, in a task of TINY


def steps_of(engine, out) -> list[Step]:
    """The steps the tasks of TASKS report on ``engine``, in the order the caller received them."""
    steps = []
    with engine.events(steps.append) as report:
        engine.map(_run_task_star, [(task, out, TINY, engine.nested(), report) for task in TASKS])
    return steps


@pytest.fixture(scope="module")
def pool():
    engine = PoolEngine(2)
    yield engine
    engine.close()


@pytest.mark.parametrize("engine_name", ["serial", "pool", pytest.param("ray", marks=pytest.mark.slow)])
def test_a_ladder_reports_each_grid_push_before_its_result(engine_name, request):
    """solve_ladder reports its last push just before it returns: the report still comes first."""
    engine = {"serial": SERIAL, "pool": request.getfixturevalue("pool"),
              "ray": request.getfixturevalue("ray_engine")}[engine_name]
    received = []
    with engine.events(received.append) as report:
        engine.map(solve_ladder, [(("one_link", 1.0), grid_pushes(direction, TINY), TINY, report)
                                  for _, _, direction in TASKS], received.append)
    assert len(received) == sum(len(grid_pushes(direction, TINY)) + 1 for _, _, direction in TASKS)
    results = [(i, item) for i, item in enumerate(received) if isinstance(item, list)]
    assert len(results) == len(TASKS)
    for i, rungs in results:  # a ladder's result: its rungs (push, solution, seed, solves)
        direction = int(np.sign(rungs[0][0]))
        before = [step.pushes[0] for step in received[:i] if isinstance(step, Step) and step.direction == direction]
        assert before == grid_pushes(direction, TINY)  # all of that ladder's steps, in order, before its result


@pytest.mark.parametrize("engine_name", ["serial", "pool"])
def test_every_grid_push_is_reported_once_from_inside_its_task_then_once_from_the_cache(
        engine_name, request, tmp_path):
    engine = SERIAL if engine_name == "serial" else request.getfixturevalue("pool")
    grid = {direction: grid_pushes(direction, TINY) for _, _, direction in TASKS}
    steps = steps_of(engine, tmp_path)
    for direction, pushes in grid.items():
        own = [step for step in steps if step.direction == direction]
        assert {(step.body, step.foot) for step in own} == {("one_link", 1.0)}
        # the ladder's steps one push each, in the ladder's order, then the phases
        assert [step.pushes for step in own] == [(push,) for push in pushes] + [()] * len(PHASES)
        assert [step.phase for step in own] == ["ladder"] * len(pushes) + PHASES
    assert sum(len(step.pushes) for step in steps) == sum(map(len, grid.values()))

    rerun = steps_of(engine, tmp_path)  # everything cached: each task's pushes at once, no phase
    assert Counter((step.direction, step.phase, step.pushes) for step in rerun) == Counter(
        (direction, "cached", tuple(pushes)) for direction, pushes in grid.items())


def test_the_label_says_what_a_step_did():
    assert Step("one_link", 0.5, -1, "ladder", (-7.5,)).label() == "one_link foot 0.5 bwd: -7.5 N s (ladder)"
    assert Step("/a/b/robot.urdf", 1.0, 1, "cached", (5.0, 10.0)).label() == "robot foot 1 fwd: 2 pushes (cached)"
    assert Step("two_link", 1.0, 1, "exchange round 2").label() == "two_link foot 1 fwd: exchange round 2"


def bar_lines(text: str, desc: str) -> list[str]:
    """The bar's drawings in captured stderr, each checked for the unit and its count within the total."""
    lines = [line for line in re.split(r"[\r\n]", text) if line.startswith(f"{desc}:")]
    assert lines and all(re.search(r"push/s|s/push", line) for line in lines)  # the unit
    counts = [tuple(map(int, re.search(r"\| (\d+)/(\d+) \[", line).groups())) for line in lines]
    assert all(n <= total for n, total in counts)
    return lines


def final_count(lines: list[str]) -> tuple[int, int]:
    """The bar's (count, total) when it closed."""
    return tuple(map(int, re.search(r"\| (\d+)/(\d+) \[", lines[-1]).groups()))


def ladder_pushes(lines: list[str]) -> set[tuple[str, str]]:
    """The (direction, push) of every ladder step the bar showed."""
    return {re.search(r"(bwd|fwd): ([+-][\d.]+) N s \(ladder\)", line).groups() for line in lines if "(ladder)" in line}


def test_the_bar_of_a_reproduction_ends_at_its_total_of_grid_pushes(tmp_path, capsys):
    """One body, both directions of --quick's grid, no random start: the bar counts pushes, and the
    rerun, all cached, counts them at once."""
    total = 2 * len(grid_pushes(1, QUICK))
    reproduce(tmp_path, quick=True, bodies=("one_link",), starts=0, figures=False, jobs=2)
    lines = bar_lines(capsys.readouterr().err, "reproduce")
    assert final_count(lines) == (total, total) and len(ladder_pushes(lines)) == total
    reproduce(tmp_path, quick=True, bodies=("one_link",), starts=0, figures=False, jobs=2)
    lines = bar_lines(capsys.readouterr().err, "reproduce")
    assert final_count(lines) == (total, total) and not ladder_pushes(lines)
    assert any("fwd: 5 pushes (cached)" in line for line in lines)


def test_pinbal_library_shows_the_same_bar(tmp_path, capsys):
    total = sum(len(grid_pushes(direction, TINY)) for direction in (-1, 1))
    write_libraries("one_link", 1.0, (-1, 1), TINY, 0, tmp_path, SERIAL)
    lines = bar_lines(capsys.readouterr().err, "library")
    assert final_count(lines) == (total, total) and len(ladder_pushes(lines)) == total
    assert any("bwd: exchange round 1" in line for line in lines)
    write_libraries("one_link", 1.0, (-1, 1), TINY, 0, tmp_path, SERIAL)
    lines = bar_lines(capsys.readouterr().err, "library")
    assert final_count(lines) == (total, total) and not ladder_pushes(lines)
