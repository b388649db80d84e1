"""The contact's per-knot work compiled (numba): the ground wrench w = (Fx, Fz, My) about the ankle
(``pinbal.model.contact``) from the compiled ABA (``pinbal.model.compiled_chain``), its linear form in tau and its
state derivatives at all knots in one call, and box-DDP's closed loop projected onto the contact.

The wrench from ABA's own quantities: the foot is massless and held still, so the ground's wrench on
it is the force that the ankle passes on to link 1 and its subtree (Featherstone 2008, 7.3),

    f_1 = IA_1 a_1 + pA_1     (link 1's articulated inertia and bias force, a_1 its spatial
                               acceleration with the root's -g: gravity included)

in link 1's coordinates about its origin, the ankle p. In the foot's (world) frame, with
R_1 = E_1' of X_1: (Fx, ., Fz) = R_1 f_1,lin and My = (R_1 f_1,ang)_y. The joint accelerations
a = M^-1 (tau - n(q, v)) enter f_1 linearly, so w = A(q, v) tau + b(q, v).

The linear form: b = w(q, v, 0) by one ABA, and column j of A = dw/dtau by a sweep of the torque e_j
alone on that ABA's factorisation at q (X_i, IA_i, U_i, D_i; v = 0 and no gravity: no bias terms).
The state derivatives by the complex step (Squire & Trapp 1998; Martins, Sturdza & Alonso 2003): w
is real analytic in x, so dw/dx_j = Im w(x + i h e_j, tau) / h + O(h^2), with no subtraction and
hence exact to rounding for h = STEP = 1e-30; the compiled ABA runs unchanged in complex arithmetic
(2n runs). Then

    C = G A,   d = g0 - G b,   Cx = d/dx (C tau - d) = G dw/dx.

Pinocchio's implementation in ``pinbal.model.contact`` stays the reference: ``compiled_contact`` returns the
arrays only for a chain with one joint on the foot, after C, d and Cx agree with it at random states.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from pinbal.model.compiled_chain import (
    ClosedLoop,
    Workspace,
    aba,
    checked_once,
    compiled_chain,
    euler_step,
    feedback_control,
    workspace,
)
from pinbal.solvers.qp import project, project_by_enumeration

STEP = 1e-30  # the complex step h
CHECK_STATES, CHECK_TOLERANCE = 10, 1e-10  # relative to 1 + the largest entry of Pinocchio's C, d, Cx


def compiled_contact(contact) -> tuple | None:
    """(chain, complex chain, G, g0) for ``contact_rows`` and ``constrained_rollout``, or None (with a
    warning for a mismatch) where the body has no compiled chain, more than one joint on the foot, or
    the compiled rows disagree with ``contact``'s Pinocchio ones (``contact.reference_rows``)."""
    model = contact.body.model
    chain = compiled_chain(model)
    if chain is None or not on_one_joint(chain):
        return None
    arrays = (chain, complex_chain(chain), np.array(contact.G), np.array(contact.g0))
    agrees = checked_once((*chain, *arrays[2:]), "contact rows", CHECK_TOLERANCE,
                          lambda: largest_mismatch(contact, arrays, np.random.default_rng(0), CHECK_STATES))
    return arrays if agrees else None


def on_one_joint(chain: tuple) -> bool:
    """Whether the chain stands on the foot by one joint, its first (the compiled rows' premise)."""
    return int(np.sum(chain[0] < 0)) == 1 and chain[0][0] == -1


def complex_chain(chain: tuple) -> tuple:
    """The chain with its base acceleration complex: the complex step's ABA (``_state_rows``)."""
    return (*chain[:6], chain[6].astype(complex), chain[7])


def rows_at(arrays, xs, us) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """C (N, m, n), d (N, m) at the states xs (N, 2n) and Cx (N, m, 2n) at (xs, us)."""
    count, n, m = len(xs), len(us[0]), len(arrays[3])
    C, d, Cx = np.empty((count, m, n)), np.empty((count, m)), np.empty((count, m, 2 * n))
    contact_rows(arrays, np.ascontiguousarray(xs, dtype=float), np.ascontiguousarray(us, dtype=float), C, d, Cx)
    return C, d, Cx


def rollout(arrays, dt, x0, u_ff, K, xs_ref, offsets, lower, upper) -> tuple[np.ndarray, np.ndarray]:
    """xs (N+1, 2n), us (N, n) of ``constrained_rollout``, the knots it leaves undecided projected by
    ``pinbal.solvers.qp.project`` (NaN where no control meets the rows, as box-DDP's ``_feasible``)."""
    xs, us = np.empty((len(u_ff) + 1, len(x0))), np.empty((len(u_ff), len(lower)))
    plan = ClosedLoop(*(np.ascontiguousarray(a, dtype=float) for a in (x0, u_ff, K, xs_ref, offsets, lower, upper)))
    start, given = 0, False
    while (knot := constrained_rollout(arrays, dt, plan, xs, us, start, given)) >= 0:
        C, d = constraint_at(arrays, xs[knot])
        try:
            us[knot] = project(us[knot], lower, upper, C, d)
        except ArithmeticError:
            us[knot] = np.nan
        start, given = knot, True
    return xs, us


def constraint_at(arrays, x) -> tuple[np.ndarray, np.ndarray]:
    """C (m, n), d (m,) at the state x."""
    n, m = len(x) // 2, len(arrays[3])
    C, d = np.empty((m, n)), np.empty(m)
    constraint_rows(arrays, np.ascontiguousarray(x, dtype=float), C, d)
    return C, d


def largest_mismatch(contact, arrays, rng: np.random.Generator, states: int) -> float:
    """max over C, d and Cx of |compiled - Pinocchio| / (1 + max |Pinocchio|) at random states: q
    uniform in the joint bounds, v normal (scale 3 rad/s), tau normal at half the torque limits."""
    body, worst = contact.body, 0.0
    for _ in range(states):
        x = np.concatenate((rng.uniform(body.q_lower, body.q_upper), rng.normal(0.0, 3.0, body.nq)))
        tau = rng.normal(size=body.nq) * 0.5 * np.asarray(body.tau_limit)
        compiled = rows_at(arrays, x[None], tau[None])
        for ours, theirs in zip(compiled, contact.reference_rows(x, tau)):
            worst = max(worst, float(np.max(np.abs(ours[0] - theirs)) / (1.0 + np.max(np.abs(theirs)))))
    return worst


@njit(cache=True)
def _workspaces(n):
    """The rows' work arrays: for the complex step, ``workspace(n)`` in complex arithmetic, its qdd, w
    and the perturbed (q, v, tau); for the linear form, ``workspace(n)``, its qdd, a zero tau, A (3, n),
    b (3,), and the unit-torque sweep's pA (n, 6), a (n, 6), u (n,), pa (6,), f (6,) and w (3,)."""
    w, c = workspace(n), np.complex128
    aba_work = Workspace(w[0].astype(c), w[1].astype(c), w[2].astype(c), w[3].astype(c), w[4].astype(c),
                         w[5].astype(c), w[6].astype(c), w[7].astype(c), w[8].astype(c), w[9].astype(c),
                         w[10].astype(c), w[11].astype(c), w[12].astype(c), w[13].astype(c))
    complex_step = (aba_work, np.empty(n, dtype=c), np.empty(3, dtype=c), np.empty(n, dtype=c),
                    np.empty(n, dtype=c), np.empty(n, dtype=c))
    linear = (workspace(n), np.empty(n), np.zeros(n), np.empty((3, n)), np.empty(3), np.empty((n, 6)),
              np.empty((n, 6)), np.empty(n), np.empty(6), np.empty(6), np.empty(3))
    return complex_step, linear


@njit(cache=True)
def _ground_wrench(X, IA, pA, acc, f, w):
    """w = (Fx, Fz, My) of f = IA a + pA (link 1's, in its frame), R_1 = E' of its X (module docstring)."""
    for r in range(6):
        s = pA[r]
        for c in range(6):
            s += IA[r, c] * acc[c]
        f[r] = s
    w[:] = 0.0
    for m in range(3):
        w[0] += X[m, 0] * f[m]
        w[1] += X[m, 2] * f[m]
        w[2] += X[m, 1] * f[3 + m]


@njit(cache=True)
def _wrench(chain, work, qdd, q, v, tau, w):
    """w = (Fx, Fz, My) at (q, v, tau), real or complex, from ABA's f_1 = IA_1 a_1 + pA_1."""
    aba(chain, q, v, tau, work, qdd)
    _ground_wrench(work.X[0], work.IA[0], work.pA[0], work.acc[0], work.scratch, w)


@njit(cache=True)
def _unit_torque_wrench(chain, work, j, sweep, w):
    """w = A e_j, the wrench of the torque e_j alone (v = 0, no gravity: no bias), on the ABA
    factorisation at q that ``work`` holds (X, IA, U, D): tips to root u_i = e_j,i - S_i'pA_i and
    pA_p += X_i'(pA_i + U_i u_i / D_i); root to tips a_i = X_i a_p + S_i qdd_i with
    qdd_i = (u_i - U_i'X_i a_p) / D_i; then f_1 = IA_1 a_1 + pA_1. sweep: (pA, a, u, pa, f)."""
    parents, axes = chain[0], chain[3]
    X, IA, U, D = work.X, work.IA, work.U, work.D
    pA, acc, u, pa, f = sweep
    n = len(D)
    pA[:] = 0.0
    for i in range(n - 1, -1, -1):
        u[i] = (1.0 if i == j else 0.0) - (axes[i, 0] * pA[i, 3] + axes[i, 1] * pA[i, 4] + axes[i, 2] * pA[i, 5])
        if parents[i] >= 0:
            for r in range(6):
                pa[r] = pA[i, r] + U[i, r] * (u[i] / D[i])
            for r in range(6):
                s = 0.0
                for c in range(6):
                    s += X[i, c, r] * pa[c]
                pA[parents[i], r] += s
    for i in range(n):
        s = 0.0
        for r in range(6):
            t = 0.0
            if parents[i] >= 0:
                for c in range(6):
                    t += X[i, r, c] * acc[parents[i], c]
            acc[i, r] = t
            s += U[i, r] * t
        for m in range(3):
            acc[i, 3 + m] += axes[i, m] * ((u[i] - s) / D[i])
    _ground_wrench(X[0], IA[0], pA[0], acc[0], f, w)


@njit(cache=True)
def _linear_rows(arrays, x, linear, C, d):
    """b = w(q, v, 0) by ABA and A = dw/dtau column by column (``_unit_torque_wrench``) at x = (q, v),
    then C = G A, d = g0 - G b."""
    chain, G, g0 = arrays[0], arrays[2], arrays[3]
    work, qdd, zero, A, b = linear[:5]
    n = len(qdd)
    _wrench(chain, work, qdd, x[:n], x[n:], zero, b)
    for j in range(n):
        _unit_torque_wrench(chain, work, j, linear[5:10], linear[10])
        A[:, j] = linear[10]
    for r in range(len(g0)):
        s = g0[r]
        for c in range(3):
            s -= G[r, c] * b[c]
        d[r] = s
        for j in range(n):
            s = 0.0
            for c in range(3):
                s += G[r, c] * A[c, j]
            C[r, j] = s


@njit(cache=True)
def _state_rows(arrays, x, tau, complex_step, Cx):
    """Cx = G dw/dx (m, 2n) at (x, tau), dw/dx by the complex step."""
    complex_chain, G = arrays[1], arrays[2]
    work, qdd, w, zq, zv, zt = complex_step
    n = len(zq)
    for j in range(2 * n):
        zq[:], zv[:], zt[:] = x[:n], x[n:], tau
        if j < n:
            zq[j] += 1j * STEP
        else:
            zv[j - n] += 1j * STEP
        _wrench(complex_chain, work, qdd, zq, zv, zt, w)
        for r in range(G.shape[0]):
            s = 0.0
            for c in range(3):
                s += G[r, c] * (w[c].imag / STEP)
            Cx[r, j] = s


@njit(cache=True)
def constraint_rows(arrays, x, C, d):
    """C = G A(x), d = g0 - G b(x) into C, d."""
    _linear_rows(arrays, x, _workspaces(len(x) // 2)[1], C, d)


@njit(cache=True)
def contact_rows(arrays, xs, us, C, d, Cx):
    """C_i = G A(x_i), d_i = g0 - G b(x_i), Cx_i = G dw/dx(x_i, u_i) at every knot, into C, d, Cx."""
    complex_step, linear = _workspaces(us.shape[1])
    for i in range(len(us)):
        _linear_rows(arrays, xs[i], linear, C[i], d[i])
        _state_rows(arrays, xs[i], us[i], complex_step, Cx[i])


@njit(cache=True)
def _feasible_into(arrays, x, u, lower, upper, linear, C, d):
    """Project u (in place) onto C(x) u <= d(x) and the box as box-DDP's ``_feasible`` does: u kept when
    it meets the rows, NaN for a non-finite x or u; False when ``project_by_enumeration`` leaves it
    undecided."""
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        u[:] = np.nan
        return True
    _linear_rows(arrays, x, linear, C, d)
    for r in range(len(d)):
        s = 0.0
        for j in range(len(u)):
            s += C[r, j] * u[j]
        if not s <= d[r]:
            return project_by_enumeration(u.copy(), lower, upper, C, d, u)
    return True


@njit(cache=True)
def constrained_rollout(arrays, dt, plan, xs, us, start, given):
    """``pinbal.model.compiled_chain.closed_loop_rollout`` (``plan``: its ``ClosedLoop``) with each clipped
    control projected onto the contact (``_feasible_into``), from knot ``start`` (xs[start] set, and
    us[start] too when ``given``): -1 when done, else the first knot whose projection is undecided (its
    clipped control in us), for the caller."""
    lower, upper = plan.lower, plan.upper
    n, m = len(lower), len(arrays[3])
    qdd, dx, linear = np.empty(n), np.empty(2 * n), _workspaces(n)[1]
    work = workspace(n)
    C, d = np.empty((m, n)), np.empty(m)
    if start == 0:
        xs[0] = plan.x0
    for i in range(start, len(plan.u_ff)):
        if not (given and i == start):
            feedback_control(i, plan, xs, dx, us)
            if not _feasible_into(arrays, xs[i], us[i], lower, upper, linear, C, d):
                return i
        euler_step(i, arrays[0], dt, xs, us, plan.offsets, xs, qdd, work)
    return -1
