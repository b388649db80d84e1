"""The compiled backward pass (pinbal.solvers.boxddp._backward_knots) against the plain-numpy recursion it
replaced, kept here as the reference: random problems with clamped knots, knots where the
active-set guess fails its KKT check (solved by enumerating the active sets up to 5 controls, by
proxsuite beyond), gaps, cross terms lux, and a Quu that is not positive definite."""
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.linalg.lapack import dpotrf, dpotrs

import pinbal.solvers.boxddp as boxddp
from pinbal.solvers.boxddp import Derivatives, _backward, _NotPositiveDefinite
from pinbal.solvers.qp import ENUMERATED_ROWS, _on_active_set, solve_box_qp, solve_box_qp_proxsuite


def reference_backward(problem, d, us, gaps, mu, k_warm):
    """The backward pass of the module docstring in numpy, knot by knot (box-DDP before numba)."""
    n_steps, nx = d.lx.shape
    nu = d.lu.shape[1]
    k, K = np.zeros((n_steps, nu)), np.zeros((n_steps, nu, nx))
    Vx, Vxx = np.empty((n_steps + 1, nx)), np.empty((n_steps + 1, nx, nx))
    Vx[-1], Vxx[-1] = d.terminal_lx, d.terminal_lxx
    dv1 = dv2 = 0.0
    lux = np.zeros((n_steps, nu, nx)) if d.lux is None else d.lux
    for i in range(n_steps - 1, -1, -1):
        vx_next = Vx[i + 1] + Vxx[i + 1] @ gaps[i]
        fx, fu = d.fx[i], d.fu[i]
        qx, qu = d.lx[i] + fx.T @ vx_next, d.lu[i] + fu.T @ vx_next
        qxx = d.lxx[i] + fx.T @ Vxx[i + 1] @ fx
        quu = d.luu[i] + fu.T @ Vxx[i + 1] @ fu
        qux = lux[i] + fu.T @ Vxx[i + 1] @ fx
        quu_reg = quu + mu * np.eye(nu)
        factor, info = dpotrf(quu_reg, lower=1, clean=0, overwrite_a=0)
        if info != 0:
            raise _NotPositiveDefinite
        gains, _ = dpotrs(factor, np.column_stack((qu, qux)), lower=1)
        ki, Ki = -gains[:, 0], -gains[:, 1:]
        lower, upper = problem.u_lower - us[i], problem.u_upper - us[i]
        if not (np.all(ki >= lower) and np.all(ki <= upper)):
            box = solve_box_qp(quu_reg, qu, lower, upper, warm_start=k_warm[i])
            ki, Ki, free = box.k, np.zeros((nu, nx)), ~box.clamped
            if free.any():
                Ki[free] = -np.linalg.solve(quu_reg[np.ix_(free, free)], qux[free])
        k[i], K[i] = ki, Ki
        Vx[i] = qx + Ki.T @ quu @ ki + Ki.T @ qu + qux.T @ ki
        vxx = qxx + Ki.T @ quu @ Ki + Ki.T @ qux + qux.T @ Ki
        Vxx[i] = 0.5 * (vxx + vxx.T)
        dv1 += ki @ qu
        dv2 += ki @ quu @ ki
    return k, K, Vx, Vxx, dv1, dv2


def random_pd(rng, n, scale=1.0):
    m = rng.normal(size=(n, n))
    return scale * (m @ m.T + 0.1 * np.eye(n))


def random_problem(rng, nx, nu, n_steps, bound, coupling, with_lux, gapped):
    """Derivatives, controls and gaps; ``coupling`` near 1 makes Quu ill-conditioned so that the
    unconstrained step's active set is often wrong (proxsuite's path)."""
    luu = np.empty((n_steps, nu, nu))
    for i in range(n_steps):
        base = coupling * np.ones((nu, nu)) + (1.0 - coupling) * np.eye(nu)
        luu[i] = rng.uniform(0.1, 2.0) * base + 0.05 * random_pd(rng, nu)
    d = Derivatives(
        fx=np.eye(nx) + 0.2 * rng.normal(size=(n_steps, nx, nx)),
        fu=rng.normal(size=(n_steps, nx, nu)),
        lx=rng.normal(size=(n_steps, nx)), lu=3.0 * rng.normal(size=(n_steps, nu)),
        lxx=np.array([random_pd(rng, nx, 0.3) for _ in range(n_steps)]), luu=luu,
        lux=0.1 * rng.normal(size=(n_steps, nu, nx)) if with_lux else None,
        terminal_lx=rng.normal(size=nx), terminal_lxx=random_pd(rng, nx),
    )
    problem = SimpleNamespace(u_lower=-bound * rng.uniform(0.5, 1.0, nu), u_upper=bound * rng.uniform(0.5, 1.0, nu))
    span = min(bound, 1.0)
    us = rng.uniform(-0.5 * span, 0.5 * span, (n_steps, nu))  # inside the box
    gaps = 0.1 * rng.normal(size=(n_steps, nx)) if gapped else np.zeros((n_steps, nx))
    k_warm = rng.uniform(-span, span, (n_steps, nu))
    return problem, d, us, gaps, k_warm


def assert_same(compiled, reference):
    for ours, theirs in zip(compiled[:4], reference[:4]):
        np.testing.assert_allclose(ours, theirs, rtol=1e-10, atol=1e-10 * (1.0 + np.abs(theirs).max()))
    for ours, theirs in zip(compiled[4:], reference[4:]):
        assert ours == pytest.approx(theirs, rel=1e-10, abs=1e-12)


CASES = [  # nx, nu, bound, coupling, lux, gaps
    (4, 2, np.inf, 0.0, False, False),
    (4, 2, 0.5, 0.9, False, True),
    (8, 4, 0.3, 0.95, True, True),
    (2, 1, 0.2, 0.0, False, True),
    (6, 3, 1.0, 0.8, True, False),
    (14, 7, 0.3, 0.95, True, True),  # more controls than ENUMERATED_ROWS: proxsuite's path
]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("nx, nu, bound, coupling, with_lux, gapped", CASES)
def test_compiled_backward_pass_equals_the_numpy_reference(monkeypatch, seed, nx, nu, bound, coupling, with_lux, gapped):
    rng = np.random.default_rng(seed)
    problem, d, us, gaps, k_warm = random_problem(rng, nx, nu, 40, bound, coupling, with_lux, gapped)
    calls = []
    proxsuite_qp = boxddp.solve_box_qp_proxsuite
    monkeypatch.setattr(boxddp, "solve_box_qp_proxsuite", lambda *a, **kw: calls.append(1) or proxsuite_qp(*a, **kw))
    for mu in (1e-9, 1e-2):
        compiled = _backward(problem, d, us, gaps, mu, k_warm)
        reference = reference_backward(problem, d, us, gaps, mu, k_warm)
        assert_same(compiled, reference)
        clamped = np.any(np.isclose(compiled[0], problem.u_lower - us) | np.isclose(compiled[0], problem.u_upper - us), axis=1)
        assert clamped.any() == np.isfinite(bound)
    if nu <= ENUMERATED_ROWS:
        assert not calls, "a knot took proxsuite's path although its active sets were enumerated"
    elif coupling >= 0.9:
        assert calls, "no knot took proxsuite's path"


def test_the_random_problems_reach_every_path(monkeypatch):
    """Across the cases above: free knots, clamped knots solved by the guess, and proxsuite knots."""
    rng = np.random.default_rng(0)
    problem, d, us, gaps, k_warm = random_problem(rng, 14, 7, 40, 0.3, 0.95, True, True)
    calls = []
    proxsuite_qp = boxddp.solve_box_qp_proxsuite
    monkeypatch.setattr(boxddp, "solve_box_qp_proxsuite", lambda *a, **kw: calls.append(1) or proxsuite_qp(*a, **kw))
    k = _backward(problem, d, us, gaps, 1e-9, k_warm)[0]
    at_bound = np.isclose(k, problem.u_lower - us) | np.isclose(k, problem.u_upper - us)
    assert 0 < len(calls) < np.count_nonzero(at_bound.any(axis=1)) < len(k)


def test_not_positive_definite_raises_as_the_reference():
    rng = np.random.default_rng(3)
    problem, d, us, gaps, k_warm = random_problem(rng, 4, 2, 20, 0.5, 0.0, False, True)
    luu = d.luu.copy()
    luu[7] = -10.0 * np.eye(2)  # Quu indefinite at knot 7
    d = Derivatives(**{**d.__dict__, "luu": luu})
    for backward in (_backward, reference_backward):
        with pytest.raises(_NotPositiveDefinite):
            backward(problem, d, us, gaps, 1e-9, k_warm)
    big_mu = 1e4  # regularised: positive definite again, both agree
    assert_same(_backward(problem, d, us, gaps, big_mu, k_warm), reference_backward(problem, d, us, gaps, big_mu, k_warm))


def test_enumerated_active_sets_solve_the_box_qps_the_guess_misses():
    """Box QPs whose unconstrained minimiser's active set fails the KKT check: the enumeration's
    solution equals proxsuite's (polished), and no QP of up to ENUMERATED_ROWS rows is left to it."""
    rng = np.random.default_rng(5)
    missed = 0
    for _ in range(400):
        n = int(rng.integers(2, ENUMERATED_ROWS + 1))
        coupling = rng.uniform(0.8, 0.97)
        H = rng.uniform(0.1, 3.0) * (coupling * np.ones((n, n)) + (1.0 - coupling) * np.eye(n)) + 0.05 * random_pd(rng, n)
        g, lower, upper = 3.0 * rng.normal(size=n), -rng.uniform(0.05, 1.0, n), rng.uniform(0.05, 1.0, n)
        free_minimum = -np.linalg.solve(H, g)
        guess = np.where(free_minimum > upper, 1, np.where(free_minimum < lower, -1, 0))
        if _on_active_set(H, g, guess, lower, upper) is not None:
            continue
        missed += 1
        np.testing.assert_allclose(solve_box_qp(H, g, lower, upper).k, solve_box_qp_proxsuite(H, g, lower, upper).k,
                                   rtol=0, atol=1e-12)
    assert missed > 50
