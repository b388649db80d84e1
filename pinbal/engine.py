"""Where independent tasks run: in this process, in a local process pool, or on Ray.

An engine has one job: ``engine.map(function, arguments)`` calls ``function(*args)`` for every
tuple of ``arguments`` and returns the results in the order of ``arguments``, whatever order the
tasks finish in (``on_result`` is called with each result as it arrives, for progress).
``engine.put(value)`` is the handle to pass as an argument instead of a large value that several
tasks share: a reference into Ray's object store (Ray resolves it in the worker), the value itself
elsewhere. ``function`` must be a module-level function (workers import it by name).

``with engine.events(on_event) as report:`` is the channel from the tasks back to the caller, for
progress: ``report`` is passed to tasks as an argument (and on to their subtasks), and every
``report(event)`` there calls ``on_event(event)`` in the caller's thread -- at once in the
caller's process (the serial engine, or the caller reporting itself), else while ``map`` waits,
and always before ``map`` hands over the result of the task that sent it. Events are small
picklable values; they never change a result.

Tasks are pure functions of their arguments and every worker computes with one BLAS thread
(``threadpoolctl``), so a result does not depend on the engine nor on the number of workers.

- ``SerialEngine``: in this process, one task after the other (``report`` is ``on_event`` itself);
- ``PoolEngine(workers)``: a ``ProcessPoolExecutor``; its workers ignore Ctrl-C (the parent stops
  them), die on SIGTERM, and exit within a second when the parent is killed outright. Events go
  through a pipe the workers inherit (a ``multiprocessing.SimpleQueue``: no extra process);
- ``RayEngine(workers, address)``: Ray tasks of one CPU each, on a local Ray started here
  (``workers`` CPUs) or on the cluster at ``address``. Ray is imported only by this engine
  (``pip install "pinbal[ray]"``). Events go to a Ray actor the caller empties as it waits.

``stop()`` ends the running tasks at once (the pool's workers killed; Ray's tasks cancelled and
a Ray started here shut down): what they had not returned is lost, what was written stays.
``close()`` releases the workers after a normal end; ``running(engine, cache)`` does both: the
engine stopped on an interrupt (and the temporary files under ``cache`` deleted), closed at the
end. ``nested()`` is the engine a task running on this engine gives its own subtasks: serial
inside a pool worker, Ray inside a Ray task.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from threadpoolctl import threadpool_limits

from pinbal.errors import InputError, Terminated
from pinbal.files import remove_partial_files

ENGINES = ("local", "ray")
POLL = 0.1  # s, how often a waiting map delivers the events of the pool's tasks


class Engine:
    """The interface (module docstring); the base runs nothing itself."""

    def map(self, function: Callable, arguments: Sequence[tuple], on_result: Callable | None = None) -> list:
        """[function(*args) for args in arguments], each task on this engine."""
        raise NotImplementedError

    def put(self, value: Any) -> Any:
        """A handle on ``value`` to pass to several tasks: the value itself."""
        return value

    @contextmanager
    def events(self, on_event: Callable[[Any], None]) -> Iterator[Callable[[Any], None]]:
        """Within: ``report``, for the tasks of this engine, delivering to ``on_event`` (module
        docstring); here the tasks run in the caller's thread, so ``report`` is ``on_event``."""
        yield on_event

    def nested(self) -> Engine:
        """The engine of a task's own subtasks: serial, in the task's process."""
        return SerialEngine()

    def stop(self) -> None:
        """End the running tasks at once: nothing runs outside the caller's thread."""

    def close(self) -> None:
        """Release the workers: there are none."""


class SerialEngine(Engine):
    """The tasks in this process, in order."""

    def map(self, function: Callable, arguments: Sequence[tuple], on_result: Callable | None = None) -> list:
        """[function(*args) for args in arguments], one BLAS thread."""
        results = []
        with threadpool_limits(1):
            for args in arguments:
                results.append(function(*args))
                if on_result is not None:
                    on_result(results[-1])
        return results


SERIAL = SerialEngine()


def _start_worker(events: multiprocessing.SimpleQueue) -> None:
    """In a pool worker: ``behave_as_worker``, and send the tasks' events to ``events``."""
    global _worker_events
    _worker_events = events
    behave_as_worker()


def behave_as_worker() -> None:
    """In a worker process (this module's pool, ``pinbal.control.solve_pool``): leave interrupts to the
    parent (ignore Ctrl-C, which the terminal sends to the whole process group; die at once on the
    parent's SIGTERM, not through the handler inherited by fork), exit when the parent dies without
    stopping us (SIGKILL), compute with one BLAS thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()
    threadpool_limits(1)


@contextmanager
def interrupts_held() -> Iterator[None]:
    """Ctrl-C and SIGTERM held back in the block and raised as it ends. A process pool forks its
    workers at its first task: an interrupt between a fork and the pool's record of the child
    leaves a worker that no ``stop_executor`` reaches and that the interpreter waits for at exit
    (``pinbal solve --jobs 2`` hung after Ctrl-C, seen once in CI). A worker forked in the block,
    before its initializer runs, does as a worker does (``behave_as_worker``): ignores Ctrl-C, ends
    on SIGTERM. Outside the main thread (no signal handlers there) the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    parent, held = os.getpid(), []

    def hold(number: int, _frame) -> None:
        if os.getpid() != parent:
            if number == signal.SIGTERM:
                os._exit(128 + number)
            return
        held.append(number)
    previous = {number: signal.signal(number, hold) for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
        if held:
            signal.raise_signal(held[0])


def _exit_with_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(1)


_worker_events = None  # in a pool worker: the queue of its pool's events (_start_worker)


class _Report:
    """``report``: in the caller's process ``on_event`` itself; pickled into a task, the engine's
    channel (``send``), which carries the event to the caller."""

    def __init__(self, on_event: Callable[[Any], None]):
        self.on_event: Callable[[Any], None] | None = on_event

    def __getstate__(self) -> dict:
        return {**self.__dict__, "on_event": None}  # the caller's function stays with the caller

    def __call__(self, event: Any) -> None:
        if self.on_event is not None:
            self.on_event(event)
        else:
            self.send(event)

    def send(self, event: Any) -> None:
        raise NotImplementedError


class _PoolReport(_Report):
    """In a pool worker: the event onto the queue the worker inherited. A small event is one write
    to a pipe, below PIPE_BUF: it is atomic, even when the worker is killed."""

    def send(self, event: Any) -> None:
        _worker_events.put(event)


class PoolEngine(Engine):
    """The tasks in a pool of ``workers`` processes."""

    def __init__(self, workers: int):
        self.queue = multiprocessing.SimpleQueue()
        self.on_event: Callable[[Any], None] | None = None
        self.pool = ProcessPoolExecutor(workers, initializer=_start_worker, initargs=(self.queue,))

    @contextmanager
    def events(self, on_event: Callable[[Any], None]) -> Iterator[Callable[[Any], None]]:
        """Within: ``report`` for the pool's tasks; their events reach ``on_event`` while ``map`` waits."""
        self.on_event = on_event
        try:
            yield _PoolReport(on_event)
        finally:
            self.on_event = None

    def map(self, function: Callable, arguments: Sequence[tuple], on_result: Callable | None = None) -> list:
        """[function(*args) for args in arguments], the tasks queued on the pool at once; every POLL
        seconds the events sent so far delivered, a finished task's before its result."""
        with interrupts_held():  # the first task forks the workers
            futures = [self.pool.submit(function, *args) for args in arguments]
        waiting = set(futures)
        while waiting:
            done, waiting = wait(waiting, timeout=POLL, return_when=FIRST_COMPLETED)
            self._deliver()
            for future in done:
                if on_result is not None:
                    on_result(future.result())
        return [future.result() for future in futures]

    def _deliver(self) -> None:
        """The queued events to ``on_event`` (dropped outside ``events``: a full pipe would block the workers)."""
        while not self.queue.empty():
            event = self.queue.get()
            if self.on_event is not None:
                self.on_event(event)

    def stop(self) -> None:
        """Cancel the queued tasks and kill the running ones (``stop_executor``)."""
        stop_executor(self.pool)
        self.queue.close()

    def close(self) -> None:
        """Shut the pool down."""
        self.pool.shutdown()
        self.queue.close()


def stop_executor(pool: ProcessPoolExecutor) -> None:
    """Cancel a process pool's queued tasks and kill its running ones (left alone, the pool would
    wait for them)."""
    workers = list(pool._processes.values())  # no public handle on them before Python 3.14
    manager, results = pool._executor_manager_thread, pool._result_queue
    pool.shutdown(wait=False, cancel_futures=True)
    for worker in workers:
        worker.terminate()
    for worker in workers:
        worker.join()
    if manager is not None:  # else its exit races the interpreter's (EBADF on its wake-up pipe)
        manager.join(timeout=1)
        if manager.is_alive():  # reading a result that a killed worker left half-sent, it would wait
            results._writer.close()  # forever (and the interpreter's exit for it): end the pipe
            manager.join(timeout=5)


@contextmanager
def _in_folder(folder: Path) -> Iterator[None]:
    """Ray puts the driver's working folder first on its workers' sys.path: started from a folder
    holding another pinbal (a checkout), they would import that one. From the folder holding the
    driver's own pinbal, they import the driver's."""
    previous = os.getcwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(previous)


def _in_ray_worker(function: Callable, *args):
    """A Ray task: ``function(*args)``, the worker's BLAS limited to one thread on its first task."""
    global _one_blas_thread
    if _one_blas_thread is None:
        _one_blas_thread = threadpool_limits(1)
    return function(*args)


_one_blas_thread = None  # a Ray worker's BLAS limit, kept for the worker's life


class _EventBox:
    """A Ray actor: the events of the tasks, until the caller takes them."""

    def __init__(self):
        self.events: list = []

    def put(self, event: Any) -> None:
        self.events.append(event)

    def take(self) -> list:
        """The events put since the last take, in the order they came."""
        events, self.events = self.events, []
        return events


class _RayReport(_Report):
    """In a Ray task: the event into the caller's ``_EventBox``, waited for, so it is there before
    the task's result is."""

    def __init__(self, on_event: Callable[[Any], None], box):
        super().__init__(on_event)
        self.box = box

    def send(self, event: Any) -> None:
        import ray  # in a Ray worker, where it is imported already

        ray.get(self.box.put.remote(event))


class RayEngine(Engine):
    """The tasks as Ray tasks of one CPU each, on a Ray started here or on the cluster at ``address``.

    Constructed inside a Ray task (``nested``), it uses the Ray that runs the task."""

    def __init__(self, workers: int | None = None, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise InputError('the ray engine needs Ray: pip install "pinbal[ray]"') from None
        self.ray = ray
        self.owned = not ray.is_initialized()
        if self.owned:
            # Ray's workers run at nice 15 by default: on a shared machine they would starve, where the
            # pool's run at the caller's priority
            options = ({"num_cpus": workers, "_system_config": {"worker_niceness": 0}} if address is None
                       else {"address": address})
            with _in_folder(Path(__file__).resolve().parent.parent):
                ray.init(include_dashboard=False, log_to_driver=False, configure_logging=False, **options)
        self.task = ray.remote(num_cpus=1)(_in_ray_worker)
        self.pending: list = []
        self.box = None  # the _EventBox within events()
        self.on_event: Callable[[Any], None] | None = None

    @contextmanager
    def events(self, on_event: Callable[[Any], None]) -> Iterator[Callable[[Any], None]]:
        """Within: ``report`` for the Ray tasks (and their subtasks); their events reach ``on_event``
        while ``map`` waits. The actor takes no CPU from the tasks and is killed at the end."""
        self.box, self.on_event = self.ray.remote(num_cpus=0)(_EventBox).remote(), on_event
        try:
            yield _RayReport(on_event, self.box)
        finally:
            if self.ray.is_initialized():  # stop() may have shut it down
                self.ray.kill(self.box)
            self.box = self.on_event = None

    def map(self, function: Callable, arguments: Sequence[tuple], on_result: Callable | None = None) -> list:
        """[function(*args) for args in arguments], all submitted at once as Ray tasks; within
        ``events``, the events sent so far delivered as they wait, a finished task's before its result."""
        refs = [self.task.remote(function, *args) for args in arguments]
        self.pending += refs
        waiting = refs if on_result is not None or self.box is not None else []
        while waiting:  # the finished ones every half second (one ray.wait per task is slow)
            done, waiting = self.ray.wait(waiting, num_returns=len(waiting), timeout=0.5)
            for event in self.ray.get(self.box.take.remote()) if self.box is not None else []:
                self.on_event(event)
            for result in self.ray.get(done):
                if on_result is not None:
                    on_result(result)
        results = self.ray.get(refs)
        finished = set(refs)
        self.pending = [ref for ref in self.pending if ref not in finished]
        return results

    def put(self, value: Any) -> Any:
        """A reference into Ray's object store, resolved in the task that receives it."""
        return self.ray.put(value)

    def nested(self) -> Engine:
        """Ray again: a Ray task's subtasks are Ray tasks."""
        return _NestedRay()

    def stop(self) -> None:
        """Cancel every task submitted here (and the tasks they submitted); shut down a Ray started here."""
        for ref in self.pending:
            self.ray.cancel(ref, force=True)
        self.pending = []
        self.close()

    def close(self) -> None:
        """Shut down a Ray started here (one at ``address`` stays up)."""
        if self.owned and self.ray.is_initialized():
            self.ray.shutdown()


class _NestedRay:
    """A picklable stand-in for the RayEngine of a task's subtasks, made in the worker on first use."""

    def __getattr__(self, name: str):
        engine = self.__dict__.get("engine")
        if engine is None:
            engine = self.__dict__["engine"] = RayEngine()
        return getattr(engine, name)

    def __getstate__(self) -> dict:
        return {}

    def __setstate__(self, state: dict) -> None:
        """Nothing: the worker makes its own RayEngine."""


def make_engine(name: str, workers: int, address: str | None = None):
    """The engine ``name`` (ENGINES) with ``workers`` workers (on a Ray started here); ``local``
    with one worker is serial, in this process."""
    if name not in ENGINES:
        raise InputError(f"engine '{name}' is not one of {', '.join(ENGINES)}")
    if address is not None and name != "ray":
        raise InputError("--address needs --engine ray")
    if name == "ray":
        return RayEngine(workers, address)
    return SerialEngine() if workers == 1 else PoolEngine(workers)


@contextmanager
def running(engine: Engine, cache: Path) -> Iterator[Engine]:
    """``engine`` within: on an interrupt (Ctrl-C, SIGTERM) its tasks stopped at once and the
    temporary files of ``atomic_write`` under ``cache`` deleted; closed at the end."""
    try:
        yield engine
    except (KeyboardInterrupt, Terminated):
        engine.stop()
        remove_partial_files(cache)
        raise
    finally:
        engine.close()
