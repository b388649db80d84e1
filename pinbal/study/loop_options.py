"""The command-line options of the closed loop's sensing and of the simulated body, shared by
``pinbal solve``, ``pinbal lqr`` and ``pinbal threshold``: ``--delay``, ``--noise``, ``--seed``,
``--predict`` (``pinbal.control.sensing``), ``--true-body`` and ``--model-error``
(``pinbal.model.model_error``)."""
from __future__ import annotations

import math

import click

from pinbal.errors import InputError


def loop_options(command):
    """Add the options (module docstring) to a click command."""
    options = [
        click.option("--delay", "delay_ms", type=float, default=0.0, show_default=True,
                     help="The loop's delay, ms: the torque acting at a step was computed from the state "
                          "measured that long before; no torque acts on the push before it is sensed."),
        click.option("--noise", default="0,0", show_default=True, metavar="SQ,SV",
                     help="Standard deviations of the Gaussian noise on the measured angles (rad) and "
                          "velocities (rad/s)."),
        click.option("--seed", "noise_seed", type=int, default=0, show_default=True,
                     help="Seed of the measurement noise (the same on every engine)."),
        click.option("--predict", is_flag=True,
                     help="The delay-aware controller: it predicts the state its torque will meet by its "
                          "model, from the delayed measurement and the torques already sent; for ddp the "
                          "plan, too, knows its first torque acts after the delay."),
        click.option("--true-body", "true_body_name", default=None,
                     help="Simulate on this body (a name or URDF path, with the planning body's joints) "
                          "instead of the one the controller was made for."),
        click.option("--model-error", default=None, metavar="mass=M,length=L",
                     help="Simulate on the planning body with every moving link's mass scaled by M and its "
                          "length by L (the foot stays)."),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def parse_noise(text: str) -> tuple[float, float]:
    """'0.001,0.01' -> (0.001, 0.01): two finite, non-negative numbers."""
    parts = [part.strip() for part in text.split(",")]
    try:
        values = tuple(float(part) for part in parts)
    except ValueError:
        values = ()
    if len(values) != 2 or not all(math.isfinite(v) and v >= 0.0 for v in values):
        raise InputError(f"--noise {text}: give SQ,SV, two non-negative standard deviations (rad, rad/s)")
    return values


def resolve_loop(body, settings, delay_ms, noise, noise_seed, predict, true_body_name, model_error):
    """(Sensing, the true body or None) of the options, checked against the body and settings
    before any work is done."""
    from pinbal.control.sensing import Sensing
    from pinbal.model.body import load_body
    from pinbal.model.model_error import check_same_joints, parse_model_error, scaled_body

    sensing = Sensing(delay=delay_ms / 1e3, noise=parse_noise(noise), seed=noise_seed, predict=predict)
    if sensing.delay_steps(settings.time_step) * settings.time_step >= settings.horizon:
        raise InputError(f"--delay {delay_ms:g} ms is not shorter than the horizon ({settings.horizon:g} s)")
    if true_body_name is not None and model_error is not None:
        raise InputError("--true-body and --model-error both name the simulated body: give one")
    true_body = None
    if true_body_name is not None:
        true_body = load_body(true_body_name, body.foot_scale)
        check_same_joints(body, true_body)
    elif model_error is not None:
        true_body = scaled_body(body, **parse_model_error(model_error))
    return sensing, true_body
