"""The summary of one simulated closed loop (``Summary``), built by ``summarise`` alone, for
``pinbal solve``/``lqr`` (``pinbal.study.one_push``) and ``pinbal reproduce`` alike. Its fall rule
is ``pinbal.control.simulate.falls`` (a non-finite state falls).
"""
from __future__ import annotations

from dataclasses import MISSING, dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from pinbal.control.strategy import strategy_of

if TYPE_CHECKING:  # for the annotations only: pinbal.control.problem imports Pinocchio
    from pinbal.control.problem import BalanceProblem
    from pinbal.control.simulate import Simulation

FIRST_MOTION = 0.01  # rad


@dataclass(frozen=True)
class Summary:
    """One closed loop. ``cost`` is the paper's criterion (plus the terminal value) of the
    simulated trajectory; ``stop_impulse`` (N m s) and ``stops_reached`` say whether the body's
    stops caught the controller. The fields with a default are the controller's details (the
    optimizer's, the library's); ``as_dict`` leaves out those not given."""

    body: str
    push: float
    foot_scale: float
    controller: str
    cost: float
    falls: bool
    ankle_saturated: bool
    strategy: str
    stop_impulse: float
    stops_reached: list[str]
    joints: list[str]
    q_min: list[float]
    q_max: list[float]
    tau_peak: list[float]
    tau0: list[float]
    first_motion: list[int]
    horizon: float  # s
    velocity_weight: float
    seed: str | None = None  # the initial guess the optimum came from
    solves: int | None = None
    converged: bool | None = None
    solver_reason: str | None = None
    optimized_cost: float | None = None  # of the plan
    open_loop_cost: float | None = None  # of the plan, by the criterion of this problem
    open_loop_falls: bool | None = None
    plan_violation: float | None = None  # rad, the plan's largest bound violation
    iterations: int | None = None
    seconds: float | None = None
    library_trajectories: int | None = None
    distinct_knots_used: int | None = None
    falls_without_stops: bool | None = None  # only when a stop engaged: does the same law fall without stops?
    support: str | None = None  # "contact" when the foot is a real support (pinbal.model.contact); else the box
    friction: float | None = None
    cop_peak: float | None = None  # m from the ankle (signed), the centre of pressure farthest out
    fz_min: float | None = None  # N, the smallest normal force
    friction_peak: float | None = None  # the largest |Fx| / Fz
    contact_failure: str | None = None  # lifts, slips, tips: why no supported torque existed (a fall)
    plan_contact_violation: float | None = None  # the plan's largest contact constraint violation
    delay: float | None = None  # s, the loop's delay (pinbal.control.sensing); given with the noise when either is
    noise: list[float] | None = None  # rad, rad/s: the measurements' standard deviations
    noise_seed: int | None = None
    predict: bool | None = None  # the delay-aware controller (and plan)
    true_body: str | None = None  # the body simulated, when not the planning one (pinbal.model.model_error)
    push_duration: float | None = None  # s, of a push other than the paper's (pinbal.push_shape), with:
    push_profile: str | None = None  # rect, half-sine
    push_site: str | None = None  # LINK@HEIGHT; None: the URDF's push link
    push_angle: float | None = None  # degrees above the horizontal
    push_foresight: str | None = None  # known, reactive: what the controller knew of it (pinbal.settings.FORESIGHTS)

    def as_dict(self) -> dict:
        """The summary as a JSON object (a table row), in field order, details given only."""
        values = ((f.name, getattr(self, f.name)) for f in fields(self))
        return {name: value for name, value in values if value is not None}


SUMMARY_FIELDS = tuple(f.name for f in fields(Summary) if f.default is MISSING)  # every summary has them


def summarise(problem: BalanceProblem, controller: str, sim: Simulation, free: Simulation | None = None,
              **details) -> Summary:
    """The summary of the closed loop ``sim`` of ``problem``; ``free``: the same controller
    simulated without the joint stops (when a stop engaged), ``details``: Summary's detail fields."""
    body = problem.body
    if free is not None:
        details["falls_without_stops"] = bool(free.falls)
    if problem.contact is not None:  # the foot as a real support: its extremes over the closed loop
        details.update(support="contact", friction=problem.contact.friction, **problem.contact.extremes(sim))
    return Summary(
        body=body.source, push=float(problem.push), foot_scale=body.foot_scale, controller=controller,
        cost=problem.cost(sim.xs, sim.tau), falls=bool(sim.falls), ankle_saturated=sim.ankle_saturated,
        strategy=strategy_of(body.joint_roles, sim.q, problem.push, bool(sim.falls)),
        stop_impulse=sim.stop_impulse, stops_reached=sim.stops_reached, joints=list(body.joint_names),
        q_min=sim.q.min(axis=0).tolist(), q_max=sim.q.max(axis=0).tolist(),
        tau_peak=np.abs(sim.tau).max(axis=0).tolist(), tau0=sim.tau[0].tolist(), first_motion=first_motion(sim.q),
        horizon=problem.horizon * problem.dt, velocity_weight=problem.criterion.velocity_weight, **details,
    )


def first_motion(q: np.ndarray) -> list[int]:
    """Per joint, the sign of its first excursion beyond FIRST_MOTION rad (0: never)."""
    signs = []
    for column in q.T:
        beyond = np.flatnonzero(np.abs(column) > FIRST_MOTION)
        signs.append(int(np.sign(column[beyond[0]])) if len(beyond) else 0)
    return signs
