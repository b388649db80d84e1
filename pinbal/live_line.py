"""Progress on stderr for a command that runs long: permanent lines, and one status line that is
rewritten in place (tqdm) with the solve under way, its iteration, cost and time.

The status line is shown only on a terminal and redrawn at most every REFRESH seconds; piped or
captured, stderr gets the permanent lines alone.
"""
from __future__ import annotations

import sys
import time

from tqdm import tqdm

REFRESH = 0.1  # s


class LiveLine:
    """``line(text)`` prints a permanent line above the status line; ``status(text)`` rewrites it."""

    def __init__(self, stream=None):
        self._stream = stream or sys.stderr
        shown = hasattr(self._stream, "isatty") and self._stream.isatty()
        self._bar = tqdm(file=self._stream, bar_format="{desc}", disable=not shown, leave=False)
        self._drawn = 0.0

    def line(self, text: str) -> None:
        """A permanent line (the status line is redrawn below it)."""
        self._bar.write(f"  {text}", file=self._stream)

    def status(self, text: str) -> None:
        """The status line, redrawn unless it was drawn less than REFRESH seconds ago."""
        now = time.monotonic()
        if now - self._drawn >= REFRESH:
            self._bar.set_description_str(f"  {text}")
            self._drawn = now

    def close(self) -> None:
        """Clear the status line."""
        self._bar.close()

    def __enter__(self) -> LiveLine:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
