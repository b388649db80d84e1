"""A body: a conforming URDF loaded into Pinocchio with its limits, foot and push site."""
from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinbal.errors import InputError
from pinbal.urdf_check import foot_length_of

BUILT_IN_BODIES = ("one_link", "two_link", "four_link")


@dataclass(frozen=True)
class Body:
    """A planar chain standing on a foot.

    ``tau_limit`` are the URDF effort limits, the ankle's scaled by ``foot_scale`` (a half foot,
    0.5, halves the ankle torque that keeps the centre of pressure on the foot). ``q_lower`` and
    ``q_upper`` are the URDF joint limits.
    """

    name: str
    source: str  # how to load it again: a built-in name or the URDF's absolute path
    urdf_path: Path
    model: pin.Model
    joint_names: tuple[str, ...]
    q_lower: np.ndarray
    q_upper: np.ndarray
    tau_limit: np.ndarray
    foot_length: float
    foot_scale: float
    push_frame: int
    total_mass: float

    @property
    def nq(self) -> int:
        return self.model.nq

    def joint_index(self, name: str) -> int | None:
        """Position of joint ``name`` in q, or None when the body has no such joint."""
        return self.joint_names.index(name) if name in self.joint_names else None


def urdf_path_of(body: str | Path) -> Path:
    """The URDF file of a built-in body name, or ``body`` itself as a path."""
    if str(body) in BUILT_IN_BODIES:
        folder = resources.files("pinbal.urdf")  # the repository's urdf/, installed inside pinbal
        with resources.as_file(folder / f"{body}.urdf") as path:
            return Path(path)
    path = Path(body)
    if path.suffix.lower() != ".urdf" and not path.exists():
        from pinbal.sagittal import cached_urdf, is_robot_name

        if is_robot_name(str(body)):  # an example-robot-data model, reduced once and cached
            return cached_urdf(str(body))
        raise InputError(
            f"unknown body '{body}': use one of {', '.join(BUILT_IN_BODIES)}, an example-robot-data "
            "humanoid (pinbal bodies) or a path to a URDF file"
        )
    return path


def load_body(body: str | Path, foot_scale: float = 1.0) -> Body:
    """Load a built-in body or a URDF path; ``foot_scale`` scales the foot and the ankle torque."""
    if not np.isfinite(foot_scale) or not 0.0 < foot_scale <= 1.0:
        raise InputError(f"foot scale {foot_scale} is outside (0, 1]")
    path = urdf_path_of(body)
    foot_length = foot_length_of(path)
    model = _pinocchio_model(path)
    joint_names = tuple(model.names[1:])
    if model.nq != model.nv or model.nq != len(joint_names):
        raise InputError(f"{path}: every joint must be a one-degree-of-freedom revolute joint")
    if joint_names[0] != "ankle" and model.parents[1] != 0:
        raise InputError(f"{path}: the first joint must connect the foot to the body")
    tau_limit = np.array(model.effortLimit, dtype=float)
    tau_limit[0] *= foot_scale
    push_frame = model.getFrameId("push")
    mass = float(sum(inertia.mass for inertia in model.inertias))
    built_in = str(body) in BUILT_IN_BODIES
    return Body(
        name=str(body) if built_in else path.stem,
        source=str(body) if built_in else str(path.resolve()),
        urdf_path=path,
        model=model,
        joint_names=joint_names,
        q_lower=np.array(model.lowerPositionLimit, dtype=float),
        q_upper=np.array(model.upperPositionLimit, dtype=float),
        tau_limit=tau_limit,
        foot_length=foot_length * foot_scale,
        foot_scale=float(foot_scale),
        push_frame=push_frame,
        total_mass=mass,
    )


def _pinocchio_model(path: Path) -> pin.Model:
    try:
        return pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as error:
        raise InputError(f"{path}: Pinocchio cannot load it ({str(error).strip()})") from error
