"""The compiled plan dynamics (pinbal.model.compiled_chain) against Pinocchio: its ABA against pinocchio.aba
at random states of every built-in body, the example-robot-data reductions and a branching tree;
its closed-loop rollout against box-DDP's Python loop on Pinocchio's step; a solve with the compiled
rollouts against the same solve without them; and the bodies it must refuse."""
import numpy as np
import pinocchio as pin
import pytest

from pinbal.control.optimize import lqr_guess
from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.model.compiled_chain import compiled_chain, largest_mismatch
from pinbal.settings import BUILT_IN_BODIES
from pinbal.solvers.boxddp import Problem, solve

TOLERANCE = 1e-12  # |a - a_pinocchio| / (1 + |a_pinocchio|)


@pytest.mark.parametrize("name", [*BUILT_IN_BODIES, "human", "talos", "g1", "romeo"])
def test_compiled_aba_matches_pinocchio_on_every_body(name):
    model = load_body(name).model
    chain = compiled_chain(model)
    assert chain is not None
    assert largest_mismatch(model, chain, np.random.default_rng(7), 300) <= TOLERANCE


def branching_tree() -> pin.Model:
    """A trunk with two arms on rotated, offset placements, axes x, y, z and unaligned; armature."""
    model, rng = pin.Model(), np.random.default_rng(3)
    joints = (pin.JointModelRY(), pin.JointModelRX(), pin.JointModelRevoluteUnaligned(np.array([0.6, 0.0, 0.8])),
              pin.JointModelRZ())
    parents = (0, 1, 1, 3)  # joints 2 and 3 both on joint 1
    for joint, parent in zip(joints, parents):
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-0.5, 0.5, 3))
        index = model.addJoint(parent, joint, placement, f"j{len(model.names)}")
        model.appendBodyToJoint(index, pin.Inertia.Random(), pin.SE3.Identity())
    model.armature = np.array([0.0, 0.05, 0.0, 0.2])
    return model


def test_compiled_aba_matches_pinocchio_on_a_branching_tree_with_armature():
    model = branching_tree()
    chain = compiled_chain(model)
    assert chain is not None
    assert largest_mismatch(model, chain, np.random.default_rng(8), 300) <= TOLERANCE


def test_a_model_with_a_prismatic_joint_is_refused():
    model = pin.Model()
    index = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "hinge")
    model.appendBodyToJoint(index, pin.Inertia.Random(), pin.SE3.Identity())
    index = model.addJoint(index, pin.JointModelPX(), pin.SE3.Identity(), "slide")
    model.appendBodyToJoint(index, pin.Inertia.Random(), pin.SE3.Identity())
    assert compiled_chain(model) is None


@pytest.mark.parametrize("name", ["two_link", "four_link"])
def test_compiled_rollout_is_the_closed_loop_on_pinocchios_step(name):
    """With gains, offsets and clamped controls: every knot of the compiled rollout obeys
    u_i = clip(u_ff_i + K_i (x_i - xs_ref_i)), x_{i+1} = step(x_i, u_i) - offsets_i with Pinocchio's
    step, and the whole trajectory is the one of box-DDP's own Python loop. A falling body with
    random gains amplifies rounding (numpy's K dx and the compiled sum differ in the last bit, by
    the machine's BLAS kernel): measured on the four-link body 5e-13 at knot 100, 3e-11 at 200, 1e-8
    at 400, relative; hence 1e-9 over the first 2 s and 1e-5 to the end (a wrong step is of order 1)."""
    problem = BalanceProblem(load_body(name, 0.5), 15.0)
    rng, n, steps = np.random.default_rng(1), problem.body.nq, problem.horizon
    xs_ref = 0.05 * rng.normal(size=(steps + 1, 2 * n))
    u_ff = 0.5 * problem.u_upper * rng.normal(size=(steps, n))
    K, offsets = 5.0 * rng.normal(size=(steps, n, 2 * n)), 1e-3 * rng.normal(size=(steps, 2 * n))
    xs, us = problem.closed_loop_rollout(u_ff, K, xs_ref, offsets)
    controls = np.clip(u_ff + np.einsum("kux,kx->ku", K, xs[:-1] - xs_ref[:-1]), problem.u_lower, problem.u_upper)
    assert np.any(np.abs(us) == problem.u_upper)  # the box clamps somewhere
    np.testing.assert_allclose(us, controls, rtol=1e-12, atol=1e-12)
    stepped = np.array([problem.dynamics.step(x, u) for x, u in zip(xs[:-1], us)]) - offsets
    np.testing.assert_allclose(xs[1:], stepped, rtol=1e-12, atol=1e-12)
    xs_py, us_py = Problem.closed_loop_rollout(problem, u_ff, K, xs_ref, offsets)  # box-DDP's own loop
    np.testing.assert_allclose(xs[:201], xs_py[:201], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(xs, xs_py, rtol=1e-5, atol=1e-5)


def test_a_solve_with_the_compiled_rollouts_equals_the_solve_without():
    compiled, python = (BalanceProblem(load_body("two_link"), 17.5) for _ in range(2))
    python.dynamics.compiled = False  # box-DDP's Python loop on Pinocchio's step
    ours, reference = (solve(p, lqr_guess(p), tolerance=1e-9) for p in (compiled, python))
    assert ours.iterations == reference.iterations > 1
    assert ours.cost == pytest.approx(reference.cost, rel=1e-9)
    np.testing.assert_allclose(ours.xs, reference.xs, rtol=0, atol=1e-8)

