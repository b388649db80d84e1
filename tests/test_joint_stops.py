"""Joint stops inside the step: physics oracles (a stopped joint is a welded joint, a stop only
pushes, no state leaves the limits), finite-difference derivatives where stops engage, and the
closed loop on a plan that meets a stop reproduces the plan."""
import numpy as np
import pinocchio as pin
import pytest

from pinbal.body import load_body
from pinbal.optimize import solve_push
from pinbal.problem import BalanceProblem
from pinbal.simulate import feedback_controller, simulate
from test_derivatives import central_difference

KNEE = 1


@pytest.fixture(scope="module")
def four_link():
    return BalanceProblem(load_body("four_link"), -5.0, horizon=0.5)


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
        x_next = dynamics.step(np.concatenate((q, v)), u)
        knee_id = body.model.getJointId(body.joint_names[KNEE])
        welded = pin.buildReducedModel(body.model, [knee_id], q)
        a = pin.aba(welded, welded.createData(), q[free], v[free], u[free])
        v_welded = v[free] + dynamics.dt * a
        assert x_next[KNEE] == pytest.approx(body.q_lower[KNEE], abs=1e-15)
        assert x_next[4 + KNEE] == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(x_next[4:][free], v_welded, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(x_next[:4][free], q[free] + dynamics.dt * v_welded, rtol=1e-10, atol=1e-12)


def test_a_stop_only_pushes(four_link):
    """Flexing away from the stop, the knee leaves it: the free step, no stop impulse."""
    body, dynamics = four_link.body, four_link.dynamics
    q = np.zeros(4)
    q[KNEE] = body.q_lower[KNEE]
    u = np.zeros(4)
    u[KNEE] = body.tau_limit[KNEE]
    x = np.concatenate((q, np.zeros(4)))
    x_next = dynamics.step(x, u)
    v_free = dynamics.dt * dynamics.acceleration(q, np.zeros(4), u)
    assert x_next[KNEE] > body.q_lower[KNEE]
    np.testing.assert_allclose(x_next[4:], v_free, rtol=1e-14)


@pytest.mark.parametrize("name", ["two_link", "four_link"])
def test_no_step_takes_a_joint_above_the_ankle_past_its_limits(name):
    problem = BalanceProblem(load_body(name), 5.0, horizon=0.5)
    body, rng = problem.body, np.random.default_rng(5)
    n, engaged = body.nq, 0
    lower, upper = body.q_lower[1:], body.q_upper[1:]
    for _ in range(300):
        q = rng.uniform(body.q_lower, body.q_upper)
        on_limit = rng.random(n) < 0.3  # many states on a limit
        q = np.where(on_limit, np.where(rng.random(n) < 0.5, body.q_lower, body.q_upper), q)
        x = np.concatenate((q, rng.normal(0.0, 5.0, n)))
        q_next = problem.step(x, rng.uniform(problem.u_lower, problem.u_upper))[1:n]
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
    x_next = dynamics.step(np.concatenate((q, v)), np.zeros(4))
    assert x_next[0] < body.q_lower[0] and x_next[4] < -1.0


def test_jacobians_where_stops_engage_match_finite_differences(four_link):
    """Knots with one, two and three joints stopped (knee moving into its stop; hip and shoulder
    at theirs): the stop projection's derivatives, RNEA term included."""
    dynamics = four_link.dynamics
    knots = [
        ([0.1, -0.01, 0.0, 0.3], [0.5, -2.0, 0.3, 0.1], [10.0, -50.0, 5.0, 1.0]),
        ([0.1, -0.005, 0.1, -0.5], [0.5, -3.0, 1.0, -1.0], [10.0, -50.0, 100.0, -20.0]),
        ([0.7999, 1.0, -1.5, 2.5], [2.0, 1.0, -3.0, 5.0], [60.0, 0.0, -100.0, 200.0]),
    ]
    for q, v, u in knots:
        x, u = np.array(q + v), np.array(u)
        x_next = dynamics.step(x, u)
        assert np.any(np.isclose(x_next[:4], four_link.body.q_lower) | np.isclose(x_next[:4], four_link.body.q_upper))
        fx, fu = dynamics.jacobians(x[None], u[None])
        np.testing.assert_allclose(fx[0], central_difference(lambda y: dynamics.step(y, u), x), atol=1e-6)
        np.testing.assert_allclose(fu[0], central_difference(lambda w: dynamics.step(x, w), u), atol=1e-8)


def test_closed_loop_on_a_four_link_backward_plan_is_the_plan():
    """-5 N s backward: the knee extends towards its -0.01 rad stop. The simulation (stops
    included) of the plan's own feedback law reproduces the plan, and both balance."""
    optimum = solve_push(load_body("four_link"), -5.0)
    solution, problem = optimum.solution, optimum.problem
    assert solution.converged
    assert solution.xs[:, KNEE].min() < -0.005  # the knee works near its stop
    sim = simulate(problem.dynamics, problem.x0, feedback_controller(solution.xs, solution.us, solution.K), problem.horizon)
    np.testing.assert_allclose(sim.xs, solution.xs, atol=1e-9)
    assert not sim.falls
