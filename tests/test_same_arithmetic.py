"""The kernels' shortcuts give the same bits as the plain formulas they replace: the compiled ABA's
motion-transform products without the zero block, the planar chain's kernels on three spatial
components instead of six (rollouts, ABA, Jacobians, contact rows), the bounds' compiled
constraints, a constant constraint Jacobian's matrix products, and the compiled finiteness check."""
import numpy as np
import pinocchio as pin
import pytest
from numba import njit

from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.model.compiled_chain import (
    ClosedLoop,
    _motion_transform,
    _plane,
    _times,
    _transform,
    aba,
    closed_loop_rollout,
    compiled_chain,
    workspace,
)
from pinbal.model.compiled_contact import complex_chain, contact_rows
from pinbal.model.compiled_derivatives import step_jacobians
from pinbal.settings import BUILT_IN_BODIES, BalanceSettings
from pinbal.solvers.augmented_lagrangian import _shifted_terms, _state_terms
from pinbal.solvers.boxddp import _finite

SIX = tuple(range(6))  # every spatial component: the kernels' general path


@njit  # not cached: a cache would keep the compiled callees of its first run
def _both_products(rotation, translation, axis, angle, x, out):
    """X x and X'x of one motion transform, by ``_times`` (out[0], out[1]) and ``_transform`` (out[2], out[3])."""
    X = np.empty((6, 6))
    _motion_transform(rotation, translation, axis, angle, X)
    _times(X, x, out[0], False, SIX)
    _times(X, x, out[1], True, SIX)
    _transform(X, x, out[2], False, SIX)
    _transform(X, x, out[3], True, SIX)


def test_motion_transform_products_without_the_zero_block_are_the_full_products():
    rng = np.random.default_rng(4)
    for _ in range(300):
        rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        axis = rng.normal(size=3)
        x = rng.normal(size=6) * 10.0 ** rng.integers(-3, 4, size=6)
        x[rng.random(6) < 0.2] = 0.0  # zero entries (and -0.0 products) too
        out = np.empty((4, 6))
        _both_products(rotation, rng.normal(size=3), axis / np.linalg.norm(axis), rng.normal() * 3.0, x, out)
        assert np.array_equal(out[0], out[2]) and np.array_equal(out[1], out[3])


def _in_six(chain: tuple) -> tuple:
    """The chain with every spatial component in its plane (the kernels' general path)."""
    return (*chain[:7], SIX)


def _turned(chain: tuple, joint: int, rpy: tuple) -> tuple:
    """The chain (without its plane) with joint's placement turned by the roll, pitch and yaw ``rpy``."""
    rotations = chain[1].copy()
    rotations[joint] = pin.rpy.rpyToMatrix(*rpy)
    return (chain[0], rotations, *chain[2:7])


def test_the_built_in_bodies_are_planar_and_a_placement_out_of_the_plane_is_not():
    for name in BUILT_IN_BODIES:
        assert compiled_chain(load_body(name).model)[7] == (0, 2, 4)  # v_x, v_z, w_y
    chain = compiled_chain(load_body("four_link").model)
    assert _plane(*_turned(chain, 2, (0.0, 0.4, 0.0))) == (0, 2, 4)  # turned about y: still in the plane
    assert _plane(*_turned(chain, 2, (0.3, 0.0, 0.0))) == SIX


def _kernels(chain, contact, xs, us, gains, offsets, dt=0.01):
    """ABA at every knot, the closed-loop rollout, the step Jacobians and the contact rows of one chain."""
    count, n = us.shape
    qdd = np.empty((count, n))
    work = workspace(n)
    for k in range(count):
        aba(chain, xs[k, :n], xs[k, n:], us[k], work, qdd[k])
    rolled = np.empty((count + 1, 2 * n)), np.empty((count, n))
    limit = np.full(n, 200.0)
    closed_loop_rollout(chain, dt, ClosedLoop(xs[0], us, gains, xs[:-1], offsets, -limit, limit), *rolled)
    fx, fu = np.empty((count, 2 * n, 2 * n)), np.empty((count, 2 * n, n))
    step_jacobians(chain, dt, xs[:-1], us, fx, fu)
    m = len(contact[3])
    rows = np.empty((count, m, n)), np.empty((count, m)), np.empty((count, m, 2 * n))
    contact_rows((chain, complex_chain(chain), *contact[2:]), xs[:-1], us, *rows)
    return qdd, *rolled, fx, fu, *rows


@pytest.mark.parametrize("name", BUILT_IN_BODIES)
def test_the_planar_kernels_give_the_six_component_bits(name):
    """On three spatial components the products left out are those with a component that stays
    exactly zero: every sum adds the same nonzero terms in the same order, so every array is the
    general path's, bit for bit (random states, torques, gains and offsets; zeros and -0.0 included)."""
    body = load_body(name, 0.5)
    contact = BalanceProblem(body, 0.0, BalanceSettings(support="contact")).contact.compiled
    chain, n, rng = contact[0], body.nq, np.random.default_rng(11)
    assert chain[7] == (0, 2, 4)
    count = 120
    xs = np.hstack((rng.uniform(-1.5, 1.5, (count + 1, n)), rng.normal(0.0, 3.0, (count + 1, n))))
    xs[rng.random(xs.shape) < 0.1] = 0.0
    xs[5] = -0.0
    us = rng.normal(0.0, 50.0, (count, n)) * (rng.random((count, n)) < 0.9)
    gains, offsets = rng.normal(0.0, 0.2, (count, n, 2 * n)), rng.normal(0.0, 1e-3, (count, 2 * n))
    planar = _kernels(chain, contact, xs, us, gains, offsets)
    general = _kernels(_in_six(chain), contact, xs, us, gains, offsets)
    for ours, reference in zip(planar, general):
        assert np.all(np.isfinite(reference)) and np.array_equal(ours, reference)


def test_the_plane_leaves_out_products_a_chain_out_of_the_plane_needs():
    """The planar path computes less: the two-link chain with its hip placement tilted about x is not
    planar (``_plane`` says so), and the planar path forced onto it gives other accelerations."""
    tilted = _turned(compiled_chain(load_body("two_link").model), 1, (0.3, 0.0, 0.0))
    rng, qdd = np.random.default_rng(12), np.empty((2, 2))
    q, v, tau = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
    for row, plane in enumerate((SIX, (0, 2, 4))):
        aba((*tilted, plane), q, v, tau, workspace(2), qdd[row])
    assert np.max(np.abs(qdd[0] - qdd[1])) > 1e-3


@pytest.mark.parametrize("name", BUILT_IN_BODIES)
def test_compiled_bound_constraints_are_the_numpy_formula(name):
    problem = BalanceProblem(load_body(name, 0.5), 10.0)
    n, rng = problem.body.nq, np.random.default_rng(5)
    stacked = rng.normal(0.0, 1.0, (3, 41, 2 * n))
    for xs in (stacked, stacked[1], stacked[:, :, :]):
        q = xs[..., :n]
        expected = np.concatenate((q - problem.q_upper, problem.q_lower - q), axis=-1)
        expected[..., 0, :] = -np.inf
        assert np.array_equal(problem.constraints(xs, None), expected)


def test_a_constant_bound_jacobian_gives_the_einsums_bits():
    """The bounds' Jacobian [[I 0], [-I 0]] broadcast over the knots (zero strides) takes the matrix
    products; a copy of it (ordinary strides) takes the einsums: the same bits. A general constant
    matrix agrees to rounding."""
    problem = BalanceProblem(load_body("four_link", 0.5), 10.0)
    rng = np.random.default_rng(6)
    xs = rng.normal(size=(3, 401, 8))
    cx, _ = problem.constraint_jacobians(xs, None)
    assert cx.strides[0] == cx.strides[1] == 0
    shifted = rng.normal(size=(3, 401, 8)) * (rng.random((3, 401, 8)) < 0.5)
    mu, active = np.maximum(shifted, 0.0), 1e3 * (shifted > 0.0)
    fast, reference = _state_terms(cx, mu, active), _state_terms(np.array(cx), mu, active)
    assert all(np.array_equal(a, b) for a, b in zip(fast, reference))
    general = np.broadcast_to(rng.normal(size=(8, 8)), cx.shape)
    for a, b in zip(_state_terms(general, mu, active), _state_terms(np.array(general), mu, active)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, None])
def test_the_compiled_finiteness_check_is_numpys(bad):
    rng = np.random.default_rng(7)
    arrays = [rng.normal(size=(401, 8)), rng.normal(size=(400, 4, 8)), np.broadcast_to(np.eye(8), (400, 8, 8))]
    if bad is not None:
        arrays[1][123, 2, 5] = bad
    for values in (*arrays, arrays[1][:, :, ::2], arrays[0].T):
        assert _finite(values) == bool(np.all(np.isfinite(values)))
    assert _finite(*arrays, 1.0) == (bad is None) and not _finite(arrays[0], float("nan"))


def test_the_compiled_multiplier_terms_are_numpys():
    """mu = max(0, lambda + rho c) and rho [lambda + rho c > 0], -inf c (no constraint) and NaN
    included: the compiled pass gives the bits of the numpy formulas it replaces."""
    rng = np.random.default_rng(8)
    c = rng.normal(size=(3, 41, 8)) * 10.0 ** rng.integers(-8, 3, size=(3, 41, 8))
    c[:, 0] = -np.inf
    c[rng.random(c.shape) < 0.1] = 0.0
    multipliers = np.abs(rng.normal(size=c.shape)) * (rng.random(c.shape) < 0.5)
    multipliers[1, 7, 3], c[2, 9, 5] = np.nan, np.nan
    penalty = np.array([10.0, 1e5, 3.7e8])
    shifted = np.where(np.isfinite(c), multipliers + penalty[:, None, None] * c, -np.inf)
    mu, active = np.empty(c.shape), np.empty(c.shape)
    _shifted_terms(c, multipliers, penalty, mu, active)
    assert np.array_equal(mu, np.maximum(shifted, 0.0), equal_nan=True)
    assert np.array_equal(active, penalty[:, None, None] * (shifted > 0.0))
    assert np.isnan(mu[1, 7, 3]) and mu[2, 9, 5] == 0.0 and np.all(mu[:, 0] == 0.0)
