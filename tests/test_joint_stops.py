"""Joint stops inside the simulation's step: physics oracles (a stopped joint is a welded joint, a
stop only pushes, no state leaves the limits, the impulse is the momentum it takes), and a plan
that keeps its bounds with its own torques: its closed loop takes no stop impulse."""
import numpy as np
import pinocchio as pin
import pytest

from pinbal.control.optimize import solve_push
from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import feedback_controller, linear_controller, simulate
from pinbal.model.body import load_body
from pinbal.settings import BalanceSettings

KNEE = 1


@pytest.fixture(scope="module")
def four_link():
    return BalanceProblem(load_body("four_link"), -5.0, BalanceSettings(horizon=0.5))


def test_a_stopped_knee_moves_the_chain_like_a_welded_knee(four_link):
    """Resting on its stop and pushed into it, the knee stays put and the other joints move as
    Pinocchio's reduced model with the knee locked (Gauss's principle: the plastic stop is the
    constraint)."""
    body, dynamics = four_link.body, four_link.dynamics
    rng = np.random.default_rng(4)
    free = [0, 2, 3]
    for _ in range(10):
        q = rng.uniform(body.q_lower + 0.1, body.q_upper - 0.1)
        q[KNEE] = body.q_lower[KNEE]
        v = rng.normal(0.0, 1.0, 4)
        v[KNEE] = 0.0
        u = rng.uniform(-0.5, 0.5, 4) * body.tau_limit
        u[KNEE] = -body.tau_limit[KNEE]  # extend hard: into the stop
        x_next, impulses = dynamics.physical_step(np.concatenate((q, v)), u)
        knee_id = body.model.getJointId(body.joint_names[KNEE])
        welded = pin.buildReducedModel(body.model, [knee_id], q)
        a = pin.aba(welded, welded.createData(), q[free], v[free], u[free])
        v_welded = v[free] + dynamics.dt * a
        assert x_next[KNEE] == pytest.approx(body.q_lower[KNEE], abs=1e-15)
        assert x_next[4 + KNEE] == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(x_next[4:][free], v_welded, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(x_next[:4][free], q[free] + dynamics.dt * v_welded, rtol=1e-10, atol=1e-12)
        # the stop's impulse is the generalised momentum it removes: M (v+ - v_free) = S' lambda
        v_free = dynamics.step(np.concatenate((q, v)), u)[4:]
        momentum = pin.crba(body.model, body.model.createData(), q)
        momentum = np.triu(momentum) + np.triu(momentum, 1).T
        np.testing.assert_allclose(momentum @ (x_next[4:] - v_free), impulses, atol=1e-9)
        assert impulses[KNEE] > 0 and np.count_nonzero(impulses) == 1


def test_a_stop_only_pushes(four_link):
    """Flexing away from the stop, the knee leaves it: the free step, no stop impulse."""
    body, dynamics = four_link.body, four_link.dynamics
    q = np.zeros(4)
    q[KNEE] = body.q_lower[KNEE]
    u = np.zeros(4)
    u[KNEE] = body.tau_limit[KNEE]
    x = np.concatenate((q, np.zeros(4)))
    x_next, impulses = dynamics.physical_step(x, u)
    v_free = dynamics.dt * dynamics.acceleration(q, np.zeros(4), u)
    assert x_next[KNEE] > body.q_lower[KNEE]
    np.testing.assert_allclose(x_next[4:], v_free, rtol=1e-14)
    assert not impulses.any()


@pytest.mark.parametrize("name", ["two_link", "four_link"])
def test_no_step_takes_a_joint_above_the_ankle_past_its_limits(name):
    problem = BalanceProblem(load_body(name), 5.0, BalanceSettings(horizon=0.5))
    body, rng = problem.body, np.random.default_rng(5)
    n, engaged = body.nq, 0
    lower, upper = body.q_lower[1:], body.q_upper[1:]
    for _ in range(300):
        q = rng.uniform(body.q_lower, body.q_upper)
        on_limit = rng.random(n) < 0.3  # many states on a limit
        q = np.where(on_limit, np.where(rng.random(n) < 0.5, body.q_lower, body.q_upper), q)
        x = np.concatenate((q, rng.normal(0.0, 5.0, n)))
        q_next = problem.dynamics.physical_step(x, rng.uniform(problem.u_lower, problem.u_upper))[0][1:n]
        assert np.all(q_next >= lower - 1e-12) and np.all(q_next <= upper + 1e-12)
        engaged += np.any(np.isclose(q_next, lower, atol=1e-12) | np.isclose(q_next, upper, atol=1e-12))
    assert engaged > 30  # the stops were exercised


def test_the_ankle_has_no_stop(four_link):
    """Its torque goes through the foot: leaning forward past -0.4 rad, the body tips on."""
    body, dynamics = four_link.body, four_link.dynamics
    q = np.zeros(4)
    q[0] = body.q_lower[0]
    v = np.zeros(4)
    v[0] = -1.0
    x_next, impulses = dynamics.physical_step(np.concatenate((q, v)), np.zeros(4))
    assert x_next[0] < body.q_lower[0] and x_next[4] < -1.0 and not impulses.any()


def test_a_four_link_backward_plan_keeps_its_bounds_and_its_closed_loop_takes_no_stop():
    """-5 N s backward: the knee extends onto its -0.01 rad bound, which the plan keeps with its own
    torques (the bound is active). The simulation (stops included) of the plan's own feedback
    law reproduces the plan, takes no stop impulse, and balances."""
    optimum = solve_push(load_body("four_link"), -5.0)
    solution, problem = optimum.solution, optimum.problem
    body = problem.body
    assert solution.converged
    q = solution.xs[:, :body.nq]
    violation = max(np.max(q - body.q_upper), np.max(body.q_lower - q))
    print(f"largest bound violation of the plan: {violation:.3e} rad")
    assert violation <= 0.0  # the URDF bounds; the plan's own are 1e-6 rad inside them
    assert q[:, KNEE].min() < body.q_lower[KNEE] + 1e-5  # the knee bound is active
    sim = simulate(problem.dynamics, problem.x0, feedback_controller(solution.xs, solution.us, solution.K), problem.horizon)
    np.testing.assert_allclose(sim.xs, solution.xs, atol=1e-9)
    assert sim.stop_impulse == 0.0 and sim.stops_reached == []
    assert not sim.falls


def test_the_lqr_closed_loop_reports_the_stops_that_caught_it():
    """Four-link -15 N s: the clipped LQR drives the knee onto its stop; the simulation says so."""
    problem = BalanceProblem(load_body("four_link"), -15.0)
    sim = simulate(problem.dynamics, problem.x0, linear_controller(problem.lqr.gain), problem.horizon)
    assert sim.stop_impulse > 0.0 and "knee" in sim.stops_reached
