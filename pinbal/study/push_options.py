"""The command-line options of the push's shape and of what the controllers know of it, shared by
``pinbal solve``, ``pinbal lqr`` and ``pinbal threshold``: ``--duration``, ``--profile``, ``--site``,
``--angle`` (``pinbal.push_shape``) and ``--foresight`` (``pinbal.settings.FORESIGHTS``)."""
from __future__ import annotations

import click

from pinbal.push_shape import PROFILES
from pinbal.settings import FORESIGHTS


def push_options(command):
    """Add the options (module docstring) to a click command."""
    options = [
        click.option("--duration", type=float, default=0.0, show_default=True,
                     help="How long the push lasts, s: its force delivers the push's impulse over this time "
                          "(the plan starts at the push's onset). 0: an impulse, the paper's."),
        click.option("--profile", type=click.Choice(PROFILES), default="rect", show_default=True,
                     help="The force's shape over --duration: rect, constant; half-sine, a sine's first half."),
        click.option("--site", default=None, metavar="LINK@HEIGHT",
                     help="Where the push lands: HEIGHT metres along a moving LINK from its origin (e.g. "
                          "torso@0.8) [default: the URDF's push link]."),
        click.option("--angle", type=float, default=0.0, show_default=True,
                     help="The push's elevation above the horizontal, degrees, in (-90, 90): positive pushes "
                          "upward as well (either direction), negative downward."),
        click.option("--foresight", type=click.Choice(FORESIGHTS), default="known", show_default=True,
                     help="What the controllers know of a push that lasts: known, its force (ddp's plan carries "
                          "it, and --predict's prediction); reactive, only what they sense (the force is a "
                          "disturbance of the simulation). An impulse is sensed in the state it leaves: the same."),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def resolve_push(body, duration: float, profile: str, site: str | None, angle: float, foresight: str) -> dict:
    """The settings of the options (``push_shape``, ``foresight``), the site checked against the
    body before any work is done."""
    from pinbal.model.push_site import Site
    from pinbal.push_shape import PushShape

    shape = PushShape(duration=duration, profile=profile, site=site, angle=angle)
    if site is not None:
        Site(body, site)
    return {"push_shape": shape, "foresight": foresight}
