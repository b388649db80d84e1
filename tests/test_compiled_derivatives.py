"""The compiled dynamics derivatives (pinbal.model.compiled_derivatives) against Pinocchio's
computeABADerivatives and against central finite differences of the compiled ABA; the Euler step's
Jacobians batched over knots against the same one knot at a time and against Pinocchio's path; a
solve on them against the solve on Pinocchio's; and a chain that disagrees is refused."""
import warnings

import numpy as np
import pytest
from test_compiled_dynamics import branching_tree

from pinbal.control.optimize import lqr_guess
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.model.compiled_chain import aba, compiled_chain, workspace
from pinbal.model.compiled_derivatives import aba_derivatives, compiled_derivatives, largest_derivative_mismatch
from pinbal.model.dynamics import Dynamics
from pinbal.settings import BUILT_IN_BODIES
from pinbal.solvers.boxddp import solve

TOLERANCE = 1e-10  # |J - J_pinocchio| / (1 + max |J_pinocchio|), per block da/dq, da/dv, M^-1
MODELS = {**{name: lambda name=name: load_body(name).model for name in (*BUILT_IN_BODIES, "human", "talos", "g1",
                                                                          "romeo")},
          "branching_tree": branching_tree}


@pytest.mark.parametrize("name", list(MODELS))
def test_compiled_derivatives_match_pinocchio(name):
    model = MODELS[name]()
    chain = compiled_chain(model)
    assert compiled_derivatives(model, chain)
    assert largest_derivative_mismatch(model, chain, np.random.default_rng(11), 200) <= TOLERANCE


@pytest.mark.parametrize("name", ["two_link", "four_link", "branching_tree"])
def test_compiled_derivatives_are_central_differences_of_the_compiled_aba(name):
    """da/d(q, v, tau) against (ABA(z + h e_j) - ABA(z - h e_j)) / 2h, h = 1e-6: truncation h^2 a'''
    and rounding eps |a| / h, both far below the tolerance."""
    model = MODELS[name]()
    chain, n, rng = compiled_chain(model), model.nq, np.random.default_rng(5)
    work, qdd, h = workspace(n), np.empty(n), 1e-6
    da_dq, da_dv, minv = np.empty((1, n, n)), np.empty((1, n, n)), np.empty((1, n, n))
    for _ in range(10):
        z = np.concatenate((rng.uniform(-np.pi, np.pi, n), rng.normal(0.0, 3.0, n), rng.normal(0.0, 5.0, n)))
        aba_derivatives(chain, z[None, :2 * n], z[None, 2 * n:], da_dq, da_dv, minv)
        differences = np.empty((n, 3 * n))
        for j in range(3 * n):
            ends = []
            for sign in (1.0, -1.0):
                shifted = z.copy()
                shifted[j] += sign * h
                aba(chain, shifted[:n], shifted[n:2 * n], shifted[2 * n:], work, qdd)
                ends.append(qdd.copy())
            differences[:, j] = (ends[0] - ends[1]) / (2.0 * h)
        ours = np.hstack((da_dq[0], da_dv[0], minv[0]))
        assert np.max(np.abs(ours - differences)) <= 1e-6 * (1.0 + np.max(np.abs(ours)))


@pytest.mark.parametrize("name", ["two_link", "four_link"])
def test_batched_jacobians_equal_pinocchios_and_one_knot_at_a_time(name):
    dynamics = Dynamics(load_body(name, 0.5))
    assert dynamics.compiled_jacobians
    rng, n = np.random.default_rng(2), dynamics.n
    xs, us = rng.normal(0.0, 1.0, (51, 2 * n)), 20.0 * rng.normal(size=(50, n))
    fx, fu = dynamics.jacobians(xs, us)
    for ours, theirs in zip((fx, fu), dynamics._pinocchio_jacobians(xs, us)):
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12 * (1.0 + np.max(np.abs(theirs))))
    one_by_one = [dynamics.jacobians(xs[k:k + 1], us[k:k + 1]) for k in range(len(us))]
    np.testing.assert_allclose(fx, np.concatenate([f[0] for f in one_by_one]), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fu, np.concatenate([f[1] for f in one_by_one]), rtol=1e-9, atol=1e-9)


def test_a_solve_on_the_compiled_derivatives_equals_the_solve_on_pinocchios():
    compiled, reference = (BalanceProblem(load_body("four_link", 0.5), 10.0) for _ in range(2))
    reference.dynamics.compiled_jacobians = False  # computeABADerivatives at every knot
    ours, theirs = (solve(p, lqr_guess(p), tolerance=1e-9) for p in (compiled, reference))
    assert ours.iterations == theirs.iterations > 1
    assert ours.cost == pytest.approx(theirs.cost, rel=1e-9)
    np.testing.assert_allclose(ours.xs, theirs.xs, rtol=0, atol=1e-8)


def test_a_chain_that_disagrees_with_pinocchio_is_refused_with_a_warning():
    """The chain of a model whose one inertia is off by 1e-6 of its mass stands for another body."""
    model = load_body("two_link").model
    chain = list(compiled_chain(model))
    chain[4] = chain[4].copy()
    chain[4][1] *= 1.0 + 1e-6
    with pytest.warns(UserWarning, match="compiled derivatives differ"):
        assert not compiled_derivatives(model, tuple(chain))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert compiled_derivatives(model, compiled_chain(model))
