"""``solve_push`` on two processes (``pinbal.control.solve_pool``) finds the serial plan, bit for bit; the
pool's workers return their members in order, pass their errors on (a dead worker's as a PinbalError)
and stop with the ladder."""
from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pinbal.control.optimize import lqr_guess, lqr_plan_guess, solve_push
from pinbal.control.problem import BalanceProblem
from pinbal.control.solve_pool import SHARE_AFTER, solve_pool
from pinbal.errors import PinbalError
from pinbal.model.body import load_body
from pinbal.solvers.augmented_lagrangian import DEFAULTS, solve_constrained
from pinbal.solvers.boxddp import Guess

PENALTY_START = DEFAULTS.penalty_start

FIELDS = ("xs", "us", "K", "multipliers")


def identical(a, b) -> bool:
    return all(np.array_equal(getattr(a, name), getattr(b, name)) for name in FIELDS) and a.cost == b.cost


@pytest.mark.parametrize("body_name, foot, push", [
    ("four_link", 0.5, 10.0),  # five screens, three refines, the polish's two first steps
    ("two_link", 0.5, 17.5),  # the hip strategy: a rung that falls, halved
])
def test_two_processes_find_the_serial_plan_bit_for_bit(body_name, foot, push):
    body = load_body(body_name, foot)
    serial, shared = solve_push(body, push), solve_push(body, push, jobs=2)
    assert identical(serial.solution, shared.solution)
    assert (serial.seed, serial.solves) == (shared.seed, shared.solves)


def test_the_workers_members_come_back_in_order_as_solved_alone():
    body = load_body("two_link")
    problem = BalanceProblem(body, 12.5)
    guesses = [lqr_guess(problem), lqr_plan_guess(problem), lqr_plan_guess(problem), lqr_guess(problem)]
    penalties = [PENALTY_START, PENALTY_START, 1e3, 1e2]
    with solve_pool(body, 3) as pool:
        pool.sharing = True  # from the first batch
        shared = pool.solves(problem, guesses, [None] * 4, penalties, 40, [None] * 4)
    alone = [solve_constrained(problem, g, None, p, max_iterations=40) for g, p in zip(guesses, penalties)]
    assert all(identical(a, b) for a, b in zip(alone, shared))
    assert len({a.cost for a in alone}) > 1  # the members differ, so an order mix-up would show


def test_a_workers_error_reaches_the_caller():
    body = load_body("two_link")
    problem = BalanceProblem(body, 5.0)
    bad = Guess(us=np.zeros((3, 2)))  # the wrong horizon: the solve raises
    with pytest.raises(ValueError) as alone:
        solve_constrained(problem, bad, None, PENALTY_START, max_iterations=10)
    with solve_pool(body, 2) as pool:
        pool.sharing = True
        with pytest.raises(ValueError) as shared:  # the last member is a worker's
            pool.solves(problem, [lqr_guess(problem), bad], [None] * 2, [PENALTY_START] * 2, 10, [None] * 2)
        assert str(shared.value) == str(alone.value)
        with pytest.raises(ValueError, match="body its workers were forked with"):
            other = BalanceProblem(load_body("one_link"), 5.0)
            pool.solves(other, [lqr_guess(other)] * 2, [None] * 2, [PENALTY_START] * 2, 10, [None] * 2)


def test_a_worker_that_dies_ends_the_batch_with_a_pinbal_error():
    body = load_body("two_link", 0.5)
    problem = BalanceProblem(body, 20.0)
    guesses = [lqr_plan_guess(problem)] * 2  # 500 iterations that never meet the bounds: seconds each
    with solve_pool(body, 2) as pool:
        pool.sharing = True

        def kill_the_worker():
            deadline = time.monotonic() + 30
            while not multiprocessing.active_children() and time.monotonic() < deadline:
                time.sleep(0.01)
            time.sleep(0.2)
            for worker in multiprocessing.active_children():
                os.kill(worker.pid, signal.SIGKILL)
        killer = threading.Thread(target=kill_the_worker)
        killer.start()
        with pytest.raises(PinbalError, match="worker process of --jobs died"):
            pool.solves(problem, guesses, [None] * 2, [PENALTY_START] * 2, 500, [None] * 2)
        killer.join()


def test_the_workers_stop_when_the_ladder_raises():
    body = load_body("one_link")
    problem = BalanceProblem(body, 2.5)
    with pytest.raises(KeyboardInterrupt):
        with solve_pool(body, 2) as pool:
            pool.sharing = True
            pool.solves(problem, [lqr_guess(problem)] * 2, [None] * 2, [PENALTY_START] * 2, 5, [None] * 2)
            workers = multiprocessing.active_children()  # forked at the first batch
            assert workers
            raise KeyboardInterrupt
    assert not any(worker.is_alive() for worker in workers)


def test_a_batch_is_shared_from_the_member_that_finds_it_past_share_after():
    body = load_body("four_link", 0.5)
    small, large = BalanceProblem(body, 2.5), BalanceProblem(body, 10.0)
    penalties = [PENALTY_START, 1e2, 1e3, PENALTY_START, 1e2, 1e3]
    with solve_pool(body, 2) as pool:
        pool.solves(small, [lqr_guess(small)] * 2, [None] * 2, [PENALTY_START] * 2, 1, [None] * 2)
        assert not pool.sharing and not multiprocessing.active_children()  # milliseconds: kept here
        started, served = time.perf_counter(), []
        shared = pool.solves(large, [lqr_plan_guess(large)] * 6, [None] * 6, penalties, 30,
                             [lambda i, c, b=b: served.append(b) for b in range(6)])
        assert time.perf_counter() - started > SHARE_AFTER and pool.sharing
        assert multiprocessing.active_children()  # forked within the batch: its last members went to the worker
        assert 0 in served and 5 not in served  # this process took the front, with its callbacks
    alone = [solve_constrained(large, lqr_plan_guess(large), None, penalty, max_iterations=30) for penalty in penalties]
    for ours, reference in zip(shared, alone):
        assert ours.cost == reference.cost and np.array_equal(ours.xs, reference.xs)


def test_one_job_is_no_pool_and_zero_is_refused():
    body = load_body("one_link")
    with solve_pool(body, 1) as pool:
        assert pool is None
    with pytest.raises(ValueError, match="at least 1"):
        with solve_pool(body, 0):
            pass


FIRST_BATCH = """
import multiprocessing
from pinbal.model.body import load_body
from pinbal.control.optimize import lqr_guess
from pinbal.control.problem import BalanceProblem
from pinbal.control.solve_pool import solve_pool
from pinbal.solvers.augmented_lagrangian import DEFAULTS
PENALTY_START = DEFAULTS.penalty_start
body = load_body("one_link")
problem = BalanceProblem(body, 2.5)
with solve_pool(body, 2) as pool:
    pool.solves(problem, [lqr_guess(problem)] * 3, [None] * 3, [PENALTY_START] * 3, 5, [None] * 3)
    print(pool.sharing, len(multiprocessing.active_children()))
"""


def test_the_first_solve_of_a_process_loading_the_kernels_does_not_make_its_batch_shared():
    """A new process's first solve loads numba's cached kernels (0.1-0.2 s, past SHARE_AFTER); the
    batch of a small push stays in the process all the same: no worker forked."""
    shown = subprocess.run([sys.executable, "-c", FIRST_BATCH], capture_output=True, text=True, check=True,
                           cwd=Path(__file__).parent.parent)
    assert shown.stdout.split() == ["False", "0"]
