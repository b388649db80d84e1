"""The paper's thresholds on the one- and two-link bodies (claims C1-C3, C5, C6, C8, C9).

Where pinbal and the paper disagree the test asserts pinbal's number and says so (README,
"Results"): two-link LQR falls at 17.5 N s here, at 20 in the paper.
"""
import numpy as np
import pytest

from pinbal.model.body import load_body
from pinbal.study.one_push import run_push


def summary(body, push, controller="ddp"):
    return run_push(load_body(body), push, controller).summary


@pytest.mark.parametrize("controller", ["lqr", "ddp"])
def test_one_link_balances_15_and_falls_at_17_5(controller):
    assert not summary("one_link", 15.0, controller).falls
    assert summary("one_link", 17.5, controller).falls


def test_one_link_lqr_saturates_from_10():
    assert not summary("one_link", 7.5, "lqr").ankle_saturated
    assert summary("one_link", 10.0, "lqr").ankle_saturated


def test_two_link_saturation_at_10_for_both_controllers():
    for controller in ("lqr", "ddp"):
        assert not summary("two_link", 7.5, controller).ankle_saturated
        assert summary("two_link", 10.0, controller).ankle_saturated


def test_two_link_ankle_strategy_up_to_15():
    s = summary("two_link", 15.0)
    assert not s.falls and s.strategy == "ankle"
    ankle, hip = s.joints.index("ankle"), s.joints.index("hip")
    assert s.q_max[ankle] <= 1e-9  # the ankle angle is entirely negative
    assert abs(s.q_min[hip]) < 0.1  # the hip moves little
    assert s.tau0[hip] > 0  # hip torque small and first positive (C6)


def test_two_link_hip_strategy_from_17_5():
    s = summary("two_link", 17.5)
    assert not s.falls and s.strategy == "hip"
    assert s.q_max[0] > 0  # the ankle moves positive
    assert s.tau0[1] < 0  # hip torque first negative (C6)


def test_two_link_lqr_falls_at_20_where_ddp_balances():
    assert summary("two_link", 20.0, "lqr").falls
    assert not summary("two_link", 20.0, "ddp").falls


def test_two_link_25_forward_is_a_deep_hip_strategy():
    run = run_push(load_body("two_link"), 25.0, "ddp")
    s, q = run.summary, run.simulation.q
    assert not s.falls and s.strategy == "hip"
    assert s.q_min[1] < -1.3  # the hip flexes past 1.3 rad
    first_ankle_move = q[np.argmax(np.abs(q[:, 0]) > 1e-3), 0]
    assert first_ankle_move > 0  # the ankle first rotates positive
    assert s.tau0[1] < -200  # the hip torque starts strongly negative
    assert s.tau_peak[0] == pytest.approx(70.0)  # ankle saturated at its limit


def test_two_link_backward_balances_at_17_5():
    s = summary("two_link", -17.5)
    assert not s.falls
    assert s.q_max[1] <= 0.1 + 1e-9  # the hip stays within its 0.1 rad backward limit


@pytest.mark.slow
def test_two_link_backward_falls_at_20():
    assert summary("two_link", -20.0).falls
