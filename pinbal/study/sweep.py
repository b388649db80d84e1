"""Thresholds swept over one parameter: for every value, controller and direction, the largest push
balanced (``pinbal.study.threshold``), each a task of its own on an engine (``pinbal.engine``),
cached as it ends (OUT/cache/<param>=<value>_<controller>_<direction>.json), so that a rerun
reuses what an interrupted one finished.

The parameters (``PARAMETERS``), each a change of the push, the loop or the body:

- ``duration`` (s): the push's (``pinbal.push_shape``), its ``profile`` the sweep's;
- ``delay`` (ms): the loop's (``pinbal.control.sensing``);
- ``noise`` (rad): the angles' noise SQ, the velocities' 10 SQ rad/s, each probe ``trials`` seeds;
- ``site-height`` (m): the push's site on ``site_link`` (default: the link of the URDF's push link);
- ``angle`` (degrees): the push's elevation;
- ``mass-scale``: the simulated body's moving links' mass (``pinbal.model.model_error``), the
  controllers made for the nominal body;
- ``foot-scale``: the body's foot and ankle torque.

A controller is ``ddp``, ``lqr``, ``library`` or ``library_loo`` (the policies of the trajectory
libraries under the folder ``library``, as ``pinbal library`` wrote them), with ``-aware`` the
delay-aware variant (``--predict``). A body of
one joint on the box support has its exact bound at every value (``pinbal.model.one_joint_bound``:
of the simulated body, with the delay and the push's shape).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

from pinbal.control.sensing import Sensing
from pinbal.errors import InputError
from pinbal.files import write_json
from pinbal.model.body import Body, load_body
from pinbal.push_shape import PushShape
from pinbal.settings import BalanceSettings
from pinbal.study.controller_names import CONTROLLERS as BASE_CONTROLLERS
from pinbal.study.controller_names import LIBRARY_CONTROLLERS
from pinbal.study.library_file import find_library

PARAMETERS = {"duration": "s", "delay": "ms", "noise": "rad", "site-height": "m", "angle": "degrees",
              "mass-scale": "", "foot-scale": ""}
CONTROLLERS = BASE_CONTROLLERS + tuple(f"{c}-aware" for c in BASE_CONTROLLERS)
VELOCITY_NOISE = 10.0  # rad/s of velocity noise per rad of angle noise


@dataclass(frozen=True)
class Sweep:
    """What a sweep varies and what it keeps (module docstring)."""

    body: str
    foot_scale: float
    parameter: str
    values: tuple[float, ...]
    controllers: tuple[str, ...]
    directions: tuple[int, ...]
    profile: str = "rect"
    site_link: str | None = None
    support: str = "box"
    tolerance: float = 0.05
    largest: float = 80.0
    trials: int = 20
    seed: int = 0
    library: str | None = None  # the folder of the library controllers' libraries
    foresight: str = "known"  # what the controllers know of a push that lasts (pinbal.settings.FORESIGHTS)

    def __post_init__(self):
        if self.parameter not in PARAMETERS:
            raise InputError(f"--param {self.parameter} is not one of {', '.join(PARAMETERS)}")
        if not self.values or not all(math.isfinite(v) for v in self.values):
            raise InputError("--values: give one or more finite numbers, comma-separated")
        unknown = [c for c in self.controllers if c not in CONTROLLERS]
        if unknown or not self.controllers:
            raise InputError(f"--controllers: each one of {', '.join(CONTROLLERS)} (not {', '.join(unknown)})")
        uses_library = any(c.removesuffix("-aware") in LIBRARY_CONTROLLERS for c in self.controllers)
        if uses_library != (self.library is not None):
            raise InputError(f"--library goes with the controllers {', '.join(LIBRARY_CONTROLLERS)}, and they need it")
        for value in self.values:  # every value checked before any task runs
            body, settings = self.point(load_body(self.body, self.foot_scale), value, self.controllers[0])[:2]
            for direction in self.directions if uses_library else ():
                find_library(Path(self.library), body, direction, settings)

    def tasks(self) -> list[tuple[float, str, int]]:
        """(value, controller, direction) of every threshold, in the order of the table."""
        return [(v, c, d) for v in self.values for c in self.controllers for d in self.directions]

    def point(self, body: Body, value: float, controller: str) -> tuple[Body, BalanceSettings, Sensing, Body | None]:
        """(the planning body, settings, sensing, simulated body or None) of one value."""
        from pinbal.model.model_error import scaled_body
        from pinbal.model.push_site import Site

        shape, sensing, true_body = PushShape(profile=self.profile), Sensing(predict=controller.endswith("-aware"),
                                                                            seed=self.seed), None
        name = self.parameter
        if name == "foot-scale":
            body = load_body(self.body, value)
        elif name == "duration":
            shape = replace(shape, duration=value)
        elif name == "angle":
            shape = replace(shape, angle=value)
        elif name == "site-height":
            link = self.site_link or _push_link(body)
            shape = replace(shape, site=f"{link}@{value:g}")
            Site(body, shape.site)
        elif name == "delay":
            sensing = replace(sensing, delay=value / 1e3)
        elif name == "noise":
            sensing = replace(sensing, noise=(value, VELOCITY_NOISE * value))
        elif name == "mass-scale":
            if not value > 0:
                raise InputError(f"mass scale {value:g} must be positive")
            true_body = scaled_body(body, mass=value, length=1.0)
        settings = BalanceSettings(support=self.support, push_shape=shape, foresight=self.foresight)
        if sensing.delay_steps(settings.time_step) * settings.time_step >= settings.horizon:
            raise InputError(f"delay {value:g} ms is not shorter than the horizon ({settings.horizon:g} s)")
        return body, settings, sensing, true_body

    def trials_at(self, sensing: Sensing) -> int:
        """Noise seeds per probe: ``trials`` under noise, else one."""
        return self.trials if sensing.noise != (0.0, 0.0) else 1


def _push_link(body: Body) -> str:
    """The link that carries the URDF's push frame."""
    import pinocchio as pin

    model = body.model
    joint = model.frames[body.push_frame].parentJoint
    return next(f.name for f in model.frames
                if f.parentJoint == joint and f.type == pin.FrameType.BODY and f.name != "push")


def cache_path(out: Path, sweep: Sweep, value: float, controller: str, direction: int) -> Path:
    """OUT/cache/<param>=<value>_<controller>_<forward|backward>.json."""
    side = "forward" if direction > 0 else "backward"
    return out / "cache" / f"{sweep.parameter}={value:g}_{controller}_{side}.json"


def sweep_point(sweep: Sweep, value: float, controller: str, direction: int, out: Path) -> dict:
    """One threshold of the sweep (a task: module-level, pure), from the cache when it is there."""
    import time

    from pinbal.model.one_joint_bound import one_joint_bound
    from pinbal.study.threshold import find_threshold

    path = cache_path(out, sweep, value, controller, direction)
    if path.exists():
        return json.loads(path.read_text())
    started = time.perf_counter()
    body, settings, sensing, true_body = sweep.point(load_body(sweep.body, sweep.foot_scale), value, controller)
    found = find_threshold(body, controller.removesuffix("-aware"), direction, settings, sweep.tolerance,
                           sweep.largest, sensing=sensing, true_body=true_body, trials=sweep.trials_at(sensing),
                           library=None if sweep.library is None else Path(sweep.library))
    bounded = (true_body or body).nq == 1 and settings.support == "box"
    bound = one_joint_bound(true_body or body, direction, delay_steps=sensing.delay_steps(settings.time_step),
                            shape=settings.push_shape) if bounded else None
    rate = found.rate_at(found.balanced)
    row = {"parameter": sweep.parameter, "value": value, "controller": controller, "direction": direction,
           "balanced": found.balanced, "falls": found.falls, "bound": bound, "probes": len(found.probes),
           "trials": sweep.trials_at(sensing), "balanced_share": None if rate is None else rate.balanced / rate.trials,
           "wilson": None if rate is None else list(rate.interval), "seconds": time.perf_counter() - started}
    write_json(path, row)
    return row


CSV_COLUMNS = ("parameter", "value", "controller", "direction", "balanced", "falls", "bound", "probes", "trials",
               "balanced_share", "seconds")


def write_results(out: Path, sweep: Sweep, rows: list[dict]) -> None:
    """OUT/sweep.json (the sweep and its rows), OUT/sweep.csv (a row a threshold)."""
    import csv
    import io
    from dataclasses import asdict

    from pinbal.files import atomic_write

    write_json(out / "sweep.json", {"sweep": asdict(sweep), "unit": PARAMETERS[sweep.parameter], "rows": rows})
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for row in rows:
        writer.writerow(["" if row[c] is None else row[c] for c in CSV_COLUMNS])
    atomic_write(out / "sweep.csv", lambda tmp: tmp.write_text(text.getvalue()))


def draw(out: Path, sweep: Sweep, rows: list[dict]) -> Path:
    """OUT/sweep.png: the sweep's panel (``draw_panel``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.4, 4.2))
    draw_panel(axes, sweep, rows)
    figure.tight_layout()
    path = out / "sweep.png"
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def draw_panel(axes, sweep: Sweep, rows: list[dict]) -> None:
    """|threshold| against the parameter on matplotlib ``axes`` (0 where no probed push
    balances), a line per controller and direction (a colour each, the delay-aware variant
    dashed), the one-joint bound where known."""
    lines = [(c, d) for c in sweep.controllers for d in sweep.directions]
    bases = list(dict.fromkeys(c.removesuffix("-aware") + f"{d}" for c, d in lines))
    for controller, direction in lines:
        mine = [r for r in rows if r["controller"] == controller and r["direction"] == direction]
        label = controller + ("" if len(sweep.directions) == 1 else f", {'forward' if direction > 0 else 'backward'}")
        style = "s--" if controller.endswith("-aware") else "o-"
        colour = f"C{bases.index(controller.removesuffix('-aware') + f'{direction}') % 10}"
        axes.plot([r["value"] for r in mine], [abs(r["balanced"] or 0.0) for r in mine], style, color=colour,
                  label=label)
    for direction in sweep.directions:
        bound = [r for r in rows if r["bound"] is not None and r["direction"] == direction
                 and r["controller"] == sweep.controllers[0]]
        if bound:
            axes.plot([r["value"] for r in bound], [r["bound"] for r in bound], "k--", lw=1,
                      label="one-joint bound" + ("" if len(sweep.directions) == 1 else f" ({direction:+d})"))
    unit = PARAMETERS[sweep.parameter]
    axes.set_xlabel(sweep.parameter + (f" ({unit})" if unit else ""))
    axes.set_ylabel("largest push balanced (N s)")
    axes.set_title(f"{sweep.body}, foot x{sweep.foot_scale:g}")
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
