"""Inequality constraints for box-DDP: an augmented-Lagrangian outer loop (as ALTRO and ProxDDP).

The problem (a ``ConstrainedProblem``: a box-DDP ``Problem`` with constraints) declares constraints
c_i(x_i, u_i) <= 0 at the knots i = 0..N (knot N has no control) through two methods:

    constraints(xs, us)          -> c  (N+1, m); a value -inf is no constraint at that knot
    constraint_jacobians(xs, us) -> cx (N+1, m, nx), cu (N, m, nu) or None (no control terms)

Each inner solve is box-DDP on the augmented cost (Powell-Hestenes-Rockafellar), with
multipliers lambda >= 0 and a penalty rho fixed:

    J_rho(x, u) = J(x, u) + sum_ij phi(c_ij),   phi(c) = (max(0, lambda + rho c)^2 - lambda^2) / (2 rho),

whose Gauss-Newton derivatives are, with mu = max(0, lambda + rho c) and A = [lambda + rho c > 0],

    d phi/dx = cx' mu,   d^2 phi/dx^2 = rho cx' A cx   (and the same in u, ux).

After each inner solve lambda <- max(0, lambda + rho c); rho (first ``penalty_start``) grows by
``penalty_factor`` (up to ``penalty_max``) when the largest violation did not fall below
``violation_decrease`` times the last one. The loop stops when the violation is at most
``tolerance`` and the inner solve converged, or, as infeasible, when the violation has not fallen
below ``stall_decrease`` times the last one for ``stalls`` outer iterations in a row (a body that
tips over the foot cannot keep the ankle's bounds at any penalty), or for ``gross_stalls`` while it
exceeds ``gross_violation`` times the tolerance (near the tolerance a feasible problem's violation
may pause for a few outer iterations; a gross one does not), or after ``max_outer`` outer
iterations (the constants: ``AugmentedLagrangianSettings``). The returned cost
is the problem's own J, without the penalty. Multipliers and penalty can be carried to a neighbouring
problem (a push ladder) as a warm start.

Independent solves run as one batch (``solve_constrained_batch``; ``solve_constrained`` is its
batch of one): their coroutines advance in lockstep (``pinbal.solvers.batch``), and the members
of one problem object have the augmented derivatives and the trials' costs computed at once,
vectorised over the members (the problem's own derivatives, costs and constraints by its batched
hooks ``batch_derivatives``, ``batch_cost``, ``batch_constraints``, ``batch_constraint_jacobians``,
by default one call a member); the trials' rollouts and the backward passes stay one
a member. Each member returns what it returns alone. An outer iteration restarts at the iterate
where the last inner solve ended; when that solve converged, it asked last for the derivatives
there, and the restart takes the problem's own derivatives from that request (only the
multipliers' terms are computed again).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np
from numba import njit

from pinbal.solvers.batch import lockstep
from pinbal.solvers.boxddp import BoxDDPSettings, Callback, Derivatives, Guess, Problem, Solution, iterate


@dataclass(frozen=True)
class AugmentedLagrangianSettings:
    """The outer loop's constants (module docstring), and the inner solves' tolerance and settings."""

    penalty_start: float = 10.0
    penalty_factor: float = 10.0
    penalty_max: float = 1e9
    violation_decrease: float = 0.25
    max_outer: int = 20
    stall_decrease: float = 0.9
    stalls: int = 3
    gross_stalls: int = 2  # fewer stalls suffice above gross_violation x tolerance
    gross_violation: float = 1e3
    inner_tolerance: float = 1e-9
    inner: BoxDDPSettings = field(default_factory=BoxDDPSettings)


DEFAULTS = AugmentedLagrangianSettings()


class ConstrainedProblem(Problem):
    """A box-DDP ``Problem`` with constraints c(x, u) <= 0 (module docstring): ``constraints`` and
    ``constraint_jacobians``, which every such problem defines, and their batched hooks and those of
    the cost and the derivatives over stacked trajectories xs (B, N+1, nx), us (B, N, nu), results
    stacked alike (costs (B,), c (B, N+1, m), Derivatives with every field (B, ...)); by default
    one call a member, stacked."""

    def constraints(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """c (N+1, m) at the knots; a value -inf is no constraint at that knot."""
        raise NotImplementedError

    def constraint_jacobians(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """cx (N+1, m, nx) and cu (N, m, nu), or None: no control terms."""
        raise NotImplementedError

    def batch_cost(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """``cost`` of stacked trajectories: (B,)."""
        return _stack([self.cost(x, u) for x, u in zip(xs, us)])

    def batch_derivatives(self, xs: np.ndarray, us: np.ndarray) -> Derivatives:
        """``derivatives`` of stacked trajectories, every field (B, ...)."""
        return _stack([self.derivatives(x, u) for x, u in zip(xs, us)])

    def batch_constraints(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """``constraints`` of stacked trajectories: (B, N+1, m)."""
        return _stack([self.constraints(x, u) for x, u in zip(xs, us)])

    def batch_constraint_jacobians(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """``constraint_jacobians`` of stacked trajectories: cx (B, N+1, m, nx), cu (B, N, m, nu) or None."""
        return _stack([self.constraint_jacobians(x, u) for x, u in zip(xs, us)])


@dataclass
class ConstrainedSolution(Solution):
    """A box-DDP solution with the constraints' state: multipliers (N+1, m), penalty, largest
    violation max(0, c), outer iterations; ``iterations`` counts inner iterations in all."""

    multipliers: np.ndarray | None = None
    penalty: float = DEFAULTS.penalty_start
    violation: float = 0.0
    outer_iterations: int = 0


class _Augmented(Problem):
    """The problem with the augmented cost J_rho at fixed multipliers and penalty, its dynamics,
    control constraints and rollouts the problem's own; ``known``: the problem's own derivatives at
    the member's last derivative request, (xs, us, Derivatives), or None (``_problem_derivatives``)."""

    def __init__(self, problem: ConstrainedProblem, multipliers: np.ndarray, penalty: float, known: tuple | None = None):
        self.problem, self.multipliers, self.penalty, self.known = problem, multipliers, penalty, known
        self.multipliers_squared = np.sum(multipliers[None] ** 2, axis=(1, 2))[0]  # sum lambda^2, of every trial's J_rho
        self.x0, self.horizon = problem.x0, problem.horizon
        self.u_lower, self.u_upper = problem.u_lower, problem.u_upper

    def step(self, x, u) -> np.ndarray:
        return self.problem.step(x, u)

    def cost(self, xs, us) -> float:
        return _augmented_costs([self], xs[None], us[None])[0]

    def derivatives(self, xs, us) -> Derivatives:
        return _augmented_derivatives([self], xs[None], us[None])[0]

    def control_constraint(self, x):
        return self.problem.control_constraint(x)

    def closed_loop_rollout(self, u_ff, K, xs_ref, offsets):
        return self.problem.closed_loop_rollout(u_ff, K, xs_ref, offsets)

    def steps(self, xs, us) -> np.ndarray:
        return self.problem.steps(xs, us)


def _stack(values: list):
    """Stack per-member values alike: arrays, floats, None, tuples and Derivatives field by field; a
    single array as a view (no copy: the batch of one that a solve alone is)."""
    first = values[0]
    if first is None:
        return None
    if isinstance(first, Derivatives):
        return Derivatives(**{f.name: _stack([getattr(v, f.name) for v in values]) for f in fields(Derivatives)})
    if isinstance(first, tuple):
        return tuple(_stack(list(parts)) for parts in zip(*values))
    if len(values) == 1 and isinstance(first, np.ndarray):
        return first[None]
    return np.stack(values)


def _member(value, b: int):
    """Member b of a value stacked as ``_stack`` stacks them."""
    if value is None:
        return None
    if isinstance(value, Derivatives):
        return Derivatives(**{f.name: _member(getattr(value, f.name), b) for f in fields(Derivatives)})
    if isinstance(value, tuple):
        return tuple(_member(part, b) for part in value)
    return value[b]


def _weights(members: list[_Augmented]) -> tuple[np.ndarray, np.ndarray]:
    """The members' multipliers (B, N+1, m) and penalties (B,)."""
    return _stack([m.multipliers for m in members]), np.array([m.penalty for m in members])


def _multiplier_terms(problem: ConstrainedProblem, members: list[_Augmented], xs,
                      us) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """mu = max(0, lambda + rho c) and rho A (A = [lambda + rho c > 0]) of the stacked members
    (``_shifted_terms``), and their penalties rho (B,)."""
    multipliers, penalty = _weights(members)
    c = problem.batch_constraints(xs, us)
    mu, active = np.empty(c.shape), np.empty(c.shape)
    _shifted_terms(np.ascontiguousarray(c, dtype=float), np.ascontiguousarray(multipliers, dtype=float), penalty,
                   mu, active)
    return mu, active, penalty


@njit(cache=True)
def _shifted_terms(c, multipliers, penalty, mu, active):
    """s = lambda + rho c (-inf where c is not finite: no constraint at that knot), mu = max(s, 0)
    with NaN kept and active = rho [s > 0], element by element as numpy's where, maximum and
    comparison do them (the same bits, in one pass instead of six array operations)."""
    for b in range(c.shape[0]):
        rho = penalty[b]
        for i in range(c.shape[1]):
            for j in range(c.shape[2]):
                value = c[b, i, j]
                shifted = multipliers[b, i, j] + rho * value if np.isfinite(value) else -np.inf
                mu[b, i, j] = shifted if (shifted >= 0.0 or shifted != shifted) else 0.0
                active[b, i, j] = rho * (1.0 if shifted > 0.0 else 0.0)


def _augmented_costs(members: list[_Augmented], xs: np.ndarray, us: np.ndarray) -> list[float]:
    """J_rho of members of one problem at their stacked trajectories (B, N+1, nx), (B, N, nu)."""
    problem = members[0].problem
    mu, _active, penalty = _multiplier_terms(problem, members, xs, us)
    squared = np.array([member.multipliers_squared for member in members])
    term = (np.sum(mu**2, axis=(1, 2)) - squared) / (2.0 * penalty)
    return [float(cost) + float(t) for cost, t in zip(problem.batch_cost(xs, us), term)]


def _augmented_derivatives(members: list[_Augmented], xs: np.ndarray, us: np.ndarray) -> list[Derivatives]:
    """The Derivatives of J_rho (module docstring) of members of one problem, at their stacked
    trajectories, vectorised over the members."""
    problem = members[0].problem
    d = _problem_derivatives(problem, members, xs, us)
    mu, active, _penalty = _multiplier_terms(problem, members, xs, us)
    cx, cu = problem.batch_constraint_jacobians(xs, us)
    grad_x, hess_x = _state_terms(cx, mu, active)
    lx, lxx, lu, luu, lux = d.lx + grad_x[:, :-1], d.lxx + hess_x[:, :-1], d.lu, d.luu, d.lux
    if cu is not None:
        lu = lu + np.einsum("bkmu,bkm->bku", cu, mu[:, :-1])
        luu = luu + np.einsum("bkmu,bkm,bkmv->bkuv", cu, active[:, :-1], cu)
        cross = np.einsum("bkmu,bkm,bkmx->bkux", cu, active[:, :-1], cx[:, :-1])
        lux = cross if lux is None else lux + cross
    stacked = Derivatives(fx=d.fx, fu=d.fu, lx=lx, lu=lu, lxx=lxx, luu=luu, lux=lux,
                          terminal_lx=d.terminal_lx + grad_x[:, -1], terminal_lxx=d.terminal_lxx + hess_x[:, -1],
                          control_constraints=d.control_constraints)
    return [_member(stacked, b) for b in range(len(members))]


def _problem_derivatives(problem: ConstrainedProblem, members: list[_Augmented], xs: np.ndarray,
                         us: np.ndarray) -> Derivatives:
    """The problem's own derivatives at the members' stacked trajectories (``batch_derivatives``). A member
    asking at the trajectory of its last request has them from there (``_Augmented.known``): an
    outer iteration restarts at the iterate where the last inner solve converged, whose
    derivatives it asked for last, and only the multipliers' terms change."""
    def known(b: int) -> bool:
        last = members[b].known
        return last is not None and np.array_equal(last[0], xs[b]) and np.array_equal(last[1], us[b])
    fresh = [b for b in range(len(members)) if not known(b)]
    if len(fresh) == len(members):
        d = problem.batch_derivatives(xs, us)
    else:
        computed = problem.batch_derivatives(xs[fresh], us[fresh]) if fresh else None
        d = _stack([_member(computed, fresh.index(b)) if b in fresh else members[b].known[2] for b in range(len(members))])
    for b, member in enumerate(members):
        member.known = (xs[b].copy(), us[b].copy(), _member(d, b))
    return d


def _state_terms(cx: np.ndarray, mu: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cx' mu (B, N+1, nx) and cx' A cx (B, N+1, nx, nx) of stacked Jacobians cx (B, N+1, m, nx).
    A Jacobian that is one matrix C at every knot (zero strides, as ``np.broadcast_to`` gives it)
    takes two matrix products, mu C and A (c_m c_m') summed over m, instead of the knots' einsums
    (the same sums: for bounds of the state, rows of 0 and +-1, bit for bit)."""
    if cx.strides[0] == cx.strides[1] == 0:
        rows = cx[0, 0]
        outer = (rows[:, :, None] * rows[:, None, :]).reshape(len(rows), -1)
        hess = (active.reshape(-1, len(rows)) @ outer).reshape(*active.shape[:2], rows.shape[1], rows.shape[1])
        return mu @ rows, hess
    return np.einsum("bkmx,bkm->bkx", cx, mu), np.einsum("bkmx,bkm,bkmy->bkxy", cx, active, cx)


def _same_problem(kind: str, augmented: _Augmented):
    """The group of a member's request (``pinbal.solvers.batch``): members of one problem answer together."""
    return kind, id(augmented.problem)


def _answer(kind: str, requests: list[tuple]) -> list:
    """The answers to the requests of members of one problem (``boxddp.answer``): the derivatives
    and the trials' costs vectorised over the members, the trials' rollouts one a member."""
    members = [request[0] for request in requests]
    if kind == "derivatives":
        return _augmented_derivatives(members, _stack([r[1] for r in requests]), _stack([r[2] for r in requests]))
    rollouts = [augmented.closed_loop_rollout(*arguments) for augmented, *arguments in requests]
    costs = _augmented_costs(members, _stack([r[0] for r in rollouts]), _stack([r[1] for r in rollouts]))
    return [(xs, us, cost) for (xs, us), cost in zip(rollouts, costs)]


def violation(problem: ConstrainedProblem, xs: np.ndarray, us: np.ndarray) -> float:
    """Largest constraint violation max(0, c) over the knots."""
    c = problem.constraints(xs, us)
    return float(np.max(np.maximum(np.where(np.isfinite(c), c, 0.0), 0.0), initial=0.0))


def solve_constrained(
    problem: ConstrainedProblem, guess: Guess | None = None, multipliers: np.ndarray | None = None,
    penalty: float | None = None, tolerance: float = 1e-7, max_iterations: int = 300,
    callback: Callback | None = None, settings: AugmentedLagrangianSettings = DEFAULTS,
) -> ConstrainedSolution:
    """Minimise J subject to c <= 0 and the control box from ``guess``, warm-started from
    ``multipliers`` and ``penalty`` (zero and ``settings.penalty_start`` by default);
    ``max_iterations`` bounds the inner iterations over all outer ones. ``callback(iteration,
    augmented cost)`` is called after every accepted inner iteration, counted over all outer ones.
    The batch of one of ``solve_constrained_batch``."""
    [solution] = solve_constrained_batch([problem], [guess], [multipliers], [penalty], tolerance, max_iterations,
                                         [callback], settings)
    return solution


@np.errstate(over="ignore", invalid="ignore")  # trial rollouts may diverge: box-DDP rejects them
def solve_constrained_batch(
    problems: list[ConstrainedProblem], guesses: list[Guess | None], multipliers: list | None = None,
    penalties: list[float | None] | None = None, tolerance: float = 1e-7, max_iterations: int = 300,
    callbacks: list[Callback | None] | None = None, settings: AugmentedLagrangianSettings = DEFAULTS,
) -> list[ConstrainedSolution]:
    """Independent ``solve_constrained`` solves, member b of problems[b] from guesses[b] (its
    multipliers, penalty and callback from the lists, None for the defaults), advanced in lockstep
    (``pinbal.solvers.batch``): the members of one problem object have their derivatives and
    their trials' costs computed together (``_answer``); each returns what it returns alone."""
    count = len(problems)
    members = [_constrained(problem, guess, (multipliers or [None] * count)[b],
                            settings.penalty_start if penalties is None or penalties[b] is None else penalties[b],
                            tolerance, max_iterations, (callbacks or [None] * count)[b], settings)
               for b, (problem, guess) in enumerate(zip(problems, guesses))]
    return lockstep(members, _answer, _same_problem)


def _constrained(problem: ConstrainedProblem, guess: Guess | None, multipliers: np.ndarray | None, penalty: float,
                 tolerance: float, max_iterations: int, callback: Callback | None,
                 settings: AugmentedLagrangianSettings):
    """One member of ``solve_constrained_batch``: the outer loop (module docstring) around the
    inner solves' coroutines (``boxddp.iterate``), returning the ConstrainedSolution."""
    solution, augmented, total, previous_violation, stalls = None, None, 0, np.inf, 0
    outer, reason, converged = 0, "outer iteration limit", False
    for outer in range(1, settings.max_outer + 1):
        if multipliers is None:
            nx = len(problem.x0)
            shape = problem.constraints(np.zeros((problem.horizon + 1, nx)),
                                        np.zeros((problem.horizon, len(problem.u_lower)))).shape
            multipliers = np.zeros(shape)
        augmented = _Augmented(problem, multipliers, penalty, None if augmented is None else augmented.known)
        inner = None if callback is None else (lambda i, cost, done=total: callback(done + i, cost))
        solution = yield from iterate(augmented, guess, max(1, max_iterations - total), settings.inner_tolerance,
                                      inner, settings.inner)
        total += solution.iterations
        if not np.all(np.isfinite(solution.xs)):
            reason = solution.reason
            break
        c = problem.constraints(solution.xs, solution.us)
        worst = violation(problem, solution.xs, solution.us)
        multipliers = np.where(np.isfinite(c), np.maximum(0.0, multipliers + penalty * c), 0.0)
        guess = Guess(us=solution.us, xs=solution.xs)  # the same iterate, gaps (if any) kept
        if worst <= tolerance and solution.converged:
            converged, reason = True, "constraints met and inner solve converged"
            break
        if total >= max_iterations:
            reason = "iteration limit"
            break
        stalls = stalls + 1 if worst > settings.stall_decrease * previous_violation else 0
        if stalls >= (settings.gross_stalls if worst > settings.gross_violation * tolerance else settings.stalls):
            reason = f"constraints look infeasible: the violation stalls at {worst:.3g}"
            break
        if worst > settings.violation_decrease * previous_violation:
            penalty = min(settings.penalty_max, penalty * settings.penalty_factor)
        previous_violation = worst
    values = {f.name: getattr(solution, f.name) for f in fields(Solution)}
    values.update(cost=problem.cost(solution.xs, solution.us), iterations=total, converged=converged, reason=reason)
    return ConstrainedSolution(**values, multipliers=multipliers, penalty=penalty,
                               violation=violation(problem, solution.xs, solution.us), outer_iterations=outer)
