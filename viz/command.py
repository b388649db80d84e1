"""The ``pinbal replay`` command: a saved trajectory in meshcat, served or as a static page."""
from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import click

from pinbal.errors import InputError
from pinbal.viz.display import draw
from pinbal.viz.replay import load_result
from pinbal.viz.server import meshcat_server, write_static_html


@click.command()
@click.argument("result", type=click.Path(path_type=Path))
@click.option("--strobe", "strobe_dt", type=click.FloatRange(min=0), default=0.25, show_default=True,
              help="Seconds between the strobe's copies of the body; 0 for no strobe.")
@click.option("--serve", is_flag=True,
              help="Serve the replay on http://127.0.0.1 (this machine only) until Ctrl-C. "
                   "The default when --html is not given.")
@click.option("--html", "html_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Write a self-contained page to FILE that plays the replay offline, with no server.")
@click.option("--speed", type=click.FloatRange(min=0, min_open=True), default=1.0, show_default=True,
              help="Playback speed: 1 is real time, 0.5 half speed.")
@click.option("--port", type=click.IntRange(1, 65535), default=None,
              help="Web port for --serve (default: the first free port from 7000).")
def replay(result: Path, strobe_dt: float, serve: bool, html_path: Path | None, speed: float,
           port: int | None) -> None:
    """Replay a saved trajectory in meshcat, with a stroboscopic view.

    RESULT is a result directory (from `pinbal solve --out DIR`) or its trajectory.npz. The page
    shows the body from the side (it faces +x, to the right) with the push as a red arrow at t = 0:
    the replay, looping, on the left, as tall as the strobe views; copies every --strobe seconds,
    fading in with time, overlaid right of it, then side by side, in as many lines as fill a 16:9
    window best, each with its time. A title names the body, push, foot, controller and verdict
    (balances and the strategy, or FALLS); play/pause, a time scrubber and readout, a legend of
    link colours (each link its own) and a scale in metres lie over the scene. The result's URDF
    is stored in it: it replays from anywhere.

    \b
    Examples:
      pinbal replay out/two_link --serve --speed 0.5
      pinbal replay out/two_link/trajectory.npz --html two_link.html --strobe 0.5
    """
    try:
        loaded = load_result(result)
        with meshcat_server(port) as server:
            viewer = server.visualizer()
            overlay = draw(viewer, loaded, speed, strobe_dt).html()
            server.set_overlay(overlay)
            if html_path is not None:
                click.echo(f"wrote {write_static_html(viewer, html_path, overlay)}")
            if serve or html_path is None:
                click.echo(f"replay of {loaded.source} at {server.web_url} (Ctrl-C to stop)")
                _serve_until_interrupted()
    except InputError as error:
        click.echo(f"pinbal: error: {error}", err=True)
        sys.exit(2)


def _serve_until_interrupted() -> None:
    """Sleep until Ctrl-C (SIGINT) or SIGTERM, either of which stops the command cleanly."""
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, signal.default_int_handler)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        click.echo("stopped")
