"""The ``pinbal`` command line: solve a push by DDP, or run the LQR baseline.

Light to import (``pinbal --help`` starts fast): the commands import the heavy modules
(Pinocchio, numba, meshcat, matplotlib) when they run, and the commands defined elsewhere load
through ``LAZY_COMMANDS``. Every PinbalError and SolverError is printed as one line,
``pinbal: error: ...``: status 2 for bad input (InputError), 1 for the others.
"""
from __future__ import annotations

import contextlib
import gc
import importlib
import json
import os
import signal
import sys
import traceback
from pathlib import Path

import click

from pinbal.errors import FileSystemError, InputError, PinbalError, Terminated
from pinbal.settings import BUILT_IN_BODIES, DEFAULT, SUPPORTS, BalanceSettings
from pinbal.solvers.errors import SolverError
from pinbal.study.loop_options import loop_options, resolve_loop
from pinbal.study.push_options import push_options, resolve_push

MAX_HORIZON = 120.0  # s
SHORT_LABELS = {"ankle": "a", "hip": "h", "squat": "s", "arm": "arm", "fall": "F"}  # F: falls


def _common_options(command):
    options = [
        click.option("--body", "body_name", default="two_link", show_default=True,
                     help=f"{', '.join(BUILT_IN_BODIES)}, an example-robot-data humanoid (reduced once and cached, "
                          "see pinbal bodies), or a path to a URDF obeying pinbal's conventions "
                          "(root link 'foot' with a box collision, a 'push' link, revolute joints about 0 -1 0)."),
        click.option("--push", type=float, default=15.0, show_default=True,
                     help="The push's impulse, N s, horizontal at the body's push site (its URDF's 'push' link: "
                          "mid-torso on the built-in bodies) unless --site and --angle say otherwise; positive "
                          "pushes forward (+x). With --duration, the total impulse of its force."),
        click.option("--foot-scale", type=float, default=1.0, show_default=True,
                     help="Foot size relative to the URDF's; scales the ankle torque limit (0.5 = half foot)."),
        click.option("--horizon", type=float, default=DEFAULT.horizon, show_default=True,
                     help=f"Optimization and simulation horizon, s, above 0.1 and at most {MAX_HORIZON:g} (the "
                          "LQR value is the terminal cost; memory and time grow linearly with it)."),
        click.option("--velocity-weight", type=float, default=None,
                     help="Weight of T*|qdot|^2 in the criterion [default: 1 for four_link, else 0]."),
        click.option("--support", type=click.Choice(SUPPORTS), default="box", show_default=True,
                     help="box: the paper's constant ankle torque bound; contact: the foot as a real support "
                          "(centre of pressure on the sole, no lift, friction cone), the dynamic limits."),
        click.option("--friction", type=float, default=DEFAULT.friction, show_default=True,
                     help="Friction coefficient of the foot on the ground (with --support contact)."),
        click.option("--json", "json_path", type=click.Path(dir_okay=False, allow_dash=True, path_type=Path),
                     help="Write the summary as JSON to this file ('-': standard output)."),
        click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
                     help="Save trajectory.npz (t, q, v, tau, K) and summary.json in this folder."),
        click.option("--quiet", is_flag=True,
                     help="No progress lines, nor the notice that numba compiles kernels before the run "
                          "(pinbal warmup compiles them ahead)."),
        click.option("--debug", is_flag=True, help="On bad input, also print the Python traceback."),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def _engine_options(command):
    """--starts, --engine, --address: the libraries' random starts and where their solves run."""
    options = [
        click.option("--starts", type=click.IntRange(min=0), default=None,
                     help="Random starts per library (seeded states near the push grid, solved and exchanged) "
                          f"[default: {DEFAULT.random_starts}, 1 with --quick]."),
        click.option("--engine", type=click.Choice(("local", "ray")), default="local", show_default=True,
                     help='Where the solves run: local, a process pool of --jobs workers; ray, Ray tasks '
                          '(pip install "pinbal[ray]"), on a Ray of --jobs CPUs started here or at --address. '
                          "Same results either way."),
        click.option("--address", default=None, help="A running Ray cluster's address (with --engine ray)."),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def _notice_compiles(bodies, controllers, support) -> None:
    """One line on stderr where numba will compile kernels that its cache lacks, before that long
    silent wait: which, and how long (``pinbal.model.kernel_cache``); nothing when all are cached."""
    from pinbal.model import kernel_cache as kernels

    try:
        line = kernels.announcement(bodies, controllers, support)
    except Exception:  # numba's cache internals changed: no notice rather than no command
        line = None
    if line:
        click.echo(line, err=True)


@contextlib.contextmanager
def _collections_paused():
    """The garbage collector off inside, and every object made so far frozen after (``gc.freeze``:
    no later collection walks it). Imports make some 10^5 objects that live to the exit; collecting
    them, during the imports and again while numba loads its kernels, took 0.15 s of a command."""
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
        gc.freeze()


def _run(controller, body_name, push, foot_scale, horizon, velocity_weight, json_path, out_dir, quiet,
         debug=False, support="box", friction=DEFAULT.friction, jobs=1, duration=0.0, profile="rect", site=None,
         angle=0.0, foresight="known", **loop):
    with _collections_paused():  # Pinocchio, numba and scipy: imported when a command runs
        from threadpoolctl import threadpool_limits

        from pinbal.control.optimize import Report
        from pinbal.files import write_json
        from pinbal.live_line import LiveLine
        from pinbal.model.body import load_body
        from pinbal.study.one_push import run_push, save_run

    try:
        if not 0.1 < horizon <= MAX_HORIZON:
            raise InputError(f"horizon {horizon} s is outside (0.1, {MAX_HORIZON:g}] s")
        if jobs < 1:
            raise InputError(f"--jobs must be at least 1, not {jobs}")
        _check_friction_needs_contact(support)
        body = load_body(body_name, foot_scale)
        settings = BalanceSettings(horizon=horizon, velocity_weight=velocity_weight, support=support,
                                   friction=friction, **resolve_push(body, duration, profile, site, angle, foresight))
        sensing, true_body = resolve_loop(body, settings, **loop)
        if not quiet:
            _notice_compiles([body] if true_body is None else [body, true_body], [controller], support)
        with LiveLine() as live, threadpool_limits(1):  # BLAS threads only slow the tiny matrices down
            report = Report() if quiet else Report(line=live.line, status=live.status)
            run = run_push(body, push, controller, settings, report, jobs, sensing, true_body)
    except (PinbalError, SolverError) as error:
        if debug:
            traceback.print_exc()
        _fail(error)
    summary = run.summary.as_dict()
    json_to_stdout = json_path is not None and str(json_path) == "-"
    click.echo(_human_summary(summary), err=json_to_stdout)  # stdout stays pure JSON with --json -
    if summary.get("converged") is False:
        click.echo(f"pinbal: warning: the final DDP solve did not converge ({summary.get('solver_reason')}); "
                   "the result is the last accepted iterate", err=True)
    if json_to_stdout:
        click.echo(json.dumps(summary, indent=2))
    elif json_path is not None:
        write_json(json_path, summary)
    if out_dir is not None:
        save_run(run, out_dir)
        click.echo(f"saved {out_dir / 'trajectory.npz'} and {out_dir / 'summary.json'}")


def _human_summary(s: dict) -> str:
    angles = ", ".join(f"{j} [{lo:+.3f}, {hi:+.3f}]" for j, lo, hi in zip(s["joints"], s["q_min"], s["q_max"]))
    torques = ", ".join(f"{j} {t:.1f}" for j, t in zip(s["joints"], s["tau_peak"]))
    stops = (f"joint stops caught it: {', '.join(s['stops_reached'])} (impulse {s['stop_impulse']:.3f} N m s)"
             if s["stops_reached"] else "no joint stop reached")
    plan = f", plan bound violation {s['plan_violation']:.1e} rad" if "plan_violation" in s else ""
    if "plan_contact_violation" in s:
        plan += f", plan contact violation {s['plan_contact_violation']:.1e}"
    contact = ""
    if s.get("support") == "contact":
        failure = f"fails ({s['contact_failure']}); " if s.get("contact_failure") else ""
        extremes = (f"peak CoP {s['cop_peak']:+.4f} m, min Fz {s['fz_min']:.1f} N, max |Fx|/Fz {s['friction_peak']:.3f}"
                    if s.get("cop_peak") is not None else "no supported step")
        contact = f"\n  contact (friction {s['friction']:g}): {failure}{extremes}"
    contact += _loop_line(s)
    case = f"{s['body']} ({s['controller']}), push {s['push']:+g} N s, foot x{s['foot_scale']:g}"
    if s["falls"]:  # the cost of a body that went over (held where it fell): no result to compare
        verdict = f"FALLS: {case} (cost {s['cost']:.4f} not comparable: the body fell)"
    else:
        verdict = f"{case}: balances, {s['strategy']} strategy, cost {s['cost']:.4f}{_cost_note(s)}"
    iterations = "" if s["controller"] == "lqr" else f"{s['iterations']} DDP iterations, "  # the LQR optimizes nothing
    return (
        f"{verdict}\n"
        f"  angles (rad): {angles}\n  peak torques (N m): {torques}"
        f"{'  (ankle saturated)' if s['ankle_saturated'] else ''}\n"
        f"  closed loop: {stops}{plan}{contact}\n"
        f"  {iterations}{s['seconds']:.1f} s"
    )


def _loop_line(s: dict) -> str:
    """'\n  sensing: delay 50 ms (delay-aware), noise 0.001 rad, 0.01 rad/s (seed 0); simulated on ...', or ''."""
    parts = []
    if "delay" in s:
        aware = "delay-aware" if s["predict"] else "delay-blind"
        angles, rates = s["noise"]
        noise = f"noise {angles:g} rad, {rates:g} rad/s (seed {s['noise_seed']})" if angles or rates else "no noise"
        parts.append(f"sensing: delay {s['delay'] * 1e3:g} ms ({aware}), {noise}")
    if "true_body" in s:
        parts.append(f"simulated on {s['true_body']}")
    return "".join(f"\n  {part}" for part in parts)


def _cost_note(s: dict) -> str:
    """What the printed cost is: the paper's criterion of the simulated closed loop, which differs
    from the last rung's plan cost (the progress lines) by the closed loop's deviation from the plan."""
    if "optimized_cost" not in s:
        return " (the criterion of the closed loop)"
    return f" (the criterion of the closed loop; the plan's own: {s['optimized_cost']:.4f})"


LAZY_COMMANDS = {  # name: (module, command, its line in ``pinbal --help``)
    "replay": ("pinbal.viz.command", "replay", "Replay a saved trajectory in meshcat, with a stroboscopic view."),
    "threshold": ("pinbal.study.threshold_command", "threshold",
                  "The largest push a controller balances, bracketed and bisected."),
    "sweep": ("pinbal.study.sweep_command", "sweep",
              "Thresholds swept over one parameter, with their figure."),
}


class _Commands(click.Group):
    """pinbal's commands: those of LAZY_COMMANDS import their module when they run or show their help."""

    def list_commands(self, ctx):
        return sorted({*self.commands, *LAZY_COMMANDS})

    def get_command(self, ctx, name):
        if name in LAZY_COMMANDS and name not in self.commands:
            module, command, _ = LAZY_COMMANDS[name]
            self.add_command(getattr(importlib.import_module(module), command), name)
        return self.commands.get(name)

    def format_commands(self, ctx, formatter):
        """The commands' help lines, without importing the lazy ones."""
        names = self.list_commands(ctx)
        limit = formatter.width - 6 - max(map(len, names))
        rows = [(name, self.commands[name].get_short_help_str(limit) if name in self.commands
                 else LAZY_COMMANDS[name][2]) for name in names]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]}, invoke_without_command=True)
@click.version_option(package_name="pinbal", prog_name="pinbal")
@click.pass_context
def cli(context):
    """pinbal: optimal-control balance of jointed bodies (Atkeson & Stephens 2007).

    A body standing on a foot is pushed at its push site (its URDF's 'push' link: mid-torso on the
    built-in bodies); one quadratic criterion, optimized by box-DDP over Pinocchio's dynamics with
    the joint bounds as constraints, chooses the ankle, hip, squat or arm strategy.
    """
    if context.invoked_subcommand is None:
        click.echo(context.get_help())


@cli.command()
@_common_options
@push_options
@loop_options
@click.option("--jobs", type=int, default=lambda: min(2, os.cpu_count() or 1), show_default="2, or 1 on one core",
              help="Processes that share each rung's independent solves (the same plan as on one). A rung's "
                   "batches hold two to five solves (more only when every guess falls), so more than 5 seldom "
                   "helps; measured on 2 cores only.")
def solve(**options):
    """Optimal balance after a push, by box-DDP (escaping local minima by continuation).

    Climbs a ladder of pushes (2.5 N s apart) up to --push, screening several initial guesses
    at each rung, with the joint bounds as constraints; then simulates the plan's feedback law
    on the body with its joint stops. Progress goes to stderr (a live line on a terminal). Large
    pushes near the body's limit take the longest (docs/performance.md, One push).

    \b
    Examples:
      pinbal solve --body two_link --push 20                  # the hip strategy
      pinbal solve --body four_link --push 10 --foot-scale 0.5 --out out/four10
      pinbal solve --body two_link --push 15 --support contact --friction 0.6
      pinbal solve --body my_robot.urdf --push 8 --json -      # summary as JSON on stdout
    """
    _run("ddp", **options)


@cli.command()
@_common_options
@push_options
@loop_options
def lqr(**options):
    """The LQR baseline: same criterion linearised at upright, torques clipped to the limits.

    No optimization: the gain G of the Riccati equation of the model linearised at upright,
    u = clip(-G x), simulated on the nonlinear body with its joint stops (the summary says
    when a stop caught it).

    \b
    Examples:
      pinbal lqr --body two_link --push 20                    # falls where solve balances
      pinbal lqr --body four_link --push -10 --foot-scale 0.5 --json lqr.json
      pinbal lqr --body two_link --push 15 --support contact  # torques projected on the contact
    """
    _run("lqr", **options)


@cli.command()
def template():
    """Print a commented template URDF for a body of your own, on standard output.

    \b
    Example:
      pinbal template > body.urdf
      pinbal solve --body body.urdf --push 5
    """
    from pinbal.model.body import template_urdf

    click.echo(template_urdf(), nl=False)


@cli.command()
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("reproduction"),
              show_default=True, help="Folder for the tables, claims report, figures and the resumable cache.")
@click.option("--quick", is_flag=True,
              help="Full foot only, grid 5 N s (plus 17.5 N s, the two-link transition), both directions; "
                   "the two-link body unless --body is given.")
@click.option("--body", "bodies", multiple=True,
              help=f"Reproduce this body only ({', '.join(BUILT_IN_BODIES)}, an example-robot-data humanoid, "
                   "see pinbal bodies, or a path to a URDF obeying pinbal's conventions, see pinbal template); "
                   "repeat for several [default: all, two_link with --quick]. "
                   "Claims on the others are reported as not measured.")
@click.option("--jobs", type=int, default=None, help="Worker processes [default: all cores].")
@click.option("--no-figures", is_flag=True, help="Skip the matplotlib figures.")
@click.option("--support", type=click.Choice(SUPPORTS), default="box", show_default=True,
              help="box: the paper's ankle torque bound; contact: the foot as a real support (cached apart).")
@click.option("--friction", type=float, default=DEFAULT.friction, show_default=True,
              help="Friction coefficient of the foot on the ground (with --support contact).")
@_engine_options
def reproduce(out_dir, quick, bodies, jobs, no_figures, support, friction, starts, engine, address):
    """Reproduce the paper: trajectory libraries with exchange, sweeps, claims report, figures.

    --quick is the short one; --support contact takes far longer than the box (its closed-loop
    simulations project every step on the contact). docs/reproduction.md has the times.

    Resumable: every result is cached in OUT/cache as it is computed; a rerun reuses it. Ctrl-C or
    SIGTERM stops the workers at once (exit status 130 or 143) and leaves complete entries only.

    Progress (stderr): a bar of the grid pushes of all tasks, one as the ladder finds its plan (cached
    ones at once), the task's later phases (random starts, exchange rounds, closed loops) named in it."""
    _check_engine(jobs, engine, address)
    from pinbal.model.body import load_body

    try:
        _check_friction_needs_contact(support)
        BalanceSettings(support=support, friction=friction)  # checks them, one line on a bad one
        for body in bodies:  # an example-robot-data name is reduced here, once, before the workers start
            load_body(body)
    except InputError as error:
        click.echo(f"pinbal: error: {error}", err=True)
        sys.exit(2)
    _notice_compiles([load_body(body) for body in bodies or BUILT_IN_BODIES], ("ddp", "lqr"), support)
    from pinbal.study.claims import headline
    from pinbal.study.layout import direction_label
    from pinbal.study.reproduce import reproduce as run_reproduction

    report = run_reproduction(out_dir, quick=quick, jobs=jobs, figures=not no_figures, bodies=bodies,
                              support=support, friction=friction, starts=starts, engine=engine, address=address)
    for result in report["results"]:
        for controller in ("ddp", "lqr"):
            rows = sorted((r for r in result["rows"] if r["controller"] == controller), key=lambda r: abs(r["push"]))
            fall = next((r["push"] for r in rows if r["falls"]), None)
            sat = next((r["push"] for r in rows if r["ankle_saturated"]), None)
            labels = " ".join(f"{abs(r['push']):g}:{'F' if r['falls'] else SHORT_LABELS[r['strategy']]}" for r in rows)
            caught = " ".join(f"{abs(r['push']):g}" for r in rows if r["stops_reached"])
            click.echo(f"{result['body']} foot {result['foot']:g} {direction_label(result['direction'])} "
                       f"{controller}: saturates: {_push_or_none(sat)}, falls: {_push_or_none(fall)}; {labels}"
                       + (f"; caught by a joint stop at {caught}" if caught else ""))
    click.echo(f"claims: {headline(report['claims'])} Exchange improvements: "
               f"{sum(len(r['log']['improvements']) for r in report['results'])}; "
               f"{report['timing']['seconds']:.0f} s; written to {out_dir}")


def _push_or_none(push: float | None) -> str:
    """A push of the reproduction's lines (-12.5), or "none" when nothing on the grid did it."""
    return "none" if push is None else f"{push:g}"


def _count(n: int, one: str, many: str) -> str:
    """'1 round', '2 rounds'."""
    return f"{n} {one if n == 1 else many}"


def _check_friction_needs_contact(support: str) -> None:
    """An InputError when --friction is given without --support contact (the box ignores it)."""
    if support != "contact" and click.get_current_context().get_parameter_source("friction") is not \
            click.core.ParameterSource.DEFAULT:
        raise InputError("--friction applies to the foot's contact: add --support contact")


def _check_engine(jobs, engine, address):
    """--jobs and --address as one line on a bad one (status 2)."""
    if jobs is not None and jobs < 1:
        click.echo("pinbal: error: --jobs must be at least 1", err=True)
        sys.exit(2)
    if address is not None and engine != "ray":
        click.echo("pinbal: error: --address needs --engine ray", err=True)
        sys.exit(2)


@cli.command()
@click.argument("body_name", metavar="BODY")
@click.option("--foot-scale", type=float, default=1.0, show_default=True,
              help="Foot size relative to the URDF's; scales the ankle torque limit (0.5 = half foot).")
@click.option("--direction", type=click.Choice(("forward", "backward", "both")), default="both", show_default=True,
              help="The push direction(s), one library each.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random starts.")
@click.option("--quick", is_flag=True, help="The grid of reproduce --quick (5 N s up to 20, plus 17.5), one sweep.")
@click.option("--horizon", type=float, default=DEFAULT.horizon, show_default=True,
              help=f"Optimization horizon, s, above 0.1 and at most {MAX_HORIZON:g}.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("reproduction"),
              show_default=True, help="Folder of the cache (the layout of pinbal reproduce, which reuses it).")
@click.option("--jobs", type=int, default=None, help="Workers [default: all cores].")
@_engine_options
def library(body_name, foot_scale, direction, seed, quick, horizon, out_dir, jobs, starts, engine, address):
    """Build the trajectory library of a body: the push ladder, N seeded random starts, exchange.

    BODY: one_link, two_link, four_link, an example-robot-data humanoid (see pinbal bodies) or a
    path to a URDF obeying pinbal's conventions (see pinbal template).

    Writes OUT/cache/BODY_foot<f>/<direction>/library.npz and exchange_log.json (docs/outputs.md), atomically, as
    pinbal reproduce does (which then reuses them); resumable: a library already there with the
    same settings and seed is kept. Ctrl-C stops the solves at once (status 130). Progress on stderr:
    the bar of pinbal reproduce (grid pushes, the phase under way).

    \b
    Example:
      pinbal library two_link --quick --starts 50 --direction forward --engine ray

    The time grows about linearly with --starts (docs/libraries.md).
    """
    _check_engine(jobs, engine, address)
    import os
    from dataclasses import replace

    from pinbal.engine import make_engine
    from pinbal.settings import QUICK
    from pinbal.study.layout import direction_label
    from pinbal.study.library_command import write_libraries

    try:
        if not 0.1 < horizon <= MAX_HORIZON:
            raise InputError(f"horizon {horizon} s is outside (0.1, {MAX_HORIZON:g}] s")
        settings = replace(QUICK if quick else DEFAULT, horizon=horizon)
        settings = settings if starts is None else replace(settings, random_starts=starts)
        directions = {"forward": (1,), "backward": (-1,), "both": (-1, 1)}[direction]
        from pinbal.model.body import load_body

        body = load_body(body_name, foot_scale)  # a bad body or foot: one line, before any worker starts
        run = make_engine(engine, jobs or os.cpu_count() or 1, address)
    except InputError as error:
        _fail(error)
    _notice_compiles([body], ("ddp",), settings.support)
    for s in write_libraries(body_name, foot_scale, directions, settings, seed, out_dir, run):
        solves = ", ".join(f"{key} {value}" for key, value in s["solves"].items())
        click.echo(f"{s['body']} foot {s['foot']:g} {direction_label(s['direction'])}: "
                   f"{'cached' if s['cached'] else 'built'}, {_count(s['trajectories'], 'trajectory', 'trajectories')}, "
                   f"{_count(s['sweeps'], 'round', 'rounds')}, {_count(s['improvements'], 'improvement', 'improvements')}; "
                   f"solves: {solves}; {s['seconds']:.1f} s, peak memory of this "
                   f"process {s['peak_memory_mb']:.0f} MB; in {s['folder']}")


@cli.command()
@click.argument("robot")
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Where to write the URDF [default: ROBOT.urdf].")
@click.option("--arms/--no-arms", default=True, show_default=True,
              help="One lumped arm on the shoulder pitch axis, or the arms folded into the trunk.")
@click.option("--joints", default="ankle,knee,hip,shoulder", show_default=True,
              help="The sagittal joints to keep (ankle included); a dropped joint merges its two segments.")
@click.option("--default", "fill", is_flag=True,
              help="Fill what the model lacks (limits, efforts, sole, shoulder pitch) and say what was filled.")
def sagittal(robot, out_path, arms, joints, fill):
    """Reduce an example-robot-data humanoid at its neutral pose to pinbal's planar chain.

    Both legs are lumped (masses and pitch inertias summed), pelvis, spine and head form the trunk,
    the arms one arm; bounds and torque limits come from the pitch joints, the foot from the sole.
    See pinbal/model/sagittal.py for the rules."""
    from pinbal.model.body import load_body
    from pinbal.model.sagittal import write_sagittal

    out_path = out_path or Path(f"{robot}.urdf")
    try:
        reduction = write_sagittal(robot, out_path, tuple(j.strip() for j in joints.split(",") if j.strip()),
                                   arms, fill)
    except InputError as error:
        click.echo(f"pinbal: error: {error}", err=True)
        sys.exit(2)
    for line in reduction.filled:
        click.echo(f"pinbal: {robot}: {line}", err=True)
    body = load_body(out_path)
    click.echo(f"wrote {out_path}: {robot} as {len(body.joint_names)} joints ({', '.join(body.joint_names)}), "
               f"{body.total_mass:.2f} kg, foot {body.foot_length:.3f} m")


@cli.command()
def bodies():
    """The built-in bodies and the installed example-robot-data's humanoids, which --body and
    `pinbal sagittal` reduce (from the index pinbal ships for the example-robot-data it pins; with
    another version, found in the package and described once, then read from the cache)."""
    from tqdm import tqdm

    from pinbal.model.body import describe_body, load_body
    from pinbal.model.sagittal import describe, humanoids, robot_names, shipped_index, unknown_robot_hint

    click.echo(f"{'body':<26} {'joints':>6} {'mass (kg)':>10} {'height (m)':>10}  sagittal chain")
    for name in BUILT_IN_BODIES:
        _echo_body_row(name, describe_body(load_body(name)))
    if not robot_names():
        click.echo(f"pinbal: no humanoids{unknown_robot_hint('')}", err=True)
        return
    names = humanoids()  # the shipped index's, or found in the package (then a bar: seconds a model)
    for name in tqdm(names, desc="example-robot-data humanoids", unit="model", leave=False,
                     disable=shipped_index() is not None):
        _echo_body_row(name, describe(name))


def _echo_body_row(name: str, row: dict) -> None:
    click.echo(f"{name:<26} {row['joints']:>6} {row['mass']:>10.2f} {row['height']:>10.2f}  {row['chain']}")


@cli.command()
def warmup():
    """Compile every numerical kernel once, ahead of the first runs.

    numba compiles the kernels on first use and caches them on disk (beside pinbal's modules, or in
    NUMBA_CACHE_DIR): without warmup, the first solve, the first with --support contact and the
    first humanoid each wait while theirs compile (saying so first, with an estimate). This
    compiles every kernel any command calls: the dynamics, derivatives, box-DDP and contact
    kernels, for both kinds of chain, planar (the built-in bodies) and non-planar (the humanoids'
    reductions); the number of joints needs no kernels of its own. A progress bar per
    kernel group on stderr; then what it compiled, and how long it took. What is cached already is
    left as it is: a second warmup finds everything cached and says so.
    """
    import time

    from tqdm import tqdm

    from pinbal.model import kernel_cache as kernels

    start = time.perf_counter()
    entries = kernels.every_entry()

    def bar(group, kind, count):
        return tqdm(total=count, desc=f"{group} ({kernels.KINDS[kind]})", unit="kernel", file=sys.stderr)

    where = os.environ.get("NUMBA_CACHE_DIR") or "the __pycache__ folders beside pinbal's modules"
    compiled = kernels.warm(entries, bar)
    for (group, kind), done in _by_group(compiled).items():
        click.echo(f"compiled {group} for {kernels.KINDS[kind]}: {len(done)} kernel{'s' * (len(done) > 1)}, "
                   f"{_duration(sum(seconds for _, seconds, _ in done))} ({_duration(sum(cpu for *_, cpu in done))} of CPU)")
    seconds = time.perf_counter() - start
    if compiled:
        click.echo(f"pinbal warmup: compiled {len(compiled)} of {len(entries)} kernels in {_duration(seconds)} "
                   f"({_duration(sum(cpu for *_, cpu in compiled))} of CPU), cached in {where}")
    else:
        click.echo(f"pinbal warmup: all {len(entries)} kernels are cached already, in {where}: nothing to compile "
                   f"({_duration(seconds)})")


def _by_group(compiled):
    """{(group, kind): [(entry, seconds, CPU seconds)]} of ``pinbal.model.kernel_cache.warm``, in their order."""
    groups = {}
    for done in compiled:
        groups.setdefault((done[0].group, done[0].kind), []).append(done)
    return groups


def _duration(seconds: float) -> str:
    """'4.2 s', '3 min 12 s'."""
    return f"{seconds:.1f} s" if seconds < 60 else f"{int(seconds // 60)} min {seconds % 60:.0f} s"


def _raise_terminated(signum, frame):
    raise Terminated


def _fail(error: Exception):
    """An error as one line on stderr; exit status 2 for bad input, 1 for the others."""
    click.echo(f"pinbal: error: {error}", err=True)
    sys.exit(2 if isinstance(error, InputError) else 1)


def main() -> None:
    """Entry point: usage errors (a non-numeric push, an unknown option) as one line, status 2;
    Ctrl-C (SIGINT) and SIGTERM unwind, clean-ups included, and exit with status 128 + the signal."""
    signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        status = _command()
    finally:
        gc.freeze()  # exit without the collection of numba's and Pinocchio's objects: 0.2-0.4 s of start-up
    sys.exit(status)


def _command() -> int:
    """The command's exit status (``main``)."""
    try:
        status = cli.main(standalone_mode=False)
    except (click.exceptions.Abort, Terminated) as stop:  # click turns KeyboardInterrupt into Abort
        click.echo("pinbal: interrupted", err=True)
        sys.exit(128 + (signal.SIGTERM if isinstance(stop, Terminated) else signal.SIGINT))
    except click.ClickException as error:
        click.echo(f"pinbal: error: {error.format_message()}", err=True)
        sys.exit(2)
    except (PinbalError, SolverError) as error:
        _fail(error)
    except OSError as error:  # one the writes do not name (atomic_write's are FileSystemErrors)
        _fail(FileSystemError(f"{error.filename}: {error.strerror}" if error.filename else str(error)))
    return status if isinstance(status, int) else 0


if __name__ == "__main__":
    main()
