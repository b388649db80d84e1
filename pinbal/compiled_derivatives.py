"""The plan's dynamics derivatives compiled (numba): da/dq, da/dv and da/dtau = M^-1 of the ABA of a
revolute tree (``pinbal.compiled_chain``), and the Euler step's Jacobians (``pinbal.dynamics``) at
every knot of a trajectory in one call.

RNEA(q, v, ABA(q, v, tau)) = tau for all (q, v, tau); differentiating (Carpentier & Mansard 2018):

    da/dq = -M^-1 dRNEA/dq,   da/dv = -M^-1 dRNEA/dv,   da/dtau = M^-1,   M = dRNEA/dqdd,

with RNEA's partials at (q, v, a) by forward-mode tangents, one per direction e_j of q, v and qdd.
RNEA, in compiled_chain's notation (X_i, S_i = (0, a_i), a_root = -gravity, x motion cross, x* force
cross):

    v_i = X_i v_p + S_i qd_i,   a_i = X_i a_p + S_i qdd_i + v_i x S_i qd_i,   f_i = I_i a_i + v_i x* I_i v_i,
    F_i = f_i + sum_children X_c'F_c,   tau_i = S_i'F_i + armature_i qdd_i.

Since d/dq_i (X_i m) = (X_i m) x S_i and d/dq_i (X_i'F) = X_i'(S_i x* F), a tangent (dq, dqd, dqdd):

    dv_i = X_i dv_p + dq_i (X_i v_p) x S_i + S_i dqd_i
    da_i = X_i da_p + dq_i (X_i a_p) x S_i + S_i dqdd_i + dv_i x S_i qd_i + v_i x S_i dqd_i
    df_i = I_i da_i + dv_i x* I_i v_i + v_i x* I_i dv_i
    dF_i = df_i + sum_children X_c'(dF_c + dq_c S_c x* F_c),   dtau_i = S_i'dF_i + armature_i dqdd_i.

A tangent is zero at the joints that do not descend from its direction's joint (skipped). M^-1 from
the Cholesky factor of M, its upper triangle mirrored (as Pinocchio fills only the upper one).

Pinocchio stays the reference: ``compiled_derivatives`` accepts a chain only after these agree with
``pinocchio.computeABADerivatives`` at random states.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from pinbal.compiled_chain import _times, aba, agrees, random_states, workspace

CHECK_TOLERANCE = 1e-10  # relative to 1 + the largest entry of each Pinocchio block


def compiled_derivatives(model: pin.Model, chain: tuple | None) -> bool:
    """Whether ``step_jacobians`` may stand for Pinocchio's derivatives of this model's ``chain``
    (``compiled_chain(model)``; None: no)."""
    return chain is not None and agrees(model, chain, "derivatives", largest_derivative_mismatch, CHECK_TOLERANCE)


def largest_derivative_mismatch(model: pin.Model, chain: tuple, rng: np.random.Generator, states: int) -> float:
    """max over random states (``compiled_chain.random_states``) and the blocks da/dq, da/dv, M^-1 of
    max |J - J_pinocchio| / (1 + max |J_pinocchio|)."""
    n, data, worst = model.nq, model.createData(), 0.0
    da_dq, da_dv, minv = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    for q, v, tau in random_states(model, rng, states):
        reference = [np.array(block) for block in pin.computeABADerivatives(model, data, q, v, tau)]
        reference[2] = np.triu(reference[2]) + np.triu(reference[2], 1).T
        aba_derivatives(chain, q, v, tau, derivative_workspace(n), da_dq, da_dv, minv)
        for ours, theirs in zip((da_dq, da_dv, minv), reference):
            worst = max(worst, float(np.max(np.abs(ours - theirs)) / (1.0 + np.max(np.abs(theirs)))))
    return worst


@njit(cache=True)
def derivative_workspace(n):
    """The ABA's work arrays, then qdd, f (n, 6), and per joint and direction dv, da, dF (n, 3n, 6),
    dtau (n, 3n), the Cholesky factor (n, n), a 6-vector scratch, two 6-vector scratches."""
    return (workspace(n), np.empty(n), np.empty((n, 6)), np.empty((n, 3 * n, 6)), np.empty((n, 3 * n, 6)),
            np.empty((n, 3 * n, 6)), np.empty((n, 3 * n)), np.empty((n, n)), np.empty(6), np.empty(6),
            np.empty(6))


@njit(cache=True)
def _add_motion_cross(m, s, scale, out):
    """out += scale (m x s), the spatial motion cross product (w x s_lin + v x s_ang, w x s_ang) of
    m = (v, w)."""
    out[0] += scale * (m[4] * s[2] - m[5] * s[1] + m[1] * s[5] - m[2] * s[4])
    out[1] += scale * (m[5] * s[0] - m[3] * s[2] + m[2] * s[3] - m[0] * s[5])
    out[2] += scale * (m[3] * s[1] - m[4] * s[0] + m[0] * s[4] - m[1] * s[3])
    out[3] += scale * (m[4] * s[5] - m[5] * s[4])
    out[4] += scale * (m[5] * s[3] - m[3] * s[5])
    out[5] += scale * (m[3] * s[4] - m[4] * s[3])


@njit(cache=True)
def _add_force_cross(m, f, out):
    """out += m x* f (spatial force cross product): (w x f_lin, w x f_ang + v x f_lin), m = (v, w)."""
    out[0] += m[4] * f[2] - m[5] * f[1]
    out[1] += m[5] * f[0] - m[3] * f[2]
    out[2] += m[3] * f[1] - m[4] * f[0]
    out[3] += m[4] * f[5] - m[5] * f[4] + m[1] * f[2] - m[2] * f[1]
    out[4] += m[5] * f[3] - m[3] * f[5] + m[2] * f[0] - m[0] * f[2]
    out[5] += m[3] * f[4] - m[4] * f[3] + m[0] * f[1] - m[1] * f[0]


@njit(cache=True)
def _descends(parents, i, j):
    """Whether joint i is joint j or one of its descendants."""
    while i > j:
        i = parents[i]
    return i == j


@njit(cache=True)
def _forward_tangents(chain, i, qd, work):
    """f_i and, for every direction, dv_i, da_i and df_i (module docstring; the ABA's X_i, v_i, a_i
    in work[0]); dF_i starts as df_i."""
    parents, axes, inertias = chain[0], chain[3], chain[4]
    X, vel, acc = work[0][0], work[0][1], work[0][8]
    f, dvel, dacc, dF, s, motion, h = work[2], work[3], work[4], work[5], work[8], work[9], work[10]
    n, p = len(qd), parents[i]
    s[:3] = 0.0
    s[3:] = axes[i]
    _times(inertias[i], vel[i], h, False)
    _times(inertias[i], acc[i], f[i], False)
    _add_force_cross(vel[i], h, f[i])
    for d in range(3 * n):
        kind, j = d // n, d % n
        dv, da = dvel[i, d], dacc[i, d]
        dv[:] = 0.0
        da[:] = 0.0
        dF[i, d] = 0.0
        if not _descends(parents, i, j):
            continue
        if p >= 0:
            _times(X[i], dvel[p, d], dv, False)
            _times(X[i], dacc[p, d], da, False)
        if j == i and kind == 0:  # dq_i: (X_i v_p) x S_i and (X_i a_p) x S_i
            if p >= 0:
                _times(X[i], vel[p], motion, False)
                _add_motion_cross(motion, s, 1.0, dv)
            _times(X[i], chain[6] if p < 0 else acc[p], motion, False)
            _add_motion_cross(motion, s, 1.0, da)
        elif j == i and kind == 1:  # dqd_i: S_i and v_i x S_i
            dv += s
            _add_motion_cross(vel[i], s, 1.0, da)
        elif j == i:  # dqdd_i: S_i
            da += s
        _add_motion_cross(dv, s, qd[i], da)
        _times(inertias[i], da, dF[i, d], False)
        _times(inertias[i], dv, motion, False)
        _add_force_cross(vel[i], motion, dF[i, d])
        _add_force_cross(dv, h, dF[i, d])


@njit(cache=True)
def rnea_partials(chain, q, v, tau, work):
    """a = ABA(q, v, tau) into work[1], then dRNEA/d(q, v, qdd) at (q, v, a) into work[6] (n, 3n):
    [dtau/dq, dtau/dv, M] (module docstring)."""
    parents, axes, armature = chain[0], chain[3], chain[5]
    X, f, dF, dtau, s, force = work[0][0], work[2], work[5], work[6], work[8], work[10]
    n = len(q)
    aba(chain, q, v, tau, work[0], work[1])
    for i in range(n):
        _forward_tangents(chain, i, v, work)
    for i in range(n - 1, -1, -1):
        p = parents[i]
        for d in range(3 * n):
            dtau[i, d] = axes[i, 0] * dF[i, d, 3] + axes[i, 1] * dF[i, d, 4] + axes[i, 2] * dF[i, d, 5]
        dtau[i, 2 * n + i] += armature[i]
        if p < 0:
            continue
        s[:3] = 0.0
        s[3:] = axes[i]
        for d in range(3 * n):
            if d == i:  # dq_i: X_i'(S_i x* F_i)
                force[:] = dF[i, d]
                _add_force_cross(s, f[i], force)
                _add_times_transposed(X[i], force, dF[p, d])
            else:
                _add_times_transposed(X[i], dF[i, d], dF[p, d])
        _add_times_transposed(X[i], f[i], f[p])


@njit(cache=True)
def _add_times_transposed(A, x, out):
    """out += A'x (6 x 6 by 6)."""
    for r in range(6):
        total = 0.0
        for c in range(6):
            total += A[c, r] * x[c]
        out[r] += total


@njit(cache=True)
def _inverse_of_positive_definite(M, L, out):
    """out = M^-1 by M = L L' (Cholesky, from M's lower triangle), its upper triangle mirrored."""
    n = len(M)
    for c in range(n):
        for r in range(c, n):
            total = M[r, c]
            for m in range(c):
                total -= L[r, m] * L[c, m]
            L[r, c] = np.sqrt(total) if r == c else total / L[c, c]
    for c in range(n):  # column c of M^-1: L y = e_c, then L' x = y
        for r in range(n):
            total = 1.0 if r == c else 0.0
            for m in range(r):
                total -= L[r, m] * out[m, c]
            out[r, c] = total / L[r, r]
        for r in range(n - 1, -1, -1):
            total = out[r, c]
            for m in range(r + 1, n):
                total -= L[m, r] * out[m, c]
            out[r, c] = total / L[r, r]
    for r in range(n):
        for c in range(r):
            out[r, c] = out[c, r]


@njit(cache=True)
def aba_derivatives(chain, q, v, tau, work, da_dq, da_dv, minv):
    """da/dq, da/dv and da/dtau = M^-1 of the ABA at (q, v, tau) (module docstring), into the last
    three (n, n) arrays; ``work`` from ``derivative_workspace(n)``."""
    n = len(q)
    rnea_partials(chain, q, v, tau, work)
    dtau = work[6]
    _inverse_of_positive_definite(dtau[:, 2 * n:], work[7], minv)
    for r in range(n):
        for c in range(n):
            dq, dv = 0.0, 0.0
            for m in range(n):
                dq -= minv[r, m] * dtau[m, c]
                dv -= minv[r, m] * dtau[m, n + c]
            da_dq[r, c] = dq
            da_dv[r, c] = dv


@njit(cache=True)
def step_jacobians(chain, dt, xs, us, fx, fu):
    """fx (N, 2n, 2n) and fu (N, 2n, n) of the Euler step v+ = v + dt a, q+ = q + dt v+ at the
    knots xs[:N], us (``pinbal.dynamics``), into fx and fu; the same arithmetic as Pinocchio's path."""
    n = us.shape[1]
    work = derivative_workspace(n)
    da_dq, da_dv, minv = np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    for k in range(len(us)):
        aba_derivatives(chain, xs[k, :n], xs[k, n:], us[k], work, da_dq, da_dv, minv)
        for r in range(n):
            for c in range(2 * n):
                g = dt * (da_dq[r, c] if c < n else da_dv[r, c - n])  # dv+/dx
                if c == n + r:
                    g += 1.0
                fx[k, n + r, c] = g
                h = dt * g  # dq+/dx
                if c == r:
                    h += 1.0
                fx[k, r, c] = h
            for c in range(n):
                g = dt * minv[r, c]
                fu[k, n + r, c] = g
                fu[k, r, c] = dt * g
