"""A rung's independent solves shared between this process and forked workers (``--jobs``).

The screens of a rung and its refines (``pinbal.control.optimize.warm_solves``) are independent
constrained solves of one problem. A SolvePool of J - 1 forked workers and this process take
them one member at a time: this process from the front of the list, with the members' callbacks
(the live line goes on), each worker from the back, handed the next one as it returns one (the
future's callback), so no core waits while members remain. A member solved alone
(``solve_constrained``) returns what it returns in its batch (``solve_constrained_batch``), so
the ladder's plans are the serial ones, bit for bit.

Members are shared once a batch has taken SHARE_AFTER: until then this process solves them one
after another, and from the member that finds its batch past SHARE_AFTER on, the rest of that
batch and every later batch are shared. A small push's solves last milliseconds: the fork (about
10 ms, and as much again while both processes copy the pages they write) and each member's
transfer (about 2 ms) would cost more than they save; the process's first solve, which also loads
numba's cached kernels, is not counted. The first costly batch comes suddenly (on
the two-link body with the half foot, a 3 s refine right after rungs of 0.05 s; on the four-link
body, the first rung's screens), so the test is by member within a batch, not by rung. Measured
over the 120 pushes of ``bench/one_push.py --jobs 2``: SHARE_AFTER 0.05 s against 0.1 s, 165 s
against 168 s in all, the four-link full foot's median 0.91 s against 1.02 s; pushes of
0.2-0.9 s on the two-link body up to 0.08 s slower.

The workers are forked once, with the body in their memory; each rebuilds a member's problem from
its push, settings and start state (``BalanceProblem``: the same arithmetic). They behave as the
engine's workers (``pinbal.engine.behave_as_worker``): Ctrl-C is this process's, which terminates
them, and they exit when it is killed. A worker that dies (killed, out of memory) ends the solve
with a PinbalError that says so. Fork is Linux's start method; elsewhere, and with J = 1,
``solve_pool`` gives no pool and the solves stay in this process.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import sys
import threading
import time
from collections import deque
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Iterator

import numpy as np

from pinbal.control.problem import BalanceProblem
from pinbal.engine import behave_as_worker, interrupts_held, stop_executor
from pinbal.errors import PinbalError
from pinbal.model.body import Body
from pinbal.settings import BalanceSettings
from pinbal.solvers.augmented_lagrangian import ConstrainedSolution, solve_constrained
from pinbal.solvers.boxddp import Callback, Guess

SHARE_AFTER = 0.05  # s: a batch is shared from the member at which it has taken longer (module docstring)
_WORKER: dict = {}  # a worker's body and its last problem
_loaded = False  # whether a SolvePool of this process has solved (the first solve loads numba's kernels, if nothing did before)


def _adopt(body: Body) -> None:
    """A worker's start: ``behave_as_worker`` (Ctrl-C left to the parent, exit with it), keep the body."""
    behave_as_worker()
    _WORKER["body"] = body


def _solve_member(push: float, settings: BalanceSettings, x0: np.ndarray, guess: Guess, multipliers, penalty: float | None,
                  iterations: int) -> ConstrainedSolution:
    """One member in a worker, its problem rebuilt (and kept for the rung's next members)."""
    problem = _WORKER.get("problem")
    if problem is None or problem.push != push or problem.settings != settings or not np.array_equal(problem.x0, x0):
        problem = _WORKER["problem"] = BalanceProblem(_WORKER["body"], push, settings, start=x0)
    return solve_constrained(problem, guess, multipliers, penalty, max_iterations=iterations)


class SolvePool:
    """``workers`` forked processes that solve members of this process's batches beside it,
    forked at the first batch shared; ``sharing``: whether batches are shared now (module
    docstring; True from the start shares every batch)."""

    def __init__(self, body: Body, workers: int):
        self.body, self.workers, self._pool, self.sharing = body, workers, None, False

    def solves(self, problem: BalanceProblem, guesses: list[Guess], multipliers: list, penalties: list[float | None],
               iterations: int, callbacks: list[Callback | None]) -> list[ConstrainedSolution]:
        """``solve_constrained`` of every member b (guesses[b], multipliers[b], penalties[b],
        callbacks[b]; the workers' members without their callbacks), in order: in this process,
        one after another, until a batch has taken SHARE_AFTER; that batch's remaining members and
        every later batch are shared."""
        if problem.body is not self.body:
            raise ValueError("a SolvePool solves problems of the body its workers were forked with")
        global _loaded
        if self.sharing:
            return self._shared(problem, guesses, multipliers, penalties, iterations, callbacks)
        started, results = time.perf_counter(), []
        for index in range(len(guesses)):
            if time.perf_counter() - started > SHARE_AFTER:  # the batch is costly: share its other members
                self.sharing = True
                return results + self._shared(problem, guesses[index:], multipliers[index:], penalties[index:],
                                              iterations, callbacks[index:])
            results.append(solve_constrained(problem, guesses[index], multipliers[index], penalties[index],
                                             max_iterations=iterations, callback=callbacks[index]))
            if not _loaded:  # numba's loading (0.1-0.2 s) is the process's, not the batch's: not counted
                _loaded, started = True, time.perf_counter()
        self.sharing = time.perf_counter() - started > SHARE_AFTER
        return results

    def _shared(self, problem: BalanceProblem, guesses: list[Guess], multipliers: list, penalties: list[float | None],
                iterations: int, callbacks: list[Callback | None]) -> list[ConstrainedSolution]:
        """The batch's members taken one at a time by this process and the workers (module docstring)."""
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.workers, multiprocessing.get_context("fork"), initializer=_adopt,
                                             initargs=(self.body,))
        results: list = [None] * len(guesses)
        front = deque(range(len(guesses)))
        change = threading.Condition()  # guards front and state; notified as a worker's member ends
        state = {"busy": 0, "error": None}

        def hand_out() -> None:  # under ``change``: the last member left, to a worker
            index = front.pop()
            state["busy"] += 1
            self._pool.submit(_solve_member, problem.push, problem.settings, problem.x0, guesses[index],
                              multipliers[index], penalties[index], iterations).add_done_callback(
                lambda future, index=index: returned(index, future))

        def returned(index: int, future: Future) -> None:  # in the executor's thread (``change`` is re-entrant)
            with change:
                state["busy"] -= 1
                if future.exception() is not None:
                    state["error"] = future.exception()
                else:
                    results[index] = future.result()
                    if front and state["error"] is None:
                        hand_out()
                change.notify_all()

        with interrupts_held(), change:  # the first batch's first member forks the workers
            for _ in range(min(self.workers, len(front) - 1)):  # this process keeps the first member
                hand_out()
        try:
            while True:
                with change:
                    if not front or state["error"] is not None:
                        break
                    index = front.popleft()
                results[index] = solve_constrained(problem, guesses[index], multipliers[index], penalties[index],
                                                   max_iterations=iterations, callback=callbacks[index])
        except BaseException:  # this process's member raised: hand the workers nothing more of the batch
            with change:
                front.clear()
            raise
        with change:
            change.wait_for(lambda: state["busy"] == 0)
        if isinstance(state["error"], BrokenProcessPool):
            raise PinbalError(f"a worker process of --jobs died ({state['error']}); run with --jobs 1 to solve "
                              "in one process") from state["error"]
        if state["error"] is not None:
            raise state["error"]
        return results

    def close(self) -> None:
        """Let the workers finish and exit."""
        if self._pool is not None:
            self._pool.shutdown()

    def terminate(self) -> None:
        """Stop the workers at once (their members' results are lost)."""
        if self._pool is not None:
            stop_executor(self._pool)


@contextlib.contextmanager
def solve_pool(body: Body, jobs: int) -> Iterator[SolvePool | None]:
    """A SolvePool of jobs - 1 workers for the body's ladder (None for jobs 1 or without fork):
    closed after the ladder, terminated if it raises (Ctrl-C included)."""
    if jobs < 1:
        raise ValueError(f"jobs must be at least 1, not {jobs}")
    if jobs == 1 or not sys.platform.startswith("linux"):
        yield None
        return
    pool = SolvePool(body, jobs - 1)
    try:
        yield pool
    except BaseException:
        pool.terminate()
        raise
    pool.close()
