"""The settings of a balance computation: one frozen object, passed explicitly.

``BalanceSettings`` holds everything a result depends on besides the body and the push: the time
step T and horizon of the problem, the criterion's weights (``pinbal.control.criterion``), the margin m
that tightens the joint bounds, the push grid of the continuation ladder and of the libraries,
and the iteration and sweep counts of the searches (``pinbal.control.optimize``, ``pinbal.study.library``).
``DEFAULT`` is the paper's reproduction, ``QUICK`` the one of ``pinbal reproduce --quick``.

The velocity weight wv is the body's own unless given: ``BODY_SETTINGS``, the table of the
built-in bodies (``BUILT_IN_BODIES``), declares it per body (the paper penalises joint velocities
on the four-link body only); a body loaded from a URDF path has wv = 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from pinbal.errors import InputError
from pinbal.push_shape import IMPULSE, PushShape

TIME_STEP = 0.01  # s, the paper's T
ANGLE_WEIGHT = 1.0  # wq and wt of the paper's criterion (pinbal.control.criterion)
TORQUE_WEIGHT = 0.002


@dataclass(frozen=True)
class BodySettings:
    """What a body brings to the criterion."""

    velocity_weight: float = 0.0


BODY_SETTINGS = {  # the built-in bodies, urdf/<name>.urdf, and what each brings
    "one_link": BodySettings(),
    "two_link": BodySettings(),
    "four_link": BodySettings(velocity_weight=1.0),
}
BUILT_IN_BODIES = tuple(BODY_SETTINGS)
SUPPORTS = ("box", "contact")  # how the foot meets the ground (BalanceSettings.support)
# What the controllers know of a push that lasts (BalanceSettings.foresight): "known", its force (a ddp
# plan starts at the onset with the force in its dynamics; a delay-aware prediction adds it); "reactive",
# only what they sense (the plan and the predictions leave it out; it acts in the simulation alone).
# An impulse acts through the state it leaves, which every controller senses: the same either way.
FORESIGHTS = ("known", "reactive")


@dataclass(frozen=True)
class BalanceSettings:
    """The problem, the push grid and the searches' budgets (module docstring)."""

    time_step: float = TIME_STEP  # s
    horizon: float = 4.0  # s, of the optimization and the simulation
    angle_weight: float = ANGLE_WEIGHT
    torque_weight: float = TORQUE_WEIGHT
    velocity_weight: float | None = None  # None: the body's (BODY_SETTINGS)
    limit_margin: float = 1e-6  # rad, m: the plan keeps q_lower + m <= q <= q_upper - m
    grid_step: float = 2.5  # N s, of the ladder and the library grid
    largest_push: float = 25.0  # N s, of the library grid
    extra_pushes: tuple[float, ...] = ()  # N s, sizes added to the library grid
    screen_iterations: int = 15  # of each initial guess's screening solve
    refine_iterations: int = 500  # of a refining solve (inner iterations over all outer ones)
    falling_iterations: int = 30  # of the last resort when every candidate falls
    exchange_iterations: int = 100  # of a promising exchange candidate's refinement
    max_sweeps: int = 3  # exchange sweeps of a library
    random_starts: int = 3  # random starts of a library
    support: str = "box"  # the foot: "box" (the paper's static ankle limit) or "contact" (pinbal.model.contact)
    friction: float = 0.8  # Coulomb coefficient of the foot on the ground, with the contact
    plan_delay: float = 0.0  # s: the plan's first torque acts this late after the push (a delay-aware plan)
    push_shape: PushShape = IMPULSE  # the push's duration, profile, site and angle (pinbal.push_shape)
    foresight: str = "known"  # what the controllers know of a push that lasts (FORESIGHTS)

    def __post_init__(self):
        if not (math.isfinite(self.time_step) and self.time_step > 0.0):
            raise InputError(f"time step {self.time_step} s must be positive")
        if not (math.isfinite(self.horizon) and self.horizon >= self.time_step):
            raise InputError(f"horizon {self.horizon} s must be at least one time step ({self.time_step} s)")
        if self.support not in SUPPORTS:
            raise InputError(f"support '{self.support}' is not one of {', '.join(SUPPORTS)}")
        if not (math.isfinite(self.friction) and self.friction >= 0.0):
            raise InputError(f"friction {self.friction} must be finite and non-negative")
        if not (math.isfinite(self.plan_delay) and 0.0 <= self.plan_delay < self.horizon):
            raise InputError(f"delay {self.plan_delay * 1e3:g} ms must be non-negative and shorter than the "
                             f"horizon ({self.horizon:g} s)")
        if self.push_shape.duration >= self.horizon:
            raise InputError(f"push duration {self.push_shape.duration:g} s must be shorter than the horizon "
                             f"({self.horizon:g} s)")
        if self.foresight not in FORESIGHTS:
            raise InputError(f"foresight '{self.foresight}' is not one of {', '.join(FORESIGHTS)}")
        if self.support != "box" and not self.push_shape.impulsive:
            raise InputError("a push that lasts is modelled on the box support only: its force would change the "
                             "ground wrench, which the contact support does not take in")
        weight = self.velocity_weight
        if weight is not None and not (math.isfinite(weight) and weight >= 0.0):
            raise InputError(f"velocity weight {weight} must be finite and non-negative "
                             "(a negative weight makes the criterion non-convex)")

    def velocity_weight_of(self, body) -> float:
        """wv for ``body`` (a ``pinbal.model.body.Body``): the given one, else the body's own."""
        if self.velocity_weight is not None:
            return self.velocity_weight
        return BODY_SETTINGS.get(body.source, BodySettings()).velocity_weight


DEFAULT = BalanceSettings()
# a 5 N s grid plus 17.5 N s, so the two-link ankle -> hip transition (15 -> 17.5) is seen; up to
# 20 N s, one random start and one exchange sweep, to stay under 3 minutes on 2 cores
QUICK = BalanceSettings(grid_step=5.0, largest_push=20.0, extra_pushes=(17.5,), random_starts=1, max_sweeps=1)
