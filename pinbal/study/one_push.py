"""One push, one controller: optimize (or not), simulate closed loop, summarise, save.

The summary's ``cost`` is the paper's criterion (plus the terminal LQR value) of the simulated
closed-loop trajectory, the one whose falls/saturation/strategy are reported.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from pinbal.control.optimize import SILENT, Optimum, Report, solve_push
from pinbal.control.problem import BalanceProblem
from pinbal.control.sensing import IDEAL, Sensing, sensed
from pinbal.control.simulate import Controller, Simulation, feedback_controller, linear_controller, simulate
from pinbal.errors import InputError
from pinbal.files import atomic_write, write_json
from pinbal.model.body import Body
from pinbal.model.contact import Contact
from pinbal.model.dynamics import Dynamics
from pinbal.model.perturbation import check_push, pushed_state
from pinbal.model.push_force import PushForce
from pinbal.push_shape import IMPULSE
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.solvers.augmented_lagrangian import violation
from pinbal.solvers.boxddp import Solution
from pinbal.study.controller_names import CONTROLLERS, LIBRARY_CONTROLLERS
from pinbal.study.library import LibraryPolicy, library_policy
from pinbal.study.library_file import find_library
from pinbal.study.summary import Summary, summarise
from pinbal.study.trajectory_file import write_trajectory


@dataclass(frozen=True)
class Run:
    """One push's closed loop: its problem, controller, simulation, gains and summary."""

    problem: BalanceProblem
    controller: str
    simulation: Simulation
    gains: np.ndarray  # (N, n, 2n) feedback gains used
    summary: Summary
    plan: Optimum | None = None  # ddp's: the plan the law follows


def run_push(
    body: Body, push: float, controller: str = "ddp", settings: BalanceSettings = DEFAULT,
    report: Report = SILENT, jobs: int = 1, sensing: Sensing = IDEAL, true_body: Body | None = None,
    start: tuple[float, Solution] | None = None, library: Path | None = None,
) -> Run:
    """Solve (ddp, on ``jobs`` processes) or not (lqr, or the nearest-knot policy of the library
    that ``pinbal library`` wrote under the folder ``library``: ``library_loo`` without the push's
    own trajectory), then simulate the controller on the nonlinear model; ``report`` gets the
    solve's lines and live status (``pinbal.control.optimize.Report``).
    ``sensing``: the loop's delay and noise (``pinbal.control.sensing``; with ``predict`` and a delay,
    ddp's plan is the delay-aware one, ``settings.plan_delay``); ``true_body``: the body the
    simulation runs on, when it is not ``body`` (``pinbal.model.model_error``); ``start``: ddp's
    ladder climbs from this balanced (push, plan) of the same settings (``solve_push``)."""
    started = time.perf_counter()
    problem, law, gains, details, plan = _controller(body, push, controller, settings, report, jobs, sensing, start,
                                                     library)
    return replace(_closed_loop(problem, controller, law, gains, details, sensing, true_body, started), plan=plan)


def run_trials(
    body: Body, push: float, controller: str, settings: BalanceSettings, sensing: Sensing, trials: int,
    report: Report = SILENT, jobs: int = 1, true_body: Body | None = None,
    start: tuple[float, Solution] | None = None, library: Path | None = None,
) -> tuple[list[Summary], Optimum | None]:
    """``run_push``'s summaries of ``trials`` closed loops of one controller (one plan), behind
    ``sensing`` with the noise seeds ``sensing.seed``, ``sensing.seed`` + 1, ..., and ddp's plan."""
    started = time.perf_counter()
    problem, law, gains, details, plan = _controller(body, push, controller, settings, report, jobs, sensing, start,
                                                     library)
    return [_closed_loop(problem, controller, law, gains, details, replace(sensing, seed=sensing.seed + trial),
                         true_body, started).summary for trial in range(trials)], plan


def _controller(body: Body, push: float, controller: str, settings: BalanceSettings, report: Report, jobs: int,
                sensing: Sensing, start: tuple[float, Solution] | None, library: Path | None):
    """(the push's problem, the law, its gains, the summary's details, ddp's plan) of ``run_push``."""
    check_push(push)
    problem = BalanceProblem(body, push, settings)  # the push's own: its cost and horizon summarise the loop
    coast = sensing.delay_steps(problem.dt) if sensing.predict else 0
    if controller == "ddp":
        optimum = solve_push(body, push, replace(settings, plan_delay=coast * problem.dt), report, jobs, start)
        plan, solution = optimum.problem, optimum.solution
        gains = np.concatenate((np.zeros((coast, *solution.K.shape[1:])), solution.K))
        law = shifted(feedback_controller(solution.xs, solution.us, solution.K), coast)
        details = {"seed": optimum.seed, "solves": optimum.solves, "converged": solution.converged,
                   "solver_reason": solution.reason, "optimized_cost": solution.cost,
                   "plan_violation": violation(plan, solution.xs, solution.us),
                   "iterations": int(solution.iterations)}
        if plan.contact is not None:
            details["plan_contact_violation"] = plan.contact.violation(solution.xs, solution.us)
    elif controller == "lqr":
        gains = np.broadcast_to(-problem.lqr.gain, (problem.horizon, body.nq, 2 * body.nq))
        law, details, optimum = linear_controller(problem.lqr.gain), {"iterations": 0}, None
    elif controller in LIBRARY_CONTROLLERS:
        if library is None:
            raise InputError(f"--controller {controller} needs --library OUT, the folder pinbal library wrote")
        law = library_policy(find_library(library, body, 1 if push > 0 else -1, settings), push,
                             leave_out=controller == "library_loo")
        gains, details, optimum = None, {"iterations": 0, "library_trajectories": law.trajectories}, None
    else:
        raise InputError(f"controller must be one of {CONTROLLERS}")
    if settings.push_shape != IMPULSE:
        details.update(settings.push_shape.as_dict(), push_foresight=settings.foresight)
    return problem, law, gains, details, optimum


def _closed_loop(problem: BalanceProblem, controller: str, law: Controller, gains, details: dict, sensing: Sensing,
                 true_body: Body | None, started: float) -> Run:
    """The law's closed loop behind ``sensing`` on ``true_body``, summarised (``run_push``)."""
    loop = ClosedLoop(problem, law, sensing, true_body)
    first = len(law.chosen) if isinstance(law, LibraryPolicy) else 0
    sim = loop.simulate()
    if isinstance(law, LibraryPolicy):  # the gains of the knots this loop chose
        chosen = law.chosen[first:]
        gains, details = law.gains(chosen, problem.horizon), dict(details, distinct_knots_used=len(set(chosen)))
    details = dict(details, **({} if sensing.ideal else sensing.as_dict()))
    if true_body is not None:
        details["true_body"] = true_body.name
    seconds = time.perf_counter() - started
    summary = summarise(problem, controller, sim, loop.without_stops(sim), **details, seconds=seconds)
    return Run(problem, controller, sim, np.asarray(gains), summary)


def shifted(law: Controller, knots: int) -> Controller:
    """The law of a plan that starts ``knots`` steps after the push (a delay-aware plan), on the
    push's clock."""
    return law if knots == 0 else (lambda k, x: law(k - knots, x))


@dataclass(frozen=True)
class ClosedLoop:
    """A law on the push's problem, behind ``sensing``, simulated on ``true_body`` (None: the
    problem's own body) from the state the push gives it."""

    problem: BalanceProblem
    law: Controller
    sensing: Sensing = IDEAL
    true_body: Body | None = None

    def simulate(self, stops: bool = True) -> Simulation:
        """The closed loop with the joint stops, or without (does a stop save it?)."""
        problem, body, shape = self.problem, self.true_body, self.problem.settings.push_shape
        if body is None:
            dynamics, x0, contact = problem.dynamics, problem.x0, problem.contact
        else:
            dynamics, x0 = Dynamics(body, problem.dt), pushed_state(body, problem.push, shape)
            contact = None if problem.contact is None else Contact(body, problem.contact.friction)
        push = PushForce.of(body or problem.body, problem.push, shape, problem.dt)  # known to the law or not
        controller = sensed(self.law, self.sensing, problem.dynamics, problem.horizon, problem.u_lower,
                            problem.u_upper, problem.push_force)
        return simulate(dynamics, x0, controller, problem.horizon, stops=stops, contact=contact, push=push)

    def without_stops(self, sim: Simulation) -> Simulation | None:
        """For a loop ``sim`` that a stop caught, the same loop without stops; None when no stop engaged."""
        return self.simulate(stops=False) if sim.stops_reached else None


def save_run(run: Run, folder: Path) -> None:
    """folder/trajectory.npz (``pinbal.study.trajectory_file``, with K) and folder/summary.json."""
    summary = run.summary.as_dict()
    atomic_write(folder / "trajectory.npz", lambda tmp: write_trajectory(tmp, run.simulation, summary, run.gains))
    write_json(folder / "summary.json", summary)
