"""The ``pinbal sweep`` command: thresholds against one parameter (``pinbal.study.sweep``)."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import click

from pinbal.errors import InputError, PinbalError, Terminated
from pinbal.push_shape import PROFILES
from pinbal.settings import FORESIGHTS, SUPPORTS
from pinbal.study.sweep import CONTROLLERS, PARAMETERS


def _numbers(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise InputError(f"--values {text}: give numbers, comma-separated (e.g. 0,0.1,0.2)") from None


@click.command()
@click.option("--body", "body_name", default="two_link", show_default=True,
              help="A built-in body, an example-robot-data humanoid or a URDF path (as pinbal solve's).")
@click.option("--foot-scale", type=float, default=1.0, show_default=True,
              help="Foot size relative to the URDF's (the value itself with --param foot-scale).")
@click.option("--param", "parameter", type=click.Choice(tuple(PARAMETERS)), required=True,
              help="What varies: duration (s), delay (ms), noise (rad, with 10x that in rad/s), site-height (m "
                   "along --site-link), angle (degrees), mass-scale (of the simulated body), foot-scale.")
@click.option("--values", required=True, help="The parameter's values, comma-separated.")
@click.option("--controllers", default="ddp,lqr", show_default=True,
              help=f"Comma-separated, of {', '.join(CONTROLLERS)} (-aware: the delay-aware variant, --predict; "
                   "library, library_loo: the policies of the libraries in --library).")
@click.option("--library", "library_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="With a library controller: the folder pinbal library (or reproduce) wrote its libraries in; "
                   "each direction's and foot's is used.")
@click.option("--direction", type=click.Choice(("forward", "backward", "both")), default="both", show_default=True)
@click.option("--profile", type=click.Choice(PROFILES), default="rect", show_default=True,
              help="The force's shape of a push that lasts (--param duration).")
@click.option("--foresight", type=click.Choice(FORESIGHTS), default="known", show_default=True,
              help="What the controllers know of a push that lasts (as pinbal threshold's).")
@click.option("--site-link", default=None, help="The link of --param site-height [default: the push link's].")
@click.option("--support", type=click.Choice(SUPPORTS), default="box", show_default=True)
@click.option("--tolerance", type=float, default=0.05, show_default=True, help="Each bracket's width, N s.")
@click.option("--largest", type=float, default=80.0, show_default=True, help="The largest grid push probed, N s.")
@click.option("--trials", type=click.IntRange(min=1), default=20, show_default=True,
              help="Noise seeds per probe, under --param noise (a push balances when 95 % of them do).")
@click.option("--seed", type=int, default=0, show_default=True, help="The first noise seed.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("sweep"),
              show_default=True, help="Folder for sweep.json, sweep.csv, sweep.png and the resumable cache.")
@click.option("--jobs", type=click.IntRange(min=1), default=None, help="Worker processes [default: all cores].")
@click.option("--engine", type=click.Choice(("local", "ray")), default="local", show_default=True,
              help="local, a process pool of --jobs workers; ray, Ray tasks. Same results either way.")
@click.option("--address", default=None, help="A running Ray cluster's address (with --engine ray).")
@click.option("--no-figure", is_flag=True, help="Skip sweep.png.")
def sweep(body_name, foot_scale, parameter, values, controllers, library_dir, direction, profile, foresight, site_link,
          support, tolerance, largest, trials, seed, out_dir, jobs, engine, address, no_figure):
    """Thresholds swept over one parameter, with their figure.

    For every value, controller and direction, pinbal threshold's bracket (grid, then bisection to
    --tolerance), each a task on the engine, cached in OUT/cache as it ends: a rerun reuses them.
    Writes OUT/sweep.json, OUT/sweep.csv and OUT/sweep.png (the threshold against the parameter;
    for a body of one joint, its exact bound dashed). Progress: a bar of the thresholds.

    \b
    Examples:
      pinbal sweep --body two_link --param duration --values 0,0.1,0.2,0.5,1
      pinbal sweep --body two_link --param delay --values 0,50,100,150,200 --controllers ddp,ddp-aware,lqr,lqr-aware
      pinbal sweep --body one_link --param mass-scale --values 0.8,0.9,1,1.1,1.2 --direction forward
      pinbal sweep --body two_link --param noise --values 0,0.002,0.005 --controllers lqr --trials 20
      pinbal sweep --body two_link --param delay --values 0,50,100 --controllers library,library-aware --library rep
    """
    from tqdm import tqdm

    from pinbal.engine import make_engine, running
    from pinbal.study.sweep import Sweep, draw, sweep_point, write_results

    try:
        plan = Sweep(body_name, foot_scale, parameter, _numbers(values), tuple(c.strip() for c in controllers.split(",")),
                     {"forward": (1,), "backward": (-1,), "both": (1, -1)}[direction], profile, site_link, support,
                     tolerance, largest, trials, seed, None if library_dir is None else str(library_dir.resolve()),
                     foresight)
        tasks = plan.tasks()
        workers = jobs or os.cpu_count() or 1
        run = make_engine(engine, workers if engine == "ray" else min(workers, len(tasks)), address)
    except PinbalError as error:
        click.echo(f"pinbal: error: {error}", err=True)
        sys.exit(2 if isinstance(error, InputError) else 1)
    out = out_dir.resolve()
    with tqdm(total=len(tasks), desc=f"sweep {parameter}", unit="threshold", file=sys.stderr) as bar:
        try:
            with running(run, out / "cache"):
                rows = run.map(sweep_point, [(plan, *task, out) for task in tasks], lambda row: bar.update())
        except (KeyboardInterrupt, Terminated):
            raise
        except PinbalError as error:
            click.echo(f"pinbal: error: {error}", err=True)
            sys.exit(1)
    write_results(out, plan, rows)
    figure = None if no_figure else draw(out, plan, rows)
    for row in rows:
        side = "forward" if row["direction"] > 0 else "backward"
        bound = "" if row["bound"] is None else f" (bound {row['bound']:.3f})"
        found = "balances no probed push" if row["balanced"] is None else f"balances up to {row['balanced']:+.3f} N s"
        click.echo(f"{parameter} {row['value']:g} {row['controller']} {side}: {found}{bound}")
    click.echo(f"written to {out}" + ("" if figure is None else f" (figure {figure.name})"))
