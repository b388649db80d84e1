"""Replay from Python, in memory: ``pinbal.show(run)`` serves a run's page on 127.0.0.1,
``pinbal.save_html(run, path)`` writes it as a page that plays offline. ::

    run = pinbal.run_push(pinbal.load_body("two_link"), 20.0)
    pinbal.save_html(run, "two20.html")
    replay = pinbal.show(run)        # replay.url; replay.close() stops its server

Both take a ``pinbal.study.one_push.Run`` or what ``pinbal solve --out`` saved (its folder or trajectory.npz),
and draw the page of ``pinbal replay``: the replay, the strobe's copies every ``strobe`` seconds
(0: none), the title with the verdict, the legend and the scale.
"""
from __future__ import annotations

import contextlib
from pathlib import Path

import meshcat

from pinbal.study.one_push import Run
from pinbal.viz.overlay import Page
from pinbal.viz.replay import Result, link_colours, load_result, prepare_scene, show_replay, side_view
from pinbal.viz.server import MeshcatServer, meshcat_server, write_static_html
from pinbal.viz.strobe import show_strobe


def result_of(run: Run | str | Path) -> Result:
    """A run's replay as ``load_result`` reads a saved one, without the disk: its body, the closed
    loop's times and angles, push, controller and verdict. A path is loaded (``load_result``)."""
    if not isinstance(run, Run):
        return load_result(run)
    summary, n = run.summary, run.problem.body.model.nq
    return Result(source=Path(f"<run {summary.body} {summary.push:+g} N s>"), body=run.problem.body,
                  t=run.simulation.t, q=run.simulation.xs[:, :n], push=summary.push,
                  controller=summary.controller, falls=summary.falls, strategy=summary.strategy)


def draw(viewer: meshcat.Visualizer, result: Result, speed: float = 1.0, strobe: float = 0.25) -> Page:
    """The whole scene in ``viewer``: the replay on the left, the strobe views (unless ``strobe``
    is 0) right of it, the replay zoomed to their height (``pinbal.viz.strobe``), the camera on it
    all. Returns the overlay (title, clock, legend, labels) that goes over it."""
    page = Page(result.title, link_colours(result.body))
    prepare_scene(viewer)
    extent = show_replay(viewer, result, page, speed)
    if strobe > 0:
        extent = show_strobe(viewer, result, page, strobe, beside=extent)
    side_view(viewer, extent)
    return page


def save_html(run: Run | str | Path, path: str | Path, strobe: float = 0.25, speed: float = 1.0) -> Path:
    """Write the run's replay page to ``path``, self-contained: it plays offline with no server.
    Returns the path."""
    result = result_of(run)
    with meshcat_server() as server:
        viewer = server.visualizer()
        return write_static_html(viewer, path, draw(viewer, result, speed, strobe).html())


class Replay:
    """A served replay: its page at ``url`` (127.0.0.1 only) until ``close()``, the end of a
    ``with`` block, or the end of this process."""

    def __init__(self, result: Result, speed: float, strobe: float, port: int | None):
        self._stack = contextlib.ExitStack()
        self.server: MeshcatServer = self._stack.enter_context(meshcat_server(port))
        self.viewer = self.server.visualizer()
        self.server.set_overlay(draw(self.viewer, result, speed, strobe).html())
        self.url = self.server.web_url

    def close(self) -> None:
        """Stop the server (the page stops updating; a static copy needs ``save_html``)."""
        self._stack.close()

    def __enter__(self) -> Replay:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Replay({self.url})"

    def _repr_html_(self) -> str:
        """In a notebook: the page in a frame."""
        return f'<iframe src="{self.url}" width="100%" height="480" style="border: 0"></iframe>'


def show(run: Run | str | Path, strobe: float = 0.25, speed: float = 1.0, port: int | None = None) -> Replay:
    """Serve the run's replay page on http://127.0.0.1 (``port``, or the first free from 7000):
    open ``Replay.url`` in a browser; a notebook shows it inline."""
    return Replay(result_of(run), speed, strobe, port)
