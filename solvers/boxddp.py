"""Box-constrained differential dynamic programming (Tassa, Mansard & Todorov 2014) with multiple
shooting (Crocoddyl's FDDP, Mastalli et al. 2020).

For x_{i+1} = f(x_i, u_i), cost J = sum_i l(x_i, u_i) + l_N(x_N), u_lower <= u_i <= u_upper. The
iterate is a state trajectory xs (xs_0 = x0) and controls us; it need not be a rollout: its gaps
d_i = f(x_i, u_i) - x_{i+1} are zero for a rollout, and otherwise closed over the iterations.
Backward pass, from V_N = l_N, about the model dx_{i+1} = fx dx_i + fu du_i + d_i:

    Vx' = Vx_{i+1} + Vxx_{i+1} d_i   (the value gradient where knot i's dynamics lands)
    Qx  = lx + fx' Vx'         Qu  = lu + fu' Vx'
    Qxx = lxx + fx' Vxx fx     Quu = luu + fu' Vxx fu     Qux = lux + fu' Vxx fx

k = argmin 0.5 k'(Quu + mu I)k + Qu'k over the box u_lower - u_i <= k <= u_upper - u_i (proxsuite,
skipped when the unconstrained step is inside the box); K = -Quu_ff^-1 Qux_f on the free rows,
zero on the clamped ones; full value update

    Vx  = Qx + K'Quu k + K'Qu + Qux'k
    Vxx = Qxx + K'Quu K + K'Qux + Qux'K.

Forward pass: x^_0 = x0, u^_i = clip(u_i + alpha k_i + K_i (x^_i - x_i)),
x^_{i+1} = f(x^_i, u^_i) - (1 - alpha) d_i, so the gaps become (1 - alpha) d_i: a full step
(alpha = 1) is a rollout, and from then on this is plain box-DDP. A backtracking line search on
alpha, with the expected reduction of Crocoddyl's FDDP (dx^_i = x^_i - x_i of the trial)

    dV(alpha) = -(alpha sum k'Qu + alpha^2/2 sum k'Quu k)
                - alpha sum_i [Vx_{i+1}'d_i + (1 - alpha/2) d_i'Vxx_{i+1} d_i
                               - (1 - alpha) d_i'Vxx_{i+1} dx^_{i+1}],

exact for a full step on the quadratic model (dV(1) is minus the constant of V_0; for alpha < 1
it is a heuristic that can be far off when the gaps are large). A step is
accepted when the actual reduction is at least ACCEPT_RATIO of dV(alpha); while gaps are open,
closing them may cost, and a step expected to raise the cost (dV < tolerance) is accepted when
the actual rise is at most ASCENT_RATIO times the expected one (or below the tolerance). Stop,
converged, when the trajectory has no gaps and the expected reduction of a full step falls below
the tolerance.

Numerical guards: a non-finite (NaN/inf) initial rollout or trajectory, derivative, backward-pass gain or
expected reduction, or a box QP that proxsuite does not solve, stops the solve and returns a Solution with ``converged=False`` and the reason
(the last accepted, finite iterate; for a non-finite initial trajectory, that trajectory with cost inf).
A trial step whose states, controls or cost are not finite is never accepted.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs

from solvers.qp import solve_box_qp

ACCEPT_RATIO = 0.1
ASCENT_RATIO = 2.0  # while gaps are open: accepted rise of the cost over an expected rise
STEP_SIZES = tuple(0.5**i for i in range(11))
MU_MIN, MU_MAX, MU_FACTOR = 1e-9, 1e10, 10.0


@dataclass(frozen=True)
class Derivatives:
    """Stacked first and Gauss-Newton second derivatives at every knot (N of them)."""

    fx: np.ndarray  # (N, nx, nx)
    fu: np.ndarray  # (N, nx, nu)
    lx: np.ndarray  # (N, nx)
    lu: np.ndarray  # (N, nu)
    lxx: np.ndarray  # (N, nx, nx)
    luu: np.ndarray  # (N, nu, nu)
    lux: np.ndarray | None  # (N, nu, nx) or None for zero
    terminal_lx: np.ndarray  # (nx,)
    terminal_lxx: np.ndarray  # (nx, nx)


class Problem(Protocol):
    """What box-DDP needs of an optimal control problem."""

    x0: np.ndarray
    horizon: int
    u_lower: np.ndarray
    u_upper: np.ndarray

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray: ...

    def cost(self, xs: np.ndarray, us: np.ndarray) -> float: ...

    def derivatives(self, xs: np.ndarray, us: np.ndarray) -> Derivatives: ...


@dataclass
class Solution:
    """Trajectory, local feedback law u = us_i + k-free + K_i (x - xs_i), and value function."""

    xs: np.ndarray  # (N+1, nx)
    us: np.ndarray  # (N, nu)
    k: np.ndarray  # (N, nu), last feed-forward step
    K: np.ndarray  # (N, nu, nx)
    Vx: np.ndarray  # (N+1, nx)
    Vxx: np.ndarray  # (N+1, nx, nx)
    cost: float
    iterations: int
    converged: bool
    reason: str
    cost_history: list[float] = field(default_factory=list)
    gap: float = 0.0  # max |f(x_i, u_i) - x_{i+1}| of xs, us: 0.0 for a rollout


@dataclass(frozen=True)
class Guess:
    """An initial guess: controls, optionally with a reference trajectory. With feedback gains the
    first rollout is closed loop, u_i = us_i + K_i (x_i - xs_i); without them the states are the
    start of a multiple-shooting solve (xs_0 replaced by x0, controls clipped to the box), their
    gaps closed over the iterations."""

    us: np.ndarray
    xs: np.ndarray | None = None
    K: np.ndarray | None = None


def rollout(problem: Problem, guess: Guess) -> tuple[np.ndarray, np.ndarray]:
    """Simulate the guess from x0, controls clipped to the box."""
    n_steps = problem.horizon
    xs = np.empty((n_steps + 1, len(problem.x0)))
    us = np.empty((n_steps, len(problem.u_lower)))
    xs[0] = problem.x0
    for i in range(n_steps):
        u = guess.us[i]
        if guess.K is not None:
            u = u + guess.K[i] @ (xs[i] - guess.xs[i])
        us[i] = np.clip(u, problem.u_lower, problem.u_upper)
        xs[i + 1] = problem.step(xs[i], us[i])
    return xs, us


def _start(problem: Problem, guess: Guess) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first iterate of the solve: states, controls and gaps d_i = f(x_i, u_i) - x_{i+1}."""
    if guess.xs is None or guess.K is not None:
        xs, us = rollout(problem, guess)
        return xs, us, np.zeros((len(us), len(xs[0])))
    us = np.clip(guess.us, problem.u_lower, problem.u_upper)
    xs = np.array(guess.xs, dtype=float)
    xs[0] = problem.x0
    gaps = np.array([problem.step(x, u) for x, u in zip(xs[:-1], us)]) - xs[1:]
    return xs, us, gaps


class _NotPositiveDefinite(Exception):
    pass


def _backward(problem: Problem, d: Derivatives, us: np.ndarray, gaps: np.ndarray, mu: float, k_warm: np.ndarray):
    n_steps, nx = d.lx.shape
    nu = d.lu.shape[1]
    k = np.zeros((n_steps, nu))
    K = np.zeros((n_steps, nu, nx))
    Vx = np.empty((n_steps + 1, nx))
    Vxx = np.empty((n_steps + 1, nx, nx))
    Vx[-1], Vxx[-1] = d.terminal_lx, d.terminal_lxx
    dv1 = dv2 = 0.0
    eye = mu * np.eye(nu)
    rhs = np.empty((nu, nx + 1))
    # F = [fx fu] and l = [lx lu], lxx/luu/lux as one block Hessian: Q = l + F'Vx, Q2 = L2 + F'Vxx F
    jacobians = np.concatenate((d.fx, d.fu), axis=2)
    gradients = np.concatenate((d.lx, d.lu), axis=1)
    hessians = np.zeros((n_steps, nx + nu, nx + nu))
    hessians[:, :nx, :nx] = d.lxx
    hessians[:, nx:, nx:] = d.luu
    if d.lux is not None:
        hessians[:, nx:, :nx] = d.lux
        hessians[:, :nx, nx:] = np.swapaxes(d.lux, 1, 2)
    for i in range(n_steps - 1, -1, -1):
        jac = jacobians[i]
        q1 = gradients[i] + jac.T @ (Vx[i + 1] + Vxx[i + 1] @ gaps[i])
        q2 = hessians[i] + jac.T @ (Vxx[i + 1] @ jac)
        qx, qu = q1[:nx], q1[nx:]
        qxx, quu, qux = q2[:nx, :nx], q2[nx:, nx:], q2[nx:, :nx]
        quu_reg = quu + eye
        factor, info = dpotrf(quu_reg, lower=1, clean=0, overwrite_a=0)
        if info != 0:
            raise _NotPositiveDefinite
        rhs[:, 0] = qu
        rhs[:, 1:] = qux
        gains, _ = dpotrs(factor, rhs, lower=1)
        ki, Ki = -gains[:, 0], -gains[:, 1:]
        lower, upper = problem.u_lower - us[i], problem.u_upper - us[i]
        if not (np.all(ki >= lower) and np.all(ki <= upper)):
            box = solve_box_qp(quu_reg, qu, lower, upper, warm_start=k_warm[i])
            ki = box.k
            Ki = np.zeros((nu, nx))
            free = ~box.clamped
            if free.any():
                Ki[free] = -np.linalg.solve(quu_reg[np.ix_(free, free)], qux[free])
        k[i], K[i] = ki, Ki
        quu_k = quu @ ki
        Vx[i] = qx + Ki.T @ quu_k + Ki.T @ qu + qux.T @ ki
        kqux = Ki.T @ qux
        vxx_i = qxx + Ki.T @ quu @ Ki + kqux + kqux.T
        Vxx[i] = 0.5 * (vxx_i + vxx_i.T)
        dv1 += ki @ qu
        dv2 += ki @ quu_k
    return k, K, Vx, Vxx, dv1, dv2


def _forward(problem: Problem, xs, us, gaps, k, K, alpha):
    new_xs = np.empty_like(xs)
    new_us = np.empty_like(us)
    new_xs[0] = problem.x0
    for i in range(len(us)):
        u = us[i] + alpha * k[i] + K[i] @ (new_xs[i] - xs[i])
        new_us[i] = np.clip(u, problem.u_lower, problem.u_upper)
        new_xs[i + 1] = problem.step(new_xs[i], new_us[i]) - (1.0 - alpha) * gaps[i]
    return new_xs, new_us


def _gap_reduction(alpha, gaps, Vx, Vxx, dxs) -> float:
    """The gaps' terms of the expected reduction dV(alpha) (the module docstring)."""
    vxx_d = np.einsum("ijk,ik->ij", Vxx[1:], gaps)
    return -alpha * (np.sum(Vx[1:] * gaps) + (1.0 - 0.5 * alpha) * np.sum(gaps * vxx_d)
                     - (1.0 - alpha) * np.sum(vxx_d * dxs[1:]))


def _accepted(actual: float, expected: float, gapped: bool, tolerance: float) -> bool:
    """The line search's test of a trial's actual reduction against the expected one."""
    if gapped and expected < tolerance:  # closing the gaps may cost
        return actual >= min(ASCENT_RATIO * expected, -tolerance)
    return actual >= ACCEPT_RATIO * expected


def solve(
    problem: Problem,
    guess: Guess | None = None,
    max_iterations: int = 300,
    tolerance: float = 1e-9,
    callback=None,
) -> Solution:
    """Minimise the problem's cost from the guess (zero controls by default)."""
    nu = len(problem.u_lower)
    if guess is None:
        guess = Guess(us=np.zeros((problem.horizon, nu)))
    xs, us, gaps = _start(problem, guess)
    cost = problem.cost(xs, us)
    k = np.zeros_like(us)
    K = np.zeros((len(us), nu, len(problem.x0)))
    Vx = Vxx = None
    if not (np.isfinite(cost) and _finite(xs, us, gaps)):
        reason = "non-finite initial rollout (NaN or inf in the states, controls, gaps or cost)"
        return Solution(xs, us, k, K, Vx, Vxx, float("inf"), 0, False, reason, [float("inf")], _gap(gaps))
    history = [cost]
    mu = MU_MIN
    reason, converged, iteration = "iteration limit", False, 0
    for iteration in range(1, max_iterations + 1):
        derivatives = problem.derivatives(xs, us)
        bad = _non_finite_fields(derivatives)
        if bad:
            reason = f"non-finite derivatives ({', '.join(bad)}) at iteration {iteration}"
            break
        qp_failure = None
        while True:
            try:
                backward = _backward(problem, derivatives, us, gaps, mu, k)
                break
            except _NotPositiveDefinite:
                mu *= MU_FACTOR
                if mu > MU_MAX:
                    break
            except ArithmeticError as error:  # solve_box_qp: proxsuite did not reach its precision
                qp_failure = error
                break
        if qp_failure is not None:
            reason = f"{qp_failure} at iteration {iteration}"
            break
        if mu > MU_MAX:
            reason = "regularisation overflow (Quu never positive definite)"
            break
        if not _finite(*backward):
            reason = f"non-finite backward pass (gains or value function) at iteration {iteration}"
            break
        k, K, Vx, Vxx, dv1, dv2 = backward
        gapped = bool(np.any(gaps))
        if not gapped and -(dv1 + 0.5 * dv2) < tolerance:
            converged, reason = True, "expected reduction below tolerance"
            break
        for alpha in STEP_SIZES:
            new_xs, new_us = _forward(problem, xs, us, gaps, k, K, alpha)
            new_cost = problem.cost(new_xs, new_us)
            if not (np.isfinite(new_cost) and _finite(new_xs, new_us)):
                continue
            expected = -(alpha * dv1 + 0.5 * alpha**2 * dv2)
            if gapped:
                expected += _gap_reduction(alpha, gaps, Vx, Vxx, new_xs - xs)
            if _accepted(cost - new_cost, expected, gapped, tolerance):
                break
        else:
            mu *= MU_FACTOR
            if mu > MU_MAX:
                reason = "line search failed at maximal regularisation"
                break
            continue
        xs, us, cost, gaps = new_xs, new_us, new_cost, (1.0 - alpha) * gaps
        history.append(cost)
        mu = max(MU_MIN, mu / MU_FACTOR)
        if callback is not None:
            callback(iteration, cost)
    return Solution(xs, us, k, K, Vx, Vxx, cost, iteration, converged, reason, history, _gap(gaps))


def _gap(gaps: np.ndarray) -> float:
    return float(np.abs(gaps).max(initial=0.0))


def _finite(*arrays) -> bool:
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


def _non_finite_fields(d: Derivatives) -> list[str]:
    names = ("fx", "fu", "lx", "lu", "lxx", "luu", "lux", "terminal_lx", "terminal_lxx")
    return [name for name in names if getattr(d, name) is not None and not _finite(getattr(d, name))]
