"""The registry of claims: each claim of CLAIMS.md, the rows it reads, the function that measures it.

A claim function takes a :class:`~pinbal.study.claims.sweep.Sweep` of what it declared and returns
``(measured, agrees, note)``. A claim whose body and feet are not in this run (``--quick`` and
``--body`` leave bodies or feet out) is reported with ``agrees: false`` and the note "not
measured"; it is not called.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from pinbal.study.claims.sweep import Sweep
from pinbal.study.rows import select_rows

Outcome = tuple[str, bool, str]
MISSING = "not measured in this run (--quick and --body leave bodies or the half foot out)"
UNEXPLAINED = ("disagrees; cause not established by this run (candidates: the grid step, a local "
               "minimum of the ladder/exchange, a model detail the paper does not give)")


@dataclass(frozen=True)
class Claim:
    """``body`` None: a claim on every body of the run (it reads ``sweep.results``).
    ``explain``: the note of a disagreement the function left unexplained, from the sweep."""

    id: str
    paper: str
    body: str | None
    feet: tuple[float, ...]
    reads: tuple[str, ...]
    measure: Callable[[Sweep], Outcome]
    explain: Callable[[Sweep], str] | None = None

    def evaluate(self, results: list[dict]) -> dict:
        if self.body is not None and not all(_has(results, self.body, foot) for foot in self.feet):
            return _report(self.id, self.paper, "not measured", False, MISSING)
        sweep = Sweep(results, self.body, self.feet, self.reads)
        measured, agrees, note = self.measure(sweep)
        if not agrees and not note and self.explain is not None:
            note = self.explain(sweep)
        return _report(self.id, self.paper, measured, agrees, note or ("" if agrees else UNEXPLAINED))


REGISTRY: dict[str, Claim] = {}


def register(entry: Claim) -> Claim:
    if entry.id in REGISTRY:
        raise ValueError(f"claim {entry.id} registered twice")
    REGISTRY[entry.id] = entry
    return entry


def claim(cid: str, paper: str, body: str | None = None, *feet: float, reads: tuple[str, ...] = (),
          explain: Callable[[Sweep], str] | None = None):
    """Decorator: register the function as the measure of claim ``cid`` (``paper``: CLAIMS.md's words, short)."""
    def decorate(measure: Callable[[Sweep], Outcome]) -> Callable[[Sweep], Outcome]:
        register(Claim(cid, paper, body, tuple(feet), tuple(reads), measure, explain))
        return measure
    return decorate


def evaluate_all(results: list[dict]) -> list[dict]:
    """Every registered claim, in number order."""
    return [c.evaluate(results) for c in sorted(REGISTRY.values(), key=lambda c: int(c.id[1:]))]


def _has(results: list[dict], body: str, foot: float) -> bool:
    """The run swept this body and foot (its forward LQR rows are there)."""
    return bool(select_rows(results, body, foot, "lqr", 1))


def _report(cid, paper, measured, agrees, note) -> dict:
    return {"id": cid, "paper": paper, "measured": measured, "agrees": bool(agrees), "note": note}
