"""Checks a URDF against pinbal's body conventions and writes the copy that Pinocchio loads.

A conforming body: the root link is ``foot`` with a box collision whose x-extent is the foot
length; a massless link ``push`` on a fixed joint, above at least one revolute joint, marks the
push site; every other joint is revolute about ``0 -1 0`` or ``0 1 0`` with radian limits
lower <= upper within +-2 pi and an effort limit; every link that a joint moves has an
``<inertial>`` with positive mass and inertia. A joint may declare its role in the strategy
rule with a ``<pinbal role="knee"/>`` child (knee, hip or shoulder; see ``pinbal.model.body``).

The copy Pinocchio loads is normalised to the ``0 -1 0`` sign: a joint about ``0 1 0`` becomes
``0 -1 0`` with its limits negated and swapped, so its q, v and tau are the negated ones of the
file's (the physics is unchanged); a ``<limit>`` without ``velocity=`` (which urdfdom requires
and pinbal never uses) gets one.

The one parser is lxml: the checks must see what the file says, and yourdfpy fills in what it
leaves out (a missing ``<axis>`` becomes 1 0 0, a missing ``<inertial>`` a massless link) and
drops the ``<pinbal>`` elements.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from pinbal.errors import InputError

ROLES = ("ankle", "knee", "hip", "shoulder")
FILLED_VELOCITY = "100"  # rad/s, written where <limit> has no velocity=; pinbal does not use it
MAX_ANGLE = 2.0 * np.pi  # rad: a limit beyond it is taken for degrees


@dataclass(frozen=True)
class ConformingUrdf:
    """A checked URDF: ``xml`` the normalised copy for Pinocchio, ``foot_length`` the foot's
    x-extent (m), ``declared_roles`` the joint name -> role of the ``<pinbal role>`` elements."""

    xml: str
    foot_length: float
    declared_roles: dict[str, str]


def conforming_urdf(path: Path) -> ConformingUrdf:
    """Check the URDF at ``path`` against the conventions (InputError naming the fix if not)."""
    robot = _parse(path)
    where = f"{path}:"
    links = _named(robot.findall("link"), where, "link")
    joints = [_Joint.of(element, where) for element in _named(robot.findall("joint"), where, "joint").values()]
    parents_of = _check_tree(where, links, joints)
    if parents_of["push"].type != "fixed":
        raise InputError(f"{where} the 'push' link must hang on a fixed joint")
    rigid = _rigid_with_foot(links, parents_of)
    if "push" in rigid:
        raise InputError(
            f"{where} the 'push' link is attached rigidly to the foot (no revolute joint between them), so "
            "a push there moves nothing: hang it on a link that a joint moves"
        )
    for joint in joints:
        _check_joint(where, joint)
    for name, link in links.items():
        _check_inertial(where, name, link, massless_allowed=name == "push" or name in rigid)
    roles = {joint.name: joint.role for joint in joints if joint.role is not None}
    for joint in joints:
        joint.normalise()
    return ConformingUrdf(etree.tostring(robot, encoding="unicode"), _foot_box_length(where, links["foot"]), roles)


def _parse(path: Path) -> etree._Element:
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
        root = etree.parse(str(path)).getroot()
    except (etree.XMLSyntaxError, OSError) as error:
        raise InputError(f"{path}: malformed XML ({error})") from error
    if root.tag != "robot":
        raise InputError(f"{path}: the root element is <{root.tag}>, not <robot>: not a URDF")
    return root


def _named(elements: list, where: str, kind: str) -> dict:
    """The elements by name, each named once."""
    by_name = {}
    for element in elements:
        name = element.get("name")
        if not name:
            raise InputError(f"{where} a <{kind}> element (line {element.sourceline}) has no name")
        if name in by_name:
            raise InputError(f"{where} two {kind}s are named '{name}' (lines {by_name[name].sourceline} and "
                             f"{element.sourceline})")
        by_name[name] = element
    return by_name


def _numbers(text: str | None, where: str, what: str) -> np.ndarray | None:
    """The floats of an attribute's text, None when it is absent."""
    if text is None:
        return None
    try:
        return np.array([float(word) for word in text.split()], dtype=float)
    except ValueError as error:
        raise InputError(f"{where} {what} is not a number") from error


def _number(element, attribute: str, where: str, what: str) -> float | None:
    values = _numbers(element.get(attribute), where, f"{what} {attribute}='{element.get(attribute)}'")
    if values is not None and len(values) != 1:
        raise InputError(f"{where} {what} {attribute}='{element.get(attribute)}' must be one number")
    return None if values is None else float(values[0])


@dataclass
class _Joint:
    """The parts of a ``<joint>`` element that the conventions read."""

    element: etree._Element
    name: str
    type: str
    parent: str
    child: str
    role: str | None

    @classmethod
    def of(cls, element, where: str) -> _Joint:
        name = element.get("name")
        ends = []
        for end in ("parent", "child"):
            tag = element.find(end)
            if tag is None or not tag.get("link"):
                raise InputError(f"{where} joint '{name}' has no <{end} link=...>")
            ends.append(tag.get("link"))
        return cls(element, name, element.get("type", "untyped"), *ends, _declared_role(element, where, name))

    def normalise(self) -> None:
        """Turn axis 0 1 0 into 0 -1 0 (limits negated and swapped); fill in a missing velocity."""
        if self.type != "revolute":
            return
        axis, limit = self.element.find("axis"), self.element.find("limit")
        if float(axis.get("xyz").split()[1]) > 0.0:
            lower, upper = limit.get("lower"), limit.get("upper")
            limit.set("lower", repr(-float(upper)))
            limit.set("upper", repr(-float(lower)))
        axis.set("xyz", "0 -1 0")
        if limit.get("velocity") is None:
            limit.set("velocity", FILLED_VELOCITY)


def _declared_role(element, where: str, joint: str) -> str | None:
    roles = [tag.get("role") for tag in element.findall("pinbal")]
    if len(roles) > 1:
        raise InputError(f"{where} joint '{joint}' declares {len(roles)} roles ({', '.join(map(str, roles))}); "
                         "give it one <pinbal role=.../>")
    if roles and roles[0] not in ROLES:
        raise InputError(f"{where} joint '{joint}' declares <pinbal role='{roles[0]}'/>: a role is one of "
                         f"{', '.join(ROLES)}")
    return roles[0] if roles else None


def _check_tree(where: str, links: dict, joints: list[_Joint]) -> dict[str, _Joint]:
    """The joint above each link, once the links form one tree rooted at 'foot' with a 'push'."""
    if "foot" not in links:
        raise InputError(f"{where} no link named 'foot' (the root link must be the foot)")
    for joint in joints:
        if joint.type in ("floating", "planar") and joint.child == "foot":
            raise InputError(
                f"{where} joint '{joint.name}' gives the foot a {joint.type} base; pinbal bodies stand on a "
                f"fixed foot: remove joint '{joint.name}' (and its parent link) so that 'foot' is the root"
            )
    parents_of = {}
    for joint in joints:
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
    unreachable = sorted(set(links) - _reachable_from("foot", joints))
    if unreachable:
        raise InputError(
            f"{where} links {unreachable} are not connected to 'foot' by a tree of joints (a closed loop?)"
        )
    if "push" not in links:
        raise InputError(f"{where} no link named 'push' (the push site, on a fixed joint)")
    return parents_of


def _rigid_with_foot(links: dict, parents_of: dict[str, _Joint]) -> set[str]:
    """The links joined to the foot by fixed joints only (the foot included): no joint moves them."""
    rigid = set()
    for name in links:
        chain = name
        while chain in parents_of and parents_of[chain].type == "fixed":
            chain = parents_of[chain].parent
        if chain == "foot":
            rigid.add(name)
    return rigid


def _check_joint(where: str, joint: _Joint) -> None:
    if joint.type == "fixed":
        if joint.role is not None:
            raise InputError(f"{where} joint '{joint.name}' is fixed: only a revolute joint can have a role")
        return
    if joint.type != "revolute":
        raise InputError(f"{where} joint '{joint.name}' is {joint.type}; pinbal bodies use revolute joints only")
    _check_axis(where, joint)
    limit = joint.element.find("limit")
    if limit is None:
        raise InputError(
            f"{where} joint '{joint.name}' has no <limit> element: add lower, upper and effort (its torque bound)"
        )
    what = f"joint '{joint.name}' <limit>"
    effort = _number(limit, "effort", where, what)
    if effort is None or not np.isfinite(effort) or effort <= 0:
        raise InputError(
            f"{where} joint '{joint.name}' has no positive effort limit (its torque bound): "
            f"set <limit effort=...> (got {effort})"
        )
    lower, upper = _number(limit, "lower", where, what), _number(limit, "upper", where, what)
    _number(limit, "velocity", where, what)
    if lower is None or upper is None or not np.isfinite([lower, upper]).all():
        raise InputError(
            f"{where} joint '{joint.name}' needs finite lower and upper limits (got lower {lower}, upper {upper})"
        )
    if lower > upper:
        raise InputError(f"{where} joint '{joint.name}' has lower limit {lower} above upper {upper}")
    if max(abs(lower), abs(upper)) > MAX_ANGLE:
        raise InputError(
            f"{where} joint '{joint.name}' has limits {lower:g} to {upper:g}, beyond +-2 pi: they look like "
            f"degrees; URDF angles are radians ({np.radians(lower):.4g} to {np.radians(upper):.4g})"
        )


def _check_axis(where: str, joint: _Joint) -> None:
    element = joint.element.find("axis")
    if element is None or element.get("xyz") is None:
        raise InputError(
            f"{where} joint '{joint.name}' has no <axis xyz=...> (URDF would turn it about 1 0 0, out of the "
            "sagittal plane): add <axis xyz=\"0 -1 0\"/>"
        )
    axis = _numbers(element.get("xyz"), where, f"joint '{joint.name}' <axis xyz='{element.get('xyz')}'>")
    if len(axis) != 3 or not np.allclose(np.abs(axis), [0.0, 1.0, 0.0]):
        raise InputError(
            f"{where} joint '{joint.name}' turns about {axis.tolist()}; use axis '0 -1 0' (sagittal plane)"
        )


def _check_inertial(where: str, name: str, link, massless_allowed: bool) -> None:
    inertial = link.find("inertial")
    if inertial is None:
        if massless_allowed:
            return
        raise InputError(
            f"{where} link '{name}' has no <inertial>: it would move as a massless link; give it a <mass> and "
            "<inertia> (only 'push' and links fixed to the foot may have none)"
        )
    mass_element, inertia_element = inertial.find("mass"), inertial.find("inertia")
    mass = None if mass_element is None else _number(mass_element, "value", where, f"link '{name}' <mass>")
    if mass is None or not np.isfinite(mass) or mass <= 0:
        raise InputError(f"{where} link '{name}' has mass {mass}; it must be positive")
    entries = [None if inertia_element is None else _number(inertia_element, key, where, f"link '{name}' <inertia>")
               for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")]
    xx, xy, xz, yy, yz, zz = [np.nan if entry is None else entry for entry in entries]
    inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    if not np.all(np.isfinite(inertia)) or np.any(np.linalg.eigvalsh(inertia) <= 0):
        raise InputError(
            f"{where} link '{name}' has an inertia that is not positive definite "
            f"(ixx, iyy, izz must be positive, finite and satisfy the triangle inequality)"
        )


def _reachable_from(root: str, joints: list[_Joint]) -> set[str]:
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
    for box in foot.findall("collision/geometry/box"):
        size = _numbers(box.get("size"), where, f"the foot's <box size='{box.get('size')}'>")
        if size is not None and len(size) == 3:
            return float(size[0])
    raise InputError(f"{where} the 'foot' link has no box collision geometry (its x-extent is the foot)")
