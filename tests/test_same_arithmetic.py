"""The shortcuts of session 9 give the same bits as the plain formulas they replace: the compiled
ABA's motion-transform products without the zero block, the bounds' compiled constraints, a
constant constraint Jacobian's matrix products, and the compiled finiteness check."""
import numpy as np
import pytest
from numba import njit

from pinbal.body import load_body
from pinbal.compiled_chain import _motion_transform, _times, _transform
from pinbal.problem import BalanceProblem
from pinbal.settings import BUILT_IN_BODIES
from pinbal.solvers.augmented_lagrangian import _state_terms
from pinbal.solvers.boxddp import _finite


@njit  # not cached: a cache would keep the compiled callees of its first run
def _both_products(rotation, translation, axis, angle, x, out):
    """X x and X'x of one motion transform, by ``_times`` (out[0], out[1]) and ``_transform`` (out[2], out[3])."""
    X = np.empty((6, 6))
    _motion_transform(rotation, translation, axis, angle, X)
    _times(X, x, out[0], False)
    _times(X, x, out[1], True)
    _transform(X, x, out[2], False)
    _transform(X, x, out[3], True)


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
