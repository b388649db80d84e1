"""Independent solves advanced in lockstep, their expensive work done together.

A member is a coroutine (a generator, as ``pinbal.solvers.boxddp.iterate``): it yields requests
(kind, problem, *arguments), receives each one's answer and returns its result. Every round,
the request of each unfinished member is answered, the requests of one group together, by one
call ``answer(kind, requests)`` -> answers (one a request, in order); a group is the requests
of equal ``group(kind, problem)`` (by default: the same kind for the same problem object). Each
member keeps its own state (iteration, regularisation, step size, stopping reason): it sees the
same answers as alone, so it follows the same path and returns the same result, whatever the
other members do, as long as ``answer`` gives each request the answer it would give it alone.
"""
from __future__ import annotations

from typing import Callable, Generator, Hashable

Member = Generator[tuple, object, object]


def same_problem(kind: str, problem) -> Hashable:
    """The default group of a request: its kind and its problem object."""
    return kind, id(problem)


def lockstep(members: list[Member], answer: Callable[[str, list[tuple]], list],
             group: Callable[[str, object], Hashable] = same_problem) -> list:
    """Run the members to their ends (module docstring); returns their results, in order."""
    results: list = [None] * len(members)
    requests: dict[int, tuple] = {}
    for index in range(len(members)):
        _advance(members, index, None, requests, results)
    while requests:
        groups: dict[Hashable, list[int]] = {}
        for index, (kind, problem, *_arguments) in requests.items():
            groups.setdefault(group(kind, problem), []).append(index)
        answers = {}
        for indices in groups.values():
            kind = requests[indices[0]][0]
            answers.update(zip(indices, answer(kind, [requests[index][1:] for index in indices])))
        for index, reply in answers.items():
            _advance(members, index, reply, requests, results)
    return results


def _advance(members: list[Member], index: int, reply, requests: dict, results: list) -> None:
    """Send member ``index`` its answer (None to start it): its next request, or its result."""
    try:
        requests[index] = members[index].send(reply)
    except StopIteration as stop:
        requests.pop(index, None)
        results[index] = stop.value
