"""A push that lasts, as the dynamics meet it: at step k the world force f_k = p_k / T at the site
(``pinbal.model.perturbation``), zero once the push is over. It enters the step as a torque:

    v+ = v + T ABA(q, v, tau + Q_k(q)),    Q_k(q) = J(q)^T f_k,

so the step's Jacobians are the free step's at the torque tau + Q_k plus the force's own term,
dv+/dq += T M^-1 dQ_k/dq and dq+/dq += T^2 M^-1 dQ_k/dq (``pinbal.model.push_site``).
"""
from __future__ import annotations

import numpy as np

from pinbal.model.body import Body
from pinbal.model.perturbation import check_push
from pinbal.model.push_site import Site
from pinbal.push_shape import PushShape


class PushForce:
    """The forces f_k (K, 3) of a push at ``site``, step by step."""

    def __init__(self, site: Site, forces: np.ndarray):
        self.site, self.forces = site, forces
        self.knots = len(forces)

    @classmethod
    def of(cls, body: Body, push: float, shape: PushShape, dt: float) -> PushForce | None:
        """The forces of a push of size ``push`` (N s) and ``shape`` at the step ``dt``; None for an
        impulse (it acts through the start state, ``pinbal.model.perturbation.pushed_state``)."""
        check_push(push)
        if shape.impulsive:
            return None
        forces = shape.step_shares(dt)[:, None] * shape.impulse(push)[None] / dt
        return cls(Site(body, shape.site), forces)

    def torque(self, k: int, q: np.ndarray) -> np.ndarray:
        """Q_k(q) (n,): zero outside the push's steps."""
        if not 0 <= k < self.knots:
            return np.zeros(len(q))
        return self.site.torque(q, self.forces[k])

    def torques(self, first: int, qs: np.ndarray) -> np.ndarray:
        """Q_{first + i}(qs[i]) (len(qs), n)."""
        return np.array([self.torque(first + i, q) for i, q in enumerate(qs)]).reshape(qs.shape)

    def add_to_jacobians(self, first: int, qs: np.ndarray, fx: np.ndarray, fu: np.ndarray) -> None:
        """fx += the force's term (module docstring) at the knots i of qs, step first + i; fu holds
        (T^2 M^-1; T M^-1) there, the free step's."""
        n, begin, end = qs.shape[1], max(0, -first), min(len(qs), self.knots - first)
        if begin < end:
            dQ = self.site.torque_jacobians(qs[begin:end], self.forces[first + begin:first + end])
            fx[begin:end, :, :n] += fu[begin:end] @ dQ
