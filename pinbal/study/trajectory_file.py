"""The trajectory file: one writer, one reader, one key list, for ``pinbal solve --out DIR``
(``DIR/trajectory.npz``) and ``pinbal reproduce`` (``cache/.../<push>_<controller>.npz``).

The file holds the simulated closed loop (not the plan) with its joint names, units and the body's
URDF text, so that it replays anywhere without the original URDF. docs/outputs.md lists every key.
"""
from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pinbal.errors import InputError
from pinbal.model.body import urdf_path_of

if TYPE_CHECKING:
    from pinbal.control.simulate import Simulation

FORMAT = "pinbal-trajectory-2"  # files without a "format" key are the older layout (t, q, tau, body, push, foot_scale)
TRAJECTORY = "closed_loop"  # q, v, tau are the controller simulated on the nonlinear model, never the plan
UNITS = {
    "t": "s", "q": "rad", "v": "rad/s", "tau": "N m",
    "K": "N m/rad (first n columns, angles), N m s/rad (last n, velocities)",
    "push": "N s", "foot_scale": "1 (fraction of the URDF foot)",
    "cost": "none (the paper's criterion)", "optimized_cost": "none (the paper's criterion)",
}
# every file has these keys, and K too when the run's controller had feedback gains (not reproduce's)
REQUIRED_KEYS = ("format", "trajectory", "t", "q", "v", "tau", "joint_names", "units", "urdf", "body",
                 "push", "foot_scale", "controller", "cost", "optimized_cost")
OLD_KEYS = ("t", "q", "body", "push", "foot_scale")


@dataclass(frozen=True)
class Trajectory:
    """A trajectory file's contents: N+1 times t (s), angles q (N+1, n) rad and velocities v
    (N+1, n) rad/s of the closed loop, its N torques tau (N, n) N m (tau[i] acts on [t_i, t_i+1)).

    ``body`` is how the run named its body (a built-in name or a URDF path, perhaps gone by now);
    ``urdf`` is that URDF's text. ``cost`` is the paper's criterion of this closed loop,
    ``optimized_cost`` that of the plan it followed (NaN without a plan). Files of the older layout
    have no v (NaN), tau only from reproduce (else NaN), controller "" and costs NaN."""

    source: Path
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    joint_names: tuple[str, ...]
    urdf: str
    body: str
    push: float
    foot_scale: float
    controller: str
    cost: float
    optimized_cost: float


LOOP_KEYS = ("delay", "noise", "noise_seed", "predict", "true_body")
SHAPE_KEYS = ("push_duration", "push_profile", "push_site", "push_angle", "push_foresight")


def write_trajectory(path: Path, sim: Simulation, summary: dict, gains: np.ndarray | None = None) -> None:
    """Write the closed loop ``sim``, the fields of its ``summary`` and the feedback ``gains`` (if
    any) to ``path``; not atomically: callers write a temporary file through ``atomic_write``."""
    arrays = {
        "format": FORMAT, "trajectory": TRAJECTORY, "t": sim.t, "q": sim.q, "v": sim.v, "tau": sim.tau,
        "joint_names": np.array(summary["joints"], dtype=str), "units": json.dumps(UNITS),
        "urdf": urdf_path_of(summary["body"]).read_text(encoding="utf-8"), "body": summary["body"],
        "push": summary["push"], "foot_scale": summary["foot_scale"], "controller": summary["controller"],
        "cost": summary["cost"], "optimized_cost": summary.get("optimized_cost", np.nan),
    }
    loop = {key: summary[key] for key in LOOP_KEYS if key in summary}
    if loop:  # the closed loop's sensing and simulated body (pinbal.control.sensing, pinbal.model.model_error)
        arrays["loop"] = json.dumps(loop)
    if "push_duration" in summary:  # a push other than the paper's impulse (pinbal.push_shape)
        arrays["push_shape"] = json.dumps({key: summary.get(key) for key in SHAPE_KEYS})
    if gains is not None:
        arrays["K"] = gains
    with open(path, "wb") as stream:
        np.savez(stream, **{key: np.asarray(value) for key, value in arrays.items()})


def read_trajectory(path: Path) -> Trajectory:
    """Read a trajectory file of either layout; InputError names the file and what is wrong."""
    path = Path(path)
    arrays = _arrays(path)
    if "format" not in arrays:
        arrays = _upgraded(path, arrays)
    elif str(arrays["format"]) != FORMAT:
        raise InputError(f"{path}: trajectory format {arrays['format']}, this pinbal reads {FORMAT}")
    missing = [key for key in REQUIRED_KEYS if key not in arrays]
    if missing:
        raise InputError(f"{path}: not a pinbal trajectory, it lacks {', '.join(missing)}")
    try:
        trajectory = Trajectory(
            source=path, t=_floats(arrays["t"]), q=_floats(arrays["q"]), v=_floats(arrays["v"]),
            tau=_floats(arrays["tau"]), joint_names=tuple(str(n) for n in arrays["joint_names"].reshape(-1)),
            urdf=str(arrays["urdf"]), body=str(arrays["body"]), push=float(arrays["push"]),
            foot_scale=float(arrays["foot_scale"]), controller=str(arrays["controller"]),
            cost=float(arrays["cost"]), optimized_cost=float(arrays["optimized_cost"]),
        )
    except (TypeError, ValueError) as error:
        raise InputError(f"{path}: malformed trajectory ({error})") from error
    _check_shapes(trajectory)
    return trajectory


def _check_shapes(trajectory: Trajectory) -> None:
    """t (N+1,), q and v (N+1, n), tau (N, n): one row fewer than t."""
    t, q = trajectory.t, trajectory.q
    if t.ndim != 1 or q.ndim != 2 or len(q) != len(t):
        raise InputError(f"{trajectory.source}: q has shape {q.shape}, expected ({len(t)}, n) for {t.shape} times")
    steps, n = len(t) - 1, q.shape[1]
    for name, expected in (("v", (steps + 1, n)), ("tau", (steps, n))):
        shape = getattr(trajectory, name).shape
        if shape != expected:
            raise InputError(f"{trajectory.source}: {name} has shape {shape}, expected {expected} "
                             f"({'as q' if name == 'v' else 'one row fewer than t'})")


def _arrays(path: Path) -> dict[str, np.ndarray]:
    if not zipfile.is_zipfile(path):
        raise InputError(f"{path}: not an .npz file (it is not a zip archive)")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        raise InputError(f"{path}: not a readable .npz trajectory ({error})") from error


def _floats(array: np.ndarray) -> np.ndarray:
    return np.asarray(array, dtype=float)


def _upgraded(path: Path, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """An older file (no URDF inside) in the current layout, its URDF read from where ``body`` names it."""
    missing = [key for key in OLD_KEYS if key not in arrays]
    if missing:
        raise InputError(f"{path}: not a pinbal trajectory, it lacks {', '.join(missing)}")
    body = str(arrays["body"])
    try:
        urdf = urdf_path_of(body).read_text(encoding="utf-8")
    except (InputError, OSError) as error:
        raise InputError(f"{path}: written by an older pinbal that did not store the URDF, and its "
                         f"body {body} cannot be read ({error}): solve it again") from error
    q = np.asarray(arrays["q"])
    blank = np.full(q.shape, np.nan) if q.ndim == 2 else np.full(0, np.nan)
    return {"format": FORMAT, "trajectory": TRAJECTORY, "v": blank, "tau": blank[:-1], "joint_names": np.array([]),
            "units": json.dumps(UNITS), "urdf": urdf, "controller": "", "cost": np.nan, "optimized_cost": np.nan,
            **arrays}
