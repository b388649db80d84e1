"""The feed-forward step of box-DDP: a small box-constrained QP.

    minimise 0.5 k' H k + g' k   subject to   lower <= k <= upper.

KKT at the solution: H k + g + z = 0, z_i >= 0 where k_i = upper_i, z_i <= 0 where
k_i = lower_i, z_i = 0 where the bound is inactive.

An active set fixes the solution: the clamped rows sit on their bounds, the free rows solve
H_ff k_f = -(g_f + H_fc k_c), and z = -(H k + g) on the clamped rows. ``solve_box_qp`` first
tries the active set of the unconstrained minimiser -H^-1 g (the rows it puts outside the box),
which is the solution whenever its KKT conditions hold (checked exactly); otherwise proxsuite's
dense QP solves the problem and its active set is polished the same way.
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
    free_minimum = -np.linalg.solve(hessian, gradient)
    side = np.where(free_minimum > upper, 1, np.where(free_minimum < lower, -1, 0))
    solution = _on_active_set(hessian, gradient, side, lower, upper)
    if solution is not None:
        return solution
    return _proxsuite(hessian, gradient, lower, upper, warm_start)


def _on_active_set(hessian, gradient, side, lower, upper) -> BoxQPSolution | None:
    """The KKT point of the active set ``side`` (-1 lower, +1 upper, 0 free), or None when it
    violates the KKT conditions (a free row outside the box, a multiplier of the wrong sign)."""
    clamped, free = side != 0, side == 0
    k = np.where(side > 0, upper, np.where(side < 0, lower, 0.0))
    if free.any():
        rhs = gradient[free] + hessian[np.ix_(free, clamped)] @ k[clamped]
        k[free] = -np.linalg.solve(hessian[np.ix_(free, free)], rhs)
    z = np.where(clamped, -(hessian @ k + gradient), 0.0)
    signs_ok = np.all(z[side > 0] >= 0.0) and np.all(z[side < 0] <= 0.0)
    inside = np.all(k[free] >= lower[free]) and np.all(k[free] <= upper[free])
    return BoxQPSolution(k=k, z=z, clamped=clamped) if signs_ok and inside else None


def _proxsuite(hessian, gradient, lower, upper, warm_start) -> BoxQPSolution:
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
    side = np.where(at_upper, 1, np.where(at_lower, -1, 0))
    polished = _on_active_set(hessian, gradient, side, lower, upper)
    if polished is not None:
        return polished
    k = np.where(at_upper, upper, np.where(at_lower, lower, k))  # exactly on the active bounds
    return BoxQPSolution(k=k, z=z, clamped=side != 0)
