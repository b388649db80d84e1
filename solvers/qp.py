"""The feed-forward step of box-DDP: a small box-constrained QP (and, at knots with general
linear control constraints, ``solve_general_qp``).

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
box-DDP's backward pass calls them at every knot from its own compiled loop; so is the projection
onto general rows by enumeration (``project_by_enumeration``), for a problem's compiled rollouts.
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
ENUMERATED_SETS = 2000  # a QP with general rows and at most this many candidate active sets: enumerated first


@dataclass(frozen=True)
class BoxQPSolution:
    """The minimiser k, the bound multipliers z and which bounds are active."""

    k: np.ndarray
    z: np.ndarray  # box multipliers
    clamped: np.ndarray  # bool mask: the rows held at a bound


@njit(cache=True, inline="always")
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


@njit(cache=True, inline="always")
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
def box_workspace(n):
    """The work arrays of ``kkt_point`` and ``kkt_by_enumeration`` for n rows: row indices, a
    right-hand side and a factor (allocated once by a caller that solves many QPs)."""
    return np.empty(n, dtype=np.int64), np.empty((n, 1)), np.empty((n, n))


@njit(cache=True)
def kkt_point(hessian, gradient, side, lower, upper, k, z, work):
    """Fill k, z with the KKT point of the active set ``side`` (-1 lower, +1 upper, 0 free); False
    when it violates the KKT conditions (a free row outside the box, a multiplier of the wrong
    sign) or H_ff is not numerically positive definite. ``work``: ``box_workspace(n)``."""
    n = len(gradient)
    rows, rhs_work, factor = work
    m = 0
    for i in range(n):
        k[i] = upper[i] if side[i] > 0 else (lower[i] if side[i] < 0 else 0.0)
        if side[i] == 0:
            rows[m] = i
            m += 1
    if m > 0:
        free, rhs = rows[:m], rhs_work[:m]
        for a in range(m):
            s = gradient[free[a]]
            for j in range(n):
                if side[j] != 0:
                    s += hessian[free[a], j] * k[j]
            rhs[a, 0] = s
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
def kkt_by_enumeration(hessian, gradient, lower, upper, k, z, side, work):
    """Try every active set but the all-free one (the unconstrained minimiser's, tried first by
    the callers) and fill k, z and ``side`` (-1 lower, +1 upper, 0 free per row) with the first
    whose KKT point passes ``kkt_point``; False when there are more than ENUMERATED_ROWS rows or
    no set passes. ``work``: ``box_workspace(n)``."""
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
        if kkt_point(hessian, gradient, side, lower, upper, k, z, work):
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
    if kkt_by_enumeration(hessian, gradient, lower, upper, k, z, side, box_workspace(n)):
        return BoxQPSolution(k=k, z=z, clamped=side != 0)
    return solve_box_qp_proxsuite(hessian, gradient, lower, upper, warm_start)


def _on_active_set(hessian, gradient, side, lower, upper) -> BoxQPSolution | None:
    """``kkt_point`` as a BoxQPSolution, or None when the KKT conditions fail."""
    n = len(gradient)
    k, z = np.empty(n), np.empty(n)
    hessian, gradient, lower, upper = (np.ascontiguousarray(a, dtype=float) for a in (hessian, gradient, lower, upper))
    if not kkt_point(hessian, gradient, np.asarray(side, dtype=np.int64), lower, upper, k, z, box_workspace(n)):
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


class InfeasibleQP(ArithmeticError):
    """No point satisfies the box and the general constraints."""


@dataclass(frozen=True)
class GeneralQPSolution:
    """The solution of ``solve_general_qp``: KKT H k + g + z + C'y = 0 with y >= 0 on the rows."""

    k: np.ndarray
    z: np.ndarray  # box multipliers
    y: np.ndarray  # row multipliers, y >= 0
    side: np.ndarray  # box rows: -1 at lower, +1 at upper, 0 free
    active: np.ndarray  # bool mask of the general rows held with equality


def solve_general_qp(hessian, gradient, lower, upper, rows, bound, warm_start=None) -> GeneralQPSolution:
    """minimise 0.5 k'H k + g'k subject to lower <= k <= upper and rows k <= bound (H positive
    definite): the unconstrained minimiser when it is feasible, else proxsuite's dense QP with
    general inequalities (ArithmeticError for NaN or inf data, InfeasibleQP for an empty set), its
    active set polished (``_polish``) when that point meets the KKT conditions."""
    n, m = len(gradient), len(bound)
    data_finite = all(np.all(np.isfinite(a)) for a in (hessian, gradient, rows, bound))
    if not data_finite or np.isnan(lower).any() or np.isnan(upper).any():  # infinite box sides are allowed
        raise ArithmeticError("QP with non-finite data (NaN or inf)")  # proxsuite would not return
    free_minimum = -np.linalg.solve(hessian, gradient)
    if np.all(free_minimum >= lower) and np.all(free_minimum <= upper) and np.all(rows @ free_minimum <= bound):
        return GeneralQPSolution(free_minimum, np.zeros(n), np.zeros(m), np.zeros(n, dtype=np.int64), np.zeros(m, dtype=bool))
    enumerated = _general_qp_by_enumeration(hessian, gradient, lower, upper, rows, bound)
    if enumerated is not None:
        return enumerated
    qp = proxsuite.proxqp.dense.QP(n, 0, m, True)
    qp.settings.eps_abs = PRECISION * max(1.0, float(np.abs(gradient).max()), float(np.abs(bound).max()))
    qp.settings.eps_rel = 0.0
    qp.settings.verbose = False
    qp.settings.max_iter = 10_000
    qp.init(hessian, gradient, None, None, rows, np.full(m, -np.inf), bound, lower, upper)
    if warm_start is not None:
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
        qp.solve(np.clip(warm_start, lower, upper), None, None)
    else:
        qp.solve()
    status = qp.results.info.status
    if status == proxsuite.proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE:
        raise InfeasibleQP("control constraints infeasible: no control meets them")
    if status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
        raise ArithmeticError(f"QP with general constraints not solved: {status}")
    k, y, z = np.array(qp.results.x), np.array(qp.results.z[:m]), np.array(qp.results.z[m:])
    side = np.where(z > ACTIVE_MULTIPLIER, 1, np.where(z < -ACTIVE_MULTIPLIER, -1, 0))
    active = y > ACTIVE_MULTIPLIER
    near = rows @ k >= bound - 1e-8 * (1.0 + np.abs(bound))  # on the boundary with a vanishing multiplier
    for guess in (active, active | near):
        polished = _polish(hessian, gradient, lower, upper, rows, bound, side, guess)
        if polished is not None:
            return polished
    return GeneralQPSolution(k, z, y, side, active)


def _general_qp_by_enumeration(hessian, gradient, lower, upper, rows, bound) -> GeneralQPSolution | None:
    """``solve_general_qp`` by ``kkt_of_row_sets`` over the rows k_i <= upper_i, -k_i <= -lower_i
    and rows k <= bound, when they have at most ENUMERATED_SETS candidate active sets; None when
    there are more, or no set passes (an empty feasible set, or a degenerate tie: proxsuite decides)."""
    n = len(gradient)
    normals = np.vstack((np.eye(n), -np.eye(n), rows))
    limits = np.concatenate((upper, -lower, bound)).astype(float)
    if candidate_sets(limits, n) > ENUMERATED_SETS:
        return None
    k, multipliers = np.empty(n), np.zeros(len(limits))
    hessian, gradient, normals = (np.ascontiguousarray(a, dtype=float) for a in (hessian, gradient, normals))
    if not kkt_of_row_sets(hessian, gradient, normals, limits, k, multipliers):
        return None
    z = multipliers[:n] - multipliers[n:2 * n]
    side = np.where(multipliers[:n] > 0.0, 1, np.where(multipliers[n:2 * n] > 0.0, -1, 0))
    y = multipliers[2 * n:]
    return GeneralQPSolution(k, z, y, side, y > 0.0)


@njit(cache=True)
def candidate_sets(limits, n):
    """The number of sets of at most n of the rows with finite limits: sum_s comb(p, s), s <= min(n, p)."""
    p = 0
    for limit in limits:
        if np.isfinite(limit):
            p += 1
    total, term = 1, 1
    for size in range(1, min(n, p) + 1):
        term = term * (p - size + 1) // size
        total += term
    return total


@njit(cache=True)
def project_by_enumeration(u, lower, upper, rows, bound, out):
    """``project`` by ``kkt_of_row_sets`` alone (H = I, g = 0, the rows w - u <= upper - u,
    -(w - u) <= -(lower - u), rows (w - u) <= bound - rows u), w into out: False, out untouched, where
    there are more than ENUMERATED_SETS candidate sets or no set passes (then ``project`` decides)."""
    n, m = len(u), len(bound)
    normals, limits = np.zeros((2 * n + m, n)), np.empty(2 * n + m)
    for a in range(n):
        normals[a, a], normals[n + a, a] = 1.0, -1.0
        limits[a], limits[n + a] = upper[a] - u[a], -(lower[a] - u[a])
    for r in range(m):
        s = 0.0
        for a in range(n):
            normals[2 * n + r, a] = rows[r, a]
            s += rows[r, a] * u[a]
        limits[2 * n + r] = bound[r] - s
    if candidate_sets(limits, n) > ENUMERATED_SETS:
        return False
    k, multipliers = np.empty(n), np.zeros(2 * n + m)
    if not kkt_of_row_sets(np.eye(n), np.zeros(n), normals, limits, k, multipliers):
        return False
    for a in range(n):
        out[a] = u[a] + k[a]
    return True


@njit(cache=True)
def kkt_of_row_sets(hessian, gradient, normals, limits, k, multipliers):
    """min 0.5 k'H k + g'k subject to normals k <= limits (H positive definite): try the sets of
    rows with finite limits by increasing size (up to n rows, linearly independent), each held
    as equalities, k = -H^-1 (g + A_S' lambda) with (A_S H^-1 A_S') lambda = -(b_S + A_S H^-1 g);
    fill k and the multipliers (zero off the set) of the first with lambda >= 0 and every row
    kept (to rounding), the unique minimiser; False when none passes."""
    n, p = len(gradient), len(limits)
    all_rows = np.arange(n)
    factor = np.empty((n, n))
    if not cholesky(hessian, all_rows, factor):
        return False
    solved = np.empty((n, p + 1))  # H^-1 [A' g]
    solved[:, :p] = normals.T
    solved[:, p] = gradient
    cholesky_solve(factor, solved)
    candidates = np.flatnonzero(np.isfinite(limits))
    scale = 1.0
    for r in candidates:
        scale = max(scale, abs(limits[r]))
    vanishing = 1e-12 * (1.0 + np.max(np.abs(gradient)))
    chosen = np.empty(n, dtype=np.int64)
    for size in range(min(n, len(candidates)) + 1):
        for a in range(size):
            chosen[a] = a
        while True:
            if _kkt_of_set(normals, limits, solved, candidates[chosen[:size]], scale, vanishing, k, multipliers):
                return True
            if not _next_combination(chosen[:size], len(candidates)):
                break
    return False


@njit(cache=True)
def _next_combination(chosen, count):
    """Advance the increasing index tuple ``chosen`` (of range(count)) to the next one; False at the last."""
    size = len(chosen)
    for a in range(size - 1, -1, -1):
        if chosen[a] < count - size + a:
            chosen[a] += 1
            for b in range(a + 1, size):
                chosen[b] = chosen[b - 1] + 1
            return True
    return False


@njit(cache=True)
def _kkt_of_set(normals, limits, solved, active, scale, vanishing, k, multipliers):
    """The KKT point of the rows ``active`` held as equalities (``kkt_of_row_sets``) into k and
    multipliers; False when they are dependent, a multiplier is negative or a row is broken."""
    n, p, s = normals.shape[1], len(limits), len(active)
    reduced, rhs = np.empty((s, s)), np.empty((s, 1))
    for a in range(s):
        for b in range(s):
            total = 0.0
            for c in range(n):
                total += normals[active[a], c] * solved[c, active[b]]
            reduced[a, b] = total
        total = limits[active[a]]
        for c in range(n):
            total += normals[active[a], c] * solved[c, p]
        rhs[a, 0] = -total
    factor = np.empty((s, s))
    if s > 0:
        if not cholesky(reduced, np.arange(s), factor):
            return False
        for a in range(s):
            if factor[a, a] ** 2 <= 1e-10 * reduced[a, a]:  # dependent rows
                return False
        cholesky_solve(factor, rhs)
    for a in range(s):
        if rhs[a, 0] < -vanishing:
            return False
    for c in range(n):
        total = solved[c, p]
        for a in range(s):
            total += solved[c, active[a]] * rhs[a, 0]
        k[c] = -total
    largest = scale
    for c in range(n):
        largest = max(largest, abs(k[c]))
    for r in range(p):
        total = 0.0
        for c in range(n):
            total += normals[r, c] * k[c]
        if total > limits[r] + 1e-12 * (1.0 + largest):
            return False
    multipliers[:] = 0.0
    for a in range(s):
        multipliers[active[a]] = max(rhs[a, 0], 0.0)
    return True


def _polish(hessian, gradient, lower, upper, rows, bound, side, active) -> GeneralQPSolution | None:
    """The KKT point of the active set (box rows on their bounds, active rows as equalities), or
    None when it breaks the KKT conditions (a multiplier of the wrong sign, an inactive row or a
    free box row violated) or the active rows are dependent."""
    n, m = len(gradient), len(bound)
    E, e = _active_rows(side, active, rows, lower, upper, bound)
    a = len(e)
    kkt = np.block([[hessian, E.T], [E, np.zeros((a, a))]])
    try:
        solution = np.linalg.solve(kkt, np.concatenate((-gradient, e)))
    except np.linalg.LinAlgError:
        return None
    k, multipliers = solution[:n], solution[n:]
    z, y = np.zeros(n), np.zeros(m)
    clamped = np.flatnonzero(side)
    z[clamped] = multipliers[: len(clamped)]
    y[active] = multipliers[len(clamped):]
    tolerance = 1e-12 * (1.0 + np.abs(bound).max(initial=0.0) + np.abs(k).max())  # rounding only
    feasible = (np.all(rows[~active] @ k <= bound[~active] + tolerance) and np.all(k >= lower - tolerance)
                and np.all(k <= upper + tolerance))
    vanishing = 1e-12 * (1.0 + np.abs(gradient).max())  # a multiplier that is zero but for rounding
    signs = np.all(z * side >= -vanishing) and np.all(y >= -vanishing)
    if not (feasible and signs):
        return None
    return GeneralQPSolution(k, np.where(z * side > 0.0, z, 0.0), np.maximum(y, 0.0), side, active)


def _active_rows(side, active, rows, lower, upper, bound):
    """E k = e of the active set: unit rows of the clamped box rows, then the active general rows."""
    clamped = np.flatnonzero(side)
    unit = np.eye(len(side))[clamped]
    E = np.vstack((unit, rows[active]))
    e = np.concatenate((np.where(side[clamped] > 0, upper[clamped], lower[clamped]), bound[active]))
    return E, e


def constrained_gain(hessian, cross, rows, rows_x):
    """The feedback gain K of du = K dx that keeps the active rows E du + F dx = 0 (``rows`` E,
    ``rows_x`` F) and minimises 0.5 du'H du + dx'cross'du: K = -E^+ F + Z Y on the null space Z of
    E, Y = -(Z'HZ)^-1 Z'(cross + H K_p) (the sensitivity of the QP's solution at a fixed active
    set; E dependent: least squares and its null space)."""
    if len(rows) == 0:
        return -np.linalg.solve(hessian, cross)
    _, s, vt = np.linalg.svd(rows)
    rank = int(np.sum(s > 1e-12 * s[0]))
    particular = -np.linalg.pinv(rows, rcond=1e-12) @ rows_x
    null = vt[rank:].T
    if null.shape[1] == 0:
        return particular
    reduced = null.T @ hessian @ null
    return particular - null @ np.linalg.solve(reduced, null.T @ (cross + hessian @ particular))


def project(u, lower, upper, rows, bound) -> np.ndarray:
    """The point of {lower <= w <= upper, rows w <= bound} nearest to u (Euclidean);
    InfeasibleQP when the set is empty."""
    return u + solve_general_qp(np.eye(len(u)), np.zeros(len(u)), lower - u, upper - u, rows, bound - rows @ u).k
