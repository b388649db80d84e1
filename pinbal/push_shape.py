"""How a push of size P (N s, its total impulse) lands: its duration and force profile, its site and
its direction (``pinbal.model.perturbation`` gives it effect)."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from pinbal.errors import InputError

PROFILES = ("rect", "half-sine")


@dataclass(frozen=True)
class PushShape:
    """How a push of size P lands (module docstring): ``duration`` s (0: an impulse), ``profile``,
    ``site`` (None: the URDF's push link; else ``LINK@HEIGHT``) and ``angle`` (degrees above the
    horizontal)."""

    duration: float = 0.0
    profile: str = "rect"
    site: str | None = None
    angle: float = 0.0

    def __post_init__(self):
        if not (math.isfinite(self.duration) and self.duration >= 0.0):
            raise InputError(f"duration {self.duration} s must be finite and non-negative (0: an impulse)")
        if self.profile not in PROFILES:
            raise InputError(f"profile '{self.profile}' is not one of {', '.join(PROFILES)}")
        if not (math.isfinite(self.angle) and -90.0 < self.angle < 90.0):
            raise InputError(f"angle {self.angle} degrees is outside (-90, 90): 0 is horizontal")

    @property
    def impulsive(self) -> bool:
        """The push is an impulse: it changes the velocities at once."""
        return self.duration == 0.0

    def impulse(self, push: float) -> np.ndarray:
        """p = |P| (sign(P) cos a, 0, sin a) (N s, world axes)."""
        angle = math.radians(self.angle)
        return abs(push) * np.array([math.copysign(math.cos(angle), push), 0.0, math.sin(angle)])

    def step_shares(self, dt: float) -> np.ndarray:
        """p_k / P over the steps k = 0 .. ceil(D / T) - 1 (they sum to 1): the profile's integral over
        each step; empty for an impulse."""
        if self.impulsive:
            return np.zeros(0)
        steps = max(1, math.ceil(self.duration / dt - 1e-9))
        t = np.minimum(dt * np.arange(steps + 1), self.duration) / self.duration
        cumulative = t if self.profile == "rect" else (1.0 - np.cos(math.pi * t)) / 2.0
        return np.diff(cumulative)

    def as_dict(self) -> dict:
        """The shape as the summary records it (push_duration, push_profile, push_site, push_angle)."""
        return {f"push_{name}": value for name, value in asdict(self).items()}


IMPULSE = PushShape()
