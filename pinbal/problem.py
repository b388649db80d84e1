"""The balance problem for the constrained box-DDP: a body just after a push, the paper's
criterion over a finite horizon, the LQR value x'Px of the same criterion as the terminal cost
(the paper's criterion is over an unbounded time; the terminal value stands for the tail), and
the paper's state bounds as constraints.

Constraints (``pinbal.solvers.augmented_lagrangian``), at the knots i = 1..N (x_0 is given):

    q_i - (q_upper - m) <= 0,    (q_lower + m) - q_i <= 0,

every joint's URDF bounds, the ankle's included, tightened by BOUND_MARGIN = m so that a plan
that meets them to the solver's tolerance (1e-7 rad) never touches the simulation's stops.

Support: ``"box"`` (the paper's), the ankle torque bounded by its constant static CoP limit; or
``"contact"``, the foot as a real support (``pinbal.contact``): the centre of pressure on the
sole, Fz >= 0 and |Fx| <= friction Fz, as control constraints C(x) u <= d(x) of the solver.
"""
from __future__ import annotations

import numpy as np

from pinbal.body import Body
from pinbal.contact import DEFAULT_FRICTION, SUPPORTS, Contact
from pinbal.criterion import Criterion, default_velocity_weight
from pinbal.dynamics import TIME_STEP, Dynamics
from pinbal.lqr import upright_lqr
from pinbal.perturbation import pushed_state
from pinbal.solvers.boxddp import Derivatives

DEFAULT_HORIZON = 4.0  # seconds
BOUND_MARGIN = 1e-6  # rad


class BalanceProblem:
    """Implements pinbal.solvers.boxddp.Problem, with constraints, for a pushed body."""

    def __init__(
        self,
        body: Body,
        push: float,
        horizon: float = DEFAULT_HORIZON,
        velocity_weight: float | None = None,
        angle_weight: float = 1.0,
        torque_weight: float = 0.002,
        dt: float = TIME_STEP,
        start: np.ndarray | None = None,
        support: str = "box",
        friction: float = DEFAULT_FRICTION,
    ):
        """``start``: a start state other than the upright body just after ``push`` (a library's
        random start near the push grid); ``support`` and ``friction``: the module docstring."""
        if support not in SUPPORTS:
            raise ValueError(f"support must be one of {', '.join(SUPPORTS)}, not {support!r}")
        if velocity_weight is None:
            velocity_weight = default_velocity_weight(body.name)
        self.body = body
        self.push = float(push)
        self.dt = dt
        self.dynamics = Dynamics(body, dt)
        self.criterion = Criterion(dt=dt, joints=body.nq, angle_weight=angle_weight,
                                   velocity_weight=velocity_weight, torque_weight=torque_weight)
        self.lqr = upright_lqr(self.dynamics, self.criterion)
        self.x0 = pushed_state(body, push) if start is None else np.array(start, dtype=float)
        self.horizon = int(round(horizon / dt))
        self.support = support
        self.contact = Contact(body, friction) if support == "contact" else None
        self.u_lower = -body.tau_limit if self.contact is None else self.contact.u_lower
        self.u_upper = body.tau_limit if self.contact is None else self.contact.u_upper
        if self.contact is not None:  # C(x) u <= d(x) at one state: the solver's forward pass projects onto it
            self.control_constraint = self.contact.constraint
        self.q_lower = body.q_lower + BOUND_MARGIN
        self.q_upper = body.q_upper - BOUND_MARGIN

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.dynamics.step(x, u)

    def terminal_cost(self, x: np.ndarray) -> float:
        return float(x @ self.lqr.P @ x)

    def cost(self, xs: np.ndarray, us: np.ndarray) -> float:
        """The paper's criterion plus the terminal value."""
        return float(np.sum(self.criterion.running_cost(xs[:-1], us))) + self.terminal_cost(xs[-1])

    def derivatives(self, xs: np.ndarray, us: np.ndarray) -> Derivatives:
        fx, fu = self.dynamics.jacobians(xs[:-1], us)
        lx, lu, lxx, luu = self.criterion.derivatives(xs[:-1], us)
        P = self.lqr.P
        return Derivatives(
            fx=fx, fu=fu, lx=lx, lu=lu, lxx=lxx, luu=luu, lux=None,
            terminal_lx=2.0 * P @ xs[-1], terminal_lxx=2.0 * P,
            control_constraints=None if self.contact is None else self._contact_linearised(xs, us),
        )

    def _contact_linearised(self, xs: np.ndarray, us: np.ndarray):
        """(C, d, Cx) of the contact limits at the knots (``pinbal.solvers.boxddp.Derivatives``)."""
        rows = [self.contact.constraint(x) for x in xs[:-1]]
        C, d = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
        Cx = np.array([self.contact.constraint_jacobian(x, u) for x, u in zip(xs[:-1], us)])
        return C, d, Cx

    def constraints(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """c (N+1, 2n) of the bounds (module docstring); knot 0 has none (-inf)."""
        q = xs[:, : self.body.nq]
        c = np.concatenate((q - self.q_upper, self.q_lower - q), axis=1)
        c[0] = -np.inf
        return c

    def constraint_jacobians(self, xs: np.ndarray, us: np.ndarray):
        """cx (N+1, 2n, 2n) = [[I 0], [-I 0]] at every knot; the bounds have no control terms."""
        n = self.body.nq
        cx = np.zeros((2 * n, 2 * n))
        cx[:n, :n], cx[n:, :n] = np.eye(n), -np.eye(n)
        return np.broadcast_to(cx, (len(xs), 2 * n, 2 * n)), None
