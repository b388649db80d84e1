"""The paper's one-step criterion, exactly as written (no factor 1/2):

    L(x, u) = T (wq |q|^2 + wv |v|^2 + wt |u|^2) = x'Qx + u'Ru.

wq = ANGLE_WEIGHT = 1, wt = TORQUE_WEIGHT = 0.002 (``pinbal.settings``); wv is the body's
(``pinbal.settings.BODY_SETTINGS``: 0 for the one- and two-link bodies, 1 for the four-link body).
The joint bounds are constraints of the optimization (``pinbal.control.problem``), not terms of L.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from pinbal.settings import ANGLE_WEIGHT, TORQUE_WEIGHT


@dataclass(frozen=True)
class Criterion:
    """Quadratic running cost of the paper with its first and second derivatives."""

    dt: float
    joints: int
    angle_weight: float = ANGLE_WEIGHT
    velocity_weight: float = 0.0
    torque_weight: float = TORQUE_WEIGHT

    @cached_property
    def state_weights(self) -> np.ndarray:
        """Diagonal of Q in L = x'Qx + u'Ru."""
        n = self.joints
        return self.dt * np.concatenate((np.full(n, self.angle_weight), np.full(n, self.velocity_weight)))

    @cached_property
    def torque_weights(self) -> np.ndarray:
        """Diagonal of R in L = x'Qx + u'Ru."""
        return np.full(self.joints, self.dt * self.torque_weight)

    def running_cost(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """L at each knot: shape (N,)."""
        return (xs**2) @ self.state_weights + (us**2) @ self.torque_weights

    def derivatives(self, xs: np.ndarray, us: np.ndarray):
        """lx (N, nx) = 2Qx, lu (N, nu) = 2Ru, lxx (N, nx, nx) = 2Q, luu (N, nu, nu) = 2R; lux is zero."""
        lx = 2.0 * xs * self.state_weights
        lu = 2.0 * us * self.torque_weights
        lxx = np.broadcast_to(np.diag(2.0 * self.state_weights), (len(xs), 2 * self.joints, 2 * self.joints))
        luu = np.broadcast_to(np.diag(2.0 * self.torque_weights), (len(us), self.joints, self.joints))
        return lx, lu, lxx, luu
