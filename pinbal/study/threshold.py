"""The largest push a controller balances, bracketed on the push grid, then bisected.

Each probe is one push (``run_push``: for ``ddp`` the push ladder from the first grid push up, then
the closed loop), its verdict the summary's ``falls``. The verdict is taken to change once along
the push's size: the grid's pushes step, 2 step, ... (``settings.grid_step``) in the push's
direction are probed until the first fall or ``largest``; then the bracket (last balanced, first
fall; from 0 when the first grid push falls) is halved until it is at most ``tolerance`` wide.
``Threshold`` keeps every probe's summary.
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
from pinbal.study.one_push import run_push
from pinbal.study.summary import Summary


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

    def as_dict(self) -> dict:
        """The JSON of ``pinbal threshold --json``."""
        return {"controller": self.controller, "direction": self.direction, "balanced": self.balanced,
                "falls": self.falls, "probes": [probe.as_dict() for probe in self.probes]}


def find_threshold(body: Body, controller: str = "ddp", direction: int = 1, settings: BalanceSettings = DEFAULT,
                   tolerance: float = 0.05, largest: float = 50.0, on_probe: Callable[[Summary], None] | None = None,
                   report: Report = SILENT, jobs: int = 1, sensing: Sensing = IDEAL,
                   true_body: Body | None = None) -> Threshold:
    """Bracket on the grid, then bisect to ``tolerance`` N s (module docstring); ``on_probe`` is
    told each probe's summary as it ends; ``report``, ``jobs``, ``sensing`` and ``true_body`` are
    each probe's ``run_push``'s."""
    if direction not in (-1, 1):
        raise InputError(f"direction {direction}: 1 (forward) or -1 (backward)")
    if not (math.isfinite(tolerance) and tolerance > 0) or not (math.isfinite(largest) and largest > 0):
        raise InputError(f"--tolerance ({tolerance}) and --largest ({largest}) must be positive N s")
    probes: list[Summary] = []

    def falls(size: float) -> bool:
        summary = run_push(body, direction * size, controller, settings, report, jobs, sensing, true_body).summary
        probes.append(summary)
        if on_probe is not None:
            on_probe(summary)
        return summary.falls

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
                     None if high is None else direction * high, tuple(probes))
