"""Discrete-time rigid-body dynamics of a body: semi-implicit Euler on Pinocchio's ABA.

State x = (q, v), control u = tau. With a = ABA(q, v, tau) and time step T:

    v+ = v + T a,    q+ = q + T v+                              (``step``: the plan's model)

Derivatives by the chain rule from da/dq, da/dv, da/dtau = M^-1 (``computeABADerivatives``, or
compiled: ``pinbal.model.compiled_derivatives``):

    dv+/dx = [0 I] + T [da/dq  da/dv],   dv+/du = T M^-1,   dq+/dx = [I 0] + T dv+/dx,   dq+/du = T dv+/du.

The plan's model has no joint stops: the optimizer keeps the joint bounds as constraints
(``pinbal.control.problem``). The simulation's model (``physical_step``) adds the body's physical limits,
the inelastic stops of ``pinbal.model.joint_stops``: v+ = P(q, v_f) where the free step would pass a
limit, and it reports the stops' impulses.

``rollout`` and ``steps`` run the plan's model compiled (``pinbal.model.compiled_chain``), for bodies whose compiled ABA
agrees with Pinocchio's (``compiled`` is then True); ``jacobians`` runs compiled, every knot in one
call, for bodies whose compiled derivatives agree with Pinocchio's too.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from pinbal.model.body import Body
from pinbal.model.compiled_chain import ClosedLoop, closed_loop_rollout, compiled_chain
from pinbal.model.compiled_derivatives import compiled_derivatives, step_jacobians
from pinbal.model.joint_stops import JointStops
from pinbal.settings import TIME_STEP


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
        self._model, self._data = body.model, body.model.createData()
        self._chain = compiled_chain(body.model)
        self.compiled = self._chain is not None
        self.compiled_jacobians = compiled_derivatives(body.model, self._chain)  # False: computeABADerivatives

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """a = ABA(q, v, tau), the joint accelerations (n,)."""
        return np.asarray(pin.aba(self.body.model, self._data, q, v, tau)).reshape(self.n)

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One semi-implicit Euler step of the free chain (the plan's model); the rollouts' inner
        loop, so written with as few numpy calls as it takes."""
        n, dt = self.n, self.dt
        q, v = x[:n], x[n:]
        v_next = v + dt * pin.aba(self._model, self._data, q, v, u)  # pin.aba: an (n,) array
        return np.concatenate((q + dt * v_next, v_next))

    def rollout(self, x0, u_ff, K, xs_ref, offsets, lower, upper) -> tuple[np.ndarray, np.ndarray]:
        """Compiled: from x_0 = x0, u_i = clip(u_ff_i + K_i (x_i - xs_ref_i), lower, upper) and
        x_{i+1} = step(x_i, u_i) - offsets_i; returns xs (N+1, 2n), us (N, n)."""
        xs, us = np.empty((len(u_ff) + 1, 2 * self.n)), np.empty((len(u_ff), self.n))
        plan = ClosedLoop(*(np.ascontiguousarray(a, dtype=float) for a in (x0, u_ff, K, xs_ref, offsets, lower, upper)))
        closed_loop_rollout(self._chain, self.dt, plan, xs, us)
        return xs, us

    def steps(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """f(x_i, u_i) (N, 2n) at every knot xs[:N], us: ``step``'s arithmetic, bit for bit (Pinocchio's
        ABA a knot, then the Euler step of all knots at once: the same elementwise operations), in
        half the time of a ``step`` call per knot (the gaps of a multiple-shooting start). Not the
        compiled ABA: it agrees with Pinocchio's to rounding only, and solves that have not converged
        (pushes without a plan) amplify a 1e-15 change of the gaps into other plans."""
        n, dt, model, data = self.n, self.dt, self._model, self._data
        count = len(us)
        a = np.array([pin.aba(model, data, x[:n], x[n:], u) for x, u in zip(xs[:count], us)]).reshape(count, n)
        v_next = xs[:count, n:] + dt * a
        return np.concatenate((xs[:count, :n] + dt * v_next, v_next), axis=1)

    def physical_step(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One step stopped at the joint limits, and the stops' impulses (n,; N m s, zero where
        no stop engaged)."""
        n, dt = self.n, self.dt
        q, v = x[:n], x[n:]
        v_free = v + dt * self.acceleration(q, v, u)
        side = self.stops.crossing(q, v_free)
        v_next, impulses = v_free, np.zeros(n)
        if side.any():
            minv = _symmetric(np.asarray(pin.computeMinverse(self.body.model, self._data, q)).reshape(n, n))
            v_next, impulses = self.stops.project(q, v_free, minv, side)
        return np.concatenate((q + dt * v_next, v_next)), impulses

    def jacobians(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """fx (N, 2n, 2n) and fu (N, 2n, n) of ``step`` at the knots xs[:N], us[:N]."""
        if not self.compiled_jacobians:
            return self._pinocchio_jacobians(xs, us)
        count, n = len(us), self.n
        fx, fu = np.empty((count, 2 * n, 2 * n)), np.empty((count, 2 * n, n))
        step_jacobians(self._chain, self.dt, np.ascontiguousarray(xs[:count], dtype=float),
                       np.ascontiguousarray(us, dtype=float), fx, fu)
        return fx, fu

    def _pinocchio_jacobians(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``jacobians`` by ``computeABADerivatives``, one call a knot (the reference of the compiled ones)."""
        n, dt, model, data = self.n, self.dt, self.body.model, self._data
        count = len(us)
        da_dx = np.empty((count, n, 2 * n))
        minv = np.empty((count, n, n))
        for q, v, u, da_dx_i, minv_i in zip(xs[:count, :n], xs[:count, n:], us, da_dx, minv):
            ddq_dq, ddq_dv, ddq_dtau = pin.computeABADerivatives(model, data, q, v, u)  # views of data
            da_dx_i[:, :n] = ddq_dq
            da_dx_i[:, n:] = ddq_dv
            minv_i[...] = ddq_dtau
        dv_dx = dt * da_dx
        dv_dx[:, :, n:] += np.eye(n)
        dv_du = dt * _symmetric(minv)
        fx = np.empty((count, 2 * n, 2 * n))
        fx[:, n:] = dv_dx
        fx[:, :n] = dt * dv_dx
        fx[:, :n, :n] += np.eye(n)
        fu = np.empty((count, 2 * n, n))
        fu[:, n:] = dv_du
        fu[:, :n] = dt * dv_du
        return fx, fu
