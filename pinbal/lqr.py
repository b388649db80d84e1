"""LQR of the paper's criterion, linearised at upright in the same discretisation.

With x+ ~ A x + B u at (x, u) = (0, 0) and L = x'Qx + u'Ru, the infinite-horizon optimum is
u = -G x, with P from the discrete algebraic Riccati equation

    P = Q + A'PA - A'PB (R + B'PB)^-1 B'PA,    G = (R + B'PB)^-1 B'PA,

and cost-to-go x'Px (no factor 1/2, as the criterion). The baseline controller clips u to the
torque limits.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from pinbal.criterion import Criterion
from pinbal.dynamics import Dynamics


@dataclass(frozen=True)
class LQR:
    """The linearisation x+ = A x + B u, the value x'Px and the gain G of u = -G x."""

    A: np.ndarray
    B: np.ndarray
    P: np.ndarray  # value x'Px
    gain: np.ndarray  # u = -gain x


def upright_lqr(dynamics: Dynamics, criterion: Criterion) -> LQR:
    """DARE solution of the criterion linearised at upright."""
    n = dynamics.n
    fx, fu = dynamics.jacobians(np.zeros((1, 2 * n)), np.zeros((1, n)))
    A, B = fx[0], fu[0]
    Q = np.diag(criterion.state_weights)
    R = np.diag(criterion.torque_weights)
    P = solve_discrete_are(A, B, Q, R)
    P = 0.5 * (P + P.T)
    gain = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return LQR(A=A, B=B, P=P, gain=gain)
