"""The plan's dynamics derivatives compiled (numba): da/dq, da/dv and da/dtau = M^-1 of the ABA of a
revolute tree (``pinbal.compiled_chain``), and the Euler step's Jacobians (``pinbal.dynamics``) at
every knot of a trajectory in one call.

RNEA(q, v, ABA(q, v, tau)) = tau for all (q, v, tau); differentiating (Carpentier & Mansard 2018):

    da/dq = -M^-1 dRNEA/dq,   da/dv = -M^-1 dRNEA/dv,   da/dtau = M^-1,   M = dRNEA/dqdd,

RNEA's partials taken at (q, v, a) in the world frame, where (x the motion cross product, x* the
force one, S_i the world motion subspace of joint i, p its parent, a_root = -gravity)

    v_i = v_p + S_i qd_i,   a_i = a_p + S_i qdd_i + v_i x S_i qd_i,   f_i = I_i a_i + v_i x* I_i v_i,
    F_i = sum_{k >= i} f_k (k >= i: k is i or descends from it),   tau_i = S_i'F_i + armature_i qdd_i.

Joint j turns its subtree about S_j: for i >= j, dS_i/dq_j = S_j x S_i and d(I_i m)/dq_j =
S_j x* I_i m - I_i (S_j x m), whence dv_i/dq_j = S_j x (v_i - v_p(j)), and with Jacobi's identity

    df_i/dq_j = S_j x* f_i - I_i psi_j + B_i u_j,    df_i/dqd_j = -B_i S_j - 2 I_i u_j,    df_i/dqdd_j = I_i S_j,
    u_j = S_j x v_p(j),   psi_j = S_j x a_p(j) + v_p(j) x u_j,   B_i m = I_i (v_i x m) - m x* I_i v_i - v_i x* I_i m.

Summed over the subtree into composites IC_i = sum_{k >= i} I_k, BC_i = sum_{k >= i} B_k, and since
S_i'(S_j x* F) = -(S_j x S_i)'F cancels the change of S_i, with r_i = IC_i S_i, b_i = BC_i'S_i:

    i >= j:           dtau_i/dq_j = -r_i'psi_j + b_i'u_j,   dtau_i/dqd_j = -b_i'S_j - 2 r_i'u_j,   M_ij = r_i'S_j
    i an ancestor:    dtau_i/dq_j = S_i'(S_j x* F_j - IC_j psi_j + BC_j u_j),
                      dtau_i/dqd_j = -S_i'(BC_j S_j + 2 IC_j u_j),   M_ij = S_i'r_j,

and zero elsewhere; M_ii += armature_i. M^-1 from the Cholesky factor of M, its upper triangle
mirrored (as Pinocchio fills only the upper one).

Pinocchio stays the reference: ``compiled_derivatives`` accepts a chain only after these agree with
``pinocchio.computeABADerivatives`` at random states.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
from numba import njit

from pinbal.compiled_chain import CHECK_STATES, _motion_transform, _times, checked_once, random_states, workspace

CHECK_TOLERANCE = 1e-10  # relative to 1 + the largest entry of each Pinocchio block


def compiled_derivatives(model: pin.Model, chain: tuple | None) -> bool:
    """Whether ``step_jacobians`` may stand for Pinocchio's derivatives of this model's ``chain``
    (``compiled_chain(model)``; None: no)."""
    return chain is not None and checked_once(
        (*chain, np.asarray(model.effortLimit)), "derivatives", CHECK_TOLERANCE,
        lambda: largest_derivative_mismatch(model, chain, np.random.default_rng(0), CHECK_STATES))


def largest_derivative_mismatch(model: pin.Model, chain: tuple, rng: np.random.Generator, states: int) -> float:
    """max over ``compiled_chain.random_states`` and the blocks da/dq, da/dv, M^-1 of
    max |J - J_pinocchio| / (1 + max |J_pinocchio|)."""
    n, data, worst = model.nq, model.createData(), 0.0
    da_dq, da_dv, minv, work = np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), derivative_workspace(n)
    for q, v, tau in random_states(model, rng, states):
        reference = [np.array(block) for block in pin.computeABADerivatives(model, data, q, v, tau)]
        reference[2] = np.triu(reference[2]) + np.triu(reference[2], 1).T
        aba_derivatives(chain, q, v, tau, work, da_dq, da_dv, minv)
        for ours, theirs in zip((da_dq, da_dv, minv), reference):
            worst = max(worst, float(np.max(np.abs(ours - theirs)) / (1.0 + np.max(np.abs(theirs)))))
    return worst


@njit(cache=True)
def derivative_workspace(n):
    """The ABA's work arrays (for X_i), qdd, then per joint (world frame) R, p, S, v, a, IC, BC, F, r,
    b; dtau (n, 3n), the Cholesky factor of M (n, n), four 6-vectors, four 3 x 3 matrices, then per
    joint I, and two 6-vectors."""
    return (workspace(n), np.empty(n), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 6)), np.empty((n, 6)),
            np.empty((n, 6)), np.empty((n, 6, 6)), np.empty((n, 6, 6)), np.empty((n, 6)), np.empty((n, 6)),
            np.empty((n, 6)), np.empty((n, 3 * n)), np.empty((n, n)), np.empty(6), np.empty(6), np.empty(6),
            np.empty(6), np.empty((4, 3, 3)), np.empty((n, 6, 6)), np.empty((n, 6)), np.empty((n, 6)))


@njit(cache=True, inline="always")
def _add_motion_cross(m, s, scale, out):
    """out += scale (m x s), the motion cross product (w x s_lin + v x s_ang, w x s_ang) of m = (v, w)."""
    out[0] += scale * (m[4] * s[2] - m[5] * s[1] + m[1] * s[5] - m[2] * s[4])
    out[1] += scale * (m[5] * s[0] - m[3] * s[2] + m[2] * s[3] - m[0] * s[5])
    out[2] += scale * (m[3] * s[1] - m[4] * s[0] + m[0] * s[4] - m[1] * s[3])
    out[3] += scale * (m[4] * s[5] - m[5] * s[4])
    out[4] += scale * (m[5] * s[3] - m[3] * s[5])
    out[5] += scale * (m[3] * s[4] - m[4] * s[3])


@njit(cache=True, inline="always")
def _add_force_cross(m, f, scale, out):
    """out += scale (m x* f), the force cross product (w x f_lin, w x f_ang + v x f_lin) of m = (v, w)."""
    out[0] += scale * (m[4] * f[2] - m[5] * f[1])
    out[1] += scale * (m[5] * f[0] - m[3] * f[2])
    out[2] += scale * (m[3] * f[1] - m[4] * f[0])
    out[3] += scale * (m[4] * f[5] - m[5] * f[4] + m[1] * f[2] - m[2] * f[1])
    out[4] += scale * (m[5] * f[3] - m[3] * f[5] + m[2] * f[0] - m[0] * f[2])
    out[5] += scale * (m[3] * f[4] - m[4] * f[3] + m[0] * f[1] - m[1] * f[0])


@njit(cache=True, inline="always")
def _add_matrix(out, a):
    """out += a (6 x 6, written out: numba's in-place slice arithmetic costs several times more)."""
    for r in range(6):
        for c in range(6):
            out[r, c] += a[r, c]


@njit(cache=True, inline="always")
def _add_vector(out, a):
    """out += a (6-vectors, written out)."""
    for r in range(6):
        out[r] += a[r]


@njit(cache=True, inline="always")
def _descends(parents, i, j):
    """Whether joint i is joint j or one of its descendants (i >= j)."""
    while i > j:
        i = parents[i]
    return i == j


@njit(cache=True, inline="always")
def _dot(a, b):
    """a'b of two 6-vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]


@njit(cache=True, inline="always")
def _world_inertia(inertia, R, p, out):
    """The spatial inertia (Pinocchio's layout [[m 1, -m [c]x], [m [c]x, I_o]], about the frame's
    origin) of a body frame at (R, p) in world coordinates: c -> p + R c, I_c -> R I_c R', with
    I_o = I_c - m [c]x [c]x = I_c + m (|c|^2 1 - c c')."""
    m = inertia[0, 0]
    c = (inertia[5, 1] / m, inertia[3, 2] / m, inertia[4, 0] / m) if m > 0.0 else (0.0, 0.0, 0.0)
    cw = (p[0] + R[0, 0] * c[0] + R[0, 1] * c[1] + R[0, 2] * c[2], p[1] + R[1, 0] * c[0] + R[1, 1] * c[1] + R[1, 2] * c[2],
          p[2] + R[2, 0] * c[0] + R[2, 1] * c[1] + R[2, 2] * c[2])
    squared, squared_w = c[0] * c[0] + c[1] * c[1] + c[2] * c[2], cw[0] * cw[0] + cw[1] * cw[1] + cw[2] * cw[2]
    central = out[:3, :3]  # scratch for I_c R' before the block is set
    for r in range(3):
        for col in range(3):
            total = 0.0
            for k in range(3):
                i_c = inertia[3 + r, 3 + k] - m * ((squared if r == k else 0.0) - c[r] * c[k])
                total += i_c * R[col, k]
            central[r, col] = total
    for r in range(3):
        for col in range(3):
            total = 0.0
            for k in range(3):
                total += R[r, k] * central[k, col]
            out[3 + r, 3 + col] = total + m * ((squared_w if r == col else 0.0) - cw[r] * cw[col])
    out[:3, :3] = 0.0
    for r in range(3):
        out[r, r] = m
        for col in range(3):
            out[3 + r, col] = 0.0
    for r, col, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):  # m [cw]x: entry (r, col) = -m cw_k, (col, r) = m cw_k
        out[3 + r, col], out[3 + col, r] = -m * cw[k], m * cw[k]
    for r in range(3):
        for col in range(3):
            out[r, 3 + col] = out[3 + col, r]


@njit(cache=True, inline="always")
def _cross_matrix(x, out):
    """out = [x]x, the 3 x 3 matrix of x cross."""
    out[0, 0], out[0, 1], out[0, 2] = 0.0, -x[2], x[1]
    out[1, 0], out[1, 1], out[1, 2] = x[2], 0.0, -x[0]
    out[2, 0], out[2, 1], out[2, 2] = -x[1], x[0], 0.0


@njit(cache=True, inline="always")
def _bias_matrix(inertia, v, h, out, crosses):
    """out = B = I [v]x - [v]x* I + [h]x-bar, that is B m = I (v x m) - v x* I m - m x* h (module
    docstring), from the blocks [v]x = [[W, V], [0, W]], [v]x* = [[W, 0], [V, W]] (W = [v_ang]x,
    V = [v_lin]x) and m -> -m x* h = [[0, H_lin], [H_lin, H_ang]] m; ``crosses`` a (4, 3, 3) scratch."""
    W, V, H_lin, H_ang = crosses[0], crosses[1], crosses[2], crosses[3]
    _cross_matrix(v[3:], W)
    _cross_matrix(v[:3], V)
    _cross_matrix(h[:3], H_lin)
    _cross_matrix(h[3:], H_ang)
    for r in range(6):
        for c in range(3):
            left, right = 0.0, 0.0
            for k in range(3):
                left += inertia[r, k] * W[k, c]
                right += inertia[r, k] * V[k, c] + inertia[r, 3 + k] * W[k, c]
            out[r, c], out[r, 3 + c] = left, right
    for r in range(3):
        for c in range(6):
            top, bottom = 0.0, 0.0
            for k in range(3):
                top += W[r, k] * inertia[k, c]
                bottom += V[r, k] * inertia[k, c] + W[r, k] * inertia[3 + k, c]
            out[r, c] -= top
            out[3 + r, c] -= bottom
        for c in range(3):
            out[r, 3 + c] += H_lin[r, c]
            out[3 + r, c] += H_lin[r, c]
            out[3 + r, 3 + c] += H_ang[r, c]


@njit(cache=True, inline="always")
def _world_placement(X, R_parent, p_parent, translation, R, p):
    """R = R_parent (R_i Rot(a_i, q_i)) and p = p_parent + R_parent p_i, from X_i (its upper left
    block is (R_i Rot)'); R_parent None: the world's frame."""
    for r in range(3):
        if R_parent is None:
            p[r] = translation[r]
            for col in range(3):
                R[r, col] = X[col, r]
            continue
        p[r] = p_parent[r]
        for col in range(3):
            p[r] += R_parent[r, col] * translation[col]
            R[r, col] = R_parent[r, 0] * X[col, 0] + R_parent[r, 1] * X[col, 1] + R_parent[r, 2] * X[col, 2]


@njit(cache=True)
def _world_kinematics(chain, q, v, work):
    """Per joint the world placement R, p, S, v, the acceleration a at qdd = 0, and I (also into IC),
    B (into BC) and f (into F) of its body alone."""
    parents, rotations, translations, axes, base = chain[0], chain[1], chain[2], chain[3], chain[6]
    X, Rw, pw, S, vel, acc = work[0][0], work[2], work[3], work[4], work[5], work[6]
    IC, BC, F, h, crosses, inertia = work[7], work[8], work[9], work[14], work[18], work[19]
    for i in range(len(q)):
        p = parents[i]
        _motion_transform(rotations[i], translations[i], axes[i], q[i], X[i])
        if p < 0:
            _world_placement(X[i], None, None, translations[i], Rw[i], pw[i])
        else:
            _world_placement(X[i], Rw[p], pw[p], translations[i], Rw[i], pw[i])
        for r in range(3):
            S[i, 3 + r] = Rw[i, r, 0] * axes[i, 0] + Rw[i, r, 1] * axes[i, 1] + Rw[i, r, 2] * axes[i, 2]
        w, o = S[i, 3:], pw[i]
        S[i, 0], S[i, 1], S[i, 2] = o[1] * w[2] - o[2] * w[1], o[2] * w[0] - o[0] * w[2], o[0] * w[1] - o[1] * w[0]
        for r in range(6):
            vel[i, r] = (0.0 if p < 0 else vel[p, r]) + S[i, r] * v[i]
            acc[i, r] = base[r] if p < 0 else acc[p, r]
        _add_motion_cross(vel[i], S[i], v[i], acc[i])
        _world_inertia(chain[4][i], Rw[i], pw[i], inertia[i])
        IC[i] = inertia[i]
        _times(IC[i], vel[i], h, False)
        _times(IC[i], acc[i], F[i], False)
        _add_force_cross(vel[i], h, 1.0, F[i])
        _bias_matrix(IC[i], vel[i], h, BC[i], crosses)


@njit(cache=True)
def _composites(chain, work):
    """IC, BC and F summed over each subtree, then r_i = IC_i S_i and b_i = BC_i'S_i."""
    parents, S, IC, BC, F, r, b = chain[0], work[4], work[7], work[8], work[9], work[10], work[11]
    for i in range(len(parents) - 1, -1, -1):
        _times(IC[i], S[i], r[i], False)
        _times(BC[i], S[i], b[i], True)
        p = parents[i]
        if p >= 0:
            _add_matrix(IC[p], IC[i])
            _add_matrix(BC[p], BC[i])
            _add_vector(F[p], F[i])


@njit(cache=True)
def _mass_matrix(chain, work, M):
    """M_ij = r_i'S_j for i >= j, S_i'r_j for i an ancestor of j, plus the armature (module docstring)."""
    parents, armature, S, r = chain[0], chain[5], work[4], work[10]
    n = len(parents)
    M[:] = 0.0
    for j in range(n):
        for i in range(j, n):
            if _descends(parents, i, j):
                M[i, j] = _dot(r[i], S[j])
        M[j, j] += armature[j]
        i = parents[j]
        while i >= 0:
            M[i, j] = _dot(S[i], r[j])
            i = parents[i]


@njit(cache=True)
def _accelerations(chain, tau, work):
    """qdd = M^-1 (tau - S_i'F_i) from the bias forces F (qdd = 0) and the Cholesky factor of M, then
    a_i += sum_{k <= i} S_k qdd_k and F_i += sum_{k >= i} I_k (that change of a_k)."""
    parents, qdd, S, acc, F, L, inertia, change, force = chain[0], work[1], work[4], work[6], work[9], work[13], \
        work[19], work[20], work[21]
    n = len(tau)
    for i in range(n):
        qdd[i] = tau[i] - _dot(S[i], F[i])
    _solve_by_cholesky(L, qdd)
    for i in range(n):
        p = parents[i]
        for r in range(6):
            change[i, r] = (0.0 if p < 0 else change[p, r]) + S[i, r] * qdd[i]
        _add_vector(acc[i], change[i])
        _times(inertia[i], change[i], force[i], False)
    for i in range(n - 1, -1, -1):
        _add_vector(F[i], force[i])
        if parents[i] >= 0:
            _add_vector(force[parents[i]], force[i])


@njit(cache=True)
def rnea_partials(chain, q, v, tau, work):
    """a = FD(q, v, tau) into work[1], the Cholesky factor of M into work[13] and dRNEA/d(q, v, qdd)
    at (q, v, a) into work[12] (n, 3n): [dtau/dq, dtau/dv, M] (module docstring)."""
    parents, base = chain[0], chain[6]
    S, vel, acc, IC, BC, F, r, b, dtau = work[4], work[5], work[6], work[7], work[8], work[9], work[10], \
        work[11], work[12]
    u, psi, on_q, on_v = work[14], work[15], work[16], work[17]
    n = len(q)
    _world_kinematics(chain, q, v, work)
    _composites(chain, work)
    _mass_matrix(chain, work, dtau[:, 2 * n:])
    _cholesky(dtau[:, 2 * n:], work[13])
    _accelerations(chain, tau, work)
    for j in range(n):
        p = parents[j]
        u[:], psi[:] = 0.0, 0.0
        if p >= 0:
            _add_motion_cross(S[j], vel[p], 1.0, u)
            _add_motion_cross(vel[p], u, 1.0, psi)
        _add_motion_cross(S[j], base if p < 0 else acc[p], 1.0, psi)
        for i in range(n):
            dtau[i, j], dtau[i, n + j] = 0.0, 0.0
            if i >= j and _descends(parents, i, j):
                dtau[i, j] = _dot(b[i], u) - _dot(r[i], psi)
                dtau[i, n + j] = -_dot(b[i], S[j]) - 2.0 * _dot(r[i], u)
        on_q[:], on_v[:] = 0.0, 0.0  # S_j x* F_j - IC_j psi_j + BC_j u_j, and -(BC_j S_j + 2 IC_j u_j)
        _add_force_cross(S[j], F[j], 1.0, on_q)
        for row in range(6):
            for c in range(6):
                on_q[row] += BC[j, row, c] * u[c] - IC[j, row, c] * psi[c]
                on_v[row] -= BC[j, row, c] * S[j, c] + 2.0 * IC[j, row, c] * u[c]
        i = p
        while i >= 0:
            dtau[i, j], dtau[i, n + j] = _dot(S[i], on_q), _dot(S[i], on_v)
            i = parents[i]


@njit(cache=True)
def _cholesky(M, L):
    """L lower triangular with L L' = M, from M's lower triangle."""
    n = len(M)
    for c in range(n):
        for r in range(c, n):
            total = M[r, c]
            for m in range(c):
                total -= L[r, m] * L[c, m]
            L[r, c] = np.sqrt(total) if r == c else total / L[c, c]


@njit(cache=True)
def _solve_by_cholesky(L, x):
    """x <- (L L')^-1 x: L y = x, then L' x = y."""
    n = len(x)
    for r in range(n):
        for m in range(r):
            x[r] -= L[r, m] * x[m]
        x[r] /= L[r, r]
    for r in range(n - 1, -1, -1):
        for m in range(r + 1, n):
            x[r] -= L[m, r] * x[m]
        x[r] /= L[r, r]


@njit(cache=True)
def _inverse_by_cholesky(L, out):
    """out = (L L')^-1, column by column, its upper triangle mirrored."""
    n = len(L)
    for c in range(n):
        out[:, c] = 0.0
        out[c, c] = 1.0
        _solve_by_cholesky(L, out[:, c])
    for r in range(n):
        for c in range(r):
            out[r, c] = out[c, r]


@njit(cache=True)
def aba_derivatives(chain, q, v, tau, work, da_dq, da_dv, minv):
    """da/dq, da/dv and da/dtau = M^-1 of the ABA at (q, v, tau) (module docstring), into the last
    three (n, n) arrays; ``work`` from ``derivative_workspace(n)``."""
    n = len(q)
    rnea_partials(chain, q, v, tau, work)
    dtau = work[12]
    _inverse_by_cholesky(work[13], minv)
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
