"""Discrete-time rigid-body dynamics of a body: semi-implicit Euler on Pinocchio's ABA.

State x = (q, v), control u = tau. With a = ABA(q, v, tau) and time step T:

    v+ = v + T a,    q+ = q + T v+.

Derivatives by the chain rule from ``computeABADerivatives`` (da/dq, da/dv, da/dtau = M^-1):

    dv+/dx = [0 I] + T [da/dq  da/dv],    dv+/du = T M^-1,
    dq+/dx = [I 0] + T dv+/dx,            dq+/du = T dv+/du.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from pinbal.body import Body

TIME_STEP = 0.01


class Dynamics:
    """x+ = f(x, u) for one body, with the Jacobians of f batched over knots."""

    def __init__(self, body: Body, dt: float = TIME_STEP):
        self.body = body
        self.dt = dt
        self.n = body.nq
        self._data = body.model.createData()

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.asarray(pin.aba(self.body.model, self._data, q, v, tau)).reshape(self.n)

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One semi-implicit Euler step."""
        n, dt = self.n, self.dt
        q, v = x[:n], x[n:]
        v_next = v + dt * self.acceleration(q, v, u)
        return np.concatenate((q + dt * v_next, v_next))

    def jacobians(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """fx (N, 2n, 2n) and fu (N, 2n, n) at the knots xs[:N], us[:N]."""
        n, dt, model, data = self.n, self.dt, self.body.model, self._data
        count = len(us)
        da_dx = np.empty((count, n, 2 * n))
        minv = np.empty((count, n, n))
        for i in range(count):
            pin.computeABADerivatives(model, data, xs[i, :n], xs[i, n:], us[i])
            da_dx[i, :, :n] = data.ddq_dq
            da_dx[i, :, n:] = data.ddq_dv
            minv[i] = data.Minv
        upper = np.triu(minv)  # Pinocchio fills only the upper triangle of Minv
        minv = upper + np.swapaxes(np.triu(minv, 1), 1, 2)
        eye = np.eye(n)
        dv_dx = dt * da_dx
        dv_dx[:, :, n:] += eye
        fx = np.empty((count, 2 * n, 2 * n))
        fx[:, n:] = dv_dx
        fx[:, :n] = dt * dv_dx
        fx[:, :n, :n] += eye
        fu = np.empty((count, 2 * n, n))
        fu[:, n:] = dt * minv
        fu[:, :n] = dt * dt * minv
        return fx, fu
