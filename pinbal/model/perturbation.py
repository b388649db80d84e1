"""The push: its size P (N s, the total impulse), and its shape (``pinbal.push_shape``): how
long it lasts, its force profile, where it lands and its direction.

An impulse (duration 0, the paper's push, Eq. 1) changes the joint velocities at once:

    dv = H(q)^-1 J(q)^T p,    p = |P| (sign(P) cos a, 0, sin a),

with H the joint-space inertia matrix, J the linear Jacobian of the push site (world axes) and a
the push's elevation above the horizontal (``angle``, degrees: positive pushes upward as well,
in either horizontal direction). Positive P pushes forward (+x).

A push of duration D > 0 delivers the same total impulse as a force over [0, D]: ``rect``,
f(t) = P / D; ``half-sine``, f(t) = (pi P / 2D) sin(pi t / D). Over step k of the time step T it
acts as the constant force p_k / T, p_k its impulse over [kT, (k+1)T] (exact: sum_k p_k = P), on
the generalised forces J(q)^T f (``pinbal.model.push_force``); the body starts upright at rest.

The site (``pinbal.model.push_site``): the URDF's ``push`` link, or ``LINK@HEIGHT``, a point HEIGHT
metres along a moving link's z axis from its origin.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from pinbal.errors import InputError
from pinbal.model.body import Body
from pinbal.model.push_site import Site
from pinbal.push_shape import IMPULSE, PushShape

MAX_PUSH = 200.0  # N s; ten times the largest push of the paper


def check_push(push: float) -> None:
    """Raise InputError unless ``push`` is finite and within +-MAX_PUSH N s."""
    if not np.isfinite(push) or abs(push) > MAX_PUSH:
        raise InputError(f"push {push} N s is not a finite number within +-{MAX_PUSH:g} N s")



def push_velocity(body: Body, push: float, q: np.ndarray | None = None, shape: PushShape = IMPULSE) -> np.ndarray:
    """Joint velocity change dv caused by an impulse ``push`` (N s) of ``shape``'s site and angle."""
    check_push(push)
    q = np.zeros(body.nq) if q is None else q
    model, data = body.model, body.model.createData()
    if shape.site is None and shape.angle == 0.0:  # the paper's push
        jacobian = pin.computeFrameJacobian(model, data, q, body.push_frame, pin.LOCAL_WORLD_ALIGNED)[:3]
        impulse = np.array([push, 0.0, 0.0])
    else:
        jacobian, impulse = Site(body, shape.site).jacobian(q), shape.impulse(push)
    inertia = pin.crba(model, data, q)
    inertia = np.triu(inertia) + np.triu(inertia, 1).T
    return np.linalg.solve(inertia, jacobian.reshape(3, body.nq).T @ impulse)


def pushed_state(body: Body, push: float, shape: PushShape = IMPULSE) -> np.ndarray:
    """State x0 = (0, dv): upright at rest, just after an impulse; upright at rest (0, 0) at the
    onset of a push that lasts."""
    if not shape.impulsive:
        check_push(push)
        return np.zeros(2 * body.nq)
    return np.concatenate((np.zeros(body.nq), push_velocity(body, push, shape=shape)))
