"""LQR of the paper's criterion, linearised at upright in the same discretisation.

With x+ ~ A x + B u at (x, u) = (0, 0) and L = x'Qx + u'Ru, the infinite-horizon optimum is
u = -G x, with P from the discrete algebraic Riccati equation

    P = Q + A'PA - A'PB (R + B'PB)^-1 B'PA,    G = (R + B'PB)^-1 B'PA,

and cost-to-go x'Px (no factor 1/2, as the criterion). The baseline controller clips u to the
torque limits.

Every ``BalanceProblem`` (each rung of a ladder, each random start) needs the LQR of its body and
settings; the Riccati equation is solved once a process for each (A, B, Q, R) and the result
reused (scipy's ``solve_discrete_are`` took 16-40 ms a call here, a small push's whole solve).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

from pinbal.control.criterion import Criterion
from pinbal.model.dynamics import Dynamics


@dataclass(frozen=True)
class LQR:
    """The linearisation x+ = A x + B u, the value x'Px and the gain G of u = -G x."""

    A: np.ndarray
    B: np.ndarray
    P: np.ndarray  # value x'Px
    gain: np.ndarray  # u = -gain x


_SOLVED: dict[bytes, LQR] = {}  # the LQRs of this process, by the bytes of (A, B, Q, R)


def upright_lqr(dynamics: Dynamics, criterion: Criterion) -> LQR:
    """DARE solution of the criterion linearised at upright (solved once for the same A, B, Q, R)."""
    n = dynamics.n
    fx, fu = dynamics.jacobians(np.zeros((1, 2 * n)), np.zeros((1, n)))
    A, B = fx[0], fu[0]
    Q = np.diag(criterion.state_weights)
    R = np.diag(criterion.torque_weights)
    key = b"".join(np.ascontiguousarray(a).tobytes() for a in (A, B, Q, R))
    if key not in _SOLVED:
        _SOLVED[key] = _solve(A, B, Q, R)
    return _SOLVED[key]


def _solve(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> LQR:
    """P of the discrete algebraic Riccati equation and the gain G (module docstring)."""
    P = solve_discrete_are(A, B, Q, R)
    P = 0.5 * (P + P.T)
    gain = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    arrays = [np.array(a) for a in (A, B, P, gain)]
    for a in arrays:
        a.flags.writeable = False  # shared by every problem of these settings
    return LQR(*arrays)
