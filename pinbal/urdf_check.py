"""Checks a URDF against pinbal's body conventions before Pinocchio loads it.

A conforming body: the root link is ``foot`` with a box collision whose x-extent is the foot
length; a massless link ``push`` on a fixed joint marks the push site; every other joint is
revolute about ``0 -1 0`` (or ``0 1 0``) with lower <= upper and an effort limit; every link with
mass has positive mass and inertia.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yourdfpy
from lxml import etree

from pinbal.errors import InputError


def foot_length_of(path: Path) -> float:
    """Check the URDF at ``path`` against the conventions and return the foot length (m)."""
    robot = _parse(path)
    links, joints = robot.link_map, robot.joint_map
    where = f"{path}:"
    if "foot" not in links:
        raise InputError(f"{where} no link named 'foot' (the root link must be the foot)")
    for joint in joints.values():
        if joint.type in ("floating", "planar") and joint.child == "foot":
            raise InputError(
                f"{where} joint '{joint.name}' gives the foot a {joint.type} base; pinbal bodies stand on a "
                f"fixed foot: remove joint '{joint.name}' (and its parent link) so that 'foot' is the root"
            )
    parents_of = {}
    for joint in joints.values():
        if joint.child in parents_of:
            raise InputError(f"{where} link '{joint.child}' has two parent joints (a closed loop)")
        parents_of[joint.child] = joint
        for end in (joint.parent, joint.child):
            if end not in links:
                raise InputError(f"{where} joint '{joint.name}' names a missing link '{end}'")
    if "foot" in parents_of:
        raise InputError(f"{where} the link 'foot' has a parent joint: it must be the root")
    roots = [name for name in links if name not in parents_of]
    if roots != ["foot"]:
        raise InputError(f"{where} the root links are {roots}: exactly one, 'foot', is allowed")
    unreachable = sorted(set(links) - _reachable_from("foot", joints.values()))
    if unreachable:
        raise InputError(
            f"{where} links {unreachable} are not connected to 'foot' by a tree of joints (a closed loop?)"
        )
    if "push" not in links:
        raise InputError(f"{where} no link named 'push' (the push site, on a fixed joint)")
    if parents_of["push"].type != "fixed":
        raise InputError(f"{where} the 'push' link must hang on a fixed joint")
    for joint in joints.values():
        _check_joint(where, joint)
    for link in links.values():
        _check_inertia(where, link)
    return _foot_box_length(where, links["foot"])


def _parse(path: Path) -> yourdfpy.URDF:
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a URDF file")
    if not path.is_file():
        raise InputError(f"{path}: no such URDF file")
    try:
        with open(path, "rb") as stream:
            stream.read(1)
    except OSError as error:
        raise InputError(f"{path}: cannot read the URDF file ({error.strerror}); check its permissions") from error
    try:
        document = etree.parse(str(path))
    except (etree.XMLSyntaxError, OSError) as error:
        raise InputError(f"{path}: malformed XML ({error})") from error
    if document.getroot().tag != "robot":
        raise InputError(f"{path}: the root element is <{document.getroot().tag}>, not <robot>: not a URDF")
    try:
        return yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False,
            build_collision_scene_graph=False, load_collision_meshes=False,
        )
    except Exception as error:  # yourdfpy raises lxml, ValueError and AttributeError alike
        first_line = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise InputError(f"{path}: not a readable URDF ({first_line})") from error


def _check_joint(where: str, joint) -> None:
    if joint.type == "fixed":
        return
    if joint.type != "revolute":
        raise InputError(
            f"{where} joint '{joint.name}' is {joint.type}; pinbal bodies use revolute joints only"
        )
    axis = np.asarray(joint.axis, dtype=float)
    if not np.allclose(np.abs(axis), [0.0, 1.0, 0.0]):
        raise InputError(
            f"{where} joint '{joint.name}' turns about {axis.tolist()}; use axis '0 -1 0' (sagittal plane)"
        )
    limit = joint.limit
    if limit is None:
        raise InputError(
            f"{where} joint '{joint.name}' has no <limit> element: add lower, upper and effort (its torque bound)"
        )
    if limit.effort is None or not np.isfinite(limit.effort) or limit.effort <= 0:
        raise InputError(
            f"{where} joint '{joint.name}' has no positive effort limit (its torque bound): "
            f"set <limit effort=...> (got {limit.effort})"
        )
    if limit.lower is None or limit.upper is None or not np.isfinite([limit.lower, limit.upper]).all():
        raise InputError(
            f"{where} joint '{joint.name}' needs finite lower and upper limits (got lower {limit.lower}, "
            f"upper {limit.upper})"
        )
    if limit.lower > limit.upper:
        raise InputError(
            f"{where} joint '{joint.name}' has lower limit {limit.lower} above upper {limit.upper}"
        )


def _check_inertia(where: str, link) -> None:
    inertial = link.inertial
    if inertial is None:
        return
    if inertial.mass is None or not np.isfinite(inertial.mass) or inertial.mass <= 0:
        raise InputError(f"{where} link '{link.name}' has mass {inertial.mass}; it must be positive")
    inertia = np.asarray(inertial.inertia, dtype=float)
    if not np.all(np.isfinite(inertia)) or np.any(np.linalg.eigvalsh(inertia) <= 0):
        raise InputError(
            f"{where} link '{link.name}' has an inertia that is not positive definite "
            f"(ixx, iyy, izz must be positive, finite and satisfy the triangle inequality)"
        )


def _reachable_from(root: str, joints) -> set[str]:
    children: dict[str, list[str]] = {}
    for joint in joints:
        children.setdefault(joint.parent, []).append(joint.child)
    seen, stack = {root}, [root]
    while stack:
        for child in children.get(stack.pop(), []):
            if child not in seen:
                seen.add(child)
                stack.append(child)
    return seen


def _foot_box_length(where: str, foot) -> float:
    for collision in foot.collisions:
        if collision.geometry is not None and collision.geometry.box is not None:
            return float(collision.geometry.box.size[0])
    raise InputError(f"{where} the 'foot' link has no box collision geometry (its x-extent is the foot)")
