"""BalanceSettings: one frozen object for a computation's settings; the velocity weight is the
body's (declared per built-in body, not guessed from a name); the quick reproduction's grid."""
from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from pinbal.control.problem import BalanceProblem
from pinbal.errors import InputError
from pinbal.model.body import BUILT_IN_BODIES, load_body, urdf_path_of
from pinbal.settings import BODY_SETTINGS, DEFAULT, QUICK, BalanceSettings
from pinbal.study.library import grid_pushes


def test_the_paper_penalises_velocities_on_the_four_link_body_only():
    weights = {name: BalanceProblem(load_body(name), 5.0).criterion.velocity_weight for name in BUILT_IN_BODIES}
    assert weights == {"one_link": 0.0, "two_link": 0.0, "four_link": 1.0}
    assert set(BODY_SETTINGS) == set(BUILT_IN_BODIES)


def test_a_urdf_file_named_like_a_built_in_body_is_not_that_body(tmp_path):
    copy = tmp_path / "four_link.urdf"
    shutil.copy(urdf_path_of("four_link"), copy)
    assert BalanceProblem(load_body(copy), 5.0).criterion.velocity_weight == 0.0
    assert BalanceProblem(load_body(copy), 5.0, BalanceSettings(velocity_weight=1.0)).criterion.velocity_weight == 1.0


def test_the_settings_reach_the_problem():
    settings = BalanceSettings(horizon=1.5, time_step=0.02, angle_weight=2.0, torque_weight=0.01, limit_margin=1e-3)
    body = load_body("two_link")
    problem = BalanceProblem(body, 5.0, settings)
    assert problem.horizon == 75 and problem.dt == 0.02
    np.testing.assert_allclose(problem.criterion.state_weights, [0.04, 0.04, 0.0, 0.0])
    np.testing.assert_allclose(problem.criterion.torque_weights, [2e-4, 2e-4])
    np.testing.assert_allclose(problem.q_upper, body.q_upper - 1e-3)


def test_settings_are_frozen_and_checked():
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULT.horizon = 6.0
    with pytest.raises(InputError, match="velocity weight -1"):
        BalanceSettings(velocity_weight=-1.0)
    with pytest.raises(InputError, match="horizon"):
        BalanceSettings(horizon=0.0)


def test_the_grids_of_the_paper_and_of_the_quick_reproduction():
    assert grid_pushes(1) == [2.5 * i for i in range(1, 11)]
    assert grid_pushes(-1, QUICK) == [-5.0, -10.0, -15.0, -17.5, -20.0]
