"""Inequality constraints for box-DDP: an augmented-Lagrangian outer loop (as ALTRO and ProxDDP).

The problem declares constraints c_i(x_i, u_i) <= 0 at the knots i = 0..N (knot N has no
control) through two methods:

    constraints(xs, us)          -> c  (N+1, m); a value -inf is no constraint at that knot
    constraint_jacobians(xs, us) -> cx (N+1, m, nx), cu (N, m, nu) or None (no control terms)

Each inner solve is box-DDP on the augmented cost (Powell-Hestenes-Rockafellar), with
multipliers lambda >= 0 and a penalty rho fixed:

    J_rho(x, u) = J(x, u) + sum_ij phi(c_ij),   phi(c) = (max(0, lambda + rho c)^2 - lambda^2) / (2 rho),

whose Gauss-Newton derivatives are, with mu = max(0, lambda + rho c) and A = [lambda + rho c > 0],

    d phi/dx = cx' mu,   d^2 phi/dx^2 = rho cx' A cx   (and the same in u, ux).

After each inner solve lambda <- max(0, lambda + rho c); rho grows by PENALTY_FACTOR when the
largest violation did not fall below VIOLATION_DECREASE times the last one. The loop stops when
the violation is at most ``tolerance`` and the inner solve converged, or, as infeasible, when
the violation has not fallen below STALL_DECREASE times the last one for STALLS outer iterations
in a row (a body that tips over the foot cannot keep the ankle's bounds at any penalty), or for
GROSS_STALLS while it exceeds GROSS_VIOLATION times the tolerance (near the tolerance a feasible
problem's violation may pause for a few outer iterations; a gross one does not). The returned cost
is the problem's own J, without the penalty. Multipliers and penalty can be carried to a neighbouring
problem (a push ladder) as a warm start.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from pinbal.solvers.boxddp import Derivatives, Guess, Problem, Solution, solve

PENALTY_START = 10.0
PENALTY_FACTOR = 10.0
PENALTY_MAX = 1e9
VIOLATION_DECREASE = 0.25
MAX_OUTER = 20
STALL_DECREASE, STALLS = 0.9, 3
GROSS_STALLS, GROSS_VIOLATION = 2, 1e3  # fewer stalls suffice above GROSS_VIOLATION x tolerance


@dataclass
class ConstrainedSolution(Solution):
    """A box-DDP solution with the constraints' state: multipliers (N+1, m), penalty, largest
    violation max(0, c), outer iterations; ``iterations`` counts inner iterations in all."""

    multipliers: np.ndarray | None = None
    penalty: float = PENALTY_START
    violation: float = 0.0
    outer_iterations: int = 0


class _Augmented:
    """The problem with the augmented cost J_rho at fixed multipliers and penalty."""

    def __init__(self, problem: Problem, multipliers: np.ndarray, penalty: float):
        self.problem, self.multipliers, self.penalty = problem, multipliers, penalty
        self.x0, self.horizon = problem.x0, problem.horizon
        self.u_lower, self.u_upper = problem.u_lower, problem.u_upper
        self.step = problem.step  # the constraints leave the dynamics alone (bound once: the rollouts' inner call)
        if hasattr(problem, "control_constraint"):  # general control constraints (``boxddp``), kept as they are
            self.control_constraint = problem.control_constraint
        if hasattr(problem, "closed_loop_rollout"):  # the compiled rollouts (``boxddp``), of the same dynamics
            self.closed_loop_rollout = problem.closed_loop_rollout

    def _shifted(self, xs, us):
        c = self.problem.constraints(xs, us)
        return np.where(np.isfinite(c), self.multipliers + self.penalty * c, -np.inf)

    def cost(self, xs, us) -> float:
        shifted = np.maximum(self._shifted(xs, us), 0.0)
        term = (np.sum(shifted**2) - np.sum(self.multipliers**2)) / (2.0 * self.penalty)
        return self.problem.cost(xs, us) + float(term)

    def derivatives(self, xs, us) -> Derivatives:
        d = self.problem.derivatives(xs, us)
        shifted = self._shifted(xs, us)
        mu, active = np.maximum(shifted, 0.0), self.penalty * (shifted > 0.0)
        cx, cu = self.problem.constraint_jacobians(xs, us)
        grad_x = np.einsum("kmx,km->kx", cx, mu)
        hess_x = np.einsum("kmx,km,kmy->kxy", cx, active, cx)
        lx, lxx, lu, luu, lux = d.lx + grad_x[:-1], d.lxx + hess_x[:-1], d.lu, d.luu, d.lux
        if cu is not None:
            lu = lu + np.einsum("kmu,km->ku", cu, mu[:-1])
            luu = luu + np.einsum("kmu,km,kmv->kuv", cu, active[:-1], cu)
            cross = np.einsum("kmu,km,kmx->kux", cu, active[:-1], cx[:-1])
            lux = cross if lux is None else lux + cross
        return Derivatives(fx=d.fx, fu=d.fu, lx=lx, lu=lu, lxx=lxx, luu=luu, lux=lux,
                           terminal_lx=d.terminal_lx + grad_x[-1], terminal_lxx=d.terminal_lxx + hess_x[-1],
                           control_constraints=d.control_constraints)


def violation(problem: Problem, xs: np.ndarray, us: np.ndarray) -> float:
    """Largest constraint violation max(0, c) over the knots."""
    c = problem.constraints(xs, us)
    return float(np.max(np.maximum(np.where(np.isfinite(c), c, 0.0), 0.0), initial=0.0))


@np.errstate(over="ignore", invalid="ignore")  # trial rollouts may diverge: box-DDP rejects them
def solve_constrained(
    problem: Problem, guess: Guess | None = None, multipliers: np.ndarray | None = None,
    penalty: float = PENALTY_START, tolerance: float = 1e-7, max_iterations: int = 300,
    max_outer: int = MAX_OUTER, inner_tolerance: float = 1e-9, callback=None,
) -> ConstrainedSolution:
    """Minimise J subject to c <= 0 and the control box from ``guess``, warm-started from
    ``multipliers`` and ``penalty`` (zero and PENALTY_START by default); ``max_iterations``
    bounds the inner iterations over all outer ones. ``callback(iteration, augmented cost)`` is
    called after every accepted inner iteration, counted over all outer ones."""
    solution, total, previous_violation, stalls = None, 0, np.inf, 0
    outer, reason, converged = 0, "outer iteration limit", False
    for outer in range(1, max_outer + 1):
        if multipliers is None:
            nx = len(problem.x0)
            shape = problem.constraints(np.zeros((problem.horizon + 1, nx)),
                                        np.zeros((problem.horizon, len(problem.u_lower)))).shape
            multipliers = np.zeros(shape)
        augmented = _Augmented(problem, multipliers, penalty)
        inner = None if callback is None else (lambda i, cost, done=total: callback(done + i, cost))
        solution = solve(augmented, guess, max_iterations=max(1, max_iterations - total), tolerance=inner_tolerance,
                         callback=inner)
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
        stalls = stalls + 1 if worst > STALL_DECREASE * previous_violation else 0
        if stalls >= (GROSS_STALLS if worst > GROSS_VIOLATION * tolerance else STALLS):
            reason = f"constraints look infeasible: the violation stalls at {worst:.3g}"
            break
        if worst > VIOLATION_DECREASE * previous_violation:
            penalty = min(PENALTY_MAX, penalty * PENALTY_FACTOR)
        previous_violation = worst
    values = {f.name: getattr(solution, f.name) for f in fields(Solution)}
    values.update(cost=problem.cost(solution.xs, solution.us), iterations=total, converged=converged, reason=reason)
    return ConstrainedSolution(**values, multipliers=multipliers, penalty=penalty,
                               violation=violation(problem, solution.xs, solution.us), outer_iterations=outer)
