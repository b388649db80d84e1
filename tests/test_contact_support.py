"""The foot as a real support in the problem, the simulation and the command line: plans keep
the contact, the simulation projects commanded torques onto it, a state without a supported
torque is a fall with its reason, bad options are one line."""
import json
import subprocess
import sys

import numpy as np
import pytest

from pinbal.control.optimize import lqr_guess
from pinbal.control.problem import BalanceProblem
from pinbal.control.simulate import linear_controller, simulate, supported_torque
from pinbal.model.body import load_body
from pinbal.settings import BalanceSettings
from pinbal.solvers.augmented_lagrangian import solve_constrained, violation

CONTACT = BalanceSettings(support="contact")  # the foot as a real support, friction 0.8


def _keeps_contact(contact, x, u, tolerance=1e-9):
    """The wrench (checked against RNEA in test_contact) within the limits, each written out."""
    n = contact.n
    fx, fz, my = contact.wrench(x[:n], x[n:], u)
    cop = -(my + contact.sole.height * fx) / fz
    s = contact.sole
    return (fz >= contact.fz_min - tolerance and abs(fx) <= contact.friction * fz + tolerance
            and s.heel - tolerance <= cop <= s.toe + tolerance)


def test_the_box_support_is_the_default_and_declares_no_control_constraints():
    problem = BalanceProblem(load_body("two_link"), 10.0)
    assert problem.contact is None and problem.control_constraint(problem.x0) is None
    np.testing.assert_array_equal(problem.u_upper, [70.0, 500.0])
    with pytest.raises(ValueError, match="support"):
        BalanceSettings(support="sticky")


def test_a_contact_plan_keeps_every_contact_limit_and_reaches_the_toe():
    problem = BalanceProblem(load_body("two_link"), 10.0, CONTACT)
    solution = solve_constrained(problem, lqr_guess(problem), max_iterations=200)
    assert solution.converged, solution.reason
    assert violation(problem, solution.xs, solution.us) <= 1e-7
    contact_violation = problem.contact.violation(solution.xs, solution.us)
    print(f"plan contact violation {contact_violation:.2e}")
    assert contact_violation <= 1e-8
    assert all(_keeps_contact(problem.contact, x, u, 1e-8) for x, u in zip(solution.xs, solution.us))
    cops = [problem.contact.centre_of_pressure(problem.contact.wrench(x[:2], x[2:], u))
            for x, u in zip(solution.xs, solution.us)]
    assert max(cops) == pytest.approx(0.1, abs=1e-8)  # the CoP limit binds at the toe
    assert np.abs(solution.us[:, 0]).max() < 68.67  # below the static m g x toe: the dynamic limit


def test_the_simulation_projects_the_lqr_torques_onto_the_contact():
    problem = BalanceProblem(load_body("two_link"), 15.0, CONTACT)
    gain = problem.lqr.gain
    sim = simulate(problem.dynamics, problem.x0, linear_controller(gain), 60, contact=problem.contact)
    assert sim.contact_failure is None
    commanded = -problem.x0 @ gain.T
    assert not _keeps_contact(problem.contact, problem.x0, commanded)  # the LQR asks for too much
    for x, u in zip(sim.xs[:-1], sim.tau):
        assert _keeps_contact(problem.contact, x, u)
    # the first applied torque is the nearest supported one: u_cmd - u = C_active' y, y >= 0
    C, d = problem.contact.constraint(problem.x0)
    active = C @ sim.tau[0] - d > -1e-7
    assert active.any()
    y = np.linalg.lstsq(C[active].T, commanded - sim.tau[0], rcond=None)[0]
    np.testing.assert_allclose(C[active].T @ y, commanded - sim.tau[0], atol=1e-6)
    assert np.all(y >= -1e-9)


def test_a_state_without_a_supported_torque_is_a_fall_that_says_why():
    body = load_body("one_link")
    problem = BalanceProblem(body, 0.0, CONTACT)
    spinning = np.array([0.0, -4.0])  # centripetal: c''z = -w^2 L/2 < -g, the foot lifts whatever the torque
    assert supported_torque(problem.contact, spinning, np.zeros(1))[1] == "lifts"
    sim = simulate(problem.dynamics, spinning, lambda i, x: np.zeros(1), 10, contact=problem.contact)
    assert sim.falls and sim.contact_failure == "lifts"
    leaning = np.array([-0.3, -3.0])  # on the toe and falling: no torque keeps the CoP without slipping
    assert supported_torque(problem.contact, leaning, np.zeros(1))[1] == "slips+tips"
    upright = np.array([0.0, 0.0])
    assert supported_torque(problem.contact, upright, np.zeros(1))[1] is None


def pinbal(*args):
    return subprocess.run([sys.executable, "-m", "pinbal.cli", *args], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("command", ["lqr", "solve"])
@pytest.mark.parametrize("option", [("--friction", "-1"), ("--friction", "nan"), ("--support", "sticky")])
def test_bad_contact_options_are_one_line_and_status_2(command, option):
    result = pinbal(command, "--body", "one_link", "--support", "contact", *option)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pinbal: error:"), result.stderr


def test_lqr_json_reports_the_contact_extremes(tmp_path):
    result = pinbal("lqr", "--body", "two_link", "--push", "15", "--support", "contact", "--friction", "0.5",
                    "--json", str(tmp_path / "s.json"), "--quiet")
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["support"] == "contact" and summary["friction"] == 0.5
    assert summary["cop_peak"] == pytest.approx(0.1, abs=1e-9)  # saturated at the toe
    assert 0.0 < summary["fz_min"] < 70 * 9.81 and 0.0 < summary["friction_peak"] <= 0.5 + 1e-9
    assert summary.get("contact_failure") is None
    assert summary["ankle_saturated"] is True and summary["tau_peak"][0] < 68.67  # the CoP saturates below 70 N m


def test_reproduce_task_with_the_contact_is_cached_apart_and_reports_the_contact(tmp_path):
    from pinbal.study.reproduce import CONTROLLERS, run_task, task_dir

    result = run_task("one_link", 1.0, 1, tmp_path, BalanceSettings(grid_step=5.0, largest_push=10.0, random_starts=0,
                                                                 max_sweeps=0, support="contact", friction=0.8))
    assert task_dir(tmp_path, "one_link", 1.0, 1, "contact", 0.8).is_dir()
    assert not task_dir(tmp_path, "one_link", 1.0, 1).exists()
    assert sorted(r["controller"] for r in result["rows"]) == sorted(2 * CONTROLLERS)
    for row in result["rows"]:
        assert row["support"] == "contact" and row["falls"] is False and row.get("contact_failure") is None
        if row["push"] == 10.0:  # 10 N s saturates the one-link's CoP at the toe
            assert row["cop_peak"] == pytest.approx(0.1, abs=1e-7) and row["ankle_saturated"]


@pytest.mark.parametrize("option", [("--friction", "-1"), ("--friction", "nan"), ("--support", "sticky")])
def test_reproduce_rejects_a_bad_contact_option_in_one_line(tmp_path, option):
    result = pinbal("reproduce", "--support", "contact", *option, "--out", str(tmp_path))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pinbal: error:"), result.stderr


def test_a_library_policy_torque_beyond_the_box_reaches_the_contact_simulation():
    """The policy commands, the support limits: at rest upright, ankle 80 N m with hip 340 N m
    (the hip's reaction gives Fx = 480 N, the CoP 0.089 m, inside the sole, |Fx| / Fz = 0.70)
    is above the URDF's 70 N m yet contact-feasible, so under the contact it is applied as
    commanded; under the box support the simulation clips it to 70 N m."""
    from pinbal.solvers.boxddp import Solution
    from pinbal.study.library import LibraryPolicy

    body = load_body("two_link")
    x, u = np.zeros(4), np.array([80.0, 340.0])
    knot = Solution(xs=np.array([x, x]), us=u[None], k=np.zeros((1, 2)), K=np.zeros((1, 2, 4)), Vx=None, Vxx=None,
                    cost=0.0, iterations=0, converged=True, reason="")
    problem = BalanceProblem(body, 0.0, CONTACT)
    assert _keeps_contact(problem.contact, x, u)
    sim = simulate(problem.dynamics, x, LibraryPolicy(body, [knot]), 1, contact=problem.contact)
    assert sim.contact_failure is None
    np.testing.assert_array_equal(sim.tau[0], u)
    box = BalanceProblem(body, 0.0)
    np.testing.assert_array_equal(simulate(box.dynamics, x, LibraryPolicy(body, [knot]), 1).tau[0], [70.0, 340.0])


def test_the_contact_extremes_skip_steps_where_the_ground_does_not_push_up():
    from types import SimpleNamespace

    contact = BalanceProblem(load_body("two_link"), 10.0, CONTACT).contact
    pressed = [[30.0, 600.0, -10.0], [-60.0, 300.0, 5.0]]
    lifted = SimpleNamespace(wrenches=np.array(pressed + [[5.0, 0.0, 1.0], [np.nan] * 3]), contact_failure="lifts")
    extremes = contact.extremes(lifted)
    assert extremes["friction_peak"] == pytest.approx(0.2)  # |Fx| / Fz of the pressed steps only, not 5 / 0
    assert extremes["fz_min"] == 0.0 and extremes["contact_failure"] == "lifts"
    cops = [contact.centre_of_pressure(np.array(w)) for w in pressed]
    assert extremes["cop_peak"] == max(cops, key=abs)
    never = contact.extremes(SimpleNamespace(wrenches=np.array([[5.0, -1.0, 1.0]]), contact_failure="lifts"))
    assert never == {"cop_peak": None, "fz_min": -1.0, "friction_peak": None, "contact_failure": "lifts"}
