"""One push, one controller: optimize (or not), simulate closed loop, summarise, save.

The summary's ``cost`` is the paper's criterion (plus the terminal LQR value) of the simulated
closed-loop trajectory, the one whose falls/saturation/strategy are reported.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pinbal.control.optimize import SILENT, Report, solve_push
from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import Controller, Simulation, feedback_controller, linear_controller, simulate
from pinbal.errors import InputError
from pinbal.files import atomic_write, write_json
from pinbal.model.body import Body
from pinbal.model.perturbation import check_push
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.solvers.augmented_lagrangian import violation
from pinbal.study.summary import Summary, summarise
from pinbal.study.trajectory_file import write_trajectory

CONTROLLERS = ("ddp", "lqr")


@dataclass(frozen=True)
class Run:
    """One push's closed loop: its problem, controller, simulation, gains and summary."""

    problem: BalanceProblem
    controller: str
    simulation: Simulation
    gains: np.ndarray  # (N, n, 2n) feedback gains used
    summary: Summary


def run_push(
    body: Body, push: float, controller: str = "ddp", settings: BalanceSettings = DEFAULT,
    report: Report = SILENT, jobs: int = 1,
) -> Run:
    """Solve (ddp, on ``jobs`` processes) or not (lqr), then simulate the controller on the
    nonlinear model; ``report`` gets the solve's lines and live status (``pinbal.control.optimize.Report``)."""
    started = time.perf_counter()
    check_push(push)
    if controller == "ddp":
        optimum = solve_push(body, push, settings, report, jobs)
        problem, solution = optimum.problem, optimum.solution
        gains = solution.K
        law = feedback_controller(solution.xs, solution.us, solution.K)
        details = {"seed": optimum.seed, "solves": optimum.solves, "converged": solution.converged,
                   "solver_reason": solution.reason, "optimized_cost": solution.cost,
                   "plan_violation": violation(problem, solution.xs, solution.us),
                   "iterations": int(solution.iterations)}
        if problem.contact is not None:
            details["plan_contact_violation"] = problem.contact.violation(solution.xs, solution.us)
    elif controller == "lqr":
        problem = BalanceProblem(body, push, settings)
        gains = np.broadcast_to(-problem.lqr.gain, (problem.horizon, body.nq, 2 * body.nq))
        law, details = linear_controller(problem.lqr.gain), {"iterations": 0}
    else:
        raise InputError(f"controller must be one of {CONTROLLERS}")
    sim = simulate(problem.dynamics, problem.x0, law, problem.horizon, contact=problem.contact)
    seconds = time.perf_counter() - started
    summary = summarise(problem, controller, sim, without_stops(problem, law, sim), **details, seconds=seconds)
    return Run(problem, controller, sim, np.asarray(gains), summary)


def without_stops(problem: BalanceProblem, law: Controller, sim: Simulation) -> Simulation | None:
    """For a closed loop that a stop caught, the same controller on the model without stops
    (does the stop save it?); None when no stop engaged."""
    if not sim.stops_reached:
        return None
    return simulate(problem.dynamics, problem.x0, law, problem.horizon, stops=False, contact=problem.contact)


def save_run(run: Run, folder: Path) -> None:
    """folder/trajectory.npz (``pinbal.study.trajectory_file``, with K) and folder/summary.json."""
    summary = run.summary.as_dict()
    atomic_write(folder / "trajectory.npz", lambda tmp: write_trajectory(tmp, run.simulation, summary, run.gains))
    write_json(folder / "summary.json", summary)
