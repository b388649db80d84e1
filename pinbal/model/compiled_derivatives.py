"""The plan's dynamics derivatives compiled (numba): da/dq, da/dv and da/dtau = M^-1 of the ABA of a
revolute tree (``pinbal.model.compiled_chain``), and the Euler step's Jacobians (``pinbal.model.dynamics``) at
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

On a planar chain the 6-vectors and 6 x 6 matrices are computed on the chain's plane, three
components (``pinbal.model.compiled_chain``: each sum keeps its nonzero terms, in order; the work arrays
start at zero).

Pinocchio stays the reference: ``compiled_derivatives`` accepts a chain only after these agree with
``pinocchio.computeABADerivatives`` at random states.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numba import njit

from pinbal.model.compiled_chain import CHECK_STATES, _motion_transform, _times, checked_once, random_states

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
    knots = list(random_states(model, rng, states))
    q, v, tau = (np.array(column) for column in zip(*knots))
    da_dq, da_dv, minv = np.empty((states, n, n)), np.empty((states, n, n)), np.empty((states, n, n))
    aba_derivatives(chain, np.hstack((q, v)), tau, da_dq, da_dv, minv)
    for k, knot in enumerate(knots):
        reference = [np.array(block) for block in pin.computeABADerivatives(model, data, *knot)]
        reference[2] = np.triu(reference[2]) + np.triu(reference[2], 1).T
        for ours, theirs in zip((da_dq[k], da_dv[k], minv[k]), reference):
            worst = max(worst, float(np.max(np.abs(ours - theirs)) / (1.0 + np.max(np.abs(theirs)))))
    return worst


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
def _add_matrix(out, a, plane):
    """out += a (6 x 6, the rows and columns of ``plane``; written out: numba's in-place slice
    arithmetic costs several times more)."""
    for r in plane:
        for c in plane:
            out[r, c] += a[r, c]


@njit(cache=True, inline="always")
def _add_vector(out, a, plane):
    """out += a (6-vectors, the components of ``plane``)."""
    for r in plane:
        out[r] += a[r]


@njit(cache=True, inline="always")
def _descends(parents, i, j):
    """Whether joint i is joint j or one of its descendants (i >= j)."""
    while i > j:
        i = parents[i]
    return i == j


@njit(cache=True, inline="always")
def _dot(a, b, plane):
    """a'b of two 6-vectors (over the components of ``plane``: the others are zero)."""
    total = 0.0
    for r in plane:
        total += a[r] * b[r]
    return total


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
    for r in range(3):  # I_c R' into the upper left block, scratch before that block is set
        for col in range(3):
            total = 0.0
            for k in range(3):
                i_c = inertia[3 + r, 3 + k] - m * ((squared if r == k else 0.0) - c[r] * c[k])
                total += i_c * R[col, k]
            out[r, col] = total
    for r in range(3):
        for col in range(3):
            total = 0.0
            for k in range(3):
                total += R[r, k] * out[k, col]
            out[3 + r, 3 + col] = total + m * ((squared_w if r == col else 0.0) - cw[r] * cw[col])
    for r in range(3):
        for col in range(3):
            out[r, col] = 0.0
        out[r, r] = m
        for col in range(3):
            out[3 + r, col] = 0.0
    for r, col, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):  # m [cw]x: entry (r, col) = -m cw_k, (col, r) = m cw_k
        out[3 + r, col], out[3 + col, r] = -m * cw[k], m * cw[k]
    for r in range(3):
        for col in range(3):
            out[r, 3 + col] = out[3 + col, r]


@njit(cache=True, inline="always")
def _cross_matrix(x, o, out, which):
    """out[which] = [y]x, the 3 x 3 matrix of y cross, y = x[o:o + 3]."""
    out[which, 0, 0], out[which, 0, 1], out[which, 0, 2] = 0.0, -x[o + 2], x[o + 1]
    out[which, 1, 0], out[which, 1, 1], out[which, 1, 2] = x[o + 2], 0.0, -x[o]
    out[which, 2, 0], out[which, 2, 1], out[which, 2, 2] = -x[o + 1], x[o], 0.0


@njit(cache=True, inline="always")
def _bias_matrix(inertia, v, h, out, crosses, plane):
    """out = B = I [v]x - [v]x* I + [h]x-bar, that is B m = I (v x m) - v x* I m - m x* h (module
    docstring), from the blocks [v]x = [[W, V], [0, W]], [v]x* = [[W, 0], [V, W]] (W = [v_ang]x,
    V = [v_lin]x) and m -> -m x* h = [[0, H_lin], [H_lin, H_ang]] m: each entry of ``plane``'s rows
    and columns as (I [v]x) - ([v]x* I) + [h]x-bar; ``crosses`` a (4, 3, 3) scratch."""
    _cross_matrix(v, 3, crosses, 0)  # W
    _cross_matrix(v, 0, crosses, 1)  # V
    _cross_matrix(h, 0, crosses, 2)  # H_lin
    _cross_matrix(h, 3, crosses, 3)  # H_ang
    for r in plane:
        for c in plane:
            right, below = c % 3, r % 3  # the column of [v]x's blocks, the row of [v]x*'s
            product, total = 0.0, 0.0
            for k in range(3):  # I [v]x: I[r, :3] W (left) or I[r, :3] V + I[r, 3:] W (right)
                if c < 3:
                    product += inertia[r, k] * crosses[0, k, c]
                else:
                    product += inertia[r, k] * crosses[1, k, right] + inertia[r, 3 + k] * crosses[0, k, right]
            for k in range(3):  # [v]x* I: W I[:3, c] (top) or V I[:3, c] + W I[3:, c] (bottom)
                if r < 3:
                    total += crosses[0, r, k] * inertia[k, c]
                else:
                    total += crosses[1, below, k] * inertia[k, c] + crosses[0, below, k] * inertia[3 + k, c]
            out[r, c] = product - total
            if r < 3 and c >= 3:
                out[r, c] += crosses[2, r, right]
            elif r >= 3:
                out[r, c] += crosses[2, below, c] if c < 3 else crosses[3, below, right]


@njit(cache=True, inline="always")
def _world_placement(X, translations, Rw, pw, i, p):
    """Rw_i = Rw_p (R_i Rot(a_i, q_i)) and pw_i = pw_p + Rw_p p_i, from X_i (its upper left block is
    (R_i Rot)'); p < 0: the world's frame."""
    for r in range(3):
        if p < 0:
            pw[i, r] = translations[i, r]
            for col in range(3):
                Rw[i, r, col] = X[i, col, r]
            continue
        pw[i, r] = pw[p, r]
        for col in range(3):
            pw[i, r] += Rw[p, r, col] * translations[i, col]
            Rw[i, r, col] = Rw[p, r, 0] * X[i, col, 0] + Rw[p, r, 1] * X[i, col, 1] + Rw[p, r, 2] * X[i, col, 2]


class DerivativeWork(NamedTuple):
    """``aba_derivatives``' work arrays for n joints (the module docstring's names), per joint in the
    world frame, then RNEA's partials, M's Cholesky factor and scratch."""

    X: np.ndarray  # (n, 6, 6) motion transforms
    Rw: np.ndarray  # (n, 3, 3) world rotations R
    pw: np.ndarray  # (n, 3) world positions p
    inertia: np.ndarray  # (n, 6, 6) I of each body alone
    IC: np.ndarray  # (n, 6, 6) composite inertias
    BC: np.ndarray  # (n, 6, 6) composite B
    S: np.ndarray  # (n, 6) motion subspaces
    vel: np.ndarray  # (n, 6) v
    acc: np.ndarray  # (n, 6) a
    F: np.ndarray  # (n, 6) subtree forces
    r: np.ndarray  # (n, 6) IC S
    b: np.ndarray  # (n, 6) BC'S
    change: np.ndarray  # (n, 6) the change of a by qdd
    force: np.ndarray  # (n, 6) its force
    dtau: np.ndarray  # (n, 3n) dRNEA/dq, dRNEA/dv, M
    L: np.ndarray  # (n, n) Cholesky factor of M
    qdd: np.ndarray  # (n, 1)
    crosses: np.ndarray  # (4, 3, 3) scratch
    u: np.ndarray  # (6,) u_j
    psi: np.ndarray  # (6,) psi_j
    on_q: np.ndarray  # (6,) scratch
    on_v: np.ndarray  # (6,) scratch
    h: np.ndarray  # (6,) scratch


@njit(cache=True, inline="always")
def _derivative_work(n):
    """``DerivativeWork`` of n joints (the components a planar chain's kernels leave out stay zero)."""
    return DerivativeWork(np.zeros((n, 6, 6)), np.empty((n, 3, 3)), np.empty((n, 3)), np.zeros((n, 6, 6)),
                          np.zeros((n, 6, 6)), np.zeros((n, 6, 6)), np.zeros((n, 6)), np.zeros((n, 6)),
                          np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6)),
                          np.zeros((n, 6)), np.empty((n, 3 * n)), np.empty((n, n)), np.empty((n, 1)),
                          np.empty((4, 3, 3)), np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6))


@njit(cache=True, inline="always")
def _world_kinematics(chain, xs, k, w):
    """Per joint the world placement R, p, S, v, the acceleration a at qdd = 0, and I (also into IC),
    B (into BC) and f (into F) of its body alone, at the knot (q, v) = xs[k]."""
    parents, rotations, translations, axes, inertias, base, plane = chain[0], chain[1], chain[2], chain[3], \
        chain[4], chain[6], chain[7]
    X, Rw, pw, S, vel, acc, inertia, IC, BC, F, h, crosses = (w.X, w.Rw, w.pw, w.S, w.vel, w.acc, w.inertia, w.IC,
                                                              w.BC, w.F, w.h, w.crosses)
    n = len(parents)
    for i in range(n):
        p = parents[i]
        _motion_transform(rotations[i], translations[i], axes[i], xs[k, i], X[i])
        _world_placement(X, translations, Rw, pw, i, p)
        for r in range(3):
            S[i, 3 + r] = Rw[i, r, 0] * axes[i, 0] + Rw[i, r, 1] * axes[i, 1] + Rw[i, r, 2] * axes[i, 2]
        S[i, 0] = pw[i, 1] * S[i, 5] - pw[i, 2] * S[i, 4]  # p x w
        S[i, 1] = pw[i, 2] * S[i, 3] - pw[i, 0] * S[i, 5]
        S[i, 2] = pw[i, 0] * S[i, 4] - pw[i, 1] * S[i, 3]
        for r in plane:
            vel[i, r] = (0.0 if p < 0 else vel[p, r]) + S[i, r] * xs[k, n + i]
            acc[i, r] = base[r] if p < 0 else acc[p, r]
        _add_motion_cross(vel[i], S[i], xs[k, n + i], acc[i])
        _world_inertia(inertias[i], Rw[i], pw[i], inertia[i])
        for r in plane:
            for c in plane:
                IC[i, r, c] = inertia[i, r, c]
        _times(IC[i], vel[i], h, False, plane)
        _times(IC[i], acc[i], F[i], False, plane)
        _add_force_cross(vel[i], h, 1.0, F[i])
        _bias_matrix(IC[i], vel[i], h, BC[i], crosses, plane)


@njit(cache=True, inline="always")
def _composites(parents, w, plane):
    """IC, BC and F summed over each subtree, then r_i = IC_i S_i and b_i = BC_i'S_i."""
    S, IC, BC, F, r, b = w.S, w.IC, w.BC, w.F, w.r, w.b
    for i in range(len(parents) - 1, -1, -1):
        _times(IC[i], S[i], r[i], False, plane)
        _times(BC[i], S[i], b[i], True, plane)
        p = parents[i]
        if p >= 0:
            _add_matrix(IC[p], IC[i], plane)
            _add_matrix(BC[p], BC[i], plane)
            _add_vector(F[p], F[i], plane)


@njit(cache=True, inline="always")
def _mass_matrix(parents, armature, w, plane):
    """M_ij = r_i'S_j for i >= j, S_i'r_j for i an ancestor of j, plus the armature (module
    docstring), into the columns 2n.. of dtau."""
    S, r, dtau = w.S, w.r, w.dtau
    n = len(parents)
    for i in range(n):
        for j in range(n):
            dtau[i, 2 * n + j] = 0.0
    for j in range(n):
        for i in range(j, n):
            if _descends(parents, i, j):
                dtau[i, 2 * n + j] = _dot(r[i], S[j], plane)
        dtau[j, 2 * n + j] += armature[j]
        i = parents[j]
        while i >= 0:
            dtau[i, 2 * n + j] = _dot(S[i], r[j], plane)
            i = parents[i]


@njit(cache=True, inline="always")
def _accelerations(parents, us, k, w, plane):
    """qdd = M^-1 (tau - S_i'F_i), tau = us[k], from the bias forces F (qdd = 0) and the Cholesky factor
    L of M, then a_i += sum_{k <= i} S_k qdd_k and F_i += sum_{k >= i} I_k (that change of a_k)."""
    qdd, S, acc, F, L, inertia, change, force = w.qdd, w.S, w.acc, w.F, w.L, w.inertia, w.change, w.force
    n = len(parents)
    for i in range(n):
        qdd[i, 0] = us[k, i] - _dot(S[i], F[i], plane)
    _solve_by_cholesky(L, qdd, 0)
    for i in range(n):
        p = parents[i]
        for r in plane:
            change[i, r] = (0.0 if p < 0 else change[p, r]) + S[i, r] * qdd[i, 0]
        _add_vector(acc[i], change[i], plane)
        _times(inertia[i], change[i], force[i], False, plane)
    for i in range(n - 1, -1, -1):
        _add_vector(F[i], force[i], plane)
        if parents[i] >= 0:
            _add_vector(force[parents[i]], force[i], plane)


@njit(cache=True, inline="always")
def _rnea_partials(parents, base, w, plane):
    """dRNEA/dq, dRNEA/dv at (q, v, a) into the columns ..2n of dtau (module docstring), from the
    world kinematics, the composites and the accelerations' forces."""
    S, vel, acc, IC, BC, F, r, b, dtau = w.S, w.vel, w.acc, w.IC, w.BC, w.F, w.r, w.b, w.dtau
    u, psi, on_q, on_v = w.u, w.psi, w.on_q, w.on_v
    n = len(parents)
    for j in range(n):
        p = parents[j]
        for row in range(6):
            u[row], psi[row] = 0.0, 0.0
        if p >= 0:
            _add_motion_cross(S[j], vel[p], 1.0, u)
            _add_motion_cross(vel[p], u, 1.0, psi)
            _add_motion_cross(S[j], acc[p], 1.0, psi)
        else:
            _add_motion_cross(S[j], base, 1.0, psi)
        for i in range(n):
            dtau[i, j], dtau[i, n + j] = 0.0, 0.0
            if i >= j and _descends(parents, i, j):
                dtau[i, j] = _dot(b[i], u, plane) - _dot(r[i], psi, plane)
                dtau[i, n + j] = -_dot(b[i], S[j], plane) - 2.0 * _dot(r[i], u, plane)
        for row in range(6):  # S_j x* F_j - IC_j psi_j + BC_j u_j, and -(BC_j S_j + 2 IC_j u_j)
            on_q[row], on_v[row] = 0.0, 0.0
        _add_force_cross(S[j], F[j], 1.0, on_q)
        for row in plane:
            for c in plane:
                on_q[row] += BC[j, row, c] * u[c] - IC[j, row, c] * psi[c]
                on_v[row] -= BC[j, row, c] * S[j, c] + 2.0 * IC[j, row, c] * u[c]
        i = p
        while i >= 0:
            dtau[i, j], dtau[i, n + j] = _dot(S[i], on_q, plane), _dot(S[i], on_v, plane)
            i = parents[i]


@njit(cache=True, inline="always")
def _cholesky(M, offset, L):
    """L lower triangular with L L' = M, M the columns offset.. of ``M``, from its lower triangle."""
    n = len(L)
    for c in range(n):
        for r in range(c, n):
            total = M[r, offset + c]
            for m in range(c):
                total -= L[r, m] * L[c, m]
            L[r, c] = np.sqrt(total) if r == c else total / L[c, c]


@njit(cache=True, inline="always")
def _solve_by_cholesky(L, x, c):
    """x[:, c] <- (L L')^-1 x[:, c]: L y = x, then L' x = y."""
    n = len(L)
    for r in range(n):
        for m in range(r):
            x[r, c] -= L[r, m] * x[m, c]
        x[r, c] /= L[r, r]
    for r in range(n - 1, -1, -1):
        for m in range(r + 1, n):
            x[r, c] -= L[m, r] * x[m, c]
        x[r, c] /= L[r, r]


@njit(cache=True, inline="always")
def _inverse_by_cholesky(L, out, k):
    """out[k] = (L L')^-1, column by column, its upper triangle mirrored."""
    n = len(L)
    for c in range(n):
        for r in range(n):
            out[k, r, c] = 0.0
        out[k, c, c] = 1.0
        _solve_by_cholesky(L, out[k], c)
    for r in range(n):
        for c in range(r):
            out[k, r, c] = out[k, c, r]


@njit(cache=True)
def aba_derivatives(chain, xs, us, da_dq, da_dv, minv):
    """da/dq, da/dv and da/dtau = M^-1 of the ABA at the knots (q, v) = xs[k], tau = us[k] (module
    docstring), into da_dq, da_dv, minv (N, n, n), with the work arrays of ``DerivativeWork``."""
    parents, armature, base, plane = chain[0], chain[5], chain[6], chain[7]
    n = len(parents)
    w = _derivative_work(n)
    dtau, L = w.dtau, w.L
    for k in range(len(us)):
        _world_kinematics(chain, xs, k, w)
        _composites(parents, w, plane)
        _mass_matrix(parents, armature, w, plane)
        _cholesky(dtau, 2 * n, L)
        _accelerations(parents, us, k, w, plane)
        _rnea_partials(parents, base, w, plane)
        _inverse_by_cholesky(L, minv, k)
        for row in range(n):
            for c in range(n):
                dq, dv = 0.0, 0.0
                for m in range(n):
                    dq -= minv[k, row, m] * dtau[m, c]
                    dv -= minv[k, row, m] * dtau[m, n + c]
                da_dq[k, row, c] = dq
                da_dv[k, row, c] = dv


@njit(cache=True)
def step_jacobians(chain, dt, xs, us, fx, fu):
    """fx (N, 2n, 2n) and fu (N, 2n, n) of the Euler step v+ = v + dt a, q+ = q + dt v+ at the
    knots xs[:N], us (``pinbal.model.dynamics``), into fx and fu; the same arithmetic as Pinocchio's path."""
    count, n = us.shape
    da_dq, da_dv, minv = np.empty((count, n, n)), np.empty((count, n, n)), np.empty((count, n, n))
    aba_derivatives(chain, xs, us, da_dq, da_dv, minv)
    for k in range(count):
        for r in range(n):
            for c in range(2 * n):
                g = dt * (da_dq[k, r, c] if c < n else da_dv[k, r, c - n])  # dv+/dx
                if c == n + r:
                    g += 1.0
                fx[k, n + r, c] = g
                h = dt * g  # dq+/dx
                if c == r:
                    h += 1.0
                fx[k, r, c] = h
            for c in range(n):
                g = dt * minv[k, r, c]
                fu[k, n + r, c] = g
                fu[k, r, c] = dt * g
