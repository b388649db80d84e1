"""A replay as a self-contained web page, written without a browser: solve a push and write its
meshcat scene (the body from the side, looping, with its strobe) to HTML, in memory.

    python examples/replay_html.py [FILE]      (default: ./replay_example.html)

Open FILE in any browser, offline. The same as ``pinbal solve --out DIR`` then
``pinbal replay DIR --html FILE``; ``pinbal.show(run)`` serves it instead.
"""
from __future__ import annotations

import sys

import pinbal

PUSH = 17.5  # N s forward: the two-link body's hip strategy


def main(path: str) -> None:
    run = pinbal.run_push(pinbal.load_body("two_link"), PUSH, "ddp")
    page = pinbal.save_html(run, path, strobe=0.25)
    print(f"{run.summary.strategy} strategy at {PUSH:+g} N s: wrote {page}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "replay_example.html")
