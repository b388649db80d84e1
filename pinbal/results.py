"""What a result is, and where it is kept.

- ``Summary``: the summary of one simulated closed loop, built by ``summarise`` alone, for
  ``pinbal solve``/``lqr`` (``pinbal.run``) and ``pinbal reproduce`` alike. Its fall rule is
  ``pinbal.simulate.falls`` (a non-finite state falls).
- Files: ``atomic_write`` (never a partial file) and ``write_json``; the cache layout of
  ``pinbal reproduce``, OUT/cache/<body>_foot<f>/<forward|backward>/<push>_<controller>.*
  (``task_dir``, ``push_name``).
- ``direction_label``: a direction as the tables and progress lines write it; ``body_label``: a
  body as file names write it.

Light on purpose: nothing here imports Pinocchio (``pinbal.viz.server`` uses ``atomic_write``).
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import MISSING, dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from pinbal.errors import FileSystemError
from pinbal.strategy import strategy_of

if TYPE_CHECKING:  # for the annotations only: pinbal.problem imports Pinocchio
    from pinbal.problem import BalanceProblem
    from pinbal.simulate import Simulation

FIRST_MOTION = 0.01  # rad
PARTIAL = ".partial-"  # atomic_write's temporary files are named .<name>.partial-<random><suffix>


@dataclass(frozen=True)
class Summary:
    """One closed loop. ``cost`` is the paper's criterion (plus the terminal value) of the
    simulated trajectory; ``stop_impulse`` (N m s) and ``stops_reached`` say whether the body's
    stops caught the controller. The fields with a default are the controller's details (the
    optimizer's, the library's); ``as_dict`` leaves out those not given."""

    body: str
    push: float
    foot_scale: float
    controller: str
    cost: float
    falls: bool
    ankle_saturated: bool
    strategy: str
    stop_impulse: float
    stops_reached: list[str]
    joints: list[str]
    q_min: list[float]
    q_max: list[float]
    tau_peak: list[float]
    tau0: list[float]
    first_motion: list[int]
    horizon: float  # s
    velocity_weight: float
    seed: str | None = None  # the initial guess the optimum came from
    solves: int | None = None
    converged: bool | None = None
    solver_reason: str | None = None
    optimized_cost: float | None = None  # of the plan
    open_loop_cost: float | None = None  # of the plan, by the criterion of this problem
    open_loop_falls: bool | None = None
    plan_violation: float | None = None  # rad, the plan's largest bound violation
    iterations: int | None = None
    seconds: float | None = None
    library_trajectories: int | None = None
    distinct_knots_used: int | None = None
    falls_without_stops: bool | None = None  # only when a stop engaged: does the same law fall without stops?
    support: str | None = None  # "contact" when the foot is a real support (pinbal.contact); else the box
    friction: float | None = None
    cop_peak: float | None = None  # m from the ankle (signed), the centre of pressure farthest out
    fz_min: float | None = None  # N, the smallest normal force
    friction_peak: float | None = None  # the largest |Fx| / Fz
    contact_failure: str | None = None  # lifts, slips, tips: why no supported torque existed (a fall)
    plan_contact_violation: float | None = None  # the plan's largest contact constraint violation

    def as_dict(self) -> dict:
        """The summary as a JSON object (a table row), in field order, details given only."""
        values = ((f.name, getattr(self, f.name)) for f in fields(self))
        return {name: value for name, value in values if value is not None}


SUMMARY_FIELDS = tuple(f.name for f in fields(Summary) if f.default is MISSING)  # every summary has them


def summarise(problem: BalanceProblem, controller: str, sim: Simulation, free: Simulation | None = None,
              **details) -> Summary:
    """The summary of the closed loop ``sim`` of ``problem``; ``free``: the same controller
    simulated without the joint stops (when a stop engaged), ``details``: Summary's detail fields."""
    body = problem.body
    if free is not None:
        details["falls_without_stops"] = bool(free.falls)
    if problem.contact is not None:  # the foot as a real support: its extremes over the closed loop
        details.update(support="contact", friction=problem.contact.friction, **problem.contact.extremes(sim))
    return Summary(
        body=body.source, push=float(problem.push), foot_scale=body.foot_scale, controller=controller,
        cost=problem.cost(sim.xs, sim.tau), falls=bool(sim.falls), ankle_saturated=sim.ankle_saturated,
        strategy=strategy_of(body.joint_roles, sim.q, problem.push, bool(sim.falls)),
        stop_impulse=sim.stop_impulse, stops_reached=sim.stops_reached, joints=list(body.joint_names),
        q_min=sim.q.min(axis=0).tolist(), q_max=sim.q.max(axis=0).tolist(),
        tau_peak=np.abs(sim.tau).max(axis=0).tolist(), tau0=sim.tau[0].tolist(), first_motion=first_motion(sim.q),
        horizon=problem.horizon * problem.dt, velocity_weight=problem.criterion.velocity_weight, **details,
    )


def first_motion(q: np.ndarray) -> list[int]:
    """Per joint, the sign of its first excursion beyond FIRST_MOTION rad (0: never)."""
    signs = []
    for column in q.T:
        beyond = np.flatnonzero(np.abs(column) > FIRST_MOTION)
        signs.append(int(np.sign(column[beyond[0]])) if len(beyond) else 0)
    return signs


def direction_label(direction: float) -> str:
    """'fwd' for a forward (positive) push or direction, 'bwd' for a backward one."""
    return "fwd" if direction > 0 else "bwd"


# ---------------------------------------------------------------- files
def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Write through a temporary file in the same folder, then rename: never a partial file.

    A process killed mid-write (SIGKILL, or a pool worker stopped by SIGTERM) leaves its temporary
    file behind; readers open results by name, never these, and ``remove_partial_files`` deletes them.
    An OSError (a full disk, an unwritable folder) is a FileSystemError naming ``path``, the
    temporary file deleted.
    """
    path = Path(path)
    temporary = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}{PARTIAL}", suffix=path.suffix)
        os.close(handle)
        write(Path(temporary))
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp's 0600 would ignore the user's umask
        os.replace(temporary, path)
    except OSError as error:
        where = f" ({error.filename})" if error.filename and str(error.filename) not in (str(path), temporary) else ""
        raise FileSystemError(f"cannot write {path}: {error.strerror or error}{where}") from error
    finally:
        if temporary is not None and os.path.exists(temporary):
            os.unlink(temporary)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def remove_partial_files(folder: Path) -> None:
    """Delete the temporary files that writers killed inside ``atomic_write`` left under folder."""
    for path in Path(folder).rglob(f".*{PARTIAL}*"):
        path.unlink(missing_ok=True)


def write_json(path: Path, data: dict) -> None:
    """``data`` as indented JSON, written atomically."""
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(data, indent=2) + "\n"))


def body_label(body: str) -> str:
    """A body as file names write it: a built-in or example-robot-data name as it is, a URDF by its
    file's name (``mybody.urdf``). ``body`` is the body's identity (``Body.source``, what the rows'
    ``body`` holds) or the name or path it was loaded by: both give the same label."""
    return Path(body).name


def task_dir(out: Path, body: str, foot: float, direction: int, support: str = "box", friction: float = 0.8) -> Path:
    """The cache folder of one ``pinbal reproduce`` task (body, foot scale, direction); the contact
    support's results (``pinbal.contact``) apart from the box's, by friction. A URDF body's folder
    carries its file's content digest (``content_tag``)."""
    tag = "" if support == "box" else f"_contact_mu{friction:g}"
    folder = f"{body_label(body)}{content_tag(body)}_foot{foot:g}{tag}"
    return Path(out) / "cache" / folder / ("forward" if direction > 0 else "backward")


def content_tag(body: str) -> str:
    """'' for a named body; for a URDF file, '-' and the first 10 hex digits of the SHA-256 of its
    bytes, so that the same file edited, or another file of the same name, has a cache of its own."""
    path = Path(body)
    if path.suffix.lower() != ".urdf" or not path.is_file():
        return ""
    return "-" + hashlib.sha256(path.read_bytes()).hexdigest()[:10]


def push_name(push: float) -> str:
    """A push as the cache's file names write it: sign, three decimals (+17.500)."""
    return f"{push:+07.3f}"
