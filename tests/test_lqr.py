"""The upright LQR: the Riccati equation's solution, solved once for the same linearisation."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.settings import DEFAULT


@pytest.mark.parametrize("name", ["one_link", "two_link", "four_link"])
def test_the_value_solves_the_riccati_equation_and_the_closed_loop_is_stable(name):
    lqr, criterion = (problem := BalanceProblem(load_body(name), 5.0)).lqr, problem.criterion
    A, B, P, G = lqr.A, lqr.B, lqr.P, lqr.gain
    Q, R = np.diag(criterion.state_weights), np.diag(criterion.torque_weights)
    residual = Q + A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) - P
    assert np.max(np.abs(residual)) <= 1e-9 * np.max(np.abs(P))
    assert np.allclose(G, np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A), rtol=1e-12, atol=0.0)
    assert np.max(np.abs(np.linalg.eigvals(A - B @ G))) < 1.0


def test_problems_of_the_same_body_and_settings_share_one_read_only_lqr():
    body = load_body("two_link")
    first, second = BalanceProblem(body, 5.0), BalanceProblem(body, -12.5, start=np.full(4, 0.01))
    assert second.lqr is first.lqr
    with pytest.raises(ValueError):
        first.lqr.P[0, 0] = 0.0


def test_other_settings_get_their_own_lqr():
    body = load_body("two_link")
    usual = BalanceProblem(body, 5.0).lqr
    heavier = BalanceProblem(body, 5.0, replace(DEFAULT, torque_weight=10 * DEFAULT.torque_weight))
    A, B = heavier.lqr.A, heavier.lqr.B
    criterion = heavier.criterion
    expected = solve_discrete_are(A, B, np.diag(criterion.state_weights), np.diag(criterion.torque_weights))
    assert not np.allclose(heavier.lqr.P, usual.P)
    assert np.allclose(heavier.lqr.P, 0.5 * (expected + expected.T), rtol=1e-12, atol=0.0)
