"""A push with a duration, a site and a direction: the force profile against its integral, the
site's Jacobian and the force's torque derivative against finite differences, the known-push plan's
dynamics against finite differences and against the CasADi + IPOPT transcription, the force in the
simulation against the impulse it delivers, and bad input refused before any work."""
from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import quad

from pinbal.control.optimize import solve_push
from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import simulate
from pinbal.errors import InputError
from pinbal.model.body import load_body
from pinbal.model.dynamics import Dynamics
from pinbal.model.perturbation import push_velocity, pushed_state
from pinbal.model.push_force import PushForce
from pinbal.model.push_site import Site
from pinbal.push_shape import PROFILES, PushShape
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.study.one_push import run_push

T = DEFAULT.time_step


@pytest.mark.parametrize("profile", PROFILES)
def test_each_step_delivers_its_share_of_the_profile_and_the_steps_the_whole_push(profile):
    duration = 0.237  # not a whole number of steps: the last step gets the rest
    force = (lambda t: 1 / duration) if profile == "rect" else \
        (lambda t: math.pi / (2 * duration) * math.sin(math.pi * t / duration))
    shares = PushShape(duration=duration, profile=profile).step_shares(T)
    expected = [quad(force, k * T, min((k + 1) * T, duration))[0] for k in range(24)]
    assert shares == pytest.approx(expected, abs=1e-12)
    assert shares.sum() == pytest.approx(1.0, abs=1e-15)
    assert len(PushShape().step_shares(T)) == 0  # an impulse acts through the start state


@pytest.mark.parametrize("fields, words", [
    ({"duration": -0.1}, "duration -0.1 s must be finite and non-negative"),
    ({"duration": math.nan}, "duration nan s must be finite"),
    ({"profile": "square"}, "profile 'square' is not one of rect, half-sine"),
    ({"angle": 90.0}, "angle 90.0 degrees is outside (-90, 90)"),
    ({"angle": -90.0}, "outside (-90, 90)"),
])
def test_a_bad_shape_is_refused(fields, words):
    with pytest.raises(InputError, match=words.replace("(", r"\(").replace(")", r"\)")):
        PushShape(**fields)


@pytest.mark.parametrize("site, words", [
    ("arm@0.3", "no link 'arm'; the moving links are leg, torso"),
    ("torso@1.5", "within torso's extent along its z axis, 0 to 1 m"),
    ("torso@-0.1", "0 to 1 m"),
    ("foot@0.01", "foot does not move"),
    ("torso", "give LINK@HEIGHT"),
    ("torso@high", "give LINK@HEIGHT"),
])
def test_a_site_off_the_body_is_refused(site, words):
    with pytest.raises(InputError, match=words):
        Site(load_body("two_link"), site)


def test_settings_refuse_a_push_as_long_as_the_horizon_and_a_lasting_push_on_the_contact():
    with pytest.raises(InputError, match="shorter than the horizon"):
        BalanceSettings(horizon=1.0, push_shape=PushShape(duration=1.0))
    with pytest.raises(InputError, match="box support only"):
        BalanceSettings(support="contact", push_shape=PushShape(duration=0.1))
    BalanceSettings(support="contact", push_shape=PushShape(site="torso@0.8", angle=10.0))  # an impulse: fine


def pinbal(*arguments):
    return subprocess.run([sys.executable, "-m", "pinbal.cli", *arguments], capture_output=True, text=True,
                          timeout=600)


@pytest.mark.parametrize("command, arguments, words", [
    ("lqr", ("--duration", "-0.1"), "duration -0.1 s must be finite and non-negative"),
    ("lqr", ("--duration", "nan"), "duration nan s"),
    ("lqr", ("--duration", "4"), "must be shorter than the horizon (4 s)"),
    ("lqr", ("--site", "arm@0.3"), "no link 'arm'"),
    ("solve", ("--site", "torso@2"), "within torso's extent"),
    ("lqr", ("--angle", "90"), "angle 90.0 degrees is outside (-90, 90)"),
    ("lqr", ("--duration", "0.2", "--support", "contact"), "box support only"),
    ("threshold", ("--site", "leg@-1"), "within leg's extent"),
])
def test_bad_push_options_are_one_line_status_2_and_nothing_written(tmp_path, command, arguments, words):
    out = tmp_path / "out.json"
    result = pinbal(command, "--body", "two_link", *(("--push", "5") if command != "threshold" else ()),
                    "--json", str(out), *arguments)
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.splitlines()) == 1 and words in result.stderr, result.stderr
    assert not out.exists()


def test_the_default_site_is_the_urdf_push_link_and_the_same_point_named_gives_the_same_push():
    body = load_body("two_link")
    default, named = Site(body), Site(body, "torso@0.5")  # the URDF's push link: mid-torso
    q = np.random.default_rng(1).uniform(-0.5, 0.5, body.nq)
    assert named.position(q) == pytest.approx(default.position(q), abs=1e-14)
    assert named.jacobian(q) == pytest.approx(default.jacobian(q), abs=1e-14)
    assert pushed_state(body, 15.0, PushShape(site="torso@0.5")) == pytest.approx(pushed_state(body, 15.0), rel=1e-13)
    inertia = pin.crba(body.model, body.model.createData(), np.zeros(body.nq))
    for site, height in (("leg@0.5", 0.5), ("torso@0.25", 1.25), (None, 1.5)):
        dv = pushed_state(body, 15.0, PushShape(site=site))[body.nq:]
        # the ankle's generalised momentum is the impulse's moment about it (axis 0 -1 0: forward is negative)
        assert (np.triu(inertia) + np.triu(inertia, 1).T) @ dv == pytest.approx([-15.0 * height, dv @ inertia[1]])


@pytest.mark.parametrize("body_name", ["one_link", "two_link"])
def test_on_an_upright_body_only_the_push_s_horizontal_part_moves_a_joint(body_name):
    """Upright, every link is vertical: a vertical impulse goes straight into the ground."""
    body = load_body(body_name)
    horizontal = pushed_state(body, 10.0)
    for angle in (60.0, -60.0):
        assert pushed_state(body, 10.0, PushShape(angle=angle)) == pytest.approx(0.5 * horizontal, rel=1e-12)
    assert pushed_state(body, -10.0, PushShape(angle=30.0)) == pytest.approx(-math.cos(math.radians(30)) * horizontal,
                                                                             rel=1e-12)


@pytest.mark.parametrize("site", [None, "thigh@0.3", "arm@-0.7"])
def test_the_site_s_jacobian_and_the_force_s_torque_derivative_match_finite_differences(site):
    body = load_body("four_link")
    point = Site(body, site)
    rng = np.random.default_rng(7)
    force, step = np.array([120.0, 0.0, -40.0]), 1e-6
    for q in rng.uniform(-0.6, 0.6, (3, body.nq)):
        unit = np.eye(body.nq) * step
        position = np.array([(point.position(q + e) - point.position(q - e)) / (2 * step) for e in unit]).T
        assert point.jacobian(q) == pytest.approx(position, abs=1e-8)
        torque = np.array([(point.torque(q + e, force) - point.torque(q - e, force)) / (2 * step) for e in unit]).T
        assert point.torque_jacobian(q, force) == pytest.approx(torque, rel=1e-6, abs=1e-6)
        assert point.torque(q, force) == pytest.approx(point.jacobian(q).T @ force, abs=1e-12)


def forced_problem():
    """A two-link known push of 5 steps, the plan starting 2 steps after its onset (a delay-aware
    plan coasting through part of the push)."""
    settings = replace(DEFAULT, push_shape=PushShape(duration=0.05, profile="half-sine", site="leg@0.9", angle=15.0),
                       plan_delay=0.02)
    return BalanceProblem(load_body("two_link"), 12.0, settings)


def test_the_known_push_s_plan_dynamics_and_their_jacobians_match_finite_differences():
    problem = forced_problem()
    n, rng, step = problem.body.nq, np.random.default_rng(3), 1e-6
    assert problem.coast == 2 and problem.push_force.knots == 5
    xs = rng.uniform(-0.3, 0.3, (problem.horizon + 1, 2 * n))
    us = rng.uniform(-30.0, 30.0, (problem.horizon, n))
    d = problem.derivatives(xs, us)
    for i in (0, 1, 2, 3, 200):  # the push acts at plan knots 0-2 (its steps 2-4), not at 3 or 200
        def at(x, u):
            return problem.steps(x[None], u[None])[0] if i == 0 else \
                problem.steps(np.vstack((xs[:i], x)), np.vstack((us[:i], u)))[i]
        fx = np.array([(at(xs[i] + e, us[i]) - at(xs[i] - e, us[i])) / (2 * step) for e in np.eye(2 * n) * step]).T
        fu = np.array([(at(xs[i], us[i] + e) - at(xs[i], us[i] - e)) / (2 * step) for e in np.eye(n) * step]).T
        assert d.fx[i] == pytest.approx(fx, rel=1e-6, abs=1e-7)
        assert d.fu[i] == pytest.approx(fu, rel=1e-6, abs=1e-7)
    batch = problem.batch_derivatives(np.stack((xs, xs)), np.stack((us, us)))
    assert np.array_equal(batch.fx[1], d.fx) and np.array_equal(batch.fu[0], d.fu)
    free = BalanceProblem(load_body("two_link"), 12.0, replace(DEFAULT, plan_delay=0.02))
    pushed, unpushed = problem.steps(xs[:-1], us), free.steps(xs[:-1], us)
    assert not np.any(np.all(np.isclose(pushed[:3], unpushed[:3]), axis=1))  # the force acts at knots 0-2
    assert np.array_equal(pushed[3:], unpushed[3:])  # and is over


def test_the_known_push_s_rollout_is_its_own_step_and_the_push_coasted_before_the_plan():
    problem = forced_problem()
    rng = np.random.default_rng(5)
    us = rng.uniform(-20.0, 20.0, (problem.horizon, problem.body.nq))
    xs, clipped = problem.closed_loop_rollout(us, None, None, None)
    assert np.max(np.abs(problem.steps(xs[:-1], clipped) - xs[1:])) < 1e-12
    body, force = problem.body, problem.push_force
    dynamics, x = Dynamics(body), np.zeros(2 * body.nq)
    for k in range(2):  # the coast: the push's first two steps at zero torque
        x = dynamics.step(x, force.torque(k, x[: body.nq]))
    assert np.array_equal(problem.x0, x)


def test_a_one_step_push_at_rest_gives_the_impulse_s_velocities():
    """From upright rest, gravity's torque and the bias are zero: one step of the force f = P / T
    changes v by T M^-1 J' f = M^-1 J' P, the impulse's dv."""
    for name, site in (("two_link", None), ("four_link", "arm@-0.4")):
        body = load_body(name)
        shape = PushShape(duration=T, site=site, angle=20.0)
        sim = simulate(Dynamics(body), np.zeros(2 * body.nq), lambda k, x: np.zeros(body.nq), 3,
                       push=PushForce.of(body, 8.0, shape, T))
        assert sim.v[1] == pytest.approx(push_velocity(body, 8.0, shape=replace(shape, duration=0.0)), rel=1e-12)
        assert np.all(sim.tau == 0.0)  # the torques alone: the push is not one of them


def test_the_known_push_s_closed_loop_reproduces_its_plan():
    run = run_push(load_body("two_link"), 20.0, "ddp", replace(DEFAULT, push_shape=PushShape(duration=0.2)))
    summary = run.summary
    assert not summary.falls and summary.stop_impulse == 0.0
    assert summary.cost == pytest.approx(summary.optimized_cost, rel=1e-9)
    assert summary.push_duration == 0.2 and summary.push_profile == "rect" and summary.push_site is None


@pytest.mark.parametrize("push, shape", [
    (20.0, PushShape(duration=0.1)),
    (15.0, PushShape(duration=0.3, profile="half-sine")),
    (-15.0, PushShape(duration=0.6, site="leg@0.8", angle=20.0)),
])
def test_known_push_plans_reach_the_transcription_s_optimum(push, shape):
    pytest.importorskip("casadi")
    from pinbal.testing.transcription import oracle_cost

    optimum = solve_push(load_body("two_link"), push, replace(DEFAULT, push_shape=shape))
    oracle = oracle_cost(optimum.problem)
    assert oracle is not None and oracle.defect < 1e-9 and oracle.bound_violation == 0.0
    assert optimum.solution.cost == pytest.approx(oracle.cost, rel=1e-4)
