"""What a controller senses and when its torque acts: a loop delay, noisy measurements, and the
delay-aware (predicting) variant of any controller.

A controller ``law(k, x) -> tau`` (``pinbal.control.simulate.Controller``) is ideal when it gets the
true state x_k and its torque acts at once. With ``Sensing``:

- **Delay** d = round(delay / T) steps: the loop's latency. The torque that acts over step k was
  computed from the measurement y_{k-d}. Before the push the body stood upright at rest, where the
  standing torque is zero, so the torques of steps 0..d-1 are zero: no controller acts on the push
  before it has sensed it.
- **Noise**: y_k = x_k + (e_q, e_v), Gaussian with standard deviations ``noise`` = (sq rad, sv
  rad/s) on every angle and velocity, drawn from numpy's ``default_rng(seed)`` for all the steps at
  once: the same seed gives the same noise on every engine.
- **Delay-blind** (``predict`` False): tau_k = law(k - d, y_{k-d}). The controller takes its
  measurement for the present; its torque arrives d steps later.
- **Delay-aware** (``predict`` True): when it measures y_j the controller predicts the state its
  torque will meet, x^_{j+d}, by its own model (the plan's dynamics, without stops) from y_j with
  the torques already sent for steps j..j+d-1 (clipped to the box, as sent), and sends
  tau_{j+d} = law(j + d, x^_{j+d}). With an exact model and no noise x^ = x, so the loop is the ideal
  one whose first d torques are zero.

With no delay and no noise (``Sensing.ideal``) the controller is the law itself, unwrapped.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinbal.control.simulate import Controller
from pinbal.errors import InputError
from pinbal.model.dynamics import Dynamics
from pinbal.model.push_force import PushForce


@dataclass(frozen=True)
class Sensing:
    """The loop's delay (s), the measurement noise (sq rad, sv rad/s), its seed, and whether the
    controllers predict over the delay (module docstring)."""

    delay: float = 0.0
    noise: tuple[float, float] = (0.0, 0.0)
    seed: int = 0
    predict: bool = False

    def __post_init__(self):
        if not (math.isfinite(self.delay) and self.delay >= 0.0):
            raise InputError(f"delay {self.delay * 1e3:g} ms must be finite and non-negative")
        if len(self.noise) != 2 or not all(math.isfinite(s) and s >= 0.0 for s in self.noise):
            raise InputError(f"noise {self.noise}: two finite, non-negative standard deviations (rad, rad/s)")

    @property
    def ideal(self) -> bool:
        """No delay and no noise: the controller gets the true state, its torque acts at once."""
        return self.delay == 0.0 and self.noise == (0.0, 0.0)

    def delay_steps(self, dt: float) -> int:
        """d, the delay in steps of ``dt``."""
        return int(round(self.delay / dt))

    def as_dict(self) -> dict:
        """The options as the summary records them."""
        return {"delay": self.delay, "noise": list(self.noise), "noise_seed": self.seed, "predict": self.predict}


IDEAL = Sensing()


def sensed(law: Controller, sensing: Sensing, model: Dynamics, steps: int, lower: np.ndarray,
           upper: np.ndarray, push: PushForce | None = None) -> Controller:
    """The controller that ``pinbal.control.simulate.simulate`` calls with the true state x_k at step
    k = 0, 1, ..., ``steps`` - 1 in turn: ``law`` behind the sensing (module docstring), its
    predictions on ``model`` with the known force of a push that lasts (``push``), the torques it
    sends clipped to [lower, upper]."""
    if sensing.ideal:
        return law
    n, d = model.n, sensing.delay_steps(model.dt)
    if d >= steps:
        raise InputError(f"delay {sensing.delay * 1e3:g} ms is not shorter than the horizon ({steps * model.dt:g} s)")
    scale = np.repeat(np.asarray(sensing.noise, dtype=float), n)
    noise = np.random.default_rng(sensing.seed).standard_normal((steps, 2 * n)) * scale
    sent = np.zeros((steps + d, n))  # sent[k]: the torque that acts over step k

    def controller(k: int, x: np.ndarray) -> np.ndarray:
        measured = x + noise[k]
        if k + d < steps:
            if sensing.predict:
                predicted = measured
                for j in range(k, k + d):
                    acting = sent[j] if push is None else sent[j] + push.torque(j, predicted[:n])
                    predicted = model.step(predicted, acting)
                sent[k + d] = np.clip(law(k + d, predicted), lower, upper)
            else:
                sent[k + d] = np.clip(law(k, measured), lower, upper)
        return sent[k]

    return controller
