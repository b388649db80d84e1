"""``pinbal reproduce``: libraries, sweeps, the claims report and the figures, resumable.

Tasks are (body, foot scale, direction). Each task writes into OUT/cache/<body>_foot<f>/<dir>/:

- ``library.npz`` and ``exchange_log.json``: the trajectory library after the exchange rounds,
  with the settings and seed it was built with (another ``--starts`` or seed rebuilds it; ``pinbal
  library`` writes the same two files);
- ``<push>_<controller>.json`` per push and controller, and ``<push>_<controller>.npz`` (the
  simulated closed loop, ``pinbal.study.trajectory_file``; docs/outputs.md), written atomically
  as soon as computed. A rerun reuses every readable cache entry and recomputes missing or
  corrupt ones.

The tasks run on an engine (``pinbal.engine``): the local process pool (each task builds its
library in its worker) or Ray (a task's library solves are Ray tasks too); the results are the
same. Interrupted (Ctrl-C, or SIGTERM through ``pinbal.cli``), the pool's workers are killed, or
the Ray tasks cancelled, at once and the temporary files they were writing deleted: the cache
holds complete entries only. Pool workers whose parent was killed outright (SIGKILL) exit within
a second; the next run deletes what they were writing.

Progress: a bar (stderr) whose total is the grid pushes of all tasks; a task advances it by one
as its ladder accepts a grid push's plan (``pinbal.study.library.Step``, through the engine's
``events`` channel), by all its pushes at once when its library is cached. The postfix names
the task and the push, or the later phase begun (random starts, exchange round N, closed loops:
named, not counted), or the task's end.

Controllers per push: ``ddp`` (the push's own library trajectory and its local feedback law
u = u_i + K_i (x - x_i), as ``pinbal solve``), ``library`` (the nearest-knot policy over the
whole library of that body, foot and direction, ``pinbal.study.library.LibraryPolicy``),
``library_loo`` (the same policy with the push's own trajectory left out: how well the library
generalises to a push it has not solved) and ``lqr``.
"""
from __future__ import annotations

import csv
import io
import json
import os
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable

from tqdm import tqdm

from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import Controller, Simulation, falls, feedback_controller, linear_controller
from pinbal.engine import SERIAL, Engine, make_engine, running
from pinbal.files import atomic_write, remove_partial_files, write_json
from pinbal.model.body import BUILT_IN_BODIES, load_body
from pinbal.settings import DEFAULT, QUICK, BalanceSettings
from pinbal.solvers.augmented_lagrangian import violation
from pinbal.study.claims import write_claims
from pinbal.study.layout import body_label, direction_label, push_name, task_dir
from pinbal.study.library import Library, Step, body_key, build_library, grid_pushes, library_policy, unreported
from pinbal.study.library_file import load_library, save_library
from pinbal.study.one_push import ClosedLoop
from pinbal.study.summary import SUMMARY_FIELDS, summarise
from pinbal.study.trajectory_file import read_trajectory, write_trajectory

FEET = (1.0, 0.5)
CONTROLLERS = ("ddp", "library", "library_loo", "lqr")


# ---------------------------------------------------------------- cache
def _read_summary(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
        if not all(key in data for key in SUMMARY_FIELDS):
            return None
        read_trajectory(path.with_suffix(".npz"))
        return data
    except Exception:  # missing, truncated or corrupt: recompute
        return None


def _write_summary(path: Path, summary: dict, sim) -> None:
    atomic_write(path.with_suffix(".npz"), lambda tmp: write_trajectory(tmp, sim, summary))
    write_json(path, summary)


# ---------------------------------------------------------------- one task
def run_task(body_name: str, foot: float, direction: int, out: Path, settings: BalanceSettings = DEFAULT,
             engine: Engine = SERIAL, report: Callable[[Step], None] = unreported) -> dict:
    """Library, exchange and the controllers for every grid push of one direction; the library's
    solves on ``engine``, its progress to ``report`` (``pinbal.study.library.Step``: the grid pushes as
    the ladder solves them or all at once from the cache, then the phases, closed loops last)."""
    started = time.perf_counter()
    folder = task_dir(out, body_name, foot, direction, settings.support, settings.friction)
    folder.mkdir(parents=True, exist_ok=True)
    body = load_body(body_name, foot)
    pushes = grid_pushes(direction, settings)
    rows, computed, cached = [], [], []
    library = load_library(folder, body, settings)
    if library is not None and not all(any(abs(p - q) < 1e-9 for q in library.entries) for p in pushes):
        library = None
    stale = library is None  # summaries of the library's controllers without their library: recompute
    if not stale:
        report(Step(*body_key(body), direction, "cached", tuple(pushes)))
    for push in pushes:
        for controller in CONTROLLERS:
            path = folder / f"{push_name(push)}_{controller}.json"
            summary = None if (stale and controller != "lqr") else _read_summary(path)
            if summary is not None:
                rows.append(summary)
                cached.append(path.name)
                continue
            if controller != "lqr" and library is None:
                library = build_library(body, pushes, settings, engine=engine, report=report)
                save_library(folder, library)
            if not computed:
                report(Step(*body_key(body), direction, "closed loops"))
            summary, sim = closed_loop(BalanceProblem(body, push, settings), controller, library)
            _write_summary(path, summary, sim)
            rows.append(summary)
            computed.append(path.name)
    log_path = folder / "exchange_log.json"
    log = json.loads(log_path.read_text()) if log_path.exists() else {"sweeps": 0, "improvements": []}
    # the body's identity, as its rows hold it (``Body.source``: a URDF by its absolute path), whatever
    # name or path ``body_name`` gave: the claims and figures select the rows by it
    return {"body": body.source, "foot": foot, "direction": direction, "rows": rows, "log": log,
            "computed": computed, "cached": cached, "seconds": time.perf_counter() - started}


def closed_loop(problem: BalanceProblem, controller: str, library: Library | None) -> tuple[dict, Simulation]:
    """Simulate one controller (CONTROLLERS) on ``problem``; its summary row and the simulation."""
    details = {}
    if controller == "lqr":
        law = linear_controller(problem.lqr.gain)
    else:
        law, details = _library_controller(problem, controller, library)
    loop = ClosedLoop(problem, law)
    sim = loop.simulate()
    if controller.startswith("library"):
        details.update(library_trajectories=law.trajectories, distinct_knots_used=len(set(law.chosen)))
    summary = summarise(problem, controller, sim, loop.without_stops(sim), **details)
    return summary.as_dict(), sim


def _library_controller(problem: BalanceProblem, controller: str, library: Library) -> tuple[Controller, dict]:
    """The ddp, library or library_loo law of the push's library trajectory, and its plan's details."""
    push, body = problem.push, problem.body
    entry = library.entries[push]
    solution = entry.solution
    details = {"seed": entry.seed, "optimized_cost": float(solution.cost),
               "open_loop_cost": problem.cost(solution.xs, solution.us), "open_loop_falls": falls(body, solution.xs),
               "plan_violation": violation(problem, solution.xs, solution.us)}
    if controller == "ddp":
        return feedback_controller(solution.xs, solution.us, solution.K), details
    return library_policy(library, push, leave_out=controller == "library_loo"), details


def _run_task_star(task, out, settings, engine, report=unreported):
    return run_task(*task, out, settings, engine, report)


# ---------------------------------------------------------------- outputs
CSV_FIELDS = ("body", "foot_scale", "push", "controller", "falls", "ankle_saturated", "strategy", "cost",
              "stop_impulse", "stops_reached", "falls_without_stops", "open_loop_cost", "optimized_cost",
              "plan_violation", "seed")


def rows_to_csv(rows: list[dict]) -> str:
    """The rows as CSV: CSV_FIELDS, then q_min, q_max and tau_peak per joint."""
    joints = rows[0]["joints"]
    header = list(CSV_FIELDS) + [f"{k}_{j}" for k in ("q_min", "q_max", "tau_peak") for j in joints]
    stream = io.StringIO()
    writer = csv.writer(stream)
    writer.writerow(header)
    for row in rows:
        values = [" ".join(v) if isinstance(v, list) else v for v in (row.get(k, "") for k in CSV_FIELDS)]
        values += [row[k][i] for k in ("q_min", "q_max", "tau_peak") for i in range(len(joints))]
        writer.writerow(values)
    return stream.getvalue()


def write_tables(out: Path, results: list[dict]) -> list[Path]:
    """One JSON and one CSV per body and foot, rows sorted by controller then push."""
    written = []
    groups: dict[tuple[str, float], list[dict]] = {}
    for result in results:
        groups.setdefault((result["body"], result["foot"]), []).extend(result["rows"])
    for (body, foot), rows in groups.items():
        rows = sorted(rows, key=lambda r: (r["controller"], r["push"]))
        table = Path(out) / f"{body_label(body)}_foot{foot:g}.json"  # not with_suffix: foot 0.5 would give _foot0.json
        write_json(table, {"body": body, "foot_scale": foot, "rows": rows})
        text = rows_to_csv(rows)
        atomic_write(table.with_suffix(".csv"), lambda tmp, text=text: tmp.write_text(text))
        written += [table, table.with_suffix(".csv")]
    return written


def tasks_for(quick: bool, bodies: tuple[str, ...] = ()) -> list[tuple[str, float, int]]:
    """Both directions of every body (default: all; two_link with --quick) and foot (full only with --quick)."""
    bodies = bodies or (("two_link",) if quick else BUILT_IN_BODIES)
    feet = FEET[:1] if quick else FEET
    order = [b for b in ("four_link", "two_link", "one_link") if b in bodies]  # slowest first
    order += [b for b in bodies if b not in order]  # example-robot-data bodies (pinbal.model.sagittal)
    return [(b, f, d) for b in order for f in feet for d in (-1, 1)]


def push_bar(total: int, desc: str, enabled: bool = True, file=None) -> tqdm:
    """The progress bar of library builds: ``total`` grid pushes (``advance`` moves it)."""
    return tqdm(total=total, desc=desc, unit="push", disable=not enabled, file=file)


def advance(bar: tqdm, step: Step) -> None:
    """``bar`` forward by the pushes ``step`` completes, its postfix what the step did or begins."""
    bar.set_postfix_str(step.label(), refresh=False)
    bar.update(len(step.pushes))
    bar.refresh()  # the new postfix even when update did not draw (none to count, or too soon)


def _run_on_engine(tasks: list[tuple], out: Path, settings: BalanceSettings, engine: Engine, bar) -> list[dict]:
    """The tasks' results, their grid pushes and phases shown on ``bar`` (``advance``) as they
    come; on an interrupt the engine's tasks are stopped at once."""

    def done(result: dict) -> None:
        bar.set_postfix_str(f"{Path(result['body']).stem} foot {result['foot']:g} "
                            f"{direction_label(result['direction'])}: done in {result['seconds']:.0f} s")

    with running(engine, out / "cache"), engine.events(lambda step: advance(bar, step)) as report:
        return engine.map(_run_task_star, [(task, out, settings, engine.nested(), report) for task in tasks], done)


def figure_step(out: Path, results: list[dict]) -> list[Path]:
    """The paper's figures (``pinbal.viz.figures``): the one place pinbal imports pinbal.viz.

    Imported here, not at the top: viz reads pinbal's results, pinbal does not depend on viz
    (and ``--no-figures`` runs without matplotlib)."""
    from pinbal.viz.figures import write_figures

    return write_figures(out, results)


def reproduce(out: Path, quick: bool = False, jobs: int | None = None, progress_bar: bool = True,
              figures: bool = True, bodies: tuple[str, ...] = (), support: str = "box",
              friction: float = DEFAULT.friction, starts: int | None = None, engine: str = "local",
              address: str | None = None) -> dict:
    """The reproduction into ``out`` (module docstring): settings QUICK with ``quick``, else DEFAULT,
    with the given support of the foot (``pinbal.model.contact``; the contact's results cached apart),
    ``starts`` random starts per library (default: the settings'), on the engine ``engine``
    (``pinbal.engine.ENGINES``; Ray at ``address``, else started here)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    remove_partial_files(out / "cache")  # left by a run killed without clean-up (SIGKILL)
    settings = replace(QUICK if quick else DEFAULT, support=support, friction=friction)
    if starts is not None:
        settings = replace(settings, random_starts=starts)
    tasks = tasks_for(quick, bodies)
    jobs = jobs or os.cpu_count() or 1
    started = time.perf_counter()
    results = []
    pushes = sum(len(grid_pushes(direction, settings)) for _, _, direction in tasks)
    with push_bar(pushes, "reproduce", progress_bar) as bar:
        workers = jobs if engine == "ray" else min(jobs, len(tasks))
        # absolute: a Ray worker's working folder is not the caller's
        results = _run_on_engine(tasks, out.resolve(), settings, make_engine(engine, workers, address), bar)
    results.sort(key=lambda r: (r["body"], -r["foot"], r["direction"]))
    tables = write_tables(out, results)
    claims = write_claims(out, results)
    figure_paths = figure_step(out, results) if figures else []
    exchange_rows = [{"body": r["body"], "foot": r["foot"], **entry} for r in results for entry in r["log"]["improvements"]]
    write_json(out / "exchange.json", {"improvements": exchange_rows})
    timing = {"seconds": time.perf_counter() - started, "jobs": jobs, "engine": engine, "quick": quick,
              "tasks": [{"body": r["body"], "foot": r["foot"], "direction": r["direction"],
                         "seconds": r["seconds"], "computed": len(r["computed"]), "cached": len(r["cached"])}
                        for r in results]}
    write_json(out / "timing.json", timing)
    return {"results": results, "tables": tables, "claims": claims, "figures": figure_paths, "timing": timing}
