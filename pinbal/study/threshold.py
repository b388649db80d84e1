"""The largest push a controller balances, bracketed on the push grid, then bisected.

Each probe is one push (``run_push``: for ``ddp`` the push ladder, then the closed loop), its verdict
the summary's ``falls``. A ``ddp`` probe's ladder climbs from the plan of the largest push balanced
so far (its neighbour below, within a grid step; the first probe's from zero), so the grid phase
solves each grid push once, and the bisection continues from the closest plan it has. Near the
limit a push can fall from a far plan and balance from a near one: once bisected, the bracket's
fall is probed again from the plan at its bottom, and if it balances now the search goes on
upward (steps of ``tolerance``, doubling) and bisects again. A fall stands only as found from a
plan within two tolerances below it. The verdict is taken to change once along
the push's size: the grid's pushes step, 2 step, ... (``settings.grid_step``) in the push's
direction are probed until the first fall or ``largest``; then the bracket (last balanced, first
fall; from 0 when the first grid push falls) is halved until it is at most ``tolerance`` wide.
``Threshold`` keeps every probe's summary.

Under measurement noise a probe runs ``trials`` closed loops of the one controller, the noise
seeds ``sensing.seed``, ``sensing.seed`` + 1, ... (``pinbal.study.one_push.run_trials``). The push
balances when at least ``BALANCED_SHARE`` (95 %) of them do; each probe's share comes with its
Wilson score interval at 95 % confidence (``Rate``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from pinbal.control.optimize import SILENT, Report
from pinbal.control.sensing import IDEAL, Sensing
from pinbal.errors import InputError
from pinbal.model.body import Body
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.solvers.boxddp import Solution
from pinbal.study.one_push import run_push, run_trials
from pinbal.study.summary import Summary

BALANCED_SHARE = 0.95  # of a probe's trials: the push balances when at least this share of them do


@dataclass(frozen=True)
class Rate:
    """A probe's trials: ``balanced`` of ``trials`` loops balanced, and the Wilson score interval
    (95 % confidence) of the share that would."""

    push: float
    balanced: int
    trials: int

    @property
    def interval(self) -> tuple[float, float]:
        """(low, high) of the Wilson score interval."""
        from scipy.stats import binomtest

        found = binomtest(self.balanced, self.trials).proportion_ci(confidence_level=0.95, method="wilson")
        return float(found.low), float(found.high)

    @property
    def balances(self) -> bool:
        """At least BALANCED_SHARE of the trials balanced."""
        return self.balanced >= BALANCED_SHARE * self.trials

    def as_dict(self) -> dict:
        """The rate as ``pinbal threshold --json`` writes it (``rates``)."""
        return {"push": self.push, "balanced": self.balanced, "trials": self.trials, "wilson": list(self.interval)}


@dataclass(frozen=True)
class Threshold:
    """The bracket of one body, controller and direction (1 forward, -1 backward): ``balanced``, the
    largest push (N s, signed) found to balance (None: not even the first), ``falls`` the smallest
    found to fall (None: none up to ``largest``); the probes' summaries, in the order probed."""

    controller: str
    direction: int
    balanced: float | None
    falls: float | None
    probes: tuple[Summary, ...]
    rates: tuple[Rate, ...] = ()  # with trials: each probe's, in the order probed
    plan: Solution | None = None  # ddp: the plan of the largest push balanced (not in the JSON)

    def rate_at(self, push: float | None) -> Rate | None:
        """The trials of the probe of ``push``, if it was probed with trials."""
        return next((rate for rate in self.rates if rate.push == push), None)

    def as_dict(self) -> dict:
        """The JSON of ``pinbal threshold --json``."""
        rates = {"rates": [rate.as_dict() for rate in self.rates]} if self.rates else {}
        return {"controller": self.controller, "direction": self.direction, "balanced": self.balanced,
                "falls": self.falls, **rates, "probes": [probe.as_dict() for probe in self.probes]}


def find_threshold(body: Body, controller: str = "ddp", direction: int = 1, settings: BalanceSettings = DEFAULT,
                   tolerance: float = 0.05, largest: float = 50.0, on_probe: Callable[[Summary], None] | None = None,
                   report: Report = SILENT, jobs: int = 1, sensing: Sensing = IDEAL,
                   true_body: Body | None = None, trials: int = 1,
                   on_rate: Callable[[Rate], None] | None = None, library: Path | None = None) -> Threshold:
    """Bracket on the grid, then bisect to ``tolerance`` N s (module docstring); ``on_probe`` is
    told each probe's summary as it ends (``on_rate``, its trials' rate); ``report``, ``jobs``,
    ``sensing``, ``true_body`` and ``library`` are each probe's ``run_push``'s; ``trials`` > 1 noise
    seeds per probe (module docstring)."""
    if direction not in (-1, 1):
        raise InputError(f"direction {direction}: 1 (forward) or -1 (backward)")
    if not (math.isfinite(tolerance) and tolerance > 0) or not (math.isfinite(largest) and largest > 0):
        raise InputError(f"--tolerance ({tolerance}) and --largest ({largest}) must be positive N s")
    if trials < 1 or (trials > 1 and sensing.noise == (0.0, 0.0)):
        raise InputError(f"--trials {trials}: at least 1, and more than 1 only with --noise (each trial a noise seed)")
    probe = _Prober(body, controller, direction, settings, on_probe, report, jobs, sensing, true_body, trials, on_rate,
                    library)
    low, high, size = 0.0, None, settings.grid_step
    while size <= largest + 1e-9:
        if probe.falls(size):
            high = size
            break
        low, size = size, size + settings.grid_step
    while high is not None:
        while high - low > tolerance:
            middle = (low + high) / 2
            low, high = (low, middle) if probe.falls(middle) else (middle, high)
        if controller != "ddp" or high - probe.climbed_from[high] <= 2 * tolerance or probe.falls(high):
            break  # it falls climbing from a plan within the bracket below it
        low, step, high = high, tolerance, None  # from the nearer plan it balances: search on upward
        while high is None and low + step <= largest + 1e-9:
            if probe.falls(low + step):
                high = low + step
            else:
                low, step = low + step, 2 * step
    return Threshold(controller, direction, direction * low if low > 0 else None,
                     None if high is None else direction * high, tuple(probe.probes), tuple(probe.rates),
                     None if probe.neighbour is None else probe.neighbour[1])


class _Prober:
    """The probes of one threshold: each push's verdict (``find_threshold``'s arguments), every
    summary and rate, and for ddp the plan of the largest push balanced so far, from which the
    next probe's ladder climbs (``climbed_from``: by size, the push each probe climbed from)."""

    def __init__(self, body, controller, direction, settings, on_probe, report, jobs, sensing, true_body, trials,
                 on_rate, library):
        self.body, self.controller, self.direction, self.settings = body, controller, direction, settings
        self.on_probe, self.on_rate, self.report, self.jobs = on_probe, on_rate, report, jobs
        self.sensing, self.true_body, self.trials, self.library = sensing, true_body, trials, library
        self.probes: list[Summary] = []
        self.rates: list[Rate] = []
        self.neighbour: tuple[float, Solution] | None = None
        self.climbed_from: dict[float, float] = {}

    def falls(self, size: float) -> bool:
        """The verdict of the push of ``size`` N s in the threshold's direction."""
        push, start = self.direction * size, self.neighbour
        self.climbed_from[size] = 0.0 if start is None else abs(start[0])
        arguments = (self.body, push, self.controller, self.settings)
        if self.trials == 1:
            run = run_push(*arguments, self.report, self.jobs, self.sensing, self.true_body, start, self.library)
            summaries, plan = [run.summary], run.plan
        else:
            summaries, plan = run_trials(*arguments, self.sensing, self.trials, self.report, self.jobs, self.true_body,
                                         start, self.library)
        for summary in summaries:
            self.probes.append(summary)
            if self.on_probe is not None:
                self.on_probe(summary)
        if self.trials == 1:
            fell = summaries[0].falls
        else:
            self.rates.append(Rate(push, sum(not summary.falls for summary in summaries), self.trials))
            if self.on_rate is not None:
                self.on_rate(self.rates[-1])
            fell = not self.rates[-1].balances
        if not fell and plan is not None and (self.neighbour is None or size > abs(self.neighbour[0])):
            self.neighbour = (push, plan.solution)
        return fell
