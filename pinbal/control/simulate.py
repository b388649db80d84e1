"""Closed-loop simulation on the nonlinear model, with the joint limits as the body's hard stops.

Each step is the optimizer's step (``pinbal.model.dynamics``, semi-implicit Euler) plus the physical
limits: perfectly inelastic joint stops inside the step (``Dynamics.physical_step``). A plan keeps
its bounds with its own torques, so its own closed loop never reaches a stop and reproduces the
plan; any other controller (the LQR, a library policy) may be caught by a stop, and the
simulation reports it: ``stop_impulse`` (the sum of the stops' impulses |lambda|, N m s) and
``stops_reached`` (the joints whose stop engaged). The ankle has no stop (``pinbal.model.joint_stops``):
once it leaves its limits the body has tipped over the foot, and the simulation holds it there,
at rest on the ankle limit (it lies where it fell; the model has no ground to stop it otherwise).

"Falls" (one rule, used everywhere, on simulations and on optimized trajectories alike): the ankle
leaves its limits at some step, or at the end of the horizon some joint is more than
FALL_TOLERANCE from upright, or the trajectory diverged to a non-finite state. A balanced body is
back near upright.
"Saturated": the ankle torque reaches its limit (to 0.1 %) at some step; with the contact, the
centre of pressure reaches the toe or the heel (to 0.1 % of the distance from the ankle).

With the foot as a real support (``contact``, ``pinbal.model.contact``), each step's commanded torque
(clipped to the box) is projected onto the torques whose ground wrench keeps the contact (the
solver's QP, ``pinbal.solvers.qp.project``). A state where no such torque exists is a fall, and
the simulation stops there (the model no longer holds), its ``contact_failure`` naming why: the
foot lifts (Fz >= Fz_min cannot hold), slips (|Fx| <= mu Fz) or tips (the CoP leaves the sole).
The ground wrench applied at each step is kept (``wrenches``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from pinbal.model.body import Body
from pinbal.model.contact import REASONS, Contact
from pinbal.model.dynamics import Dynamics
from pinbal.model.push_force import PushForce
from pinbal.solvers.qp import InfeasibleQP, project

FALL_TOLERANCE = 0.1  # rad
SATURATION_FRACTION = 0.999

Controller = Callable[[int, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Simulation:
    """A closed loop on the nonlinear model, with what the fall, saturation and stop rules say of it:
    the times t (s), the states xs = (q, v) and the torques tau applied, as in the trajectory file
    (``pinbal.study.trajectory_file``)."""

    t: np.ndarray  # (N+1,)
    xs: np.ndarray  # (N+1, 2n), the states (q, v): rad, rad/s
    tau: np.ndarray  # (N, n), the torques applied (clipped), N m; tau[i] acts over [t_i, t_i+1)
    falls: bool
    ankle_saturated: bool
    impulses: np.ndarray  # (N, n), the stops' impulses at each step (N m s)
    joint_names: tuple[str, ...]
    wrenches: np.ndarray | None = None  # (N, 3) ground wrench (Fx, Fz, My) with the contact support
    contact_failure: str | None = None  # "lifts", "slips", "tips" or "slips+tips": no feasible torque

    @property
    def stop_impulse(self) -> float:
        """Sum of the stops' impulses |lambda| over steps and joints (N m s)."""
        return float(np.sum(np.abs(self.impulses)))

    @property
    def stops_reached(self) -> list[str]:
        """The joints whose stop engaged at some step."""
        return [name for name, hit in zip(self.joint_names, np.any(self.impulses != 0.0, axis=0)) if hit]

    @property
    def q(self) -> np.ndarray:
        """The joint angles (N+1, n)."""
        return self.xs[:, : self.tau.shape[1]]

    @property
    def v(self) -> np.ndarray:
        """The joint velocities (N+1, n)."""
        return self.xs[:, self.tau.shape[1] :]


def tipped(body: Body, xs: np.ndarray) -> bool:
    """The ankle is past its limits in some state of ``xs`` (one state or a trajectory): the body
    has tipped over the foot."""
    ankle = xs[..., 0]
    return bool(np.any((ankle < body.q_lower[0]) | (ankle > body.q_upper[0])))


def falls(body: Body, xs: np.ndarray) -> bool:
    """The fall rule on a state trajectory (module docstring)."""
    if not np.all(np.isfinite(xs)):
        return True
    return tipped(body, xs) or bool(np.max(np.abs(xs[-1, : body.nq])) > FALL_TOLERANCE)


def ankle_saturated(body: Body, tau: np.ndarray) -> bool:
    """The saturation rule (module docstring) on the applied torques tau (N, n)."""
    return bool(np.max(np.abs(tau[:, 0])) >= SATURATION_FRACTION * body.tau_limit[0])


def cop_saturated(contact: Contact, wrenches: np.ndarray) -> bool:
    """The centre of pressure of some applied wrench reaches the toe or the heel (to 0.1 %)."""
    cop = np.array([contact.centre_of_pressure(w) for w in wrenches if np.all(np.isfinite(w))])
    sole = contact.sole
    return bool(np.any(cop >= SATURATION_FRACTION * sole.toe) or np.any(cop <= SATURATION_FRACTION * sole.heel))


def simulate(dynamics: Dynamics, x0: np.ndarray, controller: Controller, steps: int, stops: bool = True,
             contact: Contact | None = None, push: PushForce | None = None) -> Simulation:
    """Run tau_i = clip(controller(i, x_i)) from x0 for ``steps`` steps; ``stops=False`` leaves out
    the joint stops (the plan's model: what the closed loop would do without them); ``contact``:
    the foot as a real support (the module docstring); ``push``: the force of a push that lasts,
    acting beside the torques (``pinbal.model.push_force``; ``tau`` keeps the torques alone)."""
    body, n = dynamics.body, dynamics.n
    lower, upper = (-body.tau_limit, body.tau_limit) if contact is None else (contact.u_lower, contact.u_upper)
    xs = np.empty((steps + 1, 2 * n))
    tau = np.zeros((steps, n))
    impulses = np.zeros((steps, n))
    wrenches = None if contact is None else np.full((steps, 3), np.nan)
    failure = None
    xs[0] = x0
    for i in range(steps):
        if tipped(body, xs[i]):  # fallen: it lies there, unactuated
            xs[i:] = np.concatenate((xs[i, :n], np.zeros(n)))
            xs[i:, 0] = np.clip(xs[i, 0], body.q_lower[0], body.q_upper[0])
            break
        tau[i] = np.clip(controller(i, xs[i]), lower, upper)
        if contact is not None:
            tau[i], failure = supported_torque(contact, xs[i], tau[i])
            if failure is not None:  # the foot leaves its support: the model ends here
                xs[i + 1:] = xs[i]
                break
            wrenches[i] = contact.wrench(xs[i, :n], xs[i, n:], tau[i])
        acting = tau[i] if push is None else tau[i] + push.torque(i, xs[i, :n])
        if stops:
            xs[i + 1], impulses[i] = dynamics.physical_step(xs[i], acting)
        else:
            xs[i + 1] = dynamics.step(xs[i], acting)
    t = dynamics.dt * np.arange(steps + 1)
    saturated = ankle_saturated(body, tau) if contact is None else cop_saturated(contact, wrenches)
    return Simulation(t, xs, tau, falls(body, xs) or failure is not None, saturated, impulses,
                      body.joint_names, wrenches, failure)


def supported_torque(contact: Contact, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, str | None]:
    """The torque nearest to u (in the box) that keeps the contact at x, and None; or u and the
    reason when none exists, the first of: "lifts" (no torque gives Fz >= Fz_min), "slips" (none
    also keeps |Fx| <= mu Fz), "tips" (none also keeps the CoP on the sole), "slips+tips"."""
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        return u, None  # a diverged closed loop: non-finite, it counts as falling (``pinbal.study.summary``)
    C, d = contact.constraint(x)
    if np.all(C @ u <= d):
        return u, None
    try:
        return project(u, contact.u_lower, contact.u_upper, C, d), None
    except InfeasibleQP:
        pass
    reasons = np.array(REASONS)
    for reason in ("lifts", "slips", "tips"):
        rows = (reasons == "lifts") | (reasons == reason)
        try:
            project(u, contact.u_lower, contact.u_upper, C[rows], d[rows])
        except InfeasibleQP:
            return u, reason
    return u, "slips+tips"


def feedback_controller(xs: np.ndarray, us: np.ndarray, K: np.ndarray) -> Controller:
    """The optimized trajectory's local law tau = us_i + K_i (x - xs_i), of the plan's states xs,
    torques us (the solver's name for them) and gains K."""
    return lambda i, x: us[i] + K[i] @ (x - xs[i])


def linear_controller(gain: np.ndarray) -> Controller:
    """u = -gain x (the LQR)."""
    return lambda i, x: -gain @ x
