"""The compiled contact rows (pinbal.model.compiled_contact) against Pinocchio's (pinbal.model.contact): C, d and
the state derivatives Cx at random states and torques of every built-in body; the compiled
projection against pinbal.solvers.qp.project; the compiled closed loop against box-DDP's Python
loop on Pinocchio's rows and step; and contact solves with all of it against the same solves
without it."""
import numpy as np
import pytest

from pinbal.control.optimize import lqr_guess
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.model.compiled_chain import ClosedLoop
from pinbal.model.compiled_contact import constrained_rollout, rows_at
from pinbal.model.contact import Contact
from pinbal.settings import BUILT_IN_BODIES, BalanceSettings
from pinbal.solvers.boxddp import solve
from pinbal.solvers.qp import ENUMERATED_SETS, candidate_sets, project, project_by_enumeration

CONTACT = BalanceSettings(support="contact")
TOLERANCE = 1e-10  # |compiled - Pinocchio| / (1 + max |Pinocchio|)


def _pinocchio_problem(body, push):
    """The contact problem on Pinocchio's rows and box-DDP's Python loop: the reference."""
    problem = BalanceProblem(body, push, CONTACT)
    problem.contact.compiled = None
    return problem


@pytest.mark.parametrize("name", BUILT_IN_BODIES)
def test_compiled_rows_and_state_derivatives_equal_pinocchios(name):
    """At 50 random (q, v, tau), q also beyond the joint bounds, v up to 10 rad/s."""
    body = load_body(name)
    contact, rng = Contact(body, friction=0.6), np.random.default_rng(11)
    assert contact.compiled is not None
    xs = np.concatenate((rng.uniform(-2.0, 2.0, (50, body.nq)), rng.normal(0.0, 4.0, (50, body.nq))), axis=1)
    us = rng.normal(size=(50, body.nq)) * contact.u_upper * 0.3
    compiled = rows_at(contact.compiled, xs, us)
    reference = [np.array(r) for r in zip(*(contact.reference_rows(x, u) for x, u in zip(xs, us)))]
    for ours, theirs in zip(compiled, reference):
        assert np.abs(ours - theirs).max() <= TOLERANCE * (1.0 + np.abs(theirs).max())
    x, u = xs[0], us[0]
    C, d = contact.constraint(x)  # the single-state paths are the batched one's
    np.testing.assert_array_equal(C, compiled[0][0])
    np.testing.assert_array_equal(d, compiled[1][0])
    np.testing.assert_array_equal(contact.constraint_jacobian(x, u), compiled[2][0])


def test_compiled_projection_equals_project_and_declines_large_problems():
    rng = np.random.default_rng(5)
    projected = 0
    for _ in range(200):
        n = rng.integers(1, 5)
        rows, bound = rng.normal(size=(5, n)), rng.normal(size=5)
        u, lower, upper = 2.0 * rng.normal(size=n), -np.ones(n), np.ones(n)
        u = np.clip(u, lower, upper)
        out = np.full(n, np.nan)
        try:
            expected = project(u, lower, upper, rows, bound)
        except ArithmeticError:
            assert not project_by_enumeration(u, lower, upper, rows, bound, out)
            assert np.all(np.isnan(out))
            continue
        assert project_by_enumeration(u, lower, upper, rows, bound, out)
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)
        projected += not np.allclose(out, u)
    assert projected > 50
    n, rows = 6, np.eye(6)  # 18 finite rows, 6 of them at a time: more sets than enumerated
    assert candidate_sets(np.ones(18), n) > ENUMERATED_SETS
    out = np.zeros(n)
    assert not project_by_enumeration(2 * np.ones(n), -np.ones(n), np.ones(n), rows, np.zeros(n), out)


def test_the_contact_support_supplies_the_projected_compiled_rollout():
    problem = BalanceProblem(load_body("two_link"), 10.0, CONTACT)
    assert problem.contact.compiled is not None
    assert hasattr(problem, "closed_loop_rollout") and hasattr(problem, "control_constraint")


@pytest.mark.parametrize("name", ["one_link", "two_link", "four_link"])
def test_compiled_contact_rollout_is_the_projected_python_loop(name):
    """The LQR's closed loop after a push (it asks for more than the contact gives) with noise on
    the feed-forward and offsets: each control of the compiled loop meets its state's rows, and the
    trajectory is box-DDP's Python loop on Pinocchio's rows and step (to rounding)."""
    body = load_body(name)
    problem, reference = BalanceProblem(body, 12.5, CONTACT), _pinocchio_problem(body, 12.5)
    rng, n, steps = np.random.default_rng(2), body.nq, problem.horizon
    xs_ref = np.zeros((steps + 1, 2 * n))
    u_ff = 0.05 * problem.u_upper * rng.normal(size=(steps, n))
    K, offsets = np.broadcast_to(-problem.lqr.gain, (steps, n, 2 * n)), 1e-4 * rng.normal(size=(steps, 2 * n))
    xs, us = problem.closed_loop_rollout(u_ff, K, xs_ref, offsets)
    assert np.all(np.isfinite(xs))
    commanded = np.clip(u_ff + np.einsum("kux,kx->ku", K, xs[:-1]), problem.u_lower, problem.u_upper)
    projected = int(np.sum(np.any(np.abs(us - commanded) > 1e-6, axis=1)))
    print(f"{projected} knots projected")
    assert projected >= 5
    for x, u in zip(xs[:-1], us):
        C, d, _ = problem.contact.reference_rows(x, u)
        assert np.all(C @ u <= d + 1e-9 * (1.0 + np.abs(d).max()))
    xs_py, us_py = reference.closed_loop_rollout(u_ff, K, xs_ref, offsets)
    np.testing.assert_allclose(us, us_py, rtol=0, atol=1e-8 * np.abs(us_py).max())
    np.testing.assert_allclose(xs, xs_py, rtol=0, atol=1e-8 * np.abs(xs_py).max())


def test_the_compiled_loop_resumes_at_a_knot_with_its_control_given():
    """The contract of ``rollout``'s fallback (a knot the enumeration leaves undecided, projected by
    proxsuite): resumed at knot k with xs[:k + 1] and us[k] given, the loop continues the same."""
    problem = BalanceProblem(load_body("two_link"), 12.5, CONTACT)
    n, steps, k = problem.body.nq, problem.horizon, 7
    K = np.ascontiguousarray(np.broadcast_to(-problem.lqr.gain, (steps, n, 2 * n)))
    args = (problem.contact.compiled, problem.dt, ClosedLoop(problem.x0, np.zeros((steps, n)), K,
            np.zeros((steps + 1, 2 * n)), np.zeros((steps, 2 * n)), problem.u_lower, problem.u_upper))
    xs, us = np.empty((steps + 1, 2 * n)), np.empty((steps, n))
    assert constrained_rollout(*args, xs, us, 0, False) == -1
    resumed_xs, resumed_us = np.full_like(xs, np.nan), np.full_like(us, np.nan)
    resumed_xs[: k + 1], resumed_us[k] = xs[: k + 1], us[k]
    assert constrained_rollout(*args, resumed_xs, resumed_us, k, True) == -1
    np.testing.assert_array_equal(resumed_xs, xs)
    np.testing.assert_array_equal(resumed_us[k:], us[k:])


@pytest.mark.parametrize(("name", "push"), [("one_link", 10.0), ("one_link", 15.0), ("two_link", 10.0),
                                            ("two_link", 15.0), ("four_link", 10.0), ("four_link", 15.0)])
def test_a_contact_solve_compiled_equals_the_solve_on_pinocchio(name, push):
    body = load_body(name)
    ours, reference = (solve(p, lqr_guess(p), max_iterations=60)
                       for p in (BalanceProblem(body, push, CONTACT), _pinocchio_problem(body, push)))
    assert ours.iterations == reference.iterations and ours.reason == reference.reason
    assert ours.cost == pytest.approx(reference.cost, rel=1e-9)
    np.testing.assert_allclose(ours.us, reference.us, rtol=0, atol=1e-9 * np.abs(reference.us).max())
    np.testing.assert_allclose(ours.xs, reference.xs, rtol=0, atol=1e-9 * np.abs(reference.xs).max())
