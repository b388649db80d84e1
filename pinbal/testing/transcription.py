"""An independent oracle for the balance problem: a direct transcription solved by CasADi + IPOPT.

The same problem as ``pinbal.control.problem.BalanceProblem`` (read from its objects), written without any
of pinbal's numerics:

    min  J = sum_{i=0}^{N-1} (x_i'Q x_i + u_i'R u_i) + x_N'P x_N
    s.t. v_{i+1} = v_i + dt a(q_i, v_i, u_i),  q_{i+1} = q_i + dt v_{i+1}   (semi-implicit Euler)
         q_lower <= q_i <= q_upper (i = 1..N),  u_lower <= u_i <= u_upper,  x_0 given,

with every state x_1..x_N and control u_0..u_{N-1} a decision variable and the dynamics as equality
defects (hard bounds, no joint stops, no soft-limit penalty). A push that lasts adds its force's
generalised forces J(q)' f_i to u_i, J differentiated by CasADi from the site's position. The chain's equations of motion
M(q) a + b(q, v) = tau are written by hand in CasADi (the PyPI Pinocchio has no
``pinocchio.casadi``): the NLP uses them in inverse-dynamics form, and a = M^-1 (tau - b) is checked
against ``pinocchio.aba``; the returned defects are measured with ``pinocchio.aba`` itself.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import falls
from pinbal.testing import require

ca = require("casadi")

STARTS = ("lqr", "zeros")  # oracle_cost's default
ALL_STARTS = STARTS + ("rollout",)
IPOPT_TOL = 1e-10
MAX_ITERATIONS = 1000


def _axis_sign(joint: pin.JointModel) -> float:
    """+1 for a revolute joint about +y, -1 about -y; anything else is not a planar chain."""
    if joint.shortname() == "JointModelRY":
        return 1.0
    if joint.shortname() == "JointModelRevoluteUnaligned":
        axis = np.asarray(joint.extract().axis, dtype=float)
        if np.allclose(np.abs(axis), (0.0, 1.0, 0.0)):
            return float(axis[1])
    raise ValueError(f"{joint.shortname()} is not a revolute joint about +-y")


def _y_angle(rotation: np.ndarray) -> float:
    """The angle of a rotation about y, R = [[c, 0, s], [0, 1, 0], [-s, 0, c]]."""
    angle = float(np.arctan2(rotation[0, 2], rotation[0, 0]))
    if not np.allclose(rotation, pin.utils.rotate("y", angle)):
        raise ValueError("a joint placement rotates about an axis other than y")
    return angle


def _rotate(angle, xz):
    """Planar rotation about y acting on (x, z): x' = c x + s z, z' = -s x + c z."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(c * xz[0] + s * xz[1], -s * xz[0] + c * xz[1])


def _chain(model: pin.Model, q: ca.SX, v: ca.SX):
    """Per joint frame i: its angle theta_i, rate omega_i and origin as [(frame whose angle rotates r,
    r), ...] (``_mass_and_bias``'s docstring)."""
    angles, omegas = {0: ca.SX(0)}, {0: ca.SX(0)}
    paths = {0: []}
    for i in range(1, model.njoints):
        parent, placement = model.parents[i], model.jointPlacements[i]
        sign = _axis_sign(model.joints[i])
        angles[i] = angles[parent] + _y_angle(placement.rotation) + sign * q[model.joints[i].idx_q]
        omegas[i] = omegas[parent] + sign * v[model.joints[i].idx_q]
        paths[i] = paths[parent] + [(parent, np.asarray(placement.translation, dtype=float)[[0, 2]])]
    return angles, omegas, paths


def _mass_and_bias(model: pin.Model, q: ca.SX, v: ca.SX):
    """Mass matrix M(q) and bias b(q, v) (M a + b = tau) of a planar chain of revolute joints about +-y.

    Link i's angle theta_i = theta_parent + phi_i + s_i q_i (phi_i the placement's rotation about y,
    s_i the axis sign), so omega_i = J_wi v with a constant row J_wi. Its centre of mass is a sum of
    rotated constant vectors, c_i = sum_k R(theta_k) r_k (the placements t along the path from the
    root, rotated by the parent's angle, then the CoM lever l_i by theta_i). In the plane
    d^2/dtheta^2 R(theta) r = -R(theta) r, so c_i'' = J_ci a - sum_k R(theta_k) r_k omega_k^2 with
    J_ci = dc_i/dq. Virtual work (d'Alembert) over m_i and the inertia I_i about y at the CoM:

        M = sum_i m_i J_ci'J_ci + I_i J_wi'J_wi,  b = -sum_i m_i J_ci' (sum_k R(theta_k) r_k omega_k^2 + g).
    """
    n = model.nq
    gravity = np.asarray(model.gravity.linear, dtype=float)[[0, 2]]
    angles, omegas, paths = _chain(model, q, v)
    M, bias = ca.SX.zeros(n, n), ca.SX.zeros(n)
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        terms = paths[i] + [(i, np.asarray(inertia.lever, dtype=float)[[0, 2]])]
        com = sum((_rotate(angles[k], r) for k, r in terms), ca.SX.zeros(2))
        centripetal = sum((_rotate(angles[k], r) * omegas[k] ** 2 for k, r in terms), ca.SX.zeros(2))
        Jc, Jw = ca.jacobian(com, q), ca.jacobian(angles[i], q)
        M += inertia.mass * (Jc.T @ Jc) + float(inertia.inertia[1, 1]) * (Jw.T @ Jw)
        bias -= inertia.mass * (Jc.T @ (centripetal + gravity))
    return M, bias


def forward_dynamics(model: pin.Model) -> ca.Function:
    """a(q, v, tau) = M(q)^-1 (tau - b(q, v)), what pinocchio.aba computes."""
    n = model.nq
    q, v, tau = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("tau", n)
    M, bias = _mass_and_bias(model, q, v)
    return ca.Function("aba", [q, v, tau], [ca.solve(M, tau - bias)], ["q", "v", "tau"], ["a"])


def euler_step(model: pin.Model, data: pin.Data, dt: float, x: np.ndarray, u: np.ndarray,
               pushing: np.ndarray | None = None) -> np.ndarray:
    """Semi-implicit Euler x+ = (q + dt v+, v+), v+ = v + dt a(q, v, u + pushing), with a from
    pinocchio.aba (``pushing``: a push's generalised forces, J' f)."""
    n = model.nq
    tau = u if pushing is None else u + pushing
    v_next = x[n:] + dt * np.atleast_1d(pin.aba(model, data, x[:n], x[n:], tau))
    return np.concatenate((x[:n] + dt * v_next, v_next))


def _site_point(model: pin.Model, frame: pin.Frame, q: ca.SX) -> ca.SX:
    """The (x, z) of a frame's origin (a push site) on the planar chain."""
    angles, _, paths = _chain(model, q, ca.SX.zeros(model.nv))
    offset = np.asarray(frame.placement.translation, dtype=float)[[0, 2]]
    terms = paths[frame.parentJoint] + [(frame.parentJoint, offset)]
    return sum((_rotate(angles[k], r) for k, r in terms), ca.SX.zeros(2))


def defect_function(model: pin.Model, dt: float, site: pin.Frame | None = None) -> ca.Function:
    """The step's defect in inverse-dynamics form, zero iff x+ = euler_step(x, u):

        d = (q+ - q - dt v+,  M(q)(v+ - v) - dt (u + J(q)' f - b(q, v))),

    the second block M(q) times the explicit defect v+ - v - dt a (M is positive definite). No M^-1:
    a much smaller expression than the explicit step, so cheaper exact Hessians. f (fx, fz): the
    world force of a push that lasts at the ``site`` frame's origin, J = dp/dq of that point (by
    CasADi's differentiation of p(q)); without a site the defect takes no f."""
    n = model.nq
    x, u, x_next = ca.SX.sym("x", 2 * n), ca.SX.sym("u", n), ca.SX.sym("x_next", 2 * n)
    M, bias = _mass_and_bias(model, x[:n], x[n:])
    q_defect = x_next[:n] - x[:n] - dt * x_next[n:]
    if site is None:
        v_defect = M @ (x_next[n:] - x[n:]) - dt * (u - bias)
        return ca.Function("defect", [x, u, x_next], [ca.vertcat(q_defect, v_defect)])
    force = ca.SX.sym("f", 2)
    pushing = ca.jacobian(_site_point(model, site, x[:n]), x[:n]).T @ force
    v_defect = M @ (x_next[n:] - x[n:]) - dt * (u + pushing - bias)
    return ca.Function("defect", [x, u, x_next, force], [ca.vertcat(q_defect, v_defect)])


def plan_forces(problem: BalanceProblem) -> np.ndarray | None:
    """The push's world forces (fx, fz) at the plan's knots (N, 2), or None for an impulse."""
    push = problem.push_force
    if push is None:
        return None
    forces = np.zeros((problem.horizon, 2))
    acting = push.forces[problem.coast: problem.coast + problem.horizon, [0, 2]]
    forces[: len(acting)] = acting
    return forces


def aba_error(model: pin.Model, rng: np.random.Generator, samples: int = 20) -> float:
    """max |a_casadi - pinocchio.aba| / max(1, |a|) over random q in [-pi, pi], v and tau."""
    a_of = forward_dynamics(model)
    data = model.createData()
    worst = 0.0
    for _ in range(samples):
        q = rng.uniform(-np.pi, np.pi, model.nq)
        v = rng.uniform(-5.0, 5.0, model.nv)
        tau = rng.uniform(-300.0, 300.0, model.nv)
        reference = np.atleast_1d(pin.aba(model, data, q, v, tau))
        mine = np.asarray(a_of(q, v, tau)).ravel()
        worst = max(worst, float(np.max(np.abs(mine - reference)) / max(1.0, np.max(np.abs(reference)))))
    return worst


def criterion(problem: BalanceProblem, xs: np.ndarray, us: np.ndarray) -> float:
    """J = sum_{i<N} (x_i'Q x_i + u_i'R u_i) + x_N'P x_N, the paper's criterion plus the terminal value."""
    Q, R = problem.criterion.state_weights, problem.criterion.torque_weights
    return float(np.sum(xs[:-1] ** 2 @ Q) + np.sum(us**2 @ R) + xs[-1] @ problem.lqr.P @ xs[-1])


def bound_violation(problem: BalanceProblem, xs: np.ndarray, us: np.ndarray) -> float:
    """Largest excursion of q_1..q_N and u past their bounds (0 when inside)."""
    body, n = problem.body, problem.body.nq
    q = xs[1:, :n]
    return float(max(
        np.max(q - body.q_upper, initial=0.0), np.max(body.q_lower - q, initial=0.0),
        np.max(us - problem.u_upper, initial=0.0), np.max(problem.u_lower - us, initial=0.0),
    ))


def max_defect(problem: BalanceProblem, xs: np.ndarray, us: np.ndarray) -> float:
    """max_i |x_{i+1} - f(x_i, u_i)| and |x_0 - problem.x0|, f the Euler step of pinocchio.aba."""
    model, push = problem.body.model, problem.push_force
    data = model.createData()
    pushing = [None if push is None else push.torque(problem.coast + i, x[: model.nq]) for i, x in enumerate(xs[:-1])]
    predicted = np.array([euler_step(model, data, problem.dt, x, u, f) for x, u, f in zip(xs[:-1], us, pushing)])
    return float(max(np.max(np.abs(xs[1:] - predicted)), np.max(np.abs(xs[0] - problem.x0))))


def start_guess(problem: BalanceProblem, name: str):
    """Named initial guesses (xs, us), both finite and smooth whatever the push:

    - ``lqr``: the LQR plan on the linearised model, x_{i+1} = (A - B G) x_i, u_i = -G x_i
      (unclipped: IPOPT moves the guess inside the bounds);
    - ``zeros``: x_0 given, then upright at rest, u = 0;
    - ``rollout``: the clipped LQR u = clip(-G x) on the nonlinear model (``euler_step``), a joint
      past a bound after a step put back on it at rest (a fall becomes a body lying on its limits,
      not a blow-up). Not a default: measured here, IPOPT needs 150-520 iterations from it on
      the four-link body (25-45 from the other two), for the same optima.
    """
    n, N = problem.body.nq, problem.horizon
    xs, us = np.zeros((N + 1, 2 * n)), np.zeros((N, n))
    xs[0] = problem.x0
    if name == "zeros":
        return xs, us
    lqr, body = problem.lqr, problem.body
    if name == "lqr":
        closed_loop = lqr.A - lqr.B @ lqr.gain
        for i in range(N):
            us[i] = -lqr.gain @ xs[i]
            xs[i + 1] = closed_loop @ xs[i]
        return xs, us
    if name != "rollout":
        raise ValueError(f"unknown start '{name}': use one of {ALL_STARTS}")
    data = body.model.createData()
    for i in range(N):
        us[i] = np.clip(-lqr.gain @ xs[i], problem.u_lower, problem.u_upper)
        xs[i + 1] = euler_step(body.model, data, problem.dt, xs[i], us[i])
        q = xs[i + 1, :n]
        outside = (q < body.q_lower) | (q > body.q_upper)
        xs[i + 1, :n] = np.clip(q, body.q_lower, body.q_upper)
        xs[i + 1, n:][outside] = 0.0
    return xs, us


@dataclass(frozen=True)
class TranscriptionResult:
    """IPOPT's answer to the NLP, as pinbal's trajectories, and how it got there."""

    cost: float  # J of (xs, us), evaluated in numpy
    xs: np.ndarray  # (N+1, 2n), xs[0] = problem.x0
    us: np.ndarray  # (N, n)
    status: str  # IPOPT's return status
    success: bool
    iterations: int
    bound_violation: float
    defect: float
    wall_time: float  # s, building the NLP included
    start: str  # the initial guess's name
    falls: bool  # pinbal.control.simulate.falls on xs


def solve_transcription(
    problem: BalanceProblem,
    initial: tuple[np.ndarray, np.ndarray] | None = None,
    start: str = "lqr",
    max_iter: int = MAX_ITERATIONS,
    tol: float = IPOPT_TOL,
) -> TranscriptionResult:
    """Solve the transcription from ``initial`` = (xs, us), or from the named ``start`` guess.

    Decision variables w = [u_0, x_1, u_1, x_2, ..., u_{N-1}, x_N] (stage-interleaved: a banded
    KKT system); the dynamics as ``defect_function`` equalities. Exact Hessian: measured here,
    limited-memory BFGS did not converge in 1000 iterations at two-link 5 and 15 N s nor four-link
    20 N s, where the exact Hessian converges in 9-26 iterations.
    """
    began = time.perf_counter()
    body, n, N = problem.body, problem.body.nq, problem.horizon
    W = ca.MX.sym("w", 3 * n, N)  # column i: [u_i; x_{i+1}]
    U, X = W[:n, :], W[n:, :]
    X_prev = ca.horzcat(ca.DM(problem.x0), X[:, :-1])
    forces = plan_forces(problem)
    if forces is None:
        defects = defect_function(body.model, problem.dt).map(N)(X_prev, U, X)
    else:
        site = problem.push_force.site
        defects = defect_function(body.model, problem.dt, site.model.frames[site.frame]).map(N)(
            X_prev, U, X, ca.DM(forces.T))
    Q, R = ca.DM(problem.criterion.state_weights), ca.DM(problem.criterion.torque_weights)
    x_N = X[:, -1]
    cost = ca.sum2(Q.T @ X_prev**2) + ca.sum2(R.T @ U**2) + ca.bilin(ca.DM(problem.lqr.P), x_N, x_N)
    unbounded = np.full(n, np.inf)
    lower = np.concatenate((problem.u_lower, body.q_lower, -unbounded))
    upper = np.concatenate((problem.u_upper, body.q_upper, unbounded))
    options = {
        "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
        "ipopt.tol": tol, "ipopt.max_iter": max_iter, "ipopt.bound_relax_factor": 0.0,
        "ipopt.acceptable_iter": 0,  # success means converged to tol, never "acceptable"
    }
    solver = ca.nlpsol("transcription", "ipopt", {"x": ca.vec(W), "f": cost, "g": ca.vec(defects)}, options)
    xs0, us0 = start_guess(problem, start) if initial is None else initial
    guess = np.vstack((np.asarray(us0, dtype=float).T, np.asarray(xs0, dtype=float)[1:].T))
    solution = solver(
        x0=guess.T.ravel(), lbx=np.tile(lower, N), ubx=np.tile(upper, N), lbg=0.0, ubg=0.0,
    )
    w = np.asarray(solution["x"]).reshape(N, 3 * n)
    us, xs = w[:, :n], np.vstack((problem.x0, w[:, n:]))
    stats = solver.stats()
    return TranscriptionResult(
        cost=criterion(problem, xs, us), xs=xs, us=us, status=stats["return_status"],
        success=bool(stats["success"]), iterations=int(stats["iter_count"]),
        bound_violation=bound_violation(problem, xs, us), defect=max_defect(problem, xs, us),
        wall_time=time.perf_counter() - began, start="initial" if initial is not None else start,
        falls=falls(body, xs),
    )


def oracle_cost(
    problem: BalanceProblem, starts=STARTS, initial: tuple[np.ndarray, np.ndarray] | None = None,
) -> TranscriptionResult | None:
    """The cheapest balanced (converged, not falling) solution from the named starts and
    ``initial``, or None when every start falls or fails: then the oracle finds no balanced plan."""
    results = [solve_transcription(problem, start=name) for name in starts]
    if initial is not None:
        results.append(solve_transcription(problem, initial=initial))
    balanced = [r for r in results if r.success and not r.falls]
    return min(balanced, key=lambda r: r.cost, default=None)
