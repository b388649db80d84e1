"""``pinbal library``: the trajectory libraries of one body and foot, built on an engine, into
``pinbal reproduce``'s cache layout.

One library per direction (``pinbal.study.library.build_library``: the ladder, ``random_starts``
seeded random starts, the exchange rounds), its solves on the engine (``pinbal.engine``),
written atomically to OUT/cache/<body>_foot<f>/<forward|backward>/library.npz and
exchange_log.json (``pinbal.study.reproduce.save_library``), the directions one after the other. A
library already there with the same settings and seed is reused, so an interrupted run resumes
with the directions it had not finished, and ``pinbal reproduce --out OUT --starts N`` reuses the
libraries. Interrupted, the engine's tasks are stopped at once and what was written stays.
Progress: the bar of ``pinbal reproduce`` on stderr, one step per grid push as the ladder solves
it (a cached library's pushes at once), the phase (random starts, exchange round) in its postfix.
"""
from __future__ import annotations

import resource
import time
from pathlib import Path
from typing import Callable

from pinbal.engine import Engine, running
from pinbal.files import remove_partial_files
from pinbal.model.body import load_body
from pinbal.settings import BalanceSettings
from pinbal.study.layout import task_dir
from pinbal.study.library import Step, body_key, build_library, grid_pushes
from pinbal.study.library_file import load_library, save_library
from pinbal.study.reproduce import advance, push_bar


def write_libraries(body_name: str, foot: float, directions: tuple[int, ...], settings: BalanceSettings, seed: int,
                    out: Path, engine: Engine, progress: Callable[[str], None] | None = None,
                    progress_bar: bool = True) -> list[dict]:
    """Build (or reuse) the library of each direction into ``out``; one summary per direction."""
    out = Path(out)
    remove_partial_files(out / "cache")  # left by a run killed without clean-up (SIGKILL)
    body = load_body(body_name, foot)
    summaries = []
    total = sum(len(grid_pushes(direction, settings)) for direction in directions)
    with (push_bar(total, "library", progress_bar) as bar, running(engine, out / "cache"),
          engine.events(lambda step: advance(bar, step)) as report):
        for direction in directions:
            started = time.perf_counter()
            folder = task_dir(out, body_name, foot, direction, settings.support, settings.friction)
            pushes = grid_pushes(direction, settings)
            library = load_library(folder, body, settings, seed)
            cached = library is not None and all(any(abs(p - q) < 1e-9 for q in library.entries) for p in pushes)
            if cached:
                report(Step(*body_key(body), direction, "cached", tuple(pushes)))
            else:
                library = build_library(body, pushes, settings, seed, progress, engine, report)
                save_library(folder, library, seed)
            summaries.append({
                "body": body.source, "foot": foot, "direction": direction, "folder": str(folder), "cached": cached,
                "trajectories": len(library.entries),
                "sweeps": library.sweeps, "improvements": len(library.log), "solves": library.solves,
                "seconds": time.perf_counter() - started,
                "peak_memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            })
    return summaries
