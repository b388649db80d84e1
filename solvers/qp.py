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
    qp.settings.eps_abs = PRECISION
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
    k = np.clip(qp.results.x, lower, upper)
    scale = 1.0 + np.abs(lower) + np.abs(upper)
    clamped = (k <= lower + 1e-8 * scale) | (k >= upper - 1e-8 * scale)
    return BoxQPSolution(k=k, z=np.array(qp.results.z), clamped=clamped)
