"""One push, one controller: optimize (or not), simulate closed loop, summarise, save.

The summary's ``cost`` is the paper's criterion (plus the terminal LQR value) of the simulated
closed-loop trajectory, the one whose falls/saturation/strategy are reported.
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from pinbal.body import Body
from pinbal.optimize import solve_push
from pinbal.perturbation import check_push
from pinbal.problem import BalanceProblem
from pinbal.results import summarise, without_stops
from pinbal.simulate import Simulation, feedback_controller, linear_controller, simulate
from pinbal.solvers.augmented_lagrangian import violation

CONTROLLERS = ("ddp", "lqr")


@dataclass(frozen=True)
class Run:
    problem: BalanceProblem
    controller: str
    simulation: Simulation
    gains: np.ndarray  # (N, n, 2n) feedback gains used
    summary: dict


def run_push(
    body: Body, push: float, controller: str = "ddp",
    progress: Callable[[str], None] | None = None, **problem_options,
) -> Run:
    """Solve (ddp) or not (lqr), then simulate the controller on the nonlinear model."""
    started = time.perf_counter()
    check_push(push)
    if controller == "ddp":
        optimum = solve_push(body, push, progress=progress, **problem_options)
        problem, solution = optimum.problem, optimum.solution
        gains, iterations = solution.K, solution.iterations
        law = feedback_controller(solution.xs, solution.us, solution.K)
        extra = {"seed": optimum.seed, "solves": optimum.solves, "converged": solution.converged,
                 "solver_reason": solution.reason, "optimized_cost": solution.cost,
                 "plan_violation": violation(problem, solution.xs, solution.us)}
        if problem.contact is not None:
            extra["plan_contact_violation"] = problem.contact.violation(solution.xs, solution.us)
    elif controller == "lqr":
        problem = BalanceProblem(body, push, **problem_options)
        gains = np.broadcast_to(-problem.lqr.gain, (problem.horizon, body.nq, 2 * body.nq))
        iterations, law, extra = 0, linear_controller(problem.lqr.gain), {}
    else:
        raise ValueError(f"controller must be one of {CONTROLLERS}")
    sim = simulate(problem.dynamics, problem.x0, law, problem.horizon, contact=problem.contact)
    extra.update(iterations=int(iterations), seconds=time.perf_counter() - started)
    summary = summarise(problem, controller, sim, extra)
    summary.update(without_stops(problem, law, sim))
    return Run(problem, controller, sim, np.asarray(gains), summary)


PARTIAL = ".partial-"  # atomic_write's temporary files are named .<name>.partial-<random><suffix>


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Write through a temporary file in the same folder, then rename: never a partial file.

    A process killed mid-write (SIGKILL, or a pool worker stopped by SIGTERM) leaves its temporary
    file behind; readers open results by name, never these, and ``remove_partial_files`` deletes them."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}{PARTIAL}", suffix=path.suffix)
    os.close(handle)
    try:
        write(Path(temporary))
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp's 0600 would ignore the user's umask
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def remove_partial_files(folder: Path) -> None:
    """Delete the temporary files that writers killed inside ``atomic_write`` left under folder."""
    for path in Path(folder).rglob(f".*{PARTIAL}*"):
        path.unlink(missing_ok=True)


def write_json(path: Path, data: dict) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(data, indent=2) + "\n"))


def save_run(run: Run, folder: Path) -> None:
    """folder/trajectory.npz (t, q, v, tau, K, body, push, foot_scale) and folder/summary.json."""
    sim, summary = run.simulation, run.summary

    def write_npz(tmp: Path) -> None:
        with open(tmp, "wb") as stream:
            np.savez(
                stream, t=sim.t, q=sim.q, v=sim.v, tau=sim.us, K=run.gains,
                body=np.array(summary["body"]), push=np.array(summary["push"]),
                foot_scale=np.array(summary["foot_scale"]),
            )

    atomic_write(folder / "trajectory.npz", write_npz)
    write_json(folder / "summary.json", summary)
