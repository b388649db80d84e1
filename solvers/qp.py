"""The feed-forward step of box-DDP: a small box-constrained QP.

    minimise 0.5 k' H k + g' k   subject to   lower <= k <= upper.

KKT at the solution: H k + g + z = 0, z_i >= 0 where k_i = upper_i, z_i <= 0 where
k_i = lower_i, z_i = 0 where the bound is inactive.

An active set fixes the solution: the clamped rows sit on their bounds, the free rows solve
H_ff k_f = -(g_f + H_fc k_c) (Cholesky: H_ff is a principal block of a positive definite H), and
z = -(H k + g) on the clamped rows. ``solve_box_qp`` first tries the active set of the
unconstrained minimiser -H^-1 g (the rows it puts outside the box), which is the solution whenever
its KKT conditions hold (checked exactly). Otherwise, for up to ENUMERATED_ROWS controls, it tries
every other active set (``kkt_by_enumeration``, 3^n - 1 of them at most): H is positive definite,
so the QP has one solution and exactly the active sets that describe it pass the check. Beyond
that size, or when rounding lets no set pass (a degenerate tie), ``solve_box_qp_proxsuite``:
proxsuite's dense QP solves the problem and its active set is polished the same way.

The active-set step and its small Cholesky factorisations are compiled (numba, cached on disk):
box-DDP's backward pass calls them at every knot from its own compiled loop.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import proxsuite
from numba import njit

from pinbal.solvers.errors import BoxQPNotSolved, NonFiniteInput

PRECISION = 1e-10
ACTIVE_MULTIPLIER = 1e-9  # |z| above this marks an active bound
ENUMERATED_ROWS = 5  # up to 3^5 - 1 = 242 active sets tried before proxsuite


@dataclass(frozen=True)
class BoxQPSolution:
    """The minimiser k, the bound multipliers z and which bounds are active."""

    k: np.ndarray
    z: np.ndarray  # box multipliers
    clamped: np.ndarray  # bool mask: the rows held at a bound


@njit(cache=True)
def cholesky(a, rows, factor):
    """Lower Cholesky factor L of the principal block a[rows, rows] (its lower triangle read) into
    factor[:m, :m], m = len(rows). False when a pivot is not positive; as LAPACK's potf2 in
    OpenBLAS, a NaN pivot passes (and spreads NaN)."""
    m = len(rows)
    for j in range(m):
        for i in range(j, m):
            s = a[rows[i], rows[j]]
            for p in range(j):
                s -= factor[i, p] * factor[j, p]
            if i == j:
                if s <= 0.0:
                    return False
                factor[j, j] = np.sqrt(s)
            else:
                factor[i, j] = s / factor[j, j]
    return True


@njit(cache=True)
def cholesky_solve(factor, b):
    """Solve L L' X = b in place, L = factor[:m, :m], b (m, c)."""
    m, c = b.shape
    for col in range(c):
        for i in range(m):
            s = b[i, col]
            for p in range(i):
                s -= factor[i, p] * b[p, col]
            b[i, col] = s / factor[i, i]
        for i in range(m - 1, -1, -1):
            s = b[i, col]
            for p in range(i + 1, m):
                s -= factor[p, i] * b[p, col]
            b[i, col] = s / factor[i, i]


@njit(cache=True)
def kkt_point(hessian, gradient, side, lower, upper, k, z):
    """Fill k, z with the KKT point of the active set ``side`` (-1 lower, +1 upper, 0 free); False
    when it violates the KKT conditions (a free row outside the box, a multiplier of the wrong
    sign) or H_ff is not numerically positive definite."""
    n = len(gradient)
    free = np.flatnonzero(side == 0)
    for i in range(n):
        k[i] = upper[i] if side[i] > 0 else (lower[i] if side[i] < 0 else 0.0)
    m = len(free)
    if m > 0:
        rhs = np.empty((m, 1))
        for a in range(m):
            s = gradient[free[a]]
            for j in range(n):
                if side[j] != 0:
                    s += hessian[free[a], j] * k[j]
            rhs[a, 0] = s
        factor = np.empty((m, m))
        if not cholesky(hessian, free, factor):
            return False
        cholesky_solve(factor, rhs)
        for a in range(m):
            k[free[a]] = -rhs[a, 0]
    ok = True
    for i in range(n):
        if side[i] == 0:
            z[i] = 0.0
            if not (k[i] >= lower[i] and k[i] <= upper[i]):
                ok = False
        else:
            s = gradient[i]
            for j in range(n):
                s += hessian[i, j] * k[j]
            z[i] = -s
            if (side[i] > 0 and not z[i] >= 0.0) or (side[i] < 0 and not z[i] <= 0.0):
                ok = False
    return ok


@njit(cache=True)
def kkt_by_enumeration(hessian, gradient, lower, upper, k, z, side):
    """Try every active set but the all-free one (the unconstrained minimiser's, tried first by
    the callers) and fill k, z and ``side`` (-1 lower, +1 upper, 0 free per row) with the first
    whose KKT point passes ``kkt_point``; False when there are more than ENUMERATED_ROWS rows or
    no set passes."""
    n = len(gradient)
    if n > ENUMERATED_ROWS:
        return False
    all_free = (3**n - 1) // 2  # every base-3 digit 1
    for code in range(3**n):
        if code == all_free:
            continue
        rest = code
        for i in range(n):
            side[i] = rest % 3 - 1  # base-3 digit 0, 1, 2 -> lower, free, upper
            rest //= 3
        if kkt_point(hessian, gradient, side, lower, upper, k, z):
            return True
    return False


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
    n = len(gradient)
    k, z, side = np.empty(n), np.empty(n), np.empty(n, dtype=np.int64)
    hessian, gradient, lower, upper = (np.ascontiguousarray(a, dtype=float) for a in (hessian, gradient, lower, upper))
    if kkt_by_enumeration(hessian, gradient, lower, upper, k, z, side):
        return BoxQPSolution(k=k, z=z, clamped=side != 0)
    return solve_box_qp_proxsuite(hessian, gradient, lower, upper, warm_start)


def _on_active_set(hessian, gradient, side, lower, upper) -> BoxQPSolution | None:
    """``kkt_point`` as a BoxQPSolution, or None when the KKT conditions fail."""
    n = len(gradient)
    k, z = np.empty(n), np.empty(n)
    hessian, gradient, lower, upper = (np.ascontiguousarray(a, dtype=float) for a in (hessian, gradient, lower, upper))
    if not kkt_point(hessian, gradient, np.asarray(side, dtype=np.int64), lower, upper, k, z):
        return None
    return BoxQPSolution(k=k, z=z, clamped=side != 0)


def solve_box_qp_proxsuite(hessian, gradient, lower, upper, warm_start=None) -> BoxQPSolution:
    """The box QP by proxsuite (warm started from ``warm_start``), its active set polished.

    Raises NonFiniteInput for a Hessian or gradient with NaN or infinity, BoxQPNotSolved when
    proxsuite does not reach its precision."""
    if not (np.all(np.isfinite(hessian)) and np.all(np.isfinite(gradient))):
        raise NonFiniteInput("box QP: the Hessian or the gradient holds NaN or infinity")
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
        raise BoxQPNotSolved(f"box QP not solved: {qp.results.info.status}")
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
