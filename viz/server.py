"""A meshcat server bound to 127.0.0.1 only, run as a child process.

meshcat's own server (spawned by ``meshcat.Visualizer()`` or ``meshcat-server``) listens on
0.0.0.0 and [::]. This module runs meshcat's ZMQ-to-websocket bridge with its web page on the
loopback address only. ``python -m pinbal.viz.server [--port P] [--overlay FILE]`` prints
``zmq_url=...`` and ``web_url=...`` (or ``error=...``) on stdout; ``meshcat_server()`` starts it
and kills it on exit. With ``--overlay``, the page it serves carries that HTML before its
``</body>``, as ``write_static_html`` puts it into a static page (``pinbal.viz.overlay``).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import signal
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import meshcat
import tornado.ioloop
import tornado.web
from meshcat.servers.zmqserver import (
    VIEWER_HTML,
    VIEWER_ROOT,
    StaticFileHandlerNoCache,
    WebSocketHandler,
    ZMQWebSocketBridge,
)

from pinbal.errors import InputError
from pinbal.files import atomic_write

HOST = "127.0.0.1"


class _LoopbackApplication(tornado.web.Application):
    """meshcat's web application, listening on 127.0.0.1 whatever address it is given."""

    def listen(self, port, address=None, **kwargs):
        return super().listen(port, address=HOST, **kwargs)


def with_overlay(page: str, overlay: str) -> str:
    """The HTML ``page`` with ``overlay`` inserted before its last ``</body>``."""
    head, body_end, tail = page.rpartition("</body>")
    if not body_end:
        raise ValueError("the page has no </body>")
    return head + overlay + body_end + tail


class _PageWithOverlay(tornado.web.RequestHandler):
    """meshcat's viewer page with the overlay file's HTML (read at each request) inserted."""

    def initialize(self, overlay: Path | None):
        self.overlay = overlay

    def get(self):
        page = Path(VIEWER_ROOT, VIEWER_HTML).read_text(encoding="utf-8")
        overlay = "" if self.overlay is None else self.overlay.read_text(encoding="utf-8")
        self.set_header("Cache-Control", "no-store")
        self.write(with_overlay(page, overlay))


class _LoopbackBridge(ZMQWebSocketBridge):
    """meshcat's bridge with the same routes, served by ``_LoopbackApplication``; its page carries
    the HTML of the file ``overlay``."""

    def __init__(self, overlay: Path | None = None, **options):
        self.overlay = overlay  # before the base class's __init__, which calls make_app
        super().__init__(**options)

    def make_app(self):
        return _LoopbackApplication([
            (rf"/static/(?:{re.escape(VIEWER_HTML)})?", _PageWithOverlay, {"overlay": self.overlay}),
            (r"/static/(.*)", StaticFileHandlerNoCache, {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML}),
            (r"/", WebSocketHandler, {"bridge": self}),
        ])


@dataclass(frozen=True)
class MeshcatServer:
    """A running server: its process, the ZMQ address for clients, the page's URL and the file
    whose HTML the page carries (``set_overlay``)."""

    process: subprocess.Popen
    zmq_url: str
    web_url: str
    overlay_file: Path

    def set_overlay(self, overlay: str) -> None:
        """Insert ``overlay`` into the pages served from now on."""
        self.overlay_file.write_text(overlay, encoding="utf-8")

    def visualizer(self) -> meshcat.Visualizer:
        """A client of this server (meshcat's "You can open the visualizer" notice silenced)."""
        with contextlib.redirect_stdout(io.StringIO()):
            return meshcat.Visualizer(zmq_url=self.zmq_url)


@contextlib.contextmanager
def meshcat_server(port: int | None = None) -> Iterator[MeshcatServer]:
    """Run a loopback meshcat server on ``port`` (None: the first free port from 7000).

    Raises InputError when the port is busy. The server process is killed on exit.
    """
    with tempfile.TemporaryDirectory(prefix="pinbal-server-") as folder:
        overlay_file = Path(folder, "overlay.html")
        overlay_file.write_text("", encoding="utf-8")
        command = [sys.executable, "-u", "-m", "pinbal.viz.server", "--overlay", str(overlay_file)]
        command += [] if port is None else ["--port", str(port)]
        process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                   cwd=_folder_of_pinbal())
        try:
            lines = dict(_read_line(process) for _ in range(2))
            yield MeshcatServer(process, lines["zmq_url"], lines["web_url"], overlay_file)
        finally:
            process.kill()
            process.wait()
            process.stdout.close()


def _folder_of_pinbal() -> Path:
    """The folder holding this process's pinbal package. ``python -m`` puts the child's working
    folder first on its sys.path: started from a checkout, whose pinbal/ folder lacks pinbal.viz
    (the installed package maps viz/ into it), the child would import the checkout instead."""
    import pinbal

    return Path(pinbal.__file__).resolve().parent.parent


def write_static_html(viewer: meshcat.Visualizer, path: str | Path, overlay: str = "") -> Path:
    """Write the viewer's scene (and its animation), atomically, as a self-contained page that opens
    offline, with the HTML ``overlay`` before its ``</body>`` (FileSystemError if it cannot)."""
    path = Path(path)
    page = with_overlay(viewer.static_html(), overlay)
    atomic_write(path, lambda tmp: tmp.write_text(page, encoding="utf-8"))
    return path


def _read_line(process: subprocess.Popen) -> tuple[str, str]:
    line = process.stdout.readline().strip()
    key, _, value = line.partition("=")
    if key == "error":
        raise InputError(value)
    if key not in ("zmq_url", "web_url"):
        raise InputError(f"the meshcat server did not start (exit status {process.wait()})")
    return key, value


def _exit_with_parent(loop: tornado.ioloop.IOLoop) -> None:
    """Stop serving when the parent process dies (it may be killed before its finally runs)."""
    parent = os.getppid()
    tornado.ioloop.PeriodicCallback(lambda: os.getppid() != parent and loop.stop(), 500).start()


def main() -> None:
    """``python -m pinbal.viz.server``: serve until the parent process dies (module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=None, help="web port (default: first free from 7000)")
    parser.add_argument("--overlay", type=Path, default=None, help="HTML for the page, read at each request")
    arguments = parser.parse_args()
    port = arguments.port
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the parent, which stops us
    try:
        bridge = _LoopbackBridge(arguments.overlay, host=HOST, port=port)
    except OSError as error:
        print(f"error=port {port} on {HOST} is busy ({error.strerror}): choose another with --port", flush=True)
        sys.exit(1)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    sys.stdout = open(os.devnull, "w")  # nobody reads our stdout from now on
    _exit_with_parent(bridge.ioloop)
    bridge.run()


if __name__ == "__main__":
    main()
