"""Closed-loop simulation on the nonlinear model, with the joint limits as the body's hard stops.

Each step is the optimizer's step (``pinbal.dynamics``, semi-implicit Euler) plus the physical
limits: perfectly inelastic joint stops inside the step (``Dynamics.physical_step``). A plan keeps
its bounds with its own torques, so its own closed loop never reaches a stop and reproduces the
plan; any other controller (the LQR, a library policy) may be caught by a stop, and the
simulation reports it: ``stop_impulse`` (the sum of the stops' impulses |lambda|, N m s) and
``stops_reached`` (the joints whose stop engaged). The ankle has no stop (``pinbal.joint_stops``):
once it leaves its limits the body has tipped over the foot, and the simulation holds it there,
at rest on the ankle limit (it lies where it fell; the model has no ground to stop it otherwise).

"Falls" (one rule, used everywhere, on simulations and on optimized trajectories alike): the ankle
leaves its limits at some step, or at the end of the horizon some joint is more than
FALL_TOLERANCE from upright, or the trajectory diverged to a non-finite state. A balanced body is
back near upright.
"Saturated": the ankle torque reaches its limit (to 0.1 %) at some step.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from pinbal.body import Body
from pinbal.dynamics import Dynamics

FALL_TOLERANCE = 0.1  # rad
SATURATION_FRACTION = 0.999

Controller = Callable[[int, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Simulation:
    """A closed loop on the nonlinear model, with what the fall, saturation and stop rules say of it."""

    t: np.ndarray  # (N+1,)
    xs: np.ndarray  # (N+1, 2n)
    us: np.ndarray  # (N, n), the torques applied (clipped)
    falls: bool
    ankle_saturated: bool
    impulses: np.ndarray  # (N, n), the stops' impulses at each step (N m s)
    joint_names: tuple[str, ...]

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
        return self.xs[:, : self.us.shape[1]]

    @property
    def v(self) -> np.ndarray:
        """The joint velocities (N+1, n)."""
        return self.xs[:, self.us.shape[1] :]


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


def ankle_saturated(body: Body, us: np.ndarray) -> bool:
    """The saturation rule (module docstring) on the applied torques."""
    return bool(np.max(np.abs(us[:, 0])) >= SATURATION_FRACTION * body.tau_limit[0])


def simulate(dynamics: Dynamics, x0: np.ndarray, controller: Controller, steps: int, stops: bool = True) -> Simulation:
    """Run u_i = clip(controller(i, x_i)) from x0 for ``steps`` steps; ``stops=False`` leaves out
    the joint stops (the plan's model: what the closed loop would do without them)."""
    body, n = dynamics.body, dynamics.n
    xs = np.empty((steps + 1, 2 * n))
    us = np.empty((steps, n))
    impulses = np.zeros((steps, n))
    xs[0] = x0
    for i in range(steps):
        if tipped(body, xs[i]):  # fallen: it lies there, unactuated
            xs[i:] = np.concatenate((xs[i, :n], np.zeros(n)))
            xs[i:, 0] = np.clip(xs[i, 0], body.q_lower[0], body.q_upper[0])
            us[i:] = 0.0
            break
        us[i] = np.clip(controller(i, xs[i]), -body.tau_limit, body.tau_limit)
        if stops:
            xs[i + 1], impulses[i] = dynamics.physical_step(xs[i], us[i])
        else:
            xs[i + 1] = dynamics.step(xs[i], us[i])
    t = dynamics.dt * np.arange(steps + 1)
    return Simulation(t, xs, us, falls(body, xs), ankle_saturated(body, us), impulses, body.joint_names)


def feedback_controller(xs: np.ndarray, us: np.ndarray, K: np.ndarray) -> Controller:
    """The optimized trajectory's local law u = us_i + K_i (x - xs_i)."""
    return lambda i, x: us[i] + K[i] @ (x - xs[i])


def linear_controller(gain: np.ndarray) -> Controller:
    """u = -gain x (the LQR)."""
    return lambda i, x: -gain @ x
