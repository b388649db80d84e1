"""The feed-forward step of box-DDP: a small box-constrained QP solved by proxsuite.

    minimise 0.5 k' H k + g' k   subject to   lower <= k <= upper.

KKT at the solution: H k + g + z = 0, z_i >= 0 where k_i = upper_i, z_i <= 0 where
k_i = lower_i, z_i = 0 where the bound is inactive.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import proxsuite

PRECISION = 1e-10
ACTIVE_MULTIPLIER = 1e-9  # |z| above this marks an active bound


@dataclass(frozen=True)
class BoxQPSolution:
    k: np.ndarray
    z: np.ndarray  # box multipliers
    clamped: np.ndarray  # bool mask: the rows held at a bound


def solve_box_qp(
    hessian: np.ndarray, gradient: np.ndarray, lower: np.ndarray, upper: np.ndarray,
    warm_start: np.ndarray | None = None,
) -> BoxQPSolution:
    """Solve the box QP; ``hessian`` must be positive definite."""
    n = len(gradient)
    qp = proxsuite.proxqp.dense.QP(n, 0, 0, True)
    qp.settings.eps_abs = PRECISION * max(1.0, float(np.abs(gradient).max()))  # relative to the problem's scale
    qp.settings.eps_rel = 0.0
    qp.settings.verbose = False
    if warm_start is not None:
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
    qp.init(hessian, gradient, None, None, None, None, None, lower, upper)
    if warm_start is not None:
        qp.solve(np.clip(warm_start, lower, upper), None, None)
    else:
        qp.solve()
    if qp.results.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
        raise ArithmeticError(f"box QP not solved: {qp.results.info.status}")
    k, z = np.clip(qp.results.x, lower, upper), np.array(qp.results.z)
    scale = 1.0 + np.abs(lower) + np.abs(upper)
    at_upper = (z > ACTIVE_MULTIPLIER) | (k >= upper - 1e-8 * scale)
    at_lower = (z < -ACTIVE_MULTIPLIER) | (k <= lower + 1e-8 * scale)
    k = np.where(at_upper, upper, np.where(at_lower, lower, k))  # exactly on the active bounds
    clamped = at_upper | at_lower
    k, z = _polish(hessian, gradient, k, z, clamped, lower, upper)
    return BoxQPSolution(k=k, z=z, clamped=clamped)


def _polish(hessian, gradient, k, z, clamped, lower, upper):
    """Solve the equality-constrained QP of proxsuite's active set exactly:
    k_free = -H_ff^-1 (g_f + H_fc k_c), z = -(H k + g) on the clamped rows. Kept only if the free
    rows stay inside the box and the multipliers keep their signs."""
    free = ~clamped
    polished = k.copy()
    if free.any():
        rhs = gradient[free] + hessian[np.ix_(free, clamped)] @ k[clamped]
        polished[free] = -np.linalg.solve(hessian[np.ix_(free, free)], rhs)
    multipliers = np.where(clamped, -(hessian @ polished + gradient), 0.0)
    signs_ok = np.all(multipliers[clamped & (k >= upper)] >= 0) and np.all(multipliers[clamped & (k <= lower)] <= 0)
    inside = np.all(polished[free] >= lower[free]) and np.all(polished[free] <= upper[free])
    return (polished, multipliers) if inside and signs_ok else (k, z)
