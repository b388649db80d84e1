"""The plan's free dynamics compiled (numba): the articulated-body algorithm (ABA, Featherstone 2008,
ch. 7) of a tree of revolute joints, and box-DDP's closed-loop rollout on its semi-implicit Euler
step (``pinbal.model.dynamics``), so that a rollout is one compiled call instead of a Pinocchio call per knot.

Spatial vectors in Pinocchio's order: motion m = (v, w), force f = (f, n). Joint i turns about the
unit axis a_i (motion subspace S_i = (0, a_i)) at the placement (R_i, p_i) in its parent's frame; at
angle q_i its frame is (R_i Rot(a_i, q_i), p_i), and X_i = [[E, -E [p_i]x], [0, E]] with
E = (R_i Rot(a_i, q_i))' maps the parent's motion coordinates to joint i's. With a_root = -gravity:

    root to tips:  v_i = X_i v_p + S_i qd_i,   c_i = v_i x S_i qd_i,   pA_i = v_i x* I_i v_i
    tips to root:  U_i = IA_i S_i,   D_i = S_i'U_i + armature_i,   u_i = tau_i - S_i'pA_i,
                   IA_p += X_i'Ia_i X_i,   pA_p += X_i'(pA_i + Ia_i c_i + U_i u_i / D_i),   Ia_i = IA_i - U_i U_i'/D_i
    root to tips:  a'_i = X_i a_p + c_i,   qdd_i = (u_i - U_i'a'_i) / D_i,   a_i = a'_i + S_i qdd_i

A planar chain (``_plane``: every axis +-e_k, every placement turning about e_k and moving normal to
it, inertias and gravity coupling nothing in the plane to the rest) moves in its plane: v normal to
e_k, w along it, and its forces alike, so three of the six components of every motion and force stay
exactly zero. The kernels then loop over the other three only (the chain's last entry, its plane:
all six for any other chain). Every product they leave out has a zero factor, so each sum adds the
same nonzero terms in the same order, and every result is the six-component one bit for bit (the
work arrays start at zero, so the components left out stay zero).

Pinocchio stays the reference: ``compiled_chain`` returns the model's arrays only for revolute
joints, and only after the compiled ABA agrees with ``pinocchio.aba`` at random states.
"""
from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numba import njit

REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
CHECK_STATES, CHECK_TOLERANCE = 20, 1e-12  # relative to 1 + |a|, the largest acceleration
_CHECKED: dict[bytes, bool] = {}  # the checks' verdicts by what and the model's arrays


def compiled_chain(model: pin.Model) -> tuple | None:
    """The model's arrays for ``aba`` and ``closed_loop_rollout``: (parents, rotations, translations,
    axes, inertias, armature, base acceleration, plane: ``_plane``); None (with a warning for a mismatch) where the
    model is not a tree of revolute joints or the compiled ABA disagrees with Pinocchio's."""
    chain = chain_arrays(model)
    if chain is None:
        return None
    agrees = checked_once((*chain, np.asarray(model.effortLimit)), "dynamics", CHECK_TOLERANCE,
                          lambda: largest_mismatch(model, chain, np.random.default_rng(0), CHECK_STATES))
    return chain if agrees else None


def chain_arrays(model: pin.Model) -> tuple | None:
    """``compiled_chain``'s arrays unchecked (Pinocchio's and the kernels' ABA not compared, so nothing
    compiles: ``pinbal.model.kernel_cache`` types them); None where the model is not a tree of revolute joints."""
    joints = list(model.joints)[1:]
    if not joints or any(joint.shortname() not in REVOLUTE or joint.idx_q != i for i, joint in enumerate(joints)):
        return None
    axes = []
    for joint in joints:
        data = joint.createData()
        joint.calc(data, np.zeros(1))
        motion = np.asarray(data.S).reshape(6)
        if np.any(motion[:3] != 0.0) or abs(np.linalg.norm(motion[3:]) - 1.0) > 1e-15:
            return None
        axes.append(motion[3:])
    placements = list(model.jointPlacements)[1:]
    chain = (np.array(model.parents[1:], dtype=np.int64) - 1,
             np.array([p.rotation for p in placements]), np.array([p.translation for p in placements]),
             np.array(axes), np.array([inertia.matrix() for inertia in list(model.inertias)[1:]]),
             np.array(model.armature, dtype=float), -np.asarray(model.gravity.vector, dtype=float))
    return (*chain, _plane(*chain))


def _plane(parents, rotations, translations, axes, inertias, armature, base) -> tuple[int, ...]:
    """The spatial components that a motion of the chain can have: for a planar chain, one whose
    axes are all +-e_k, whose placements turn about e_k and move normal to it, and whose inertias
    and gravity couple nothing in the plane (v normal to e_k, w along it) to the rest, the three
    in-plane ones; else all six. The others stay exactly zero in every motion and force of the
    ABA, so the kernels leave out their products: each sum keeps its nonzero terms, in order."""
    for k in range(3):
        inside = [j for j in range(3) if j != k] + [3 + k]
        outside = [j for j in range(6) if j not in inside]
        if (np.all(np.abs(axes) == np.eye(3)[k])
                and np.all(rotations[:, k, inside[:2]] == 0.0) and np.all(rotations[:, inside[:2], k] == 0.0)
                and np.all(translations[:, k] == 0.0) and np.all(base[outside] == 0.0)
                and np.all(inertias[:, inside][:, :, outside] == 0.0) and np.all(inertias[:, outside][:, :, inside] == 0.0)):
            return tuple(inside)
    return tuple(range(6))


def checked_once(arrays: tuple, what: str, tolerance: float, mismatch) -> bool:
    """Whether compiled code agrees with Pinocchio's: ``mismatch()`` <= tolerance, computed once a
    process for the same ``arrays`` (the model's data), with a warning where it disagrees."""
    key = what.encode() + b"".join(np.ascontiguousarray(a).tobytes() for a in arrays)
    if key not in _CHECKED:
        worst = mismatch()
        _CHECKED[key] = worst <= tolerance
        if not _CHECKED[key]:
            warnings.warn(f"the compiled {what} differ from Pinocchio's by {worst:.3g}: using Pinocchio's",
                          stacklevel=3)
    return _CHECKED[key]


def random_states(model: pin.Model, rng: np.random.Generator, states: int):
    """``states`` random (q, v, tau): q uniform on [-pi, pi], v and tau normal (scale 3 rad/s, and
    the effort limits clipped to [1, 1e4] N m)."""
    n = model.nq
    for _ in range(states):
        q, v = rng.uniform(-np.pi, np.pi, n), rng.normal(0.0, 3.0, n)
        yield q, v, rng.normal(0.0, 1.0, n) * np.clip(np.asarray(model.effortLimit), 1.0, 1e4)


def largest_mismatch(model: pin.Model, chain: tuple, rng: np.random.Generator, states: int) -> float:
    """max |a - a_pinocchio| / (1 + |a_pinocchio|) over ``random_states``, a the ABA of
    ``closed_loop_rollout``, the kernel the solves run (so the check compiles none of its own): one
    step of dt = 1 s from (q, v) under tau, unclipped and without feedback, ends at v+ = v + a, and
    v+ - v is a to an ulp of v+ (about 1e-15 of 1 + |a| here, far below CHECK_TOLERANCE)."""
    data, worst, n = model.createData(), 0.0, model.nq
    xs, us, gains, zero = np.empty((2, 2 * n)), np.empty((1, n)), np.zeros((1, n, 2 * n)), np.zeros((1, 2 * n))
    unbounded = np.full(n, np.inf)
    for q, v, tau in random_states(model, rng, states):
        reference = np.asarray(pin.aba(model, data, q, v, tau))
        plan = ClosedLoop(np.concatenate((q, v)), tau.reshape(1, n).copy(), gains, zero, zero, -unbounded, unbounded)
        closed_loop_rollout(chain, 1.0, plan, xs, us)
        qdd = xs[1, n:] - v
        worst = max(worst, float(np.max(np.abs(qdd - reference)) / (1.0 + np.max(np.abs(reference)))))
    return worst


class Workspace(NamedTuple):
    """ABA's work arrays for n joints (the module docstring's names), float or complex: per joint,
    then Ia, h, pa of the joint at hand and two scratch arrays."""

    X: np.ndarray  # (n, 6, 6) motion transforms
    vel: np.ndarray  # (n, 6) v
    bias: np.ndarray  # (n, 6) c
    IA: np.ndarray  # (n, 6, 6)
    pA: np.ndarray  # (n, 6)
    U: np.ndarray  # (n, 6)
    D: np.ndarray  # (n,)
    u: np.ndarray  # (n,)
    acc: np.ndarray  # (n, 6) a
    Ia: np.ndarray  # (6, 6)
    h: np.ndarray  # (6,)
    pa: np.ndarray  # (6,)
    square: np.ndarray  # (6, 6) scratch
    scratch: np.ndarray  # (6,) scratch


class ClosedLoop(NamedTuple):
    """A closed-loop rollout's inputs (``closed_loop_rollout``), N knots, n joints, C-contiguous floats."""

    x0: np.ndarray  # (2n,) the first state
    u_ff: np.ndarray  # (N, n) feed-forward controls
    K: np.ndarray  # (N, n, 2n) feedback gains
    xs_ref: np.ndarray  # (N, 2n), or more rows: the states the feedback acts about
    offsets: np.ndarray  # (N, 2n) subtracted from each step (the gaps' share kept)
    lower: np.ndarray  # (n,) the controls' box
    upper: np.ndarray  # (n,)


@njit(cache=True)
def workspace(n):
    """``Workspace`` of n joints, zeros (the components a planar chain's kernels leave out stay zero)."""
    return Workspace(np.zeros((n, 6, 6)), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6, 6)), np.zeros((n, 6)),
                     np.zeros((n, 6)), np.zeros(n), np.zeros(n), np.zeros((n, 6)), np.zeros((6, 6)), np.zeros(6),
                     np.zeros(6), np.zeros((6, 6)), np.zeros(6))


@njit(cache=True, inline="always")
def _motion_transform(rotation, translation, axis, angle, X):
    """X = [[E, -E [p]x], [0, E]], E = (R Rot(axis, angle))' with Rot by Rodrigues' formula, into X."""
    s, c = np.sin(angle), np.cos(angle)
    a, r = axis, 1.0 - c
    turn = ((c + a[0] * a[0] * r, a[0] * a[1] * r - a[2] * s, a[0] * a[2] * r + a[1] * s),
            (a[0] * a[1] * r + a[2] * s, c + a[1] * a[1] * r, a[1] * a[2] * r - a[0] * s),
            (a[0] * a[2] * r - a[1] * s, a[1] * a[2] * r + a[0] * s, c + a[2] * a[2] * r))
    for row in range(6):  # written out, as every array operation of these kernels: numba keeps the
        for col in range(6):  # reference counts of a function's arrays wherever one is an array operation
            X[row, col] = 0.0
    for row in range(3):
        for col in range(3):
            e = 0.0  # E[row, col] = (R Rot)[col, row]
            for m in range(3):
                e += rotation[col, m] * turn[m][row]
            X[row, col] = X[row + 3, col + 3] = e
    p = translation
    for row in range(3):  # -E [p]x: column j of [p]x is p x e_j
        X[row, 3] = -(X[row, 1] * p[2] - X[row, 2] * p[1])
        X[row, 4] = -(X[row, 2] * p[0] - X[row, 0] * p[2])
        X[row, 5] = -(X[row, 0] * p[1] - X[row, 1] * p[0])


@njit(cache=True, inline="always")
def _cross(a, ao, b, bo, out, oo):
    """out[oo:oo + 3] = a[ao:ao + 3] x b[bo:bo + 3]."""
    out[oo] = a[ao + 1] * b[bo + 2] - a[ao + 2] * b[bo + 1]
    out[oo + 1] = a[ao + 2] * b[bo] - a[ao] * b[bo + 2]
    out[oo + 2] = a[ao] * b[bo + 1] - a[ao + 1] * b[bo]


@njit(cache=True, inline="always")
def _times(A, x, out, transposed, plane):
    """out = A x, or A'x (6 x 6 by 6), the components of ``plane`` only (the chain's: ``_plane``)."""
    for r in plane:
        s = 0.0
        for c in plane:
            s += (A[c, r] if transposed else A[r, c]) * x[c]
        out[r] = s


@njit(cache=True, inline="always")
def _transform(X, x, out, transposed, plane):
    """out = X x, or X'x, for a motion transform X = [[E, -E [p]x], [0, E]] (6 x 6 by 6, the components
    of ``plane``): as ``_times``, without the products of the zero block (each sum starts at 0.0 and
    adds the same nonzero products in the same order, so the values are ``_times``'s for finite inputs)."""
    for r in plane:
        s = 0.0
        for c in plane:
            if transposed and not (c >= 3 > r):  # X[c, r] = 0 for c >= 3 > r
                s += X[c, r] * x[c]
            elif not transposed and not (r >= 3 > c):  # X[r, c] = 0 for r >= 3 > c
                s += X[r, c] * x[c]
        out[r] = s


@njit(cache=True, inline="always")
def _add_congruence(X, Ia, out, work, plane):
    """out += X' Ia X (6 x 6, the rows and columns of ``plane``) for a motion transform X (``_transform``:
    the zero block's products left out); work: a 6 x 6 array."""
    for r in plane:
        for c in plane:
            s = 0.0
            for m in plane:
                if not (m >= 3 > c):  # X[m, c] = 0 for m >= 3 > c
                    s += Ia[r, m] * X[m, c]
            work[r, c] = s
    for r in plane:
        for c in plane:
            s = 0.0
            for m in plane:
                if not (m >= 3 > r):  # X[m, r] = 0 for m >= 3 > r
                    s += X[m, r] * work[m, c]
            out[r, c] += s


@njit(cache=True, inline="always")
def _root_to_tips(chain, q, v, work):
    """Pass 1: X_i, v_i, c_i, IA_i = I_i, pA_i = v_i x* I_i v_i (module docstring), into ``work``."""
    X, vel, bias, IA, pA, h, scratch = work.X, work.vel, work.bias, work.IA, work.pA, work.h, work.scratch
    parents, rotations, translations, axes, inertias, plane = chain[0], chain[1], chain[2], chain[3], chain[4], chain[7]
    for i in range(len(q)):
        _motion_transform(rotations[i], translations[i], axes[i], q[i], X[i])
        if parents[i] < 0:
            for m in range(6):
                vel[i, m] = 0.0
        else:
            _transform(X[i], vel[parents[i]], vel[i], False, plane)
        for m in range(3):  # w = scratch[:3]
            scratch[m] = axes[i, m] * v[i]
            vel[i, 3 + m] += scratch[m]
        _cross(vel[i], 0, scratch, 0, bias[i], 0)  # c = v x (0, w) = (v_lin x w, v_ang x w)
        _cross(vel[i], 3, scratch, 0, bias[i], 3)
        for r in plane:
            for c in plane:
                IA[i, r, c] = inertias[i, r, c]
        _times(inertias[i], vel[i], h, False, plane)
        _cross(vel[i], 3, h, 0, pA[i], 0)  # v x* h = (v_ang x h_lin, v_ang x h_ang + v_lin x h_lin)
        _cross(vel[i], 3, h, 3, pA[i], 3)
        _cross(vel[i], 0, h, 0, scratch, 3)  # t = scratch[3:]
        for m in range(3):
            pA[i, 3 + m] += scratch[3 + m]


@njit(cache=True, inline="always")
def _tips_to_root(chain, tau, work):
    """Pass 2: U_i, D_i, u_i, and IA, pA of each parent (module docstring), into ``work``."""
    X, bias, IA, pA, U, D, u = work.X, work.bias, work.IA, work.pA, work.U, work.D, work.u
    Ia, h, pa, square = work.Ia, work.h, work.pa, work.square
    parents, axes, armature, plane = chain[0], chain[3], chain[5], chain[7]
    for i in range(len(tau) - 1, -1, -1):
        a = axes[i]
        for r in plane:
            U[i, r] = IA[i, r, 3] * a[0] + IA[i, r, 4] * a[1] + IA[i, r, 5] * a[2]
        D[i] = a[0] * U[i, 3] + a[1] * U[i, 4] + a[2] * U[i, 5] + armature[i]
        u[i] = tau[i] - (a[0] * pA[i, 3] + a[1] * pA[i, 4] + a[2] * pA[i, 5])
        p = parents[i]
        if p < 0:
            continue
        for r in plane:
            for c in plane:
                Ia[r, c] = IA[i, r, c] - U[i, r] * U[i, c] / D[i]
        _times(Ia, bias[i], pa, False, plane)
        for r in plane:
            pa[r] += pA[i, r] + U[i, r] * (u[i] / D[i])
        _add_congruence(X[i], Ia, IA[p], square, plane)
        _transform(X[i], pa, h, True, plane)
        for r in plane:
            pA[p, r] += h[r]


@njit(cache=True, inline="always")
def aba(chain, q, v, tau, work, qdd):
    """qdd = ABA(q, v, tau) into qdd (the module docstring); ``work`` from ``workspace(n)``."""
    parents, axes, base, plane = chain[0], chain[3], chain[6], chain[7]
    X, bias, U, u, D, acc = work.X, work.bias, work.U, work.u, work.D, work.acc
    _root_to_tips(chain, q, v, work)
    _tips_to_root(chain, tau, work)
    for i in range(len(q)):
        if parents[i] < 0:
            _transform(X[i], base, acc[i], False, plane)
        else:
            _transform(X[i], acc[parents[i]], acc[i], False, plane)
        s = 0.0
        for r in plane:
            acc[i, r] += bias[i, r]
            s += U[i, r] * acc[i, r]
        qdd[i] = (u[i] - s) / D[i]
        for m in range(3):
            acc[i, 3 + m] += axes[i, m] * qdd[i]


@njit(cache=True, inline="always")
def _clip(u, lower, upper):
    """min(upper, max(lower, u)), NaN kept (np.minimum(upper, np.maximum(lower, u)))."""
    if u < lower:
        return lower
    if u > upper:
        return upper
    return u


@njit(cache=True, inline="always")
def feedback_control(i, plan, xs, dx, us):
    """us_i = clip(u_ff_i + K_i (xs_i - xs_ref_i), lower, upper) into us[i] (``plan``: a ``ClosedLoop``);
    dx: a 2n work vector."""
    u_ff, K, xs_ref, lower, upper = plan.u_ff, plan.K, plan.xs_ref, plan.lower, plan.upper
    for j in range(len(dx)):
        dx[j] = xs[i, j] - xs_ref[i, j]
    for a in range(len(lower)):
        s = 0.0
        for b in range(len(dx)):
            s += K[i, a, b] * dx[b]
        us[i, a] = _clip(u_ff[i, a] + s, lower[a], upper[a])


@njit(cache=True, inline="always")
def euler_step(i, chain, dt, xs, us, offsets, target, qdd, work):
    """target_{i+1} = the Euler step v+ = v + dt ABA(q, v, us_i), q+ = q + dt v+ from xs_i, less offsets_i
    (qdd, work: ``aba``'s)."""
    n = len(qdd)
    aba(chain, xs[i, :n], xs[i, n:], us[i], work, qdd)
    for j in range(n):
        v_next = xs[i, n + j] + dt * qdd[j]
        target[i + 1, n + j] = v_next - offsets[i, n + j]
        target[i + 1, j] = xs[i, j] + dt * v_next - offsets[i, j]


@njit(cache=True)
def closed_loop_rollout(chain, dt, plan, xs, us):
    """From xs_0 = x0: us_i = clip(u_ff_i + K_i (xs_i - xs_ref_i), lower, upper), then the Euler step
    v+ = v + dt ABA(q, v, us_i), q+ = q + dt v+, less offsets_i, into xs_{i+1} (``plan``: a ``ClosedLoop``)."""
    n = len(plan.lower)
    qdd, dx = np.empty(n), np.empty(2 * n)
    work = workspace(n)
    for j in range(2 * n):
        xs[0, j] = plan.x0[j]
    for i in range(len(plan.u_ff)):
        feedback_control(i, plan, xs, dx, us)
        euler_step(i, chain, dt, xs, us, plan.offsets, xs, qdd, work)
