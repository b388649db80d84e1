"""A body: a conforming URDF loaded into Pinocchio with its limits, foot, push site and joint roles.

Joint roles, used by the strategy rule (``pinbal.control.strategy``), come from the structure and from the
URDF, never from a guess: the ankle is the one joint on the foot (q[0] in the chain order from the
foot); knee, hip and shoulder are declared by a ``<pinbal role="hip"/>`` child of the joint's
element. A joint that declares none and is named exactly ``knee``, ``hip`` or ``shoulder`` takes
that role (the naming rule); any other joint has none.

Angles follow the ``0 -1 0`` sign: a joint about ``0 1 0`` is loaded as ``0 -1 0`` with its limits
negated, so its q, v and tau are the negated ones of the file's, and the same body written either
way gives the same solution and cost (``pinbal.model.urdf_check``).
"""
from __future__ import annotations

import difflib
import os
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from pinbal.errors import InputError
from pinbal.model.urdf_check import ROLES, conforming_urdf
from pinbal.settings import BUILT_IN_BODIES

TEMPLATE = "template.urdf"  # in urdf/: `pinbal template` prints it


@dataclass(frozen=True)
class Body:
    """A planar chain standing on a foot.

    ``tau_limit`` are the URDF effort limits, the ankle's scaled by ``foot_scale`` (a half foot,
    0.5, halves the ankle torque that keeps the centre of pressure on the foot). ``q_lower`` and
    ``q_upper`` are the URDF joint limits in the ``0 -1 0`` sign. ``joint_roles[i]`` is the role of
    q[i] (``"ankle"``, ``"knee"``, ``"hip"``, ``"shoulder"``, or ``""``); ``urdf_xml`` is the
    normalised URDF that Pinocchio loaded.
    """

    name: str
    source: str  # how to load it again: a built-in or example-robot-data name, or the URDF's absolute path
    urdf_path: Path
    urdf_xml: str
    model: pin.Model
    joint_names: tuple[str, ...]
    joint_roles: tuple[str, ...]
    q_lower: np.ndarray
    q_upper: np.ndarray
    tau_limit: np.ndarray
    foot_length: float
    foot_scale: float
    push_frame: int
    total_mass: float

    @property
    def nq(self) -> int:
        """The number of joints (all revolute: one coordinate each)."""
        return self.model.nq


def urdf_path_of(body: str | Path) -> Path:
    """The URDF file of a built-in body name, or ``body`` itself as a path."""
    if not str(body).strip():
        raise InputError("the body is empty: give a body's name (pinbal bodies lists them) or a URDF file's path")
    if str(body) in BUILT_IN_BODIES:
        return _packaged(f"{body}.urdf")
    path = Path(body)
    if path.suffix.lower() != ".urdf" and not path.exists():
        from pinbal.model.sagittal import cached_urdf, is_robot_name, unknown_robot_hint

        if is_robot_name(str(body)):  # an example-robot-data model, reduced once and cached
            return cached_urdf(str(body))
        near = difflib.get_close_matches(str(body), BUILT_IN_BODIES, n=1)
        raise InputError(
            f"unknown body '{body}': use one of {', '.join(BUILT_IN_BODIES)}, an example-robot-data "
            "humanoid (pinbal bodies) or a path to a URDF file"
            + (f"; did you mean {near[0]}?" if near else unknown_robot_hint(str(body)))
        )
    return path


def template_urdf() -> str:
    """The commented template of a body of one's own (``pinbal template > body.urdf``)."""
    return _packaged(TEMPLATE).read_text()


def _packaged(file: str) -> Path:
    folder = resources.files("pinbal.urdf")  # the repository's urdf/, installed inside pinbal
    with resources.as_file(folder / file) as path:
        return Path(path)


def describe_body(body: Body) -> dict:
    """``pinbal bodies``' row of a pinbal body: joints, mass, height (m, sole to top), chain."""
    data = body.model.createData()
    pin.framesForwardKinematics(body.model, data, pin.neutral(body.model))
    top = max(frame.translation[2] for frame in data.oMf)
    box = etree.fromstring(body.urdf_xml.encode()).find("link[@name='foot']/collision/geometry/box")
    return {"joints": body.nq, "mass": body.total_mass, "height": top + float(box.get("size").split()[2]),
            "chain": ", ".join(body.joint_names)}


def load_body(body: str | Path, foot_scale: float = 1.0) -> Body:
    """Load a built-in body or a URDF path; ``foot_scale`` scales the foot and the ankle torque."""
    if not np.isfinite(foot_scale) or not 0.0 < foot_scale <= 1.0:
        raise InputError(f"foot scale {foot_scale} is outside (0, 1]")
    path = urdf_path_of(body)
    urdf = conforming_urdf(path)
    model = _pinocchio_model(path, urdf.xml)
    joint_names = tuple(model.names[1:])
    if model.nq != model.nv or model.nq != len(joint_names):
        raise InputError(f"{path}: every joint must be a one-degree-of-freedom revolute joint")
    tau_limit = np.array(model.effortLimit, dtype=float)
    tau_limit[0] *= foot_scale
    named = path != Path(body)  # a built-in or example-robot-data name, resolved by urdf_path_of
    return Body(
        name=str(body) if named else path.stem,
        source=str(body) if named else str(path.resolve()),
        urdf_path=path,
        urdf_xml=urdf.xml,
        model=model,
        joint_names=joint_names,
        joint_roles=joint_roles(path, model, urdf.declared_roles),
        q_lower=np.array(model.lowerPositionLimit, dtype=float),
        q_upper=np.array(model.upperPositionLimit, dtype=float),
        tau_limit=tau_limit,
        foot_length=urdf.foot_length * foot_scale,
        foot_scale=float(foot_scale),
        push_frame=model.getFrameId("push"),
        total_mass=float(sum(inertia.mass for inertia in model.inertias)),
    )


def joint_roles(path: Path, model: pin.Model, declared: dict[str, str]) -> tuple[str, ...]:
    """The role of each joint in q order: the ankle is the one joint on the foot, the others'
    roles are declared (or given by the naming rule); each role belongs to one joint at most."""
    names = list(model.names[1:])
    on_foot = [name for name, parent in zip(names, model.parents[1:]) if parent == 0]
    if len(on_foot) != 1:
        raise InputError(f"{path}: joints {on_foot} all move on the foot; a pinbal body has one ankle")
    if declared.get(names[0], "ankle") != "ankle":
        raise InputError(f"{path}: joint '{names[0]}' declares the role {declared[names[0]]}, but it is the "
                         "joint on the foot: the ankle")
    roles = ["ankle"] + [declared.get(name, name if name in ROLES[1:] else "") for name in names[1:]]
    for name, role in zip(names[1:], roles[1:]):
        if role == "ankle":
            raise InputError(f"{path}: joint '{name}' declares the role ankle, but the ankle is '{names[0]}', "
                             "the joint on the foot")
    for role in ROLES[1:]:
        holders = [name for name, held in zip(names, roles) if held == role]
        if len(holders) > 1:
            raise InputError(f"{path}: joints {holders} all have the role {role}; give it to one")
    return tuple(roles)


def _pinocchio_model(path: Path, xml: str) -> pin.Model:
    """Pinocchio's model of the normalised URDF. urdfdom's messages, which its C++ code writes on
    file descriptor 2, are captured and told in one line: in the error when it fails, else in one
    warning (a part it could not read, such as a visual, is left out of the model)."""
    with _captured_stderr() as said:
        try:
            model = pin.buildModelFromXML(xml)
        except (RuntimeError, ValueError) as error:
            failure = error
        else:
            failure = None
    told = "; ".join(_urdfdom_messages(said))
    if failure is not None:
        reason = f"urdfdom: {told}" if told else str(failure).strip()
        raise InputError(f"{path}: Pinocchio cannot load it ({reason})") from failure
    if told:
        print(f"pinbal: warning: {path}: urdfdom: {told}", file=sys.stderr)
    return model


def _urdfdom_messages(lines: list[str]) -> list[str]:
    """urdfdom's error lines without their "Error:" prefix and "at line N in file.cpp" trailers."""
    messages = (line.removeprefix("Error:").strip() for line in lines if not line.startswith("at line "))
    return [message for message in messages if message]


@contextmanager
def _captured_stderr():
    """Point file descriptor 2 at a temporary file for the block; yields the list of its lines,
    filled when the block ends (C++ writes to the descriptor, not to ``sys.stderr``)."""
    lines: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            lines.extend(line.strip() for line in sink.read().decode(errors="replace").splitlines() if line.strip())
