"""A trajectory library for one body, foot and push direction, and the policy built from it.

Library (the paper's "optimal trajectories from a grid of starting points ... information is
exchanged between trajectories"):

The counts and the grid are the library's ``pinbal.settings.BalanceSettings``.

1. The push grid ``step, 2 step, ..., max`` (with the direction's sign) is solved by the
   continuation ladder of ``pinbal.control.optimize.ladder_solutions``; every accepted rung (the grid
   pushes and any halving rungs in between) becomes a library trajectory.
2. Random starts: ``random_starts`` seeded states near the grid (the upright body just after a
   uniformly drawn push in the grid's range, plus normal noise of ANGLE_NOISE rad on the angles
   and VELOCITY_NOISE rad/s on the velocities), each solved from the policy of its nearest ladder
   trajectory (by push) and the LQR (``optimize.best_of``); the balanced ones join the library.
   The solves are independent tasks.
3. Exchange rounds: every start is re-solved by box-DDP warm-started from each of its NEIGHBOURS
   nearest starts (a k-d tree over the start states x_0, in the policy's metric below), three
   ways: from the closed-loop rollout of the neighbour's optimal feedback law (``policy_guess``),
   from its control sequence played open loop (``controls_guess``) and from its states and
   controls as a multiple-shooting start (``states_guess``; these two from balanced neighbours
   only). Each guess is screened for ``screen_iterations`` iterations and refined (up to
   ``exchange_iterations``) only when the screen already ranks better (falls, then cost; a screen
   may still have gaps); every solve keeps the joint bounds as constraints, warm-started with
   the neighbour's multipliers (``optimize.warm_solves``: a start's screens solved as one batch,
   then its refines). A candidate improves its start when it
   ranks better (``optimize.rank``: not falling first, then feasible, then cost). All candidates
   of a round are solved from the library as the round began, as independent tasks; then each
   start takes its best improving candidate (the first of equals, in the order neighbour by
   distance, then policy, controls, states), starts in order of push. Rounds repeat until one
   improves nothing (at most ``max_sweeps``). Every improvement is logged: round ("sweep"), push,
   neighbour, guess, old and new cost, old and new falls.

The tasks run on an engine (``pinbal.engine``: this process, a process pool or Ray); as each task
is a pure function of its arguments, the library is the same on every engine and worker count.
A build reports its progress as ``Step`` events to ``report`` (an engine's ``events`` channel):
one per grid push as the ladder accepts its plan, in the ladder's own task, and one as the random
starts and each exchange round begin.
``Library.solves`` counts the solves of each step (the solve counts of docs/libraries.md).

Policy: u(x) = u_i + K_i (x - x_i) of the library knot i nearest to x over all knots of
all trajectories, in the scaled metric |W (x - x_i)| with W = diag(1/q_scale, ..., 1/v_scale, ...):
angles divided by ANGLE_SCALE rad, velocities by VELOCITY_SCALE rad/s (a velocity error of
1 rad/s counts like an angle error of 0.25 rad). The time index plays no role (the policy is
time-invariant, as the paper's). The nearest knot is found by a k-d tree (``scipy.spatial.cKDTree``).
Like the LQR, the policy commands; the limits are the problem's support, applied by the
simulation (``pinbal.control.simulate``): the box clips, and with the foot as a real support the
contact's wider box and its QP projection onto the CoP, unilateral and friction limits (the
ankle's limit is the centre of pressure there, not the URDF's 70 N m).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from pinbal.control.optimize import best_of, ladder_solutions, policy_guess, rank, states_guess, warm_solves
from pinbal.control.problem import BalanceProblem
from pinbal.engine import SERIAL, Engine
from pinbal.model.body import Body, load_body
from pinbal.model.perturbation import pushed_state
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.solvers.boxddp import Guess, Solution
from pinbal.study.layout import direction_label

ANGLE_NOISE = 0.01  # rad
VELOCITY_NOISE = 0.05  # rad/s
ANGLE_SCALE = 0.25  # rad
VELOCITY_SCALE = 1.0  # rad/s
NEIGHBOURS = 2  # k, the nearest starts each start of the exchange is re-solved from
TIES = 4  # the policy's nearest knots compared for a tie


@dataclass
class Entry:
    """One library trajectory: the solution from the upright body pushed by ``push`` (or a random start)."""

    push: float
    problem: BalanceProblem
    solution: Solution
    seed: str
    on_grid: bool


@dataclass
class Library:
    """The trajectories of one body, foot and direction (``entries`` by push) and the exchange's log."""

    body: Body
    direction: int
    entries: dict[float, Entry]
    log: list[dict] = field(default_factory=list)
    sweeps: int = 0
    settings: BalanceSettings = DEFAULT  # those of its problems
    solves: dict[str, int] = field(default_factory=dict)  # DDP solves by step: ladder, random starts, exchange ...


@dataclass(frozen=True)
class Step:
    """A library build's progress (``report``): ``pushes``, the grid pushes whose plan is done with
    this step (one as the ladder accepts it; all at once when read from a cache; none when a
    ``phase`` begins), of the library of ``body`` (its source), ``foot`` and ``direction``."""

    body: str
    foot: float
    direction: int
    phase: str  # ladder, cached, random starts, exchange round N, closed loops (pinbal.study.reproduce)
    pushes: tuple[float, ...] = ()

    def label(self) -> str:
        """'two_link foot 1 fwd: +5 N s (ladder)', '...: 8 pushes (cached)' or '...: exchange round 1'
        (a URDF's body by its file's stem)."""
        what = self.phase
        if len(self.pushes) == 1:
            what = f"{self.pushes[0]:+g} N s ({self.phase})"
        elif self.pushes:
            what = f"{len(self.pushes)} pushes ({self.phase})"
        return f"{Path(self.body).stem} foot {self.foot:g} {direction_label(self.direction)}: {what}"


def unreported(step: Step) -> None:
    """The default ``report``: nothing."""


def grid_pushes(direction: int, settings: BalanceSettings = DEFAULT) -> list[float]:
    """The library grid of one direction, by size: ``grid_step`` up to ``largest_push`` and the
    ``extra_pushes``, with the direction's sign."""
    count = int(round(settings.largest_push / settings.grid_step))
    grid = {float(direction * settings.grid_step * i) for i in range(1, count + 1)}
    return sorted(grid | {direction * abs(p) for p in settings.extra_pushes}, key=abs)


def metric_weights(joints: int) -> np.ndarray:
    """The diagonal of W: 1/ANGLE_SCALE for the angles, 1/VELOCITY_SCALE for the velocities."""
    return np.concatenate((np.full(joints, 1 / ANGLE_SCALE), np.full(joints, 1 / VELOCITY_SCALE)))


def controls_guess(solution: Solution) -> Guess:
    """A neighbour's control sequence, played open loop."""
    return Guess(us=solution.us, xs=solution.xs, K=np.zeros_like(solution.K))


GUESSES = {"policy": policy_guess, "controls": controls_guess, "states": states_guess}


def body_key(body: Body) -> tuple[str, float]:
    """What a task carries of the body, (source, foot scale): its worker loads the body once."""
    return body.source, body.foot_scale


@lru_cache(maxsize=8)
def _body(source: str, foot_scale: float) -> Body:
    return load_body(source, foot_scale)


def _lean(solution: Solution) -> Solution:
    """The solution without its value function (the library never reads Vx, Vxx): lighter to send and keep."""
    return replace(solution, Vx=np.empty(0), Vxx=np.empty(0))


# ---------------------------------------------------------------- tasks (pinbal.engine runs them)
def solve_ladder(body: tuple[str, float], pushes: list[float], settings: BalanceSettings,
                 report: Callable[[Step], None] = unreported) -> list[tuple]:
    """Step 1 as one task: the ladder's accepted rungs as (push, solution, seed, solves); each
    grid push reported as its rung is accepted."""
    rungs = []
    for push, _problem, solution, seed, solves in ladder_solutions(_body(*body), pushes, settings):
        rungs.append((push, _lean(solution), seed, solves))
        if push in pushes:  # not a halving rung in between
            report(Step(*body, int(np.sign(push)), "ladder", (push,)))
    return rungs


def solve_random_start(body: tuple[str, float], settings: BalanceSettings, push: float, x0: np.ndarray,
                       nearest: Solution) -> tuple[str, Solution, int, bool]:
    """One random start of step 2, from its nearest ladder trajectory: (seed, solution, solves, balanced)."""
    problem = BalanceProblem(_body(*body), push, settings, start=x0)
    seed, solution, solves = best_of(problem, nearest, explore=False)
    return seed, _lean(solution), solves, not any(rank(problem, solution)[:2])


def solve_candidates(body: tuple[str, float], settings: BalanceSettings, push: float, x0: np.ndarray, old: tuple,
                     guesses: list[tuple[int, str]], *sources: Solution) -> list[tuple[Solution | None, tuple, int]]:
    """The exchange candidates of step 3 for the start (push, x0) ranked ``old``, one per (i, kind)
    of ``guesses``: from the neighbour's solution sources[i] by the guess ``kind``. Each as (the
    candidate if it improves the start, else None; its rank; its solves)."""
    problem = BalanceProblem(_body(*body), push, settings, start=x0)
    starts = [sources[index] for index, _kind in guesses]
    candidates = warm_solves(problem, [GUESSES[kind](source) for (_i, kind), source in zip(guesses, starts)], starts,
                             settings.screen_iterations)  # the screens together, then the refines
    ranks = [rank(problem, candidate) for candidate in candidates]
    promising = [i for i, (candidate, new) in enumerate(zip(candidates, ranks))
                 if not candidate.converged and (new[0], new[2]) < (old[0], old[2])]
    refined = warm_solves(problem, [states_guess(candidates[i]) for i in promising], [candidates[i] for i in promising],
                          settings.exchange_iterations)
    for i, candidate in zip(promising, refined):
        candidates[i], ranks[i] = candidate, rank(problem, candidate)
    results = []
    for i, (candidate, new) in enumerate(zip(candidates, ranks)):
        # never adopt a diverged trajectory; a cost must improve by more than rounding
        improves = bool(np.isfinite(new[2])) and new < old and (new[:2] < old[:2] or new[2] < old[2] * (1 - 1e-6))
        results.append(((_lean(candidate) if improves else None), new, 2 if i in promising else 1))
    return results


# ---------------------------------------------------------------- the steps
def ladder_library(body: Body, pushes: list[float], settings: BalanceSettings = DEFAULT, engine: Engine = SERIAL,
                   report: Callable[[Step], None] = unreported) -> Library:
    """Step 1: the continuation ladder over ``pushes`` (one sign, increasing size), one task."""
    grid = {round(p, 6) for p in pushes}
    [rungs] = engine.map(solve_ladder, [(body_key(body), pushes, settings, report)])
    entries = {push: Entry(push, BalanceProblem(body, push, settings), solution, seed, round(push, 6) in grid)
               for push, solution, seed, _solves in rungs}
    return Library(body, int(np.sign(pushes[0])), entries, settings=settings,
                   solves={"ladder": sum(rung[3] for rung in rungs)})


def random_start_states(
    body: Body, pushes: list[float], count: int, seed: int, margin: float = DEFAULT.limit_margin,
) -> list[tuple[float, np.ndarray]]:
    """``count`` seeded (push, start state) pairs near the grid ``pushes`` (see module docstring),
    the angles ``margin`` inside the joint bounds."""
    rng = np.random.default_rng(seed)
    sizes = np.abs(pushes)
    starts = []
    for _ in range(count):
        push = float(np.sign(pushes[0]) * rng.uniform(sizes.min(), sizes.max()))
        x0 = pushed_state(body, push)
        x0[: body.nq] = np.clip(rng.normal(0.0, ANGLE_NOISE, body.nq), body.q_lower + margin, body.q_upper - margin)
        x0[body.nq:] += rng.normal(0.0, VELOCITY_NOISE, body.nq)
        starts.append((push, x0))
    return starts


def add_random_starts(library: Library, seed: int = 0, engine: Engine = SERIAL,
                      progress: Callable[[str], None] | None = None) -> Library:
    """Step 2, in place: solve ``settings.random_starts`` seeded random starts (independent tasks)
    and add the balanced ones."""
    settings, body = library.settings, library.body
    ladder = sorted(library.entries, key=abs)
    starts = random_start_states(body, ladder, settings.random_starts, seed, settings.limit_margin)
    handles = {push: engine.put(library.entries[push].solution) for push in ladder}
    nearest = [min(ladder, key=lambda p, push=push: abs(p - push)) for push, _ in starts]
    results = engine.map(solve_random_start, [(body_key(body), settings, push, x0, handles[near])
                                              for (push, x0), near in zip(starts, nearest)])
    for (push, x0), (seed_name, solution, _solves, balanced) in zip(starts, results):
        if balanced:
            problem = BalanceProblem(body, push, settings, start=x0)
            library.entries[push] = Entry(push, problem, solution, f"random start ({seed_name})", False)
        if progress is not None:
            progress(f"random start {push:+.3f} N s: cost {solution.cost:.4f}, {'kept' if balanced else 'falls, dropped'}")
    library.solves["random starts"] = sum(result[2] for result in results)
    return library


def nearest_starts(body: Body, entries: list[Entry], k: int = NEIGHBOURS) -> list[list[int]]:
    """For every entry, the indices of its k nearest others by start state, nearest first (a k-d
    tree in the policy's metric |W (x_0 - x_0')|)."""
    states = np.array([entry.problem.x0 for entry in entries]) * metric_weights(body.nq)
    count = min(k + 1, len(entries))
    _, found = cKDTree(states).query(states, k=count)
    found = np.asarray(found).reshape(len(entries), count)
    return [[int(j) for j in row if j != i][:k] for i, row in enumerate(found)]


def exchange_round(library: Library, sweep: int, engine: Engine = SERIAL, progress: Callable[[str], None] | None = None) -> int:
    """One round of step 3, in place: every candidate solved from the library as it is now (one
    task per start), then each start's best improvement applied; returns the number of starts improved."""
    pushes = sorted(library.entries)
    entries = [library.entries[p] for p in pushes]
    ranks = [rank(entry.problem, entry.solution) for entry in entries]
    handles = [engine.put(entry.solution) for entry in entries]
    neighbours = nearest_starts(library.body, entries)
    # a falling neighbour's controls or states only fall again: its policy only
    guesses = [[(n, kind) for n, j in enumerate(near) for kind in GUESSES if kind == "policy" or not ranks[j][0]]
               for near in neighbours]
    key = body_key(library.body)
    results = engine.map(solve_candidates, [(key, library.settings, pushes[i], entries[i].problem.x0, ranks[i], guesses[i],
                                             *(handles[j] for j in neighbours[i])) for i in range(len(entries))])
    tried = [result for start in results for result in start]
    library.solves["exchange screens"] = library.solves.get("exchange screens", 0) + len(tried)
    library.solves["exchange refines"] = library.solves.get("exchange refines", 0) + sum(r[2] - 1 for r in tried)
    improved = 0
    for i, start in enumerate(results):
        better = [(new, n, kind, candidate) for (n, kind), (candidate, new, _) in zip(guesses[i], start) if candidate is not None]
        if not better:
            continue
        new, n, kind, candidate = min(better, key=lambda b: b[0])  # the first of equals
        old, push, neighbour = ranks[i], pushes[i], pushes[neighbours[i][n]]
        library.log.append({
            "sweep": sweep, "push": push, "neighbour": neighbour, "guess": kind,
            "old_cost": old[2], "new_cost": new[2], "old_falls": old[0], "new_falls": new[0],
            "old_infeasible": old[1], "new_infeasible": new[1], "improvement": old[2] - new[2],
        })
        library.entries[push] = Entry(push, entries[i].problem, candidate, f"exchange from {neighbour:+g} ({kind})",
                                      entries[i].on_grid)
        improved += 1
        if progress is not None:
            progress(f"round {sweep}: {push:+g} improved from {neighbour:+g} ({kind}): {old[2]:.4f} -> {new[2]:.4f}")
    return improved


def exchange(library: Library, engine: Engine = SERIAL, progress: Callable[[str], None] | None = None,
             report: Callable[[Step], None] = unreported) -> Library:
    """Step 3: exchange rounds until one improves nothing (at most ``max_sweeps``), in place; returns the library."""
    for sweep in range(1, library.settings.max_sweeps + 1):
        report(Step(*body_key(library.body), library.direction, f"exchange round {sweep}"))
        improved = exchange_round(library, sweep, engine, progress)
        library.sweeps = sweep
        if improved == 0:
            break
    return library


def build_library(
    body: Body, pushes: list[float], settings: BalanceSettings = DEFAULT, seed: int = 0,
    progress: Callable[[str], None] | None = None, engine: Engine = SERIAL,
    report: Callable[[Step], None] = unreported,
) -> Library:
    """Steps 1-3 of the module docstring, their tasks on ``engine`` (pinbal.engine), their
    progress to ``report`` (``Step``)."""
    library = ladder_library(body, pushes, settings, engine, report)
    report(Step(*body_key(body), library.direction, "random starts"))
    add_random_starts(library, seed, engine, progress)
    return exchange(library, engine, progress, report)


def library_policy(library: Library, push: float, leave_out: bool = False) -> LibraryPolicy:
    """The policy over all of ``library``'s trajectories, or (``leave_out``) over all but those of
    ``push`` itself: how well the library generalises to a push it has not solved."""
    kept = [e.solution for p, e in library.entries.items() if not (leave_out and abs(p - push) <= 1e-9)]
    return LibraryPolicy(library.body, kept)


class LibraryPolicy:
    """Nearest-knot local linear policy over the library trajectories (see module docstring)."""

    def __init__(self, body: Body, solutions: list[Solution]):
        self.trajectories = len(solutions)
        self.weights = metric_weights(body.nq)
        self.xs = np.concatenate([s.xs[:-1] for s in solutions])
        self.us = np.concatenate([s.us for s in solutions])
        self.K = np.concatenate([s.K for s in solutions])
        self.tree = cKDTree(self.xs * self.weights)
        self.chosen: list[int] = []

    def nearest(self, x: np.ndarray) -> int:
        """The knot i nearest to x in the scaled metric |W (x - x_i)| (the k-d tree's exact search),
        the first of equals, as a linear scan's: at a 10 N s start, the 5 and 15 N s starts are
        equally far."""
        distances, found = self.tree.query(x * self.weights, k=min(TIES, len(self.xs)))
        return int(np.min(np.atleast_1d(found)[np.atleast_1d(distances) == np.min(distances)]))

    def __call__(self, _i: int, x: np.ndarray) -> np.ndarray:
        """u(x) = u_i + K_i (x - x_i) of the nearest knot i (the step index plays no role; the
        simulation applies the support's limits)."""
        j = self.nearest(x)
        self.chosen.append(j)
        return self.us[j] + self.K[j] @ (x - self.xs[j])

    def gains(self, chosen: list[int], steps: int) -> np.ndarray:
        """The (steps, n, 2n) gains of a loop whose last len(chosen) torques came from the knots
        ``chosen``, in turn; zero for the steps before (a delay's, when no torque acts)."""
        gains = np.zeros((steps, *self.K.shape[1:]))
        gains[steps - len(chosen):] = self.K[chosen]
        return gains
