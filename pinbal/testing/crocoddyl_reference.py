"""pinbal's balance problem rebuilt in Crocoddyl: the reference for tests and the benchmark.

Same model (Pinocchio ABA, DifferentialActionModelFreeFwdDynamics, ActuationModelFull; pinbal's
plan model has no joint stops either: they belong to its simulation), same integrator
(IntegratedActionModelEuler: dx = (dt v + dt^2 a, dt a), q+ = q + dt v + dt^2 a, which is pinbal's
semi-implicit q+ = q + dt (v + dt a) up to rounding), same cost, same torque box.
pinbal's state bounds are constraints, which Crocoddyl's BoxFDDP lacks: compare where none is active.

Cost, term by term. Crocoddyl's running cost is dt * weight * activation(residual), with the
quadratic activations 0.5 r'Wr; pinbal's L has no 1/2 and already contains dt, so:

- state    dt (wq |q|^2 + wv |v|^2): ResidualModelState, ActivationModelWeightedQuad(2 [wq.., wv..])
- torque   dt wt |u|^2:              ResidualModelControl, ActivationModelWeightedQuad(2 wt)
- terminal x'Px (P full, the DARE value): the terminal Euler model does not scale by dt;
  P = C'C (Cholesky), a residual r = C x with ActivationModelQuad (0.5 |r|^2) and weight 2.

Why a residual and not a full-matrix activation: in Crocoddyl 3 ActivationDataAbstract.Arr is a
*diagonal* matrix, so a Python activation with a full Hessian W would silently keep diag(W) only.
The residual is a small Python-derived ResidualModelAbstract, called at the terminal knot only.

Crocoddyl is a test and benchmark reference, never a runtime dependency of pinbal.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pinbal.control.problem import BalanceProblem
from pinbal.testing import require

crocoddyl = require("crocoddyl")


class LinearResidual(crocoddyl.ResidualModelAbstract):
    """r = C x for a state whose difference is plain subtraction (revolute joints, no wrap)."""

    def __init__(self, state: crocoddyl.StateMultibody, C: np.ndarray, nu: int):
        crocoddyl.ResidualModelAbstract.__init__(self, state, C.shape[0], nu, True, True, False)
        self.C = np.array(C, dtype=float)

    def calc(self, data, x, u=None):
        """r = C x."""
        data.r[:] = self.C @ x

    def calcDiff(self, data, x, u=None):
        """dr/dx = C; r does not depend on u."""
        data.Rx[:, :] = self.C


def _costs(problem: BalanceProblem, state, nu: int) -> crocoddyl.CostModelSum:
    c = problem.criterion
    n = problem.body.nq
    costs = crocoddyl.CostModelSum(state, nu)
    xref = np.zeros(2 * n)
    state_weights = 2.0 * np.concatenate((np.full(n, c.angle_weight), np.full(n, c.velocity_weight)))
    costs.addCost(
        "state",
        crocoddyl.CostModelResidual(
            state, crocoddyl.ActivationModelWeightedQuad(state_weights), crocoddyl.ResidualModelState(state, xref, nu)
        ),
        1.0,
    )
    costs.addCost(
        "torque",
        crocoddyl.CostModelResidual(
            state,
            crocoddyl.ActivationModelWeightedQuad(np.full(n, 2.0 * c.torque_weight)),
            crocoddyl.ResidualModelControl(state, nu),
        ),
        1.0,
    )
    return costs


def _terminal_costs(problem: BalanceProblem, state, nu: int) -> crocoddyl.CostModelSum:
    costs = crocoddyl.CostModelSum(state, nu)
    C = np.linalg.cholesky(problem.lqr.P).T  # P = C'C
    residual = LinearResidual(state, C, nu)
    costs.addCost("value", crocoddyl.CostModelResidual(state, crocoddyl.ActivationModelQuad(C.shape[0]), residual), 2.0)
    return costs


@dataclass
class CrocoddylProblem:
    """The shooting problem and its running and terminal action models."""

    shooting: crocoddyl.ShootingProblem
    running: crocoddyl.IntegratedActionModelEuler
    terminal: crocoddyl.IntegratedActionModelEuler
    # keep the Python-derived residual alive as long as the problem
    _keep: object = None


def build(problem: BalanceProblem) -> CrocoddylProblem:
    """The Crocoddyl shooting problem equal to ``problem`` (same x0, horizon, dt, cost, torque box)."""
    body = problem.body
    if body.model.nq != body.model.nv:  # continuous joints (nq = 2) would not difference by subtraction
        raise ValueError("only bodies with nq == nv")
    state = crocoddyl.StateMultibody(body.model)
    actuation = crocoddyl.ActuationModelFull(state)
    nu = actuation.nu
    running_dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, _costs(problem, state, nu))
    terminal_costs = _terminal_costs(problem, state, nu)
    terminal_dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, terminal_costs)
    running = crocoddyl.IntegratedActionModelEuler(running_dam, problem.dt)
    running.u_lb = np.array(problem.u_lower, dtype=float)
    running.u_ub = np.array(problem.u_upper, dtype=float)
    terminal = crocoddyl.IntegratedActionModelEuler(terminal_dam, 0.0)
    shooting = crocoddyl.ShootingProblem(np.array(problem.x0, dtype=float), [running] * problem.horizon, terminal)
    return CrocoddylProblem(shooting=shooting, running=running, terminal=terminal, _keep=terminal_costs)


@dataclass
class CrocoddylResult:
    """What SolverBoxFDDP returned."""

    xs: np.ndarray
    us: np.ndarray
    cost: float  # Crocoddyl's own total cost of (xs, us)
    iterations: int  # backward passes, counted as pinbal counts them (see solve)
    converged: bool
    stop: float  # Crocoddyl's stopping criterion at the end


def solve(
    reference: CrocoddylProblem,
    xs: np.ndarray,
    us: np.ndarray,
    max_iterations: int = 300,
    th_stop: float = 1e-9,
) -> CrocoddylResult:
    """SolverBoxFDDP from the feasible guess (xs, us) (a rollout of us from x0).

    Every Crocoddyl iteration is a backward pass and a line search, and the convergence test
    comes at the end of the iteration; ``solver.iter`` is the index of the last iteration, so
    a converged solve ran iter + 1 backward passes and one stopped by the limit ran iter.
    pinbal's ``Solution.iterations`` counts backward passes too (its last one finds nothing
    to gain and stops), so the two counts compare."""
    solver = crocoddyl.SolverBoxFDDP(reference.shooting)
    solver.th_stop = th_stop
    converged = bool(solver.solve(list(np.asarray(xs, float)), list(np.asarray(us, float)), max_iterations, True))
    return CrocoddylResult(
        xs=np.array(solver.xs), us=np.array(solver.us), cost=float(solver.cost),
        iterations=int(solver.iter) + int(converged), converged=converged, stop=float(solver.stop),
    )
