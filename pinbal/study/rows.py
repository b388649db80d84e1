"""The sweep rows of a reproduction: the one row filter.

A result (one task: body, foot, direction) holds ``rows``, one summary per push and controller;
a row carries its own ``body``, ``foot_scale``, ``controller`` and signed ``push``.
"""
from __future__ import annotations

import numpy as np

FOOT_TOLERANCE = 1e-6


def select_rows(results: list[dict], body: str, foot: float, controller: str,
                direction: int | None = None) -> list[dict]:
    """The rows of one body, foot scale and controller, of one direction (the push's sign) or both.

    Ordered along the push: by size within one direction, by signed push over both."""
    rows = [r for result in results for r in result["rows"]
            if r["body"] == body and abs(r["foot_scale"] - foot) < FOOT_TOLERANCE and r["controller"] == controller
            and (direction is None or np.sign(r["push"]) == direction)]
    return sorted(rows, key=lambda r: r["push"] * (direction or 1))
