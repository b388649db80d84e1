"""The balance problem for the constrained box-DDP: a body just after a push, the paper's
criterion over a finite horizon, the LQR value x'Px of the same criterion as the terminal cost
(the paper's criterion is over an unbounded time; the terminal value stands for the tail), and
the paper's state bounds as constraints.

Constraints (``pinbal.solvers.augmented_lagrangian``), at the knots i = 1..N (x_0 is given):

    q_i - (q_upper - m) <= 0,    (q_lower + m) - q_i <= 0,

every joint's URDF bounds, the ankle's included, tightened by m = ``settings.limit_margin`` so that
a plan that meets them to the solver's tolerance (1e-7 rad) never touches the simulation's stops.
The time step, horizon and weights are the ``pinbal.settings.BalanceSettings`` given. A
delay-aware plan (``settings.plan_delay`` D, ``pinbal.control.sensing``) starts from the state the
pushed body reaches after d = D / T steps at the standing torque, zero, and spans the rest of the
horizon: no torque can act on the push before it is sensed.

A push that lasts (``settings.push_shape``, ``pinbal.model.perturbation``) is known to the plan
(``settings.foresight`` "known"): it starts at the push's onset, upright at rest, and its dynamics
carry the push's force at the knots it acts (``pinbal.model.push_force``; plan knot i is the push's
step i + d). A "reactive" problem leaves the force out (``push_force`` None): its plan is the
standing one, and the push acts in the simulation alone.

Support (``settings.support``): ``"box"`` (the paper's), the ankle torque bounded by its constant
static CoP limit; or ``"contact"``, the foot as a real support (``pinbal.model.contact``): the centre of
pressure on the sole, Fz >= 0 and |Fx| <= friction Fz, as control constraints C(x) u <= d(x) of
the solver.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from pinbal.control.criterion import Criterion
from pinbal.control.lqr import upright_lqr
from pinbal.model.body import Body
from pinbal.model.compiled_contact import rollout
from pinbal.model.contact import Contact
from pinbal.model.dynamics import Dynamics
from pinbal.model.perturbation import pushed_state
from pinbal.model.push_force import PushForce
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.solvers.augmented_lagrangian import ConstrainedProblem
from pinbal.solvers.boxddp import Derivatives


class BalanceProblem(ConstrainedProblem):
    """The solvers' problem (``pinbal.solvers.augmented_lagrangian.ConstrainedProblem``) of a pushed
    body, with its hooks: the rollouts compiled, the contact's control constraints, the batched
    cost, derivatives and constraints."""

    def __init__(self, body: Body, push: float, settings: BalanceSettings = DEFAULT,
                 start: np.ndarray | None = None):
        """``start``: a start state other than the upright body just after ``push`` (a library's
        random start near the push grid)."""
        self.body = body
        self.push = float(push)
        self.settings = settings
        self.dt = dt = settings.time_step
        self.dynamics = Dynamics(body, dt)
        self.criterion = Criterion(dt=dt, joints=body.nq, angle_weight=settings.angle_weight,
                                   velocity_weight=settings.velocity_weight_of(body),
                                   torque_weight=settings.torque_weight)
        self.lqr = upright_lqr(self.dynamics, self.criterion)
        self.coast = int(round(settings.plan_delay / dt))
        known = settings.foresight == "known"  # else the push is the simulation's alone (pinbal.settings.FORESIGHTS)
        self.push_force = PushForce.of(body, push, settings.push_shape, dt) if known else None
        self.x0 = (self._coasted(pushed_state(body, push, settings.push_shape)) if start is None
                   else np.array(start, dtype=float))
        self.horizon = int(round(settings.horizon / dt)) - self.coast
        self.support = settings.support
        self.contact = Contact(body, settings.friction) if settings.support == "contact" else None
        self.u_lower = -body.tau_limit if self.contact is None else self.contact.u_lower
        self.u_upper = body.tau_limit if self.contact is None else self.contact.u_upper
        self.q_lower = body.q_lower + settings.limit_margin
        self.q_upper = body.q_upper - settings.limit_margin

    def _coasted(self, x: np.ndarray) -> np.ndarray:
        """The state ``coast`` steps after x with the standing torque, zero (a delay-aware plan's
        start: its first torque acts ``settings.plan_delay`` after the push)."""
        for k in range(self.coast):
            x = self.dynamics.step(x, self._pushing(k, x))
        return x

    def _pushing(self, step: int, x: np.ndarray) -> np.ndarray:
        """The push's force as a torque at the push's step ``step`` (zero when it does not act)."""
        n = self.body.nq
        return np.zeros(n) if self.push_force is None else self.push_force.torque(step, x[:n])

    def _forced(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """us + Q_k(q) at the knots xs[:len(us)]: the torques the step meets (the push's own added)."""
        if self.push_force is None:
            return us
        return us + self.push_force.torques(self.coast, xs[: len(us), : self.body.nq])

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x+ = f(x, u), the plan's model (``pinbal.model.dynamics``), of a knot the push does not act on
        (``closed_loop_rollout`` and ``steps`` give the push's knots theirs)."""
        return self.dynamics.step(x, u)

    def control_constraint(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """C(x) u <= d(x) of the contact at one state (the solver's forward pass projects onto it);
        None on the box support."""
        return None if self.contact is None else self.contact.constraint(x)

    def closed_loop_rollout(self, u_ff, K, xs_ref, offsets):
        """The solver's closed-loop rollout in one compiled call (``pinbal.model.compiled_chain``; on the
        contact support projected onto it, ``pinbal.model.compiled_contact``), where the compiled kernels
        agree with Pinocchio's; else the solver's own loop. K, xs_ref None: no feedback; offsets None: zero."""
        compiled = self.dynamics.compiled if self.contact is None else self.contact.compiled is not None
        if not compiled and self.push_force is None:
            return super().closed_loop_rollout(u_ff, K, xs_ref, offsets)
        count, nu, nx = len(u_ff), u_ff.shape[1], len(self.x0)
        if K is None:
            K, xs_ref = np.zeros((count, nu, nx)), np.zeros((count, nx))
        offsets = np.zeros((count, nx)) if offsets is None else offsets
        if self.push_force is not None:
            return self._pushed_rollout(u_ff, K, xs_ref, offsets, compiled)
        if self.contact is None:
            return self.dynamics.rollout(self.x0, u_ff, K, xs_ref, offsets, self.u_lower, self.u_upper)
        return rollout(self.contact.compiled, self.dt, self.x0, u_ff, K, xs_ref, offsets, self.u_lower, self.u_upper)

    def _pushed_rollout(self, u_ff, K, xs_ref, offsets, compiled: bool):
        """The closed-loop rollout of a push that lasts (box support): knot by knot while the push acts
        (all the way without compiled kernels), then the compiled rollout from there."""
        count = len(u_ff)
        head = min(count, max(0, self.push_force.knots - self.coast)) if compiled else count
        xs, us = np.empty((count + 1, len(self.x0))), np.empty((count, u_ff.shape[1]))
        xs[0] = self.x0
        for i in range(head):
            us[i] = np.clip(u_ff[i] + K[i] @ (xs[i] - xs_ref[i]), self.u_lower, self.u_upper)
            xs[i + 1] = self.dynamics.step(xs[i], us[i] + self._pushing(self.coast + i, xs[i])) - offsets[i]
        if head < count:
            xs[head:], us[head:] = self.dynamics.rollout(xs[head], u_ff[head:], K[head:], xs_ref[head:],
                                                         offsets[head:], self.u_lower, self.u_upper)
        return xs, us

    def steps(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """The gaps' hook: f(x_i, u_i) at every knot in one call (``pinbal.model.dynamics.Dynamics.steps``)."""
        return self.dynamics.steps(xs, self._forced(xs, us))

    def terminal_cost(self, x: np.ndarray) -> float:
        """The LQR value x'Px."""
        return float(x @ self.lqr.P @ x)

    def cost(self, xs: np.ndarray, us: np.ndarray) -> float:
        """The paper's criterion plus the terminal value."""
        return float(np.sum(self.criterion.running_cost(xs[:-1], us))) + self.terminal_cost(xs[-1])

    def batch_cost(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """``cost`` of stacked trajectories xs (B, N+1, 2n), us (B, N, n): (B,) (the solver's batched hook)."""
        running = np.sum(self.criterion.running_cost(xs[:, :-1], us), axis=1)
        return running + np.array([self.terminal_cost(x) for x in xs[:, -1]])

    def derivatives(self, xs: np.ndarray, us: np.ndarray) -> Derivatives:
        """The dynamics' Jacobians and the cost's derivatives at every knot, the terminal value's last."""
        fx, fu = self._jacobians(xs[:-1], us)
        lx, lu, lxx, luu = self.criterion.derivatives(xs[:-1], us)
        P = self.lqr.P
        return Derivatives(
            fx=fx, fu=fu, lx=lx, lu=lu, lxx=lxx, luu=luu, lux=None,
            terminal_lx=2.0 * P @ xs[-1], terminal_lxx=2.0 * P,
            control_constraints=None if self.contact is None else self._contact_linearised(xs, us),
        )

    def batch_derivatives(self, xs: np.ndarray, us: np.ndarray) -> Derivatives:
        """``derivatives`` of stacked trajectories xs (B, N+1, 2n), us (B, N, n), every field
        stacked (B, ...) (the solver's batched hook): the Jacobians of all B N knots in one call."""
        count, n_steps, nx = us.shape[0], us.shape[1], xs.shape[2]
        knots_x, knots_u = xs[:, :-1].reshape(-1, nx), us.reshape(count * n_steps, -1)
        fx, fu = (self.dynamics.jacobians(knots_x, knots_u) if self.push_force is None else
                  tuple(np.concatenate(parts) for parts in zip(*(self._jacobians(x[:-1], u) for x, u in zip(xs, us)))))
        lx, lu, lxx, luu = self.criterion.derivatives(knots_x, knots_u)
        P = self.lqr.P
        rows = None if self.contact is None else tuple(
            np.stack(parts) for parts in zip(*(self._contact_linearised(x, u) for x, u in zip(xs, us))))
        return Derivatives(
            fx=fx.reshape(count, n_steps, nx, nx), fu=fu.reshape(count, n_steps, nx, -1),
            lx=lx.reshape(count, n_steps, nx), lu=lu.reshape(count, n_steps, -1),
            lxx=lxx.reshape(count, n_steps, nx, nx), luu=luu.reshape(count, n_steps, *luu.shape[1:]), lux=None,
            terminal_lx=np.array([2.0 * P @ x for x in xs[:, -1]]),
            terminal_lxx=np.broadcast_to(2.0 * P, (count, nx, nx)), control_constraints=rows,
        )

    def _jacobians(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """fx, fu of one trajectory's knots xs (N, 2n), us (N, n), the push's force in those it acts on
        (``pinbal.model.push_force``)."""
        fx, fu = self.dynamics.jacobians(xs, self._forced(xs, us))
        if self.push_force is not None:
            self.push_force.add_to_jacobians(self.coast, xs[:, : self.body.nq], fx, fu)
        return fx, fu

    def _contact_linearised(self, xs: np.ndarray, us: np.ndarray):
        """(C, d, Cx) of the contact limits at the knots (``pinbal.solvers.boxddp.Derivatives``)."""
        return self.contact.rows(xs[:-1], us)

    def constraints(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """c (N+1, 2n) of the bounds (module docstring); knot 0 has none (-inf). Of stacked
        trajectories (B, N+1, 2n) too: c (B, N+1, 2n) (``batch_constraints``)."""
        c = np.empty(xs.shape[:-1] + (2 * self.body.nq,))
        _bounds(self.q_lower, self.q_upper, xs.reshape(-1, *xs.shape[-2:]), c.reshape(-1, *c.shape[-2:]))
        return c

    def constraint_jacobians(self, xs: np.ndarray, us: np.ndarray):
        """cx (N+1, 2n, 2n) = [[I 0], [-I 0]] at every knot (of stacked trajectories: (B, N+1, 2n,
        2n)); the bounds have no control terms."""
        n = self.body.nq
        cx = np.zeros((2 * n, 2 * n))
        cx[:n, :n], cx[n:, :n] = np.eye(n), -np.eye(n)
        return np.broadcast_to(cx, xs.shape[:-1] + (2 * n, 2 * n)), None

    def batch_constraints(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """``constraints`` of stacked trajectories (the solver's batched hook)."""
        return self.constraints(xs, us)

    def batch_constraint_jacobians(self, xs: np.ndarray, us: np.ndarray):
        """``constraint_jacobians`` of stacked trajectories (the solver's batched hook)."""
        return self.constraint_jacobians(xs, us)


@njit(cache=True)
def _bounds(q_lower, q_upper, xs, c):
    """c[b, i] = (q - q_upper, q_lower - q) of xs[b, i] = (q, v), and -inf at knot 0, for stacked
    trajectories xs (B, N+1, 2n) (compiled: numpy's operations on the n-wide columns cost ten times
    more)."""
    n = len(q_lower)
    for b in range(xs.shape[0]):
        for j in range(2 * n):
            c[b, 0, j] = -np.inf
        for i in range(1, xs.shape[1]):
            for j in range(n):
                c[b, i, j] = xs[b, i, j] - q_upper[j]
                c[b, i, n + j] = q_lower[j] - xs[b, i, j]
