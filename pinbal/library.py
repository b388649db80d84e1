"""A trajectory library for one body, foot and push direction, and the policy built from it.

Library (the paper's "optimal trajectories from a grid of starting points ... information is
exchanged between trajectories"):

1. The push grid ``step, 2 step, ..., max`` (with the direction's sign) is solved by the
   continuation ladder of ``pinbal.optimize.ladder_solutions``; every accepted rung (the grid
   pushes and any halving rungs in between) becomes a library trajectory.
2. Exchange sweeps: every grid push is re-solved by box-DDP warm-started from the closed-loop
   rollout of each neighbour's optimal feedback law (``policy_guess``); the result replaces the
   push's trajectory when it ranks better (not falling first, then cost, as ``optimize._rank``).
   Each neighbour's guess is screened for SCREEN_ITERATIONS iterations and refined (up to
   EXCHANGE_ITERATIONS) only when the screen balances or already ranks better.
   Sweeps repeat until one improves nothing (at most ``max_sweeps``). Every improvement is
   logged: push, neighbour, old and new cost, old and new falls.

Policy: u(x) = clip(u_i + K_i (x - x_i)) of the library knot i nearest to x over all knots of
all trajectories, in the scaled metric |W (x - x_i)| with W = diag(1/q_scale, ..., 1/v_scale, ...):
angles divided by ANGLE_SCALE rad, velocities by VELOCITY_SCALE rad/s (a velocity error of
1 rad/s counts like an angle error of 0.25 rad). The time index plays no role (the policy is
time-invariant, as the paper's).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from pinbal.body import Body
from pinbal.optimize import SCREEN_ITERATIONS, ladder_solutions, policy_guess
from pinbal.problem import BalanceProblem
from pinbal.simulate import Controller, falls
from solvers.boxddp import Solution, solve

EXCHANGE_ITERATIONS = 100
MAX_SWEEPS = 3
ANGLE_SCALE = 0.25  # rad
VELOCITY_SCALE = 1.0  # rad/s


@dataclass
class Entry:
    push: float
    problem: BalanceProblem
    solution: Solution
    seed: str
    on_grid: bool


@dataclass
class Library:
    body: Body
    direction: int
    entries: dict[float, Entry]
    log: list[dict] = field(default_factory=list)
    sweeps: int = 0

    def grid(self) -> list[float]:
        return sorted((p for p, e in self.entries.items() if e.on_grid), key=abs)


def grid_pushes(direction: int, step: float = 2.5, largest: float = 25.0) -> list[float]:
    count = int(round(largest / step))
    return [float(direction * step * i) for i in range(1, count + 1)]


def rank(body: Body, solution: Solution) -> tuple[bool, float]:
    """As ``optimize._rank``: a non-finite trajectory falls, with infinite cost."""
    if not np.all(np.isfinite(solution.xs)):
        return True, float("inf")
    return falls(body, solution.xs), float(solution.cost)


def ladder_library(
    body: Body, pushes: list[float], progress: Callable[[str], None] | None = None, **problem_options
) -> Library:
    """Step 1: the continuation ladder over ``pushes`` (one sign, increasing size)."""
    direction = int(np.sign(pushes[0]))
    grid = {round(p, 6) for p in pushes}
    entries = {}
    for push, problem, solution, seed, _solves in ladder_solutions(body, pushes, progress, **problem_options):
        entries[push] = Entry(push, problem, solution, seed, round(push, 6) in grid)
    return Library(body, direction, entries)


def exchange(
    library: Library, max_sweeps: int = MAX_SWEEPS, iterations: int = EXCHANGE_ITERATIONS,
    progress: Callable[[str], None] | None = None,
) -> Library:
    """Step 2: exchange sweeps between neighbouring grid pushes, in place; returns the library."""
    body = library.body
    for sweep in range(1, max_sweeps + 1):
        improved = 0
        grid = library.grid()
        for index, push in enumerate(grid):
            for neighbour in grid[max(0, index - 1): index] + grid[index + 1: index + 2]:
                entry = library.entries[push]
                guess = policy_guess(library.entries[neighbour].solution)
                try:
                    candidate = solve(entry.problem, guess, max_iterations=SCREEN_ITERATIONS)
                    old, new = rank(body, entry.solution), rank(body, candidate)
                    if not candidate.converged and (not new[0] or new < old):
                        # a promising screen (balances, or already better): refine it
                        candidate = solve(entry.problem, policy_guess(candidate), max_iterations=iterations)
                        new = rank(body, candidate)
                except FloatingPointError:  # the neighbour's law diverges from this start
                    continue
                if not np.isfinite(new[1]):  # never adopt a diverged trajectory
                    continue
                if new < old and (new[0] < old[0] or new[1] < old[1] * (1 - 1e-6)):
                    library.log.append({
                        "sweep": sweep, "push": push, "neighbour": neighbour,
                        "old_cost": old[1], "new_cost": new[1], "old_falls": old[0], "new_falls": new[0],
                        "improvement": old[1] - new[1],
                    })
                    library.entries[push] = Entry(push, entry.problem, candidate, f"exchange from {neighbour:+g}", True)
                    improved += 1
                    if progress is not None:
                        progress(f"sweep {sweep}: {push:+g} improved from {neighbour:+g}: {old[1]:.4f} -> {new[1]:.4f}")
        library.sweeps = sweep
        if improved == 0:
            break
    return library


def build_library(
    body: Body, pushes: list[float], max_sweeps: int = MAX_SWEEPS,
    progress: Callable[[str], None] | None = None, **problem_options,
) -> Library:
    library = ladder_library(body, pushes, progress, **problem_options)
    return exchange(library, max_sweeps, progress=progress)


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
        self.limit = body.tau_limit
        self.chosen: list[int] = []

    def nearest(self, x: np.ndarray) -> int:
        return int(np.argmin(np.sum((self.scaled - x * self.weights) ** 2, axis=1)))

    def __call__(self, _i: int, x: np.ndarray) -> np.ndarray:
        j = self.nearest(x)
        self.chosen.append(j)
        return np.clip(self.us[j] + self.K[j] @ (x - self.xs[j]), -self.limit, self.limit)


def policy_of(library: Library) -> Controller:
    return LibraryPolicy(library.body, [e.solution for e in library.entries.values()])
