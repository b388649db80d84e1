"""Closed-loop simulation on the nonlinear model, with the joint limits as hard stops.

Each step is the optimizer's own step (``pinbal.dynamics``): semi-implicit Euler with perfectly
inelastic joint stops inside it, so a closed loop on an optimized trajectory's own feedback law
reproduces that trajectory.

"Falls" (one rule, used everywhere): at the end of the simulated horizon some joint is more than
FALL_TOLERANCE from upright. A balanced body is back near upright; a fallen one rests on its stops.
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
    t: np.ndarray  # (N+1,)
    xs: np.ndarray  # (N+1, 2n)
    us: np.ndarray  # (N, n), the torques applied (clipped)
    falls: bool
    ankle_saturated: bool

    @property
    def q(self) -> np.ndarray:
        return self.xs[:, : self.us.shape[1]]

    @property
    def v(self) -> np.ndarray:
        return self.xs[:, self.us.shape[1] :]


def falls(body: Body, xs: np.ndarray) -> bool:
    """The fall rule on a state trajectory."""
    return bool(np.max(np.abs(xs[-1, : body.nq])) > FALL_TOLERANCE)


def ankle_saturated(body: Body, us: np.ndarray) -> bool:
    return bool(np.max(np.abs(us[:, 0])) >= SATURATION_FRACTION * body.tau_limit[0])


def simulate(dynamics: Dynamics, x0: np.ndarray, controller: Controller, steps: int) -> Simulation:
    """Run u_i = clip(controller(i, x_i)) from x0 for ``steps`` steps."""
    body, n = dynamics.body, dynamics.n
    xs = np.empty((steps + 1, 2 * n))
    us = np.empty((steps, n))
    xs[0] = x0
    for i in range(steps):
        us[i] = np.clip(controller(i, xs[i]), -body.tau_limit, body.tau_limit)
        xs[i + 1] = dynamics.step(xs[i], us[i])
    t = dynamics.dt * np.arange(steps + 1)
    return Simulation(t, xs, us, falls(body, xs), ankle_saturated(body, us))


def feedback_controller(xs: np.ndarray, us: np.ndarray, K: np.ndarray) -> Controller:
    """The optimized trajectory's local law u = us_i + K_i (x - xs_i)."""
    return lambda i, x: us[i] + K[i] @ (x - xs[i])


def linear_controller(gain: np.ndarray) -> Controller:
    """u = -gain x (the LQR)."""
    return lambda i, x: -gain @ x
