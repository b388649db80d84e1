"""A trajectory library for one body, foot and push direction, and the policy built from it.

Library (the paper's "optimal trajectories from a grid of starting points ... information is
exchanged between trajectories"):

The counts and the grid are the library's ``pinbal.settings.BalanceSettings``.

1. The push grid ``step, 2 step, ..., max`` (with the direction's sign) is solved by the
   continuation ladder of ``pinbal.optimize.ladder_solutions``; every accepted rung (the grid
   pushes and any halving rungs in between) becomes a library trajectory.
2. Random starts: ``random_starts`` seeded states near the grid (the upright body just after a
   uniformly drawn push in the grid's range, plus normal noise of ANGLE_NOISE rad on the angles
   and VELOCITY_NOISE rad/s on the velocities), each solved from its nearest library neighbour's
   policy and the LQR (``optimize.best_of``); the balanced ones join the library.
3. Exchange sweeps: every start (all trajectories, in order of push) is re-solved by box-DDP
   warm-started from each neighbour in that order, three ways: from the closed-loop rollout of the
   neighbour's optimal feedback law (``policy_guess``), from its control sequence played
   open loop (``controls_guess``) and from its states and controls as a multiple-shooting start
   (``states_guess``; these two from balanced neighbours only). The result replaces the start's
   trajectory when it ranks better (``optimize.rank``: not falling first, then feasible, then
   cost). Each guess is screened for ``screen_iterations`` iterations and refined (up to
   ``exchange_iterations``) only when the screen already ranks better (falls, then cost; a screen may
   still have gaps). Every solve keeps the joint bounds as constraints, warm-started with the
   neighbour's multipliers (``optimize.warm_solve``). Sweeps repeat until one improves nothing
   (at most ``max_sweeps``). Every improvement is logged: push, neighbour, guess, old and new cost, old
   and new falls.

Policy: u(x) = u_i + K_i (x - x_i) of the library knot i nearest to x over all knots of
all trajectories, in the scaled metric |W (x - x_i)| with W = diag(1/q_scale, ..., 1/v_scale, ...):
angles divided by ANGLE_SCALE rad, velocities by VELOCITY_SCALE rad/s (a velocity error of
1 rad/s counts like an angle error of 0.25 rad). The time index plays no role (the policy is
time-invariant, as the paper's). Like the LQR, the policy commands; the limits are the problem's
support, applied by the simulation (``pinbal.simulate``): the box clips, and with the foot as a
real support the contact's wider box and its QP projection onto the CoP, unilateral and friction
limits (the ankle's limit is the centre of pressure there, not the URDF's 70 N m).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from pinbal.body import Body
from pinbal.optimize import best_of, ladder_solutions, policy_guess, rank, states_guess, warm_solve
from pinbal.perturbation import pushed_state
from pinbal.problem import BalanceProblem
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.solvers.boxddp import Guess, Solution

ANGLE_NOISE = 0.01  # rad
VELOCITY_NOISE = 0.05  # rad/s
ANGLE_SCALE = 0.25  # rad
VELOCITY_SCALE = 1.0  # rad/s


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


def grid_pushes(direction: int, settings: BalanceSettings = DEFAULT) -> list[float]:
    """The library grid of one direction, by size: ``grid_step`` up to ``largest_push`` and the
    ``extra_pushes``, with the direction's sign."""
    count = int(round(settings.largest_push / settings.grid_step))
    grid = {float(direction * settings.grid_step * i) for i in range(1, count + 1)}
    return sorted(grid | {direction * abs(p) for p in settings.extra_pushes}, key=abs)


def ladder_library(
    body: Body, pushes: list[float], settings: BalanceSettings = DEFAULT,
    progress: Callable[[str], None] | None = None,
) -> Library:
    """Step 1: the continuation ladder over ``pushes`` (one sign, increasing size)."""
    direction = int(np.sign(pushes[0]))
    grid = {round(p, 6) for p in pushes}
    entries = {}
    for push, problem, solution, seed, _solves in ladder_solutions(body, pushes, settings, progress):
        entries[push] = Entry(push, problem, solution, seed, round(push, 6) in grid)
    return Library(body, direction, entries, settings=settings)


def controls_guess(solution: Solution) -> Guess:
    """A neighbour's control sequence, played open loop."""
    return Guess(us=solution.us, xs=solution.xs, K=np.zeros_like(solution.K))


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


def add_random_starts(library: Library, seed: int = 0, progress: Callable[[str], None] | None = None) -> Library:
    """Step 2, in place: solve ``settings.random_starts`` seeded random starts and add the balanced ones."""
    settings = library.settings
    pushes = sorted(library.entries, key=abs)
    for push, x0 in random_start_states(library.body, pushes, settings.random_starts, seed, settings.limit_margin):
        nearest = library.entries[min(pushes, key=lambda p: abs(p - push))]
        problem = BalanceProblem(library.body, push, settings, start=x0)
        seed_name, solution, _ = best_of(problem, nearest.solution, explore=False)
        balanced = not any(rank(problem, solution)[:2])
        if balanced:
            library.entries[push] = Entry(push, problem, solution, f"random start ({seed_name})", False)
        if progress is not None:
            progress(f"random start {push:+.3f} N s: cost {solution.cost:.4f}, {'kept' if balanced else 'falls, dropped'}")
    return library


def exchange(library: Library, progress: Callable[[str], None] | None = None) -> Library:
    """Step 3: exchange sweeps between neighbouring starts, in place; returns the library."""
    guesses = {"policy": policy_guess, "controls": controls_guess, "states": states_guess}
    settings = library.settings
    iterations = settings.exchange_iterations
    for sweep in range(1, settings.max_sweeps + 1):
        improved = 0
        starts = sorted(library.entries)
        for index, push in enumerate(starts):
            for neighbour in starts[max(0, index - 1): index] + starts[index + 1: index + 2]:
                for kind, make_guess in guesses.items():
                    entry, source = library.entries[push], library.entries[neighbour].solution
                    neighbour_entry = library.entries[neighbour]
                    if kind != "policy" and rank(neighbour_entry.problem, source)[0]:
                        continue  # a falling neighbour's controls or states only fall again
                    candidate = warm_solve(entry.problem, make_guess(source), source, settings.screen_iterations)
                    old, new = rank(entry.problem, entry.solution), rank(entry.problem, candidate)
                    if not candidate.converged and (new[0], new[2]) < (old[0], old[2]):  # promising: refine it
                        candidate = warm_solve(entry.problem, states_guess(candidate), candidate, iterations)
                        new = rank(entry.problem, candidate)
                    if not np.isfinite(new[2]):  # never adopt a diverged trajectory
                        continue
                    if new < old and (new[:2] < old[:2] or new[2] < old[2] * (1 - 1e-6)):
                        library.log.append({
                            "sweep": sweep, "push": push, "neighbour": neighbour, "guess": kind,
                            "old_cost": old[2], "new_cost": new[2], "old_falls": old[0], "new_falls": new[0],
                            "old_infeasible": old[1], "new_infeasible": new[1], "improvement": old[2] - new[2],
                        })
                        library.entries[push] = Entry(push, entry.problem, candidate,
                                                      f"exchange from {neighbour:+g} ({kind})", entry.on_grid)
                        improved += 1
                        if progress is not None:
                            progress(f"sweep {sweep}: {push:+g} improved from {neighbour:+g} ({kind}): "
                                     f"{old[2]:.4f} -> {new[2]:.4f}")
        library.sweeps = sweep
        if improved == 0:
            break
    return library


def build_library(
    body: Body, pushes: list[float], settings: BalanceSettings = DEFAULT, seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> Library:
    """Steps 1-3 of the module docstring."""
    library = ladder_library(body, pushes, settings, progress)
    add_random_starts(library, seed, progress)
    return exchange(library, progress)


class LibraryPolicy:
    """Nearest-knot local linear policy over the library trajectories (see module docstring)."""

    def __init__(self, body: Body, solutions: list[Solution]):
        n = body.nq
        self.trajectories = len(solutions)
        self.weights = np.concatenate((np.full(n, 1 / ANGLE_SCALE), np.full(n, 1 / VELOCITY_SCALE)))
        self.xs = np.concatenate([s.xs[:-1] for s in solutions])
        self.us = np.concatenate([s.us for s in solutions])
        self.K = np.concatenate([s.K for s in solutions])
        self.scaled = self.xs * self.weights
        self.chosen: list[int] = []

    def nearest(self, x: np.ndarray) -> int:
        """The knot i nearest to x in the scaled metric |W (x - x_i)|."""
        return int(np.argmin(np.sum((self.scaled - x * self.weights) ** 2, axis=1)))

    def __call__(self, _i: int, x: np.ndarray) -> np.ndarray:
        """u(x) = u_i + K_i (x - x_i) of the nearest knot i (the step index plays no role; the
        simulation applies the support's limits)."""
        j = self.nearest(x)
        self.chosen.append(j)
        return self.us[j] + self.K[j] @ (x - self.xs[j])
