"""What a claim reads: the rows of one body and foot, and the thresholds measured on them.

On the rows of one body, foot, controller and direction, ordered by push size:

- ``saturates`` the smallest push whose closed loop saturates the ankle torque;
- ``falls`` the smallest push that falls; ``handles`` the largest push below it (every push up
  to it balances); None when nothing falls (then the grid's largest push is handled);
- ``transition`` the smallest balanced push whose strategy label is not ``ankle``.
"""
from __future__ import annotations

from typing import NamedTuple

from pinbal.study.rows import select_rows


class Thresholds(NamedTuple):
    saturates: float | None
    falls: float | None
    handles: float | None


def saturates_at(rows: list[dict]) -> float | None:
    return next((abs(r["push"]) for r in rows if r["ankle_saturated"]), None)


def falls_at(rows: list[dict]) -> float | None:
    return next((abs(r["push"]) for r in rows if r["falls"]), None)


def handles(rows: list[dict]) -> float | None:
    largest = None
    for r in rows:
        if r["falls"]:
            break
        largest = abs(r["push"])
    return largest


def transition(rows: list[dict]) -> float | None:
    return next((abs(r["push"]) for r in rows if not r["falls"] and r["strategy"] != "ankle"), None)


def peak(row: dict, joint: str) -> float:
    """The largest |angle| of ``joint`` over the closed loop."""
    i = row["joints"].index(joint)
    return max(abs(row["q_min"][i]), abs(row["q_max"][i]))


def fmt(value: float | None) -> str:
    return "none on the grid" if value is None else f"{value:g}"


def parse_read(read: str) -> tuple[str, int]:
    """``"ddp+"`` -> ("ddp", 1), ``"lqr-"`` -> ("lqr", -1): a controller and a push direction."""
    if read[-1:] not in ("+", "-"):
        raise ValueError(f"a read is a controller and + or -, not {read!r}")
    return read[:-1], 1 if read[-1] == "+" else -1


class Sweep:
    """The rows a claim declared: its body, its feet, its (controller, direction) reads.

    Reading anything else raises, so a claim's declaration is what it reads."""

    def __init__(self, results: list[dict], body: str, feet: tuple[float, ...], reads: tuple[str, ...]):
        self.results, self.body, self.feet, self.reads = results, body, feet, reads

    def rows(self, read: str, foot: float | None = None) -> list[dict]:
        """The rows of ``read`` (e.g. ``"ddp+"``) on ``foot`` (the claim's first foot by default)."""
        foot = self.feet[0] if foot is None else foot
        if read not in self.reads or foot not in self.feet:
            raise KeyError(f"reads {read} on foot {foot:g}, not declared ({self.reads}, feet {self.feet})")
        return select_rows(self.results, self.body, foot, *parse_read(read))

    def balanced(self, read: str, foot: float | None = None) -> list[dict]:
        return [r for r in self.rows(read, foot) if not r["falls"]]

    def thresholds(self, read: str, foot: float | None = None) -> Thresholds:
        rows = self.rows(read, foot)
        return Thresholds(saturates_at(rows), falls_at(rows), handles(rows))

    def at(self, read: str, push: float) -> dict | None:
        """The row of ``read`` at push size ``push``, if on the grid."""
        return next((r for r in self.rows(read) if abs(r["push"]) == push), None)
