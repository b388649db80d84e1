"""The paper's one-step criterion, exactly as written (no factor 1/2), plus soft joint limits:

    L(x, u) = T (wq |q|^2 + wv |v|^2 + wt |u|^2)
            + T wl (|max(0, q - (q_upper - m))|^2 + |max(0, (q_lower + m) - q)|^2).

wq = 1, wt = 0.002; wv = 0 for the one- and two-link bodies and 1 for the four-link body.
The joint limits are hard stops in the dynamics (``pinbal.joint_stops``), so no trajectory leaves
them. The soft-limit term (wl = LIMIT_WEIGHT, from LIMIT_MARGIN = m inside each limit) keeps an
optimized trajectory from resting on a stop, where the dynamics are not differentiable and DDP
stalls (its quadratic model predicts reductions that the stop does not give). It is zero for a
trajectory that keeps m away from the limits; the paper soft-constrains its shoulder limit too.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ANGLE_WEIGHT = 1.0
TORQUE_WEIGHT = 0.002
LIMIT_WEIGHT = 1.0e5
LIMIT_MARGIN = 1.0e-3  # rad


def default_velocity_weight(body_name: str) -> float:
    """The paper penalises joint velocities on the four-link body only."""
    return 1.0 if body_name == "four_link" else 0.0


@dataclass(frozen=True)
class Criterion:
    """Quadratic running cost of the paper with its first and (exact) second derivatives."""

    dt: float
    q_lower: np.ndarray
    q_upper: np.ndarray
    angle_weight: float = ANGLE_WEIGHT
    velocity_weight: float = 0.0
    torque_weight: float = TORQUE_WEIGHT
    limit_weight: float = LIMIT_WEIGHT

    @property
    def state_weights(self) -> np.ndarray:
        """Diagonal of Q in L = x'Qx + u'Ru (paper's terms only)."""
        n = len(self.q_lower)
        return self.dt * np.concatenate((np.full(n, self.angle_weight), np.full(n, self.velocity_weight)))

    @property
    def torque_weights(self) -> np.ndarray:
        """Diagonal of R in L = x'Qx + u'Ru."""
        return np.full(len(self.q_lower), self.dt * self.torque_weight)

    def paper_cost(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """The paper's L at each knot, without the joint-limit term: shape (N,)."""
        return (xs**2) @ self.state_weights + (us**2) @ self.torque_weights

    @property
    def soft_lower(self) -> np.ndarray:
        return self.q_lower + LIMIT_MARGIN

    @property
    def soft_upper(self) -> np.ndarray:
        return self.q_upper - LIMIT_MARGIN

    def _violation(self, xs: np.ndarray) -> np.ndarray:
        q = xs[:, : len(self.q_lower)]
        return np.maximum(q - self.soft_upper, 0.0) + np.minimum(q - self.soft_lower, 0.0)

    def running_cost(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """L at each knot, joint-limit term included: shape (N,)."""
        penalty = self.dt * self.limit_weight * np.sum(self._violation(xs) ** 2, axis=1)
        return self.paper_cost(xs, us) + penalty

    def derivatives(self, xs: np.ndarray, us: np.ndarray):
        """lx (N, nx), lu (N, nu), lxx (N, nx, nx), luu (N, nu, nu) of L; lux is zero."""
        n = len(self.q_lower)
        violation = self._violation(xs)
        wl = self.dt * self.limit_weight
        lx = 2.0 * xs * self.state_weights
        lx[:, :n] += 2.0 * wl * violation
        lu = 2.0 * us * self.torque_weights
        hessian_diag = np.tile(2.0 * self.state_weights, (len(xs), 1))
        hessian_diag[:, :n] += 2.0 * wl * (violation != 0.0)
        lxx = hessian_diag[:, :, None] * np.eye(2 * n)
        luu = np.broadcast_to(np.diag(2.0 * self.torque_weights), (len(us), n, n))
        return lx, lu, lxx, luu
