"""Discrete-time rigid-body dynamics of a body: semi-implicit Euler on Pinocchio's ABA, with the
joint limits as inelastic stops inside the step (``pinbal.joint_stops``).

State x = (q, v), control u = tau. With a = ABA(q, v, tau), time step T and the stop projection
v+ = P(q, v_f) (the identity when no joint reaches a limit):

    v_f = v + T a,    v+ = P(q, v_f),    q+ = q + T v+.

Derivatives by the chain rule from ``computeABADerivatives`` (da/dq, da/dv, da/dtau = M^-1):

    dv_f/dx = [0 I] + T [da/dq  da/dv],    dv_f/du = T M^-1,
    dv+ = dv_f where no joint is stopped, else JointStops.velocity_jacobians,
    dq+/dx = [I 0] + T dv+/dx,             dq+/du = T dv+/du.

The optimizer plans on exactly the model the simulation runs: a plan never leaves the limits.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from pinbal.body import Body
from pinbal.joint_stops import JointStops

TIME_STEP = 0.01


def _symmetric(upper: np.ndarray) -> np.ndarray:
    """Pinocchio fills only the upper triangle of Minv."""
    return np.triu(upper) + np.swapaxes(np.triu(upper, 1), -1, -2)


class Dynamics:
    """x+ = f(x, u) for one body, with the Jacobians of f batched over knots."""

    def __init__(self, body: Body, dt: float = TIME_STEP):
        self.body = body
        self.dt = dt
        self.n = body.nq
        self.stops = JointStops(body, dt)
        self._data = body.model.createData()

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.asarray(pin.aba(self.body.model, self._data, q, v, tau)).reshape(self.n)

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One semi-implicit Euler step, stopped at the joint limits."""
        n, dt = self.n, self.dt
        q, v = x[:n], x[n:]
        v_free = v + dt * self.acceleration(q, v, u)
        side = self.stops.crossing(q, v_free)
        v_next = v_free
        if side.any():
            minv = _symmetric(np.asarray(pin.computeMinverse(self.body.model, self._data, q)).reshape(n, n))
            v_next, _ = self.stops.project(q, v_free, minv, side)
        return np.concatenate((q + dt * v_next, v_next))

    def jacobians(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """fx (N, 2n, 2n) and fu (N, 2n, n) at the knots xs[:N], us[:N]."""
        n, dt, model, data = self.n, self.dt, self.body.model, self._data
        count = len(us)
        da_dx = np.empty((count, n, 2 * n))
        minv = np.empty((count, n, n))
        acceleration = np.empty((count, n))
        for i in range(count):
            pin.computeABADerivatives(model, data, xs[i, :n], xs[i, n:], us[i])
            da_dx[i, :, :n] = data.ddq_dq
            da_dx[i, :, n:] = data.ddq_dv
            minv[i] = data.Minv
            acceleration[i] = data.ddq
        minv = _symmetric(minv)
        dv_dx = dt * da_dx
        dv_dx[:, :, n:] += np.eye(n)
        dv_du = dt * minv
        v_free = xs[:count, n:] + dt * acceleration
        for i in np.flatnonzero(np.any(self.stops.crossing(xs[:count, :n], v_free) != 0, axis=1)):
            q = xs[i, :n]
            v_next, side = self.stops.project(q, v_free[i], minv[i], self.stops.crossing(q, v_free[i]))
            if side.any():
                dv_dx[i], dv_du[i] = self.stops.velocity_jacobians(
                    q, v_free[i], v_next, minv[i], side, dv_dx[i], dv_du[i])
        fx = np.empty((count, 2 * n, 2 * n))
        fx[:, n:] = dv_dx
        fx[:, :n] = dt * dv_dx
        fx[:, :n, :n] += np.eye(n)
        fu = np.empty((count, 2 * n, n))
        fu[:, n:] = dv_du
        fu[:, :n] = dt * dv_du
        return fx, fu
