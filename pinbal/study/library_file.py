"""A trajectory library on disk: OUT/cache/<body>_foot<f>/<forward|backward>/library.npz and
exchange_log.json, as ``pinbal library`` and ``pinbal reproduce`` write them (docs/outputs.md).

``save_library`` writes one atomically; ``load_library`` reads it back for a rebuild's cache (None
unless it was built with the same settings and seed); ``find_library`` reads the library of a
body, foot, support and direction under a folder a user names (``--library OUT``), whatever
settings it was built with, and says in one line what is wrong when it cannot.
"""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from pinbal.control.problem import BalanceProblem
from pinbal.errors import InputError
from pinbal.files import atomic_write, write_json
from pinbal.model.body import Body
from pinbal.settings import DEFAULT, BalanceSettings
from pinbal.solvers.boxddp import Solution
from pinbal.study.layout import body_label, direction_label, task_dir
from pinbal.study.library import Entry, Library


def save_library(folder: Path, library: Library, seed: int = 0) -> None:
    """folder/library.npz (the trajectories by push, the settings and random-start seed) and
    folder/exchange_log.json (the improvements and the solves by step), atomically."""
    pushes = sorted(library.entries, key=abs)
    entries = [library.entries[p] for p in pushes]

    def write_npz(tmp: Path) -> None:
        with open(tmp, "wb") as stream:
            np.savez(
                stream, pushes=np.array(pushes), on_grid=np.array([e.on_grid for e in entries]),
                seeds=np.array([e.seed for e in entries]), costs=np.array([e.solution.cost for e in entries]),
                xs=np.stack([e.solution.xs for e in entries]), us=np.stack([e.solution.us for e in entries]),
                K=np.stack([e.solution.K for e in entries]), sweeps=np.array(library.sweeps),
                settings=np.array(repr(library.settings)), seed=np.array(seed),
            )
    atomic_write(folder / "library.npz", write_npz)
    write_json(folder / "exchange_log.json", {"sweeps": library.sweeps, "improvements": library.log,
                                              "solves": library.solves})


def load_library(folder: Path, body: Body, settings: BalanceSettings = DEFAULT, seed: int = 0) -> Library | None:
    """The library ``save_library`` wrote, or None when it is missing, corrupt, has a diverged
    trajectory or was built with other settings or another seed."""
    try:
        with np.load(folder / "library.npz") as data:
            if str(data["settings"]) != repr(settings) or int(data["seed"]) != seed:
                return None
        return read_library(folder, body, settings)
    except Exception:
        return None


def read_library(folder: Path, body: Body, settings: BalanceSettings = DEFAULT) -> Library:
    """The library in ``folder``, its problems posed with ``settings``; raises ValueError when a
    trajectory diverged (an older pinbal adopted them) or its states are not the body's, and
    OSError, KeyError or ValueError when a file is missing or corrupt."""
    log = json.loads((folder / "exchange_log.json").read_text())
    with np.load(folder / "library.npz") as data:
        xs_all = data["xs"]
        if xs_all.ndim != 3 or xs_all.shape[2] != 2 * body.nq:
            raise ValueError(f"its states have {xs_all.shape[-1]} numbers, {body.name}'s {2 * body.nq}")
        if not np.all(np.isfinite(xs_all)):
            raise ValueError("a trajectory diverged")
        us_all, K_all, costs, seeds, on_grid = (data[key] for key in ("us", "K", "costs", "seeds", "on_grid"))
        entries = {}  # each array read once: an npz reads a whole array at every data[key]
        for i, push in enumerate(data["pushes"].tolist()):
            xs, us, K = xs_all[i], us_all[i], K_all[i]
            solution = Solution(xs=xs, us=us, k=np.zeros_like(us), K=K, Vx=np.empty(0), Vxx=np.empty(0),
                                cost=float(costs[i]), iterations=0, converged=True, reason="cached")
            problem = BalanceProblem(body, push, settings, start=xs[0])
            entries[push] = Entry(push, problem, solution, str(seeds[i]), bool(on_grid[i]))
    direction = int(np.sign(next(iter(entries))))
    return Library(body, direction, entries, log["improvements"], int(log["sweeps"]), settings, log["solves"])


def find_library(out: Path, body: Body, direction: int, settings: BalanceSettings = DEFAULT) -> Library:
    """The library of ``body`` (its foot), ``settings``' support and ``direction`` under ``out``, as
    ``pinbal library`` wrote it there, its problems posed with the default settings on that
    support; read once per process. InputError, one line, when there is none or it cannot be read."""
    support = replace(DEFAULT, support=settings.support, friction=settings.friction)  # what the policy depends on
    key = (str(out), body.source, body.foot_scale, direction, support.support, support.friction)
    if key not in _FOUND:
        _FOUND[key] = _read_found(out, body, direction, support)
    return _FOUND[key]


_FOUND: dict[tuple, Library] = {}  # find_library's, by (out, body, foot, direction, support, friction)


def _read_found(out: Path, body: Body, direction: int, settings: BalanceSettings) -> Library:
    folder = task_dir(Path(out), body.source, body.foot_scale, direction, settings.support, settings.friction)
    which = f"{body_label(body.source)} foot {body.foot_scale:g} {direction_label(direction)}"
    if not (folder / "library.npz").is_file():
        side = "forward" if direction > 0 else "backward"
        build = (f"pinbal library {body.source} --foot-scale {body.foot_scale:g} --direction {side} --out {out}"
                 if settings.support == "box" else f"pinbal reproduce --body {body.source} --support contact "
                 f"--friction {settings.friction:g} --out {out}")
        raise InputError(f"--library {out}: no library of {which} ({settings.support} support) in {folder}; build it "
                         f"with: {build}")
    try:
        return read_library(folder, body, settings)
    except (OSError, KeyError, ValueError) as error:
        raise InputError(f"--library {out}: the library of {which} in {folder} cannot be used: {error}") from None
