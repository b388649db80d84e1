"""The ``pinbal threshold`` command: the largest push a controller balances (``pinbal.study.threshold``)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from pinbal.errors import InputError, PinbalError
from pinbal.settings import SUPPORTS, BalanceSettings
from pinbal.solvers.errors import SolverError
from pinbal.study.controller_names import CONTROLLERS, LIBRARY_CONTROLLERS
from pinbal.study.loop_options import loop_options, resolve_loop
from pinbal.study.push_options import push_options, resolve_push


@click.command()
@click.option("--body", "body_name", default="two_link", show_default=True,
              help="A built-in body, an example-robot-data humanoid or a URDF path (as pinbal solve's).")
@click.option("--foot-scale", type=float, default=1.0, show_default=True, help="Foot size relative to the URDF's.")
@click.option("--direction", type=click.Choice(("forward", "backward")), default="forward", show_default=True,
              help="The push's direction: forward pushes +x.")
@click.option("--controller", type=click.Choice(CONTROLLERS), default="ddp", show_default=True,
              help="ddp: the optimum of pinbal solve; lqr: the LQR baseline of pinbal lqr; library: the "
                   "nearest-knot policy of the trajectory library in --library; library_loo: the same without "
                   "the push's own trajectory (a grid push's).")
@click.option("--library", "library_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="With --controller library or library_loo: the folder pinbal library (or reproduce) wrote "
                   "its libraries in (its --out); the body's, foot's and direction's is used.")
@click.option("--tolerance", type=float, default=0.05, show_default=True,
              help="Width of the final bracket, N s.")
@click.option("--largest", type=float, default=50.0, show_default=True,
              help="The largest grid push probed, N s: beyond it the threshold is reported as not found.")
@click.option("--support", type=click.Choice(SUPPORTS), default="box", show_default=True,
              help="box: the paper's constant ankle torque bound; contact: the foot as a real support.")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="Processes that share each rung's solves (the same plans).")
@click.option("--json", "json_path", type=click.Path(dir_okay=False, allow_dash=True, path_type=Path),
              help="Write the bracket and every probe's summary as JSON to this file ('-': standard output).")
@click.option("--quiet", is_flag=True, help="No line per probe.")
@click.option("--trials", type=click.IntRange(min=1), default=1, show_default=True,
              help="With --noise: closed loops per probe, the noise seeds --seed, --seed + 1, ...; a push "
                   "balances when 95 % of them do (each probe's share with its Wilson interval).")
@push_options
@loop_options
def threshold(body_name, foot_scale, direction, controller, library_dir, tolerance, largest, support, jobs, json_path,
              quiet, trials, duration, profile, site, angle, foresight, **loop):
    """The largest push a controller balances, bracketed and bisected.

    Probes the grid pushes (2.5 N s apart) in --direction until the first one falls, then halves
    the bracket between the last balanced push and the first fall until it is at most
    --tolerance wide. Each probe is a pinbal solve (or lqr) of its own, reported on stderr as it
    ends. A body of one joint also gets its exact bound: the largest push that braking at the
    full ankle torque from the first step it can act (after --delay) does not prove lost; no
    controller exceeds it. Where full braking would stop the body before a lasting push's peak
    (a long half-sine), a controller that brakes and then holds still does less, and the line
    says how much: knowing the push, the optimum leans into it first. The verdict is taken to
    change once along the push's size.

    \b
    Examples:
      pinbal threshold --body one_link                        # just below its one-joint bound
      pinbal threshold --body two_link --controller lqr --direction backward
      pinbal threshold --body four_link --foot-scale 0.5 --json four_half.json
      pinbal threshold --body one_link --delay 100 --predict  # the delay-aware optimum and its bound
      pinbal threshold --body two_link --duration 0.3 --profile half-sine --site torso@0.8
      pinbal threshold --body two_link --controller lqr --noise 0.002,0.02 --trials 20
      pinbal threshold --body two_link --controller library --library reproduction --delay 50
    """
    from pinbal.files import write_json
    from pinbal.model.body import load_body
    from pinbal.push_shape import IMPULSE
    from pinbal.study.threshold import find_threshold

    sign = 1 if direction == "forward" else -1
    try:
        body = load_body(body_name, foot_scale)
        settings = BalanceSettings(support=support, **resolve_push(body, duration, profile, site, angle, foresight))
        sensing, true_body = resolve_loop(body, settings, **loop)
        library = _library(library_dir, controller, body, sign, settings)
        found = find_threshold(body, controller, sign, settings, tolerance, largest, jobs=jobs, sensing=sensing,
                               true_body=true_body, trials=trials, library=library, **_reporters(quiet, trials))
        bound = _one_joint_bounds(body, sign, settings, sensing) if true_body is None else None
    except (PinbalError, SolverError) as error:
        click.echo(f"pinbal: error: {error}", err=True)
        sys.exit(2 if isinstance(error, InputError) else 1)
    result = {"body": body.source, "foot_scale": foot_scale, "support": support, "tolerance": tolerance,
              **({} if sensing.ideal else sensing.as_dict()),
              **({} if true_body is None else {"true_body": true_body.name}),
              **({} if settings.push_shape == IMPULSE else
                 dict(settings.push_shape.as_dict(), push_foresight=settings.foresight)),
              **({} if library is None else {"library": str(library.resolve())}),
              "one_joint_bound": None if bound is None else bound[0],
              "one_joint_braking_and_holding": None if bound is None else bound[1], **found.as_dict()}
    to_stdout = json_path is not None and str(json_path) == "-"
    click.echo(_line(body.name, foot_scale, found, bound), err=to_stdout)
    if to_stdout:
        click.echo(json.dumps(result, indent=2))
    elif json_path is not None:
        write_json(json_path, result)


def _library(folder: Path | None, controller: str, body, sign: int, settings: BalanceSettings) -> Path | None:
    """--library, checked before any probe: given with a library controller only, the body's
    library there readable (``pinbal.study.library_file.find_library``)."""
    from pinbal.study.library_file import find_library

    if (folder is None) != (controller not in LIBRARY_CONTROLLERS):
        raise InputError(f"--library goes with --controller {' or '.join(LIBRARY_CONTROLLERS)}, and they need it")
    if folder is not None:
        find_library(folder, body, sign, settings)
    return folder


def _reporters(quiet: bool, trials: int) -> dict:
    """find_threshold's on_probe (one trial) or on_rate (several): a line per probe on stderr."""
    if quiet:
        return {}
    if trials == 1:
        return {"on_probe": lambda summary: click.echo(
            f"  {summary.push:+.3f} N s: {'FALLS' if summary.falls else 'balances'}", err=True)}
    return {"on_rate": lambda rate: click.echo(
        f"  {rate.push:+.3f} N s: {'balances' if rate.balances else 'FALLS'} ({_rate(rate)})", err=True)}


def _rate(rate) -> str:
    """'19 of 20 trials balance, Wilson 95 %: 0.76-0.99'."""
    low, high = rate.interval
    return f"{rate.balanced} of {rate.trials} trials balance, Wilson 95 %: {low:.2f}-{high:.2f}"


def _one_joint_bounds(body, sign: int, settings: BalanceSettings, sensing) -> list[float] | None:
    """[the bound, the braking-and-holding controller's push] (``pinbal.model.one_joint_bound``) of a
    one-joint body on the box support; None for any other."""
    from pinbal.model.one_joint_bound import one_joint_bound

    if body.nq != 1 or settings.support != "box":
        return None
    delay = sensing.delay_steps(settings.time_step)
    return [one_joint_bound(body, sign, delay_steps=delay, shape=settings.push_shape, braking=braking)
            for braking in ("full", "hold")]


def _line(name: str, foot_scale: float, found, bound: list[float] | None) -> str:
    """'one_link (ddp), forward, foot x1: balances up to +17.148 N s, falls at +17.188 (12 probes); ...'."""
    where = f"{name} ({found.controller}), {'forward' if found.direction > 0 else 'backward'}, foot x{foot_scale:g}"
    balanced = "balances no probed push" if found.balanced is None else f"balances up to {found.balanced:+.3f} N s"
    falls = "no probed push falls" if found.falls is None else f"falls at {found.falls:+.3f} N s"
    at = found.rate_at(found.balanced)
    probes = f"{len(found.rates)} probes of {found.rates[0].trials} trials" if found.rates else f"{len(found.probes)} probes"
    line = f"{where}: {balanced}{'' if at is None else f' ({_rate(at)})'}, {falls} ({probes})"
    if bound is None:
        return line
    full, held = bound
    line += f"; the one-joint bound: {full:.3f} N s"
    return line if full - held <= 1e-9 * max(1.0, full) else line + f" (braking and holding balances {held:.3f})"
