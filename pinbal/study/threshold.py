"""The largest push a controller balances, bracketed on the push grid, then bisected.

Each probe is one push (``run_push``: for ``ddp`` the push ladder from the first grid push up, then
the closed loop), its verdict the summary's ``falls``. The verdict is taken to change once along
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
from typing import Callable

from pinbal.control.optimize import SILENT, Report
from pinbal.control.sensing import IDEAL, Sensing
from pinbal.errors import InputError
from pinbal.model.body import Body
from pinbal.settings import DEFAULT, BalanceSettings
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
                   on_rate: Callable[[Rate], None] | None = None) -> Threshold:
    """Bracket on the grid, then bisect to ``tolerance`` N s (module docstring); ``on_probe`` is
    told each probe's summary as it ends (``on_rate``, its trials' rate); ``report``, ``jobs``,
    ``sensing`` and ``true_body`` are each probe's ``run_push``'s; ``trials`` > 1 noise seeds per
    probe (module docstring)."""
    if direction not in (-1, 1):
        raise InputError(f"direction {direction}: 1 (forward) or -1 (backward)")
    if not (math.isfinite(tolerance) and tolerance > 0) or not (math.isfinite(largest) and largest > 0):
        raise InputError(f"--tolerance ({tolerance}) and --largest ({largest}) must be positive N s")
    if trials < 1 or (trials > 1 and sensing.noise == (0.0, 0.0)):
        raise InputError(f"--trials {trials}: at least 1, and more than 1 only with --noise (each trial a noise seed)")
    probes: list[Summary] = []
    rates: list[Rate] = []

    def falls(size: float) -> bool:
        push = direction * size
        if trials == 1:
            summaries = [run_push(body, push, controller, settings, report, jobs, sensing, true_body).summary]
        else:
            summaries = run_trials(body, push, controller, settings, sensing, trials, report, jobs, true_body)
        for summary in summaries:
            probes.append(summary)
            if on_probe is not None:
                on_probe(summary)
        if trials == 1:
            return summaries[0].falls
        rates.append(Rate(push, sum(not summary.falls for summary in summaries), trials))
        if on_rate is not None:
            on_rate(rates[-1])
        return not rates[-1].balances

    low, high, size = 0.0, None, settings.grid_step
    while size <= largest + 1e-9:
        if falls(size):
            high = size
            break
        low, size = size, size + settings.grid_step
    while high is not None and high - low > tolerance:
        middle = (low + high) / 2
        low, high = (low, middle) if falls(middle) else (middle, high)
    return Threshold(controller, direction, direction * low if low > 0 else None,
                     None if high is None else direction * high, tuple(probes), tuple(rates))
