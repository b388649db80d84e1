"""The solvers' contract with a problem is declared (``pinbal.solvers.boxddp.Problem`` and
``pinbal.solvers.augmented_lagrangian.ConstrainedProblem``): the solvers use nothing of a problem
that these classes do not declare, never look for a hook by name (hasattr, getattr), and pinbal's
problems and the augmented-Lagrangian wrapper are such problems."""
from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from pinbal.control.problem import BalanceProblem
from pinbal.model.body import load_body
from pinbal.settings import BalanceSettings
from pinbal.solvers.augmented_lagrangian import ConstrainedProblem, _Augmented
from pinbal.solvers.boxddp import Problem

SOLVERS = sorted((Path(__file__).resolve().parent.parent / "solvers").glob("*.py"))
DATA = ("x0", "horizon", "u_lower", "u_upper")


def calls_to(name: str) -> list[tuple[str, ast.Call]]:
    """Every call of the builtin ``name`` in solvers/, with its file's name."""
    return [(path.name, node) for path in SOLVERS for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == name]


def test_the_solvers_never_look_for_an_attribute_of_a_problem_by_name():
    """No hasattr at all; getattr only over the fields of the solvers' own dataclasses (``f.name``)."""
    assert [(file, ast.unparse(call)) for file, call in calls_to("hasattr")] == []
    by_name = [(file, ast.unparse(call)) for file, call in calls_to("getattr")
               if ast.unparse(call.args[1]) != "f.name" or "problem" in ast.unparse(call.args[0])]
    assert by_name == []
    for path in SOLVERS:
        text = path.read_text()
        assert "hasattr(problem" not in text and "getattr(problem" not in text, path.name


def used_on_problems() -> set[str]:
    """The attributes the solvers read of a problem: of every name ``problem`` and of
    ``self.problem`` (the augmented-Lagrangian wrapper's problem)."""
    used = set()
    for path in SOLVERS:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and ast.unparse(node.value) in ("problem", "self.problem"):
                used.add(node.attr)
    return used


def test_everything_the_solvers_use_of_a_problem_is_declared():
    declared = set(DATA) | {name for name in dir(ConstrainedProblem) if not name.startswith("_")}
    used = used_on_problems()
    assert {"step", "cost", "derivatives", "closed_loop_rollout", "control_constraint", "steps",
            "constraints", "batch_derivatives"} <= used  # the walk sees the hooks
    assert used <= declared, used - declared


@pytest.fixture(scope="module", params=["box", "contact"])
def balance_problem(request):
    return BalanceProblem(load_body("two_link"), 10.0, BalanceSettings(horizon=0.5, support=request.param))


def assert_keeps_the_contract(problem: Problem) -> None:
    """The data, and every hook's answer of the declared shape."""
    for name in DATA:
        assert getattr(problem, name) is not None, name
    n, nx, nu = problem.horizon, len(problem.x0), len(problem.u_lower)
    us = np.zeros((n, nu))
    xs, rolled = problem.closed_loop_rollout(us, None, None, None)
    assert xs.shape == (n + 1, nx) and rolled.shape == (n, nu)
    assert problem.steps(xs[:-1], rolled).shape == (n, nx)
    np.testing.assert_allclose(problem.steps(xs[:-1], rolled), xs[1:], rtol=1e-12, atol=1e-12)  # no gaps
    d = problem.derivatives(xs, rolled)
    assert d.fx.shape == (n, nx, nx) and d.fu.shape == (n, nx, nu)
    assert np.isfinite(problem.cost(xs, rolled))


def test_the_balance_problems_are_constrained_problems(balance_problem):
    problem = balance_problem
    assert isinstance(problem, ConstrainedProblem) and isinstance(problem, Problem)
    assert_keeps_the_contract(problem)
    rows = problem.control_constraint(problem.x0)
    assert (rows is None) is (problem.contact is None)
    xs, us = problem.closed_loop_rollout(np.zeros((problem.horizon, problem.body.nq)), None, None, None)
    c = problem.constraints(xs, us)
    np.testing.assert_array_equal(problem.batch_constraints(xs[None], us[None])[0], c)
    assert problem.batch_cost(xs[None], us[None])[0] == problem.cost(xs, us)


def test_the_augmented_lagrangian_wrapper_is_a_problem_with_the_problems_hooks(balance_problem):
    problem = balance_problem
    c = problem.constraints(np.zeros((problem.horizon + 1, len(problem.x0))),
                            np.zeros((problem.horizon, problem.body.nq)))
    augmented = _Augmented(problem, np.zeros(c.shape), 10.0)
    assert isinstance(augmented, Problem)
    assert_keeps_the_contract(augmented)
    us = np.zeros((problem.horizon, problem.body.nq))
    for ours, theirs in zip(augmented.closed_loop_rollout(us, None, None, None),
                            problem.closed_loop_rollout(us, None, None, None)):
        np.testing.assert_array_equal(ours, theirs)
    rows, theirs = augmented.control_constraint(problem.x0), problem.control_constraint(problem.x0)
    assert (rows is None and theirs is None) or all(np.array_equal(a, b) for a, b in zip(rows, theirs))


def test_a_problem_must_define_its_dynamics_cost_and_derivatives():
    bare = Problem()
    for call in (lambda: bare.step(None, None), lambda: bare.cost(None, None), lambda: bare.derivatives(None, None)):
        with pytest.raises(NotImplementedError):
            call()
    assert bare.control_constraint(np.zeros(2)) is None  # the default: no general control constraints
