"""Box-constrained differential dynamic programming (Tassa, Mansard & Todorov 2014) with multiple
shooting (Crocoddyl's FDDP, Mastalli et al. 2020).

For x_{i+1} = f(x_i, u_i), cost J = sum_i l(x_i, u_i) + l_N(x_N), u_lower <= u_i <= u_upper. The
iterate is a state trajectory xs (xs_0 = x0) and controls us; it need not be a rollout: its gaps
d_i = f(x_i, u_i) - x_{i+1} are zero for a rollout, and otherwise closed over the iterations.
Backward pass, from V_N = l_N, about the model dx_{i+1} = fx dx_i + fu du_i + d_i:

    Vx' = Vx_{i+1} + Vxx_{i+1} d_i   (the value gradient where knot i's dynamics lands)
    Qx  = lx + fx' Vx'         Qu  = lu + fu' Vx'
    Qxx = lxx + fx' Vxx fx     Quu = luu + fu' Vxx fu     Qux = lux + fu' Vxx fx

k = argmin 0.5 k'(Quu + mu I)k + Qu'k over the box u_lower - u_i <= k <= u_upper - u_i: the
unconstrained step where it is inside the box, else the KKT point of its active set where the exact
KKT check holds, else of the first other active set that passes it (up to 5 controls), else
proxsuite (``pinbal.solvers.qp``); K = -Quu_ff^-1 Qux_f on the free rows (Cholesky
of Quu + mu I and of its free block), zero on the clamped ones; full value update

    Vx  = Qx + K'Quu k + K'Qu + Qux'k
    Vxx = Qxx + K'Quu K + K'Qux + Qux'K.

The recursion runs compiled (numba, cached on disk), leaving it only at the knots whose box QP goes
to proxsuite.

Forward pass: x^_0 = x0, u^_i = clip(u_i + alpha k_i + K_i (x^_i - x_i)),
x^_{i+1} = f(x^_i, u^_i) - (1 - alpha) d_i, so the gaps become (1 - alpha) d_i: a full step
(alpha = 1) is a rollout, and from then on this is plain box-DDP. A backtracking line search on
alpha, with the expected reduction of Crocoddyl's FDDP (dx^_i = x^_i - x_i of the trial)

    dV(alpha) = -(alpha sum k'Qu + alpha^2/2 sum k'Quu k)
                - alpha sum_i [Vx_{i+1}'d_i + (1 - alpha/2) d_i'Vxx_{i+1} d_i
                               - (1 - alpha) d_i'Vxx_{i+1} dx^_{i+1}],

exact for a full step on the quadratic model (dV(1) is minus the constant of V_0; for alpha < 1
it is a heuristic that can be far off when the gaps are large). A step is
accepted when the actual reduction is at least ``accept_ratio`` of dV(alpha); while gaps are open,
closing them may cost, and a step expected to raise the cost (dV < tolerance) is accepted when
the actual rise is at most ``ascent_ratio`` times the expected one (or below the tolerance). Stop,
converged, when the trajectory has no gaps and the expected reduction of a full step falls below
the tolerance.

General linear control constraints C_i(x_i) u_i <= d_i(x_i), declared by the problem (its
derivatives' ``control_constraints``: C_i, d_i and the state derivative Cx_i of C_i u_i - d_i; and
``Problem.control_constraint(x)`` -> (C, d) at one state), take the backward pass knot by knot through
proxsuite's QP with general inequalities (``_backward_general``), and the forward pass projects
each trial control onto them and the box (the same QP: the constrained analogue of the clip;
rejecting trials that break them instead would refuse every step along an active constraint that
is nonlinear in x, whose linearisation the trial breaks at second order).

The contract with a problem is ``Problem``: its data (x0, horizon, the box), the three methods every
problem defines (``step``, ``cost``, ``derivatives``), and the hooks with defaults a problem may
override: ``control_constraint`` (default: none), ``closed_loop_rollout`` (default: knot by knot
through ``step``; a problem may run it compiled, one call for a rollout) and ``steps`` (default: a
``step`` call per knot). The solver uses nothing else of a problem. Its constants are
``BoxDDPSettings``; ``callback(iteration, cost)`` (a ``Callback``) observes the accepted iterations.

The solve is a coroutine (``iterate``): it yields its requests of derivatives and trial rollouts
and receives their answers, so that ``pinbal.solvers.batch.lockstep`` can advance independent
solves together and answer their requests at once (``solve`` answers them alone, by the problem's
own calls: ``answer``).

Numerical guards: a non-finite (NaN/inf) initial rollout or trajectory, derivative, backward-pass gain or
expected reduction, or a box QP that proxsuite does not solve (or a knot's QP with general
constraints: unsolved, or infeasible, no control meets them), stops the solve and returns a Solution
with ``converged=False`` and the reason (the last accepted, finite iterate; for a non-finite initial
trajectory, that trajectory with cost inf).
A trial step whose states, controls or cost are not finite is never accepted.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from pinbal.solvers.batch import lockstep
from pinbal.solvers.errors import SolverError
from pinbal.solvers.qp import (
    InfeasibleQP,
    box_workspace,
    cholesky,
    cholesky_solve,
    constrained_gain,
    kkt_by_enumeration,
    kkt_point,
    project,
    solve_box_qp_proxsuite,
    solve_general_qp,
)


@dataclass(frozen=True)
class BoxDDPSettings:
    """The line search's and the regularisation's constants (module docstring); a solve's iteration
    limit and tolerance are its arguments."""

    accept_ratio: float = 0.1  # accepted: actual reduction >= accept_ratio dV(alpha)
    ascent_ratio: float = 2.0  # while gaps are open: accepted rise of the cost over an expected rise
    step_sizes: tuple[float, ...] = tuple(0.5**i for i in range(11))  # the line search's alphas, in order
    mu_min: float = 1e-9  # the regularisation mu of Quu + mu I: its start and floor,
    mu_max: float = 1e10  # its ceiling (beyond: the solve stops),
    mu_factor: float = 10.0  # its factor up after a failure, down after an accepted step


DEFAULTS = BoxDDPSettings()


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
    # general linear control constraints, linearised: C_i (u_i + du) + Cx_i dx <= d_i (``_backward_general``)
    control_constraints: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # C (N, m, nu), d (N, m), Cx (N, m, nx)


class Problem:
    """Everything box-DDP uses of an optimal control problem: x0 (nx,), the horizon N, the box
    u_lower <= u <= u_upper (nu,), the three methods every problem defines, and the hooks whose
    defaults a problem may override (module docstring)."""

    x0: np.ndarray
    horizon: int
    u_lower: np.ndarray
    u_upper: np.ndarray

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x_{i+1} = f(x_i, u_i), the discrete dynamics."""
        raise NotImplementedError

    def cost(self, xs: np.ndarray, us: np.ndarray) -> float:
        """J = sum_i l(x_i, u_i) + l_N(x_N) of the trajectory xs (N+1, nx), us (N, nu)."""
        raise NotImplementedError

    def derivatives(self, xs: np.ndarray, us: np.ndarray) -> Derivatives:
        """f_x, f_u, l_x, l_u, l_xx, l_uu, l_ux at every knot, and the terminal cost's l_x, l_xx."""
        raise NotImplementedError

    def control_constraint(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(C, d) of the general control constraints C u <= d at the state x (any x, finite or
        not), or None: none (the default). A problem with them linearises them in its derivatives
        too (``Derivatives.control_constraints``)."""
        return None

    def closed_loop_rollout(self, u_ff: np.ndarray, K: np.ndarray | None, xs_ref: np.ndarray | None,
                            offsets: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """(xs, us) from x_0 = x0: u_i = clip(u_ff_i + K_i (x_i - xs_ref_i)) to the box (K, xs_ref
        None: no feedback), projected onto the general control constraints (``_feasible``), and
        x_{i+1} = f(x_i, u_i) - offsets_i (None: zero). By default knot by knot through ``step``."""
        xs = np.empty((len(u_ff) + 1, len(self.x0)))
        us = np.empty_like(u_ff, dtype=float)
        xs[0] = self.x0
        lower, upper, step = self.u_lower, self.u_upper, self.step
        for i, u in enumerate(u_ff):
            _clip_into(u if K is None else u + K[i] @ (xs[i] - xs_ref[i]), lower, upper, us[i])
            us[i] = _feasible(self, xs[i], us[i])
            x_next = step(xs[i], us[i])
            xs[i + 1] = x_next if offsets is None else x_next - offsets[i]
        return xs, us

    def steps(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """f(x_i, u_i) (N, nx) at every knot xs[:N], us (the gaps of a multiple-shooting start). By
        default a ``step`` call per knot."""
        return np.array([self.step(x, u) for x, u in zip(xs, us)])


class Callback:
    """Observes a solve, as Crocoddyl's callbacks (``setCallbacks``): called after every accepted
    iteration with its number and cost. This one reports nothing; any callable (iteration, cost)
    serves as one."""

    def __call__(self, iteration: int, cost: float) -> None:
        """After accepted iteration ``iteration``, at cost ``cost``."""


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
    return problem.closed_loop_rollout(guess.us[: problem.horizon], guess.K, guess.xs, None)


def _start(problem: Problem, guess: Guess) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first iterate of the solve: states, controls and gaps d_i = f(x_i, u_i) - x_{i+1}."""
    if guess.xs is None or guess.K is not None:
        xs, us = rollout(problem, guess)
        return xs, us, np.zeros((len(us), len(xs[0])))
    us = np.clip(guess.us, problem.u_lower, problem.u_upper)
    xs = np.array(guess.xs, dtype=float)
    xs[0] = problem.x0
    us = np.array([_feasible(problem, x, u) for x, u in zip(xs[:-1], us)])
    return xs, us, problem.steps(xs[:-1], us) - xs[1:]


class _NotPositiveDefinite(Exception):
    pass


@njit(cache=True, inline="always")
def _add_transposed_product(base, a, b, out, i):
    """out = base[i] + a[i]' b, matrices (the Q terms of knot i). Each sum runs in the order of c,
    as a dot product would; the inner loop runs across the row's independent sums (so the
    additions of one sum do not wait on each other: the same arithmetic, faster)."""
    for r in range(a.shape[2]):
        for col in range(b.shape[1]):
            out[r, col] = base[i, r, col]
        for c in range(a.shape[1]):
            weight = a[i, c, r]
            for col in range(b.shape[1]):
                out[r, col] += weight * b[c, col]


@njit(cache=True, inline="always")
def _add_transposed_times_vector(base, a, b, out, i):
    """out = base[i] + a[i]' b for a vector b (numba's inlining types both branches of an ndim test);
    each sum in the order of c, the inner loop across the sums (``_add_transposed_product``)."""
    for r in range(a.shape[2]):
        out[r] = base[i, r]
    for c in range(a.shape[1]):
        weight = b[c]
        for r in range(a.shape[2]):
            out[r] += a[i, c, r] * weight


@njit(cache=True, inline="always")
def _value_update(q, policy, i, quu_k_qu, quu_K_qux):
    """Vx = Qx + K'(Quu k + Qu) + Qux'k, Vxx = Qxx + K'(Quu K + Qux) + Qux'K (symmetrised), k = k[i] and
    K = K[i], into Vx[i] and Vxx[i]; adds (k'Qu, k'Quu k) to dv. q = (qx, qu, qxx, quu, qux), the knot's
    Q terms; policy = (k, K, Vx, Vxx, dv), the pass's outputs; quu_k_qu, quu_K_qux: work arrays.
    Each sum in the order of c, the inner loops across independent sums (``_add_transposed_product``)."""
    qx, qu, qxx, quu, qux = q
    k, K, Vx, Vxx, dv = policy
    nx, nu = len(qx), len(qu)
    for a in range(nu):
        s = 0.0
        for b in range(nu):
            s += quu[a, b] * k[i, b]
        dv[0] += k[i, a] * qu[a]
        dv[1] += k[i, a] * s
        quu_k_qu[a] = s + qu[a]
        for b in range(nx):
            quu_K_qux[a, b] = qux[a, b]
        for c in range(nu):
            weight = quu[a, c]
            for b in range(nx):
                quu_K_qux[a, b] += weight * K[i, c, b]
    for a in range(nx):
        Vx[i, a] = qx[a]
    for c in range(nu):
        for a in range(nx):
            Vx[i, a] += K[i, c, a] * quu_k_qu[c] + qux[c, a] * k[i, c]
    for a in range(nx):
        for b in range(nx):
            Vxx[i, a, b] = qxx[a, b]
        for c in range(nu):
            gain, cross = K[i, c, a], qux[c, a]
            for b in range(nx):
                Vxx[i, a, b] += gain * quu_K_qux[c, b] + cross * K[i, c, b]
    for a in range(nx):
        for b in range(a):
            s = 0.5 * (Vxx[i, a, b] + Vxx[i, b, a])
            Vxx[i, a, b] = s
            Vxx[i, b, a] = s


@njit(cache=True, inline="always")
def _knot_q_terms(i, expansion, Vx, Vxx, q, work):
    """The Q terms of knot i (the module docstring) from the next knot's Vx, Vxx and the expansion
    (fx, fu, lx, lu, lxx, luu, lux, gaps): Vx' = Vx + Vxx d into vx_next, Vxx [fx fu] into vf_x, vf_u
    (the first three of ``work``), then q = (qx, qu, qxx, quu, qux). Each sum in the order of its
    index, the inner loops across independent sums (``_add_transposed_product``)."""
    fx, fu, lx, lu, lxx, luu, lux, gaps = expansion
    qx, qu, qxx, quu, qux = q
    vx_next, vf_x, vf_u = work[0], work[1], work[2]
    nx, nu = lx.shape[1], lu.shape[1]
    for a in range(nx):
        vx_next[a] = Vx[i + 1, a]
    for b in range(nx):
        gap = gaps[i, b]
        for a in range(nx):
            vx_next[a] += Vxx[i + 1, a, b] * gap
    for a in range(nx):
        for b in range(nx):
            vf_x[a, b] = 0.0
        for b in range(nu):
            vf_u[a, b] = 0.0
        for c in range(nx):
            weight = Vxx[i + 1, a, c]
            for b in range(nx):
                vf_x[a, b] += weight * fx[i, c, b]
            for b in range(nu):
                vf_u[a, b] += weight * fu[i, c, b]
    _add_transposed_times_vector(lx, fx, vx_next, qx, i)  # Qx = lx + fx' Vx'
    _add_transposed_product(lxx, fx, vf_x, qxx, i)  # Qxx = lxx + fx' Vxx fx
    _add_transposed_times_vector(lu, fu, vx_next, qu, i)  # Qu = lu + fu' Vx'
    _add_transposed_product(luu, fu, vf_u, quu, i)  # Quu = luu + fu' Vxx fu
    _add_transposed_product(lux, fu, vf_x, qux, i)  # Qux = lux + fu' Vxx fx


@njit(cache=True, inline="always")
def _feedback_gain(clamped, gains, quu_reg, qux, K, i, work):
    """K[i] = -Quu_ff^-1 Qux_f on the free rows, zero on the clamped ones (Quu_ff: the free block of
    quu_reg = Quu + mu I); ``gains`` holds (Quu + mu I)^-1 [Qu Qux], the all-free case. work = (rows
    (nu,), factor (nu, nu), rhs (nu, nx))."""
    rows, factor, rhs_work = work
    nu, nx = qux.shape
    free = 0
    for a in range(nu):
        if not clamped[a]:
            rows[free] = a
            free += 1
    for a in range(nu):
        for b in range(nx):
            K[i, a, b] = -gains[a, 1 + b] if free == nu else 0.0
    if 0 < free < nu:
        _free_rows_gain(rows[:free], quu_reg, qux, K[i], factor, rhs_work[:free])


@njit(cache=True)
def _free_rows_gain(free, quu_reg, qux, K, free_factor, rhs):
    """K_f = -Quu_ff^-1 Qux_f on the free rows ``free`` (some rows clamped), into K; free_factor,
    rhs (len(free), nx): work arrays."""
    m, nx = len(free), qux.shape[1]
    for a in range(m):
        for b in range(nx):
            rhs[a, b] = qux[free[a], b]
    cholesky(quu_reg, free, free_factor)
    cholesky_solve(free_factor, rhs)
    for a in range(m):
        for b in range(nx):
            K[free[a], b] = -rhs[a, b]


@njit(cache=True, inline="always")
def _newton_step(i, expansion, Vx, Vxx, mu, q, quu_reg, gains, work):
    """Knot i's Q terms q = (qx, qu, qxx, quu, qux) from V_{i+1} (``_knot_q_terms``), quu_reg = Quu + mu I
    and gains = (Quu + mu I)^-1 [Qu Qux] (the all-free step and gain); False when Quu + mu I has no
    Cholesky factor. work = ``_newton_work``."""
    _knot_q_terms(i, expansion, Vx, Vxx, q, work)
    qu, quu, qux = q[1], q[3], q[4]
    factor, all_rows = work[3], work[4]
    nu = len(qu)
    for a in range(nu):
        for b in range(nu):
            quu_reg[a, b] = quu[a, b]
        quu_reg[a, a] += mu
    if not cholesky(quu_reg, all_rows, factor):
        return False
    for a in range(nu):
        gains[a, 0] = qu[a]
        for b in range(qux.shape[1]):
            gains[a, 1 + b] = qux[a, b]
    cholesky_solve(factor, gains)
    return True


@njit(cache=True, inline="always")
def _newton_work(nx, nu):
    """``_newton_step``'s work arrays: vx_next (nx,), vf_x (nx, nx), vf_u (nx, nu), factor (nu, nu) and
    all_rows = arange(nu)."""
    return np.empty(nx), np.empty((nx, nx)), np.empty((nx, nu)), np.empty((nu, nu)), np.arange(nu)


_DONE, _NOT_POSITIVE_DEFINITE = -1, -2  # _backward_knots' returns other than a knot for proxsuite


@njit(cache=True)
def _backward_knots(start, fixed, fixed_clamped, expansion, bounds, mu, policy, quu_reg, qu):
    """The backward recursion from knot ``start`` down to knot 0 (the module docstring), compiled, on
    the expansion (fx, fu, lx, lu, lxx, luu, lux, gaps) within bounds = (lower, upper) of k.

    Vx[start + 1], Vxx[start + 1] must be set; fills policy = (k, K, Vx, Vxx, dv) at the knots it passes:
    k, K, Vx, Vxx, and adds to dv = (sum k'Qu, sum k'Quu k). Returns _DONE, or _NOT_POSITIVE_DEFINITE where Quu + mu I has
    no Cholesky factor, or the knot whose box step the active-set guess does not solve (its KKT
    check fails), with quu_reg = Quu + mu I and qu = Qu of that knot: the caller solves that QP and
    resumes here with ``fixed``, k[start] set to its solution and ``fixed_clamped`` its clamped rows.
    """
    lower, upper = bounds
    k, K, Vx, Vxx, dv = policy
    nx, nu = expansion[2].shape[1], expansion[3].shape[1]  # lx, lu
    work = _newton_work(nx, nu)
    q = (np.empty(nx), qu, np.empty((nx, nx)), np.empty((nu, nu)), np.empty((nu, nx)))
    gains = np.empty((nu, nx + 1))
    quu_k_qu, quu_K_qux = np.empty(nu), np.empty((nu, nx))
    side, z = np.empty(nu, dtype=np.int64), np.empty(nu)
    clamped = np.empty(nu, dtype=np.bool_)
    box_work, gain_work = box_workspace(nu), (np.empty(nu, dtype=np.int64), work[3], np.empty((nu, nx)))
    for i in range(start, -1, -1):
        if not _newton_step(i, expansion, Vx, Vxx, mu, q, quu_reg, gains, work):
            return _NOT_POSITIVE_DEFINITE
        inside = True
        for a in range(nu):
            if not (fixed and i == start):
                k[i, a] = -gains[a, 0]
                inside = inside and k[i, a] >= lower[i, a] and k[i, a] <= upper[i, a]
                side[a] = 1 if k[i, a] > upper[i, a] else (-1 if k[i, a] < lower[i, a] else 0)
        if fixed and i == start:
            for a in range(nu):
                clamped[a] = fixed_clamped[a]
        elif not inside and not (kkt_point(quu_reg, qu, side, lower[i], upper[i], k[i], z, box_work) or
                                 kkt_by_enumeration(quu_reg, qu, lower[i], upper[i], k[i], z, side, box_work)):
            return i
        else:
            for a in range(nu):
                clamped[a] = False if inside else side[a] != 0
        _feedback_gain(clamped, gains, quu_reg, q[4], K, i, gain_work)
        _value_update(q, policy, i, quu_k_qu, quu_K_qux)
    return _DONE


def _backward(problem: Problem, d: Derivatives, us: np.ndarray, gaps: np.ndarray, mu: float, k_warm: np.ndarray):
    """``_backward_knots`` over all knots, with proxsuite (``solve_box_qp_proxsuite``) at the knots
    where the active-set guess fails its KKT check; ``_backward_general`` for problems with general
    control constraints."""
    if d.control_constraints is not None:
        return _backward_general(problem, d, us, gaps, mu, k_warm)
    n_steps, nx = d.lx.shape
    nu = d.lu.shape[1]
    k = np.zeros((n_steps, nu))
    K = np.zeros((n_steps, nu, nx))
    Vx = np.empty((n_steps + 1, nx))
    Vxx = np.empty((n_steps + 1, nx, nx))
    Vx[-1], Vxx[-1] = d.terminal_lx, d.terminal_lxx
    dv = np.zeros(2)
    quu_reg, qu = np.empty((nu, nu)), np.empty(nu)
    lux = np.zeros((n_steps, nu, nx)) if d.lux is None else d.lux
    expansion = tuple(np.ascontiguousarray(a, dtype=float) for a in (d.fx, d.fu, d.lx, d.lu, d.lxx, d.luu, lux, gaps))
    lower, upper = problem.u_lower - us, problem.u_upper - us
    knot, fixed, clamped = n_steps - 1, False, np.zeros(nu, dtype=bool)
    while True:
        knot = _backward_knots(knot, fixed, clamped, expansion, (lower, upper), mu, (k, K, Vx, Vxx, dv), quu_reg, qu)
        if knot == _DONE:
            return k, K, Vx, Vxx, dv[0], dv[1]
        if knot == _NOT_POSITIVE_DEFINITE:
            raise _NotPositiveDefinite
        box = solve_box_qp_proxsuite(quu_reg, qu, lower[knot], upper[knot], warm_start=k_warm[knot])
        k[knot], clamped, fixed = box.k, box.clamped, True


@njit(cache=True)
def _general_knots(start, expansion, bounds, limits, mu, policy, quu_reg, q):
    """The backward recursion with general rows (``_backward_general``) from knot ``start`` down,
    compiled, through the knots whose unconstrained step k = -(Quu + mu I)^-1 Qu keeps the box
    bounds = (lower, upper), lower <= k <= upper, and the rows, limits = (rows, slack), rows k <= slack:
    there no row is active, K = -(Quu + mu I)^-1 Qux. Fills policy = (k, K, Vx, Vxx, dv) as
    ``_backward_knots`` does. Returns _DONE, _NOT_POSITIVE_DEFINITE, or the first knot whose step leaves
    them, its Q terms in quu_reg (= Quu + mu I) and q = (qx, qu, qxx, quu, qux) for the caller's QP."""
    lower, upper = bounds
    rows, slack = limits
    k, K, Vx, Vxx, dv = policy
    nx, nu = expansion[2].shape[1], expansion[3].shape[1]  # lx, lu
    work = _newton_work(nx, nu)
    gains = np.empty((nu, nx + 1))
    quu_k_qu, quu_K_qux = np.empty(nu), np.empty((nu, nx))
    for i in range(start, -1, -1):
        if not _newton_step(i, expansion, Vx, Vxx, mu, q, quu_reg, gains, work):
            return _NOT_POSITIVE_DEFINITE
        feasible = True
        for a in range(nu):
            k[i, a] = -gains[a, 0]
            feasible = feasible and k[i, a] >= lower[i, a] and k[i, a] <= upper[i, a]
        for r in range(rows.shape[1]):
            s = 0.0
            for a in range(nu):
                s += rows[i, r, a] * k[i, a]
            feasible = feasible and s <= slack[i, r]
        if not feasible:
            return i
        for a in range(nu):
            for b in range(nx):
                K[i, a, b] = -gains[a, 1 + b]
        _value_update(q, policy, i, quu_k_qu, quu_K_qux)
    return _DONE


def _backward_general(problem: Problem, d: Derivatives, us: np.ndarray, gaps: np.ndarray, mu: float, k_warm):
    """The backward pass with general control constraints C_i(u_i + k) + Cx_i dx <= d_i and the box,
    knot by knot: k solves the knot's QP, and K keeps its active rows E du + F dx = 0 (box rows:
    F = 0; general rows: E = C_a, F = Cx_a) by ``constrained_gain``. This K is the QP solution's
    sensitivity, so that at a fixed point (k = 0, Qu = -E'nu) the value gradient Vx = Qx + K'Qu =
    Qx + F'nu carries the constraints' multipliers: DDP's fixed point is the KKT point of the whole
    horizon. Compiled (``_general_knots``) where the unconstrained step is feasible; the other
    knots' QPs by ``solve_general_qp`` (proxsuite)."""
    C, bound, Cx = d.control_constraints
    n_steps, nx = d.lx.shape
    nu = d.lu.shape[1]
    k, K = np.zeros((n_steps, nu)), np.zeros((n_steps, nu, nx))
    Vx, Vxx = np.empty((n_steps + 1, nx)), np.empty((n_steps + 1, nx, nx))
    Vx[-1], Vxx[-1] = d.terminal_lx, d.terminal_lxx
    dv, work_u, work_ux = np.zeros(2), np.empty(nu), np.empty((nu, nx))
    quu_reg = np.empty((nu, nu))
    q = qx, qu, qxx, quu, qux = tuple(np.empty(shape) for shape in (nx, nu, (nx, nx), (nu, nu), (nu, nx)))
    lux = np.zeros((n_steps, nu, nx)) if d.lux is None else d.lux
    expansion = tuple(np.ascontiguousarray(a, dtype=float) for a in (d.fx, d.fu, d.lx, d.lu, d.lxx, d.luu, lux, gaps))
    lower, upper = problem.u_lower - us, problem.u_upper - us
    rows, slack = np.ascontiguousarray(C, dtype=float), bound - np.einsum("imn,in->im", C, us)
    policy = (k, K, Vx, Vxx, dv)
    knot = n_steps - 1
    while knot >= 0:
        knot = _general_knots(knot, expansion, (lower, upper), (rows, slack), mu, policy, quu_reg, q)
        if knot == _NOT_POSITIVE_DEFINITE:
            raise _NotPositiveDefinite
        if knot >= 0:
            qp = solve_general_qp(quu_reg, qu, lower[knot], upper[knot], rows[knot], slack[knot],
                                  warm_start=k_warm[knot])
            clamped = np.flatnonzero(qp.side)
            active_rows = np.vstack((np.eye(nu)[clamped], rows[knot][qp.active]))
            active_rows_x = np.vstack((np.zeros((len(clamped), nx)), Cx[knot][qp.active]))
            k[knot], K[knot] = qp.k, constrained_gain(quu_reg, qux, active_rows, active_rows_x)
            _value_update(q, policy, knot, work_u, work_ux)
            knot -= 1
    return k, K, Vx, Vxx, dv[0], dv[1]


def _feasible(problem: Problem, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """u itself when the problem has no control constraints at x (``control_constraint(x)`` None) or
    u meets them (C, d = control_constraint(x)), else its projection onto them and the box
    (``pinbal.solvers.qp.project``); NaN when none exists (the trial is then rejected)."""
    rows = problem.control_constraint(x)
    if rows is None:
        return u
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        return np.full_like(u, np.nan)  # a diverged trial: rejected as non-finite
    C, bound = rows
    if np.all(C @ u <= bound):
        return u
    try:
        return project(u, problem.u_lower, problem.u_upper, C, bound)
    except ArithmeticError:
        return np.full_like(u, np.nan)


def _clip_into(u, lower, upper, out):
    """out = np.clip(u, lower, upper), NaN and ties included, without np.clip's Python overhead."""
    np.minimum(upper, np.maximum(lower, u), out=out)


def _trial(xs, us, gaps, k, K, alpha):
    """The closed-loop rollout of the trial of step size alpha (module docstring): a "trial" request
    (u_ff, K, xs_ref, offsets) of ``iterate``, offsets None for a full step."""
    return us + alpha * k, K, xs, (1.0 - alpha) * gaps if alpha != 1.0 else None


def _gap_terms(gaps, Vx, Vxx) -> tuple[np.ndarray, float, float]:
    """The parts of the gaps' terms of dV(alpha) that no trial changes: Vxx_{i+1} d_i, sum Vx_{i+1}'d_i
    and sum d_i'Vxx_{i+1} d_i (computed once a line search)."""
    vxx_d = np.einsum("ijk,ik->ij", Vxx[1:], gaps)
    return vxx_d, np.sum(Vx[1:] * gaps), np.sum(gaps * vxx_d)


def _gap_reduction(alpha, terms, dxs) -> float:
    """The gaps' terms of the expected reduction dV(alpha) (the module docstring), from ``_gap_terms``."""
    vxx_d, vx_d, d_vxx_d = terms
    return -alpha * (vx_d + (1.0 - 0.5 * alpha) * d_vxx_d - (1.0 - alpha) * np.sum(vxx_d * dxs[1:]))


def _accepted(actual: float, expected: float, gapped: bool, tolerance: float, settings: BoxDDPSettings) -> bool:
    """The line search's test of a trial's actual reduction against the expected one."""
    if gapped and expected < tolerance:  # closing the gaps may cost
        return actual >= min(settings.ascent_ratio * expected, -tolerance)
    return actual >= settings.accept_ratio * expected


def _regularised_backward(problem: Problem, derivatives: Derivatives, us, gaps, mu: float, k_warm,
                          settings: BoxDDPSettings):
    """The backward pass at the smallest mu (raised by ``mu_factor``) where Quu + mu I is positive
    definite: (backward, mu, None), or (None, mu, reason) when proxsuite fails, a knot's state
    admits no control (C(x) u <= d(x) and the box empty: a guess's state the support cannot
    hold), or mu overflows."""
    while True:
        try:
            return _backward(problem, derivatives, us, gaps, mu, k_warm), mu, None
        except _NotPositiveDefinite:
            mu *= settings.mu_factor
            if mu > settings.mu_max:
                return None, mu, "regularisation overflow (Quu never positive definite)"
        except (SolverError, InfeasibleQP) as error:
            return None, mu, str(error)


def _line_search(problem: Problem, xs, us, gaps, cost: float, backward, tolerance: float, settings: BoxDDPSettings):
    """The first step size of ``step_sizes`` whose finite trial is accepted (the module docstring):
    (alpha, xs, us, cost), or None. A coroutine of ``iterate``: each trial is a request."""
    k, K, Vx, Vxx, dv1, dv2 = backward
    gapped = bool(np.any(gaps))
    gap_terms = _gap_terms(gaps, Vx, Vxx) if gapped else None
    for alpha in settings.step_sizes:
        new_xs, new_us, new_cost = yield ("trial", problem, *_trial(xs, us, gaps, k, K, alpha))
        if not (np.isfinite(new_cost) and _finite(new_xs, new_us)):
            continue
        expected = -(alpha * dv1 + 0.5 * alpha**2 * dv2)
        if gapped:
            expected += _gap_reduction(alpha, gap_terms, new_xs - xs)
        if _accepted(cost - new_cost, expected, gapped, tolerance, settings):
            return alpha, new_xs, new_us, new_cost
    return None


def answer(kind: str, requests: list[tuple]) -> list:
    """The answers to requests of ``iterate`` by the problems' own calls, one a member: a
    "derivatives" request (problem, xs, us) by problem.derivatives, a "trial" request (problem,
    u_ff, K, xs_ref, offsets) by the closed-loop rollout and its cost, (xs, us, cost)."""
    if kind == "derivatives":
        return [problem.derivatives(xs, us) for problem, xs, us in requests]
    return [_costed(problem, *problem.closed_loop_rollout(*arguments)) for problem, *arguments in requests]


def _costed(problem: Problem, xs, us):
    return xs, us, problem.cost(xs, us)


def solve(
    problem: Problem,
    guess: Guess | None = None,
    max_iterations: int = 300,
    tolerance: float = 1e-9,
    callback: Callback | None = None,
    settings: BoxDDPSettings = DEFAULTS,
) -> Solution:
    """Minimise the problem's cost from the guess (zero controls by default): ``iterate`` alone,
    its requests answered by the problem's own calls (``answer``)."""
    [solution] = lockstep([iterate(problem, guess, max_iterations, tolerance, callback, settings)], answer)
    return solution


def iterate(problem: Problem, guess: Guess | None, max_iterations: int, tolerance: float,
            callback: Callback | None, settings: BoxDDPSettings):
    """The solve as a coroutine (``pinbal.solvers.batch.lockstep`` advances several together): it
    yields its requests of derivatives and trial rollouts (``answer``), receives their answers
    and returns the Solution."""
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
    mu = settings.mu_min
    reason, converged, iteration, derivatives = "iteration limit", False, 0, None
    for iteration in range(1, max_iterations + 1):
        if derivatives is None:  # else the iterate is the one a failed line search kept: the same derivatives
            derivatives = yield ("derivatives", problem, xs, us)
            bad = _non_finite_fields(derivatives)
            if bad:
                reason = f"non-finite derivatives ({', '.join(bad)}) at iteration {iteration}"
                break
        backward, mu, failure = _regularised_backward(problem, derivatives, us, gaps, mu, k, settings)
        if failure is not None:
            reason = failure if failure.startswith("regularisation") else f"{failure} at iteration {iteration}"
            break
        if not _finite(*backward):
            reason = f"non-finite backward pass (gains or value function) at iteration {iteration}"
            break
        k, K, Vx, Vxx, dv1, dv2 = backward
        gapped = bool(np.any(gaps))
        if not gapped and -(dv1 + 0.5 * dv2) < tolerance:
            converged, reason = True, "expected reduction below tolerance"
            break
        step = yield from _line_search(problem, xs, us, gaps, cost, backward, tolerance, settings)
        if step is None:
            mu *= settings.mu_factor
            if mu > settings.mu_max:
                reason = "line search failed at maximal regularisation"
                break
            continue
        alpha, xs, us, cost = step
        gaps, derivatives = (1.0 - alpha) * gaps, None
        history.append(cost)
        mu = max(settings.mu_min, mu / settings.mu_factor)
        if callback is not None:
            callback(iteration, cost)
    return Solution(xs, us, k, K, Vx, Vxx, cost, iteration, converged, reason, history, _gap(gaps))


def _gap(gaps: np.ndarray) -> float:
    return float(np.abs(gaps).max(initial=0.0))


def _finite(*arrays) -> bool:
    """Whether every value of the arrays (or floats) is finite."""
    return all(_all_finite(a) if isinstance(a, np.ndarray) else bool(np.isfinite(a)) for a in arrays)


@njit(cache=True)
def _all_finite(values) -> bool:
    """np.all(np.isfinite(values)) without the temporary (compiled; stops at the first non-finite value)."""
    for value in values.flat:
        if not np.isfinite(value):
            return False
    return True


def _non_finite_fields(d: Derivatives) -> list[str]:
    values = {"fx": d.fx, "fu": d.fu, "lx": d.lx, "lu": d.lu, "lxx": d.lxx, "luu": d.luu, "lux": d.lux,
              "terminal_lx": d.terminal_lx, "terminal_lxx": d.terminal_lxx}
    return [name for name, value in values.items() if value is not None and not _finite(value)]
