"""pinbal's errors: one base class for pinbal's, specific solver errors raised where a numerical
method fails, each printed by the CLI as one line."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from pinbal.errors import InputError, PinbalError
from pinbal.solvers.errors import BoxQPNotSolved, NonFiniteInput, SolverError
from pinbal.solvers.qp import solve_box_qp_proxsuite


def test_input_errors_are_pinbal_errors_and_value_errors():
    assert issubclass(InputError, PinbalError) and issubclass(InputError, ValueError)


def test_a_box_qp_proxsuite_cannot_solve_raises_box_qp_not_solved():
    hessian = np.diag([1e-30, 1.0])  # a nearly flat direction with bounds out of reach: no precision in time
    with pytest.raises(BoxQPNotSolved, match="box QP not solved"):
        solve_box_qp_proxsuite(hessian, np.ones(2), np.full(2, -1e30), np.full(2, 1e30))


@pytest.mark.parametrize("bad", ["hessian", "gradient"])
def test_a_box_qp_with_nan_raises_non_finite_input(bad):
    hessian, gradient = np.eye(2), np.ones(2)
    (hessian if bad == "hessian" else gradient)[0] = np.nan
    with pytest.raises(NonFiniteInput):
        solve_box_qp_proxsuite(hessian, gradient, -np.ones(2), np.ones(2))
    assert issubclass(NonFiniteInput, SolverError) and issubclass(BoxQPNotSolved, SolverError)


def test_the_cli_prints_a_pinbal_error_as_one_line_with_status_2(tmp_path):
    result = subprocess.run([sys.executable, "-m", "pinbal.cli", "lqr", "--velocity-weight", "-1"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 2
    assert result.stderr.splitlines() == ["pinbal: error: velocity weight -1.0 must be finite and non-negative "
                                          "(a negative weight makes the criterion non-convex)"]
