"""The push of Eq. 1: a horizontal impulse p at the push site changes the joint velocities by

    dv = H(q)^-1 J(q)^T (p, 0, 0),

with H the joint-space inertia matrix and J the linear Jacobian of the push frame (world axes).
Positive p pushes forward (+x).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from pinbal.errors import InputError
from pinbal.model.body import Body

MAX_PUSH = 200.0  # N s; ten times the largest push of the paper


def check_push(push: float) -> None:
    """Raise InputError unless ``push`` is finite and within +-MAX_PUSH N s."""
    if not np.isfinite(push) or abs(push) > MAX_PUSH:
        raise InputError(f"push {push} N s is not a finite number within +-{MAX_PUSH:g} N s")


def push_velocity(body: Body, push: float, q: np.ndarray | None = None) -> np.ndarray:
    """Joint velocity change dv caused by a horizontal impulse ``push`` (N s) at the push site."""
    check_push(push)
    model, data = body.model, body.model.createData()
    q = np.zeros(body.nq) if q is None else q
    jacobian = pin.computeFrameJacobian(model, data, q, body.push_frame, pin.LOCAL_WORLD_ALIGNED)
    inertia = pin.crba(model, data, q)
    inertia = np.triu(inertia) + np.triu(inertia, 1).T
    impulse = np.array([push, 0.0, 0.0])
    return np.linalg.solve(inertia, jacobian[:3].reshape(3, body.nq).T @ impulse)


def pushed_state(body: Body, push: float) -> np.ndarray:
    """State x0 = (0, dv): upright at rest, just after the push."""
    return np.concatenate((np.zeros(body.nq), push_velocity(body, push)))
