"""A replay as a self-contained web page, written without a browser: solve a push, save the
result, and write its meshcat scene (the body from the side, looping, with its strobe) to HTML.

    python examples/replay_html.py [FOLDER]      (default: ./replay_example)

Open FOLDER/replay.html in any browser, offline. The same as ``pinbal solve --out FOLDER`` then
``pinbal replay FOLDER --html FOLDER/replay.html``.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pinbal
from pinbal.run import save_run
from pinbal.viz.command import show
from pinbal.viz.overlay import Page
from pinbal.viz.replay import link_colours, load_result
from pinbal.viz.server import meshcat_server, write_static_html

PUSH = 17.5  # N s forward: the two-link body's hip strategy


def main(folder: Path) -> None:
    run = pinbal.run_push(pinbal.load_body("two_link"), PUSH, "ddp")
    save_run(run, folder)
    with meshcat_server() as server:  # a meshcat server on 127.0.0.1, stopped on exit
        viewer = server.visualizer()
        result = load_result(folder)
        overlay = Page(result.title, link_colours(result.body))  # the title, clock, legend and labels
        show(viewer, result, overlay, speed=1.0, strobe_dt=0.25)
        page = write_static_html(viewer, folder / "replay.html", overlay.html())
    print(f"{run.summary.strategy} strategy at {PUSH:+g} N s: wrote {page}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("replay_example"))
