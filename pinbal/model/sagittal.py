"""An example-robot-data humanoid at its neutral pose reduced to pinbal's planar chain.

The full model's tree is read at its neutral configuration (all joints 0, standing straight).
Pitch joints are revolute joints whose world axis is within 30 degrees of +-y. On each leg, the
path from the root to the lowest leaf (the foot) holds hip, knee and ankle: its first three pitch
joints. On each arm (the path to the leaf farthest to that side that is not a leg), the shoulder
is its first pitch joint, provided it moves at least SHOULDER_SHARE of the arm's mass.

Every body of the full model goes to one segment, by the pitch joints between it and the feet:
``foot`` (below the ankles: fixed, the root), ``shank``, ``thigh``, ``trunk`` (pelvis, spine,
head, hip and shoulder links above the pitch joints; the arms too with --no-arms) and ``arm``.
Both sides are lumped: a segment's mass, centre of mass c and inertia are the sums, in the world
frame, of its bodies' spatial inertias, I_c = sum_i (R_i I_i R_i^T + m_i (|r_i|^2 E - r_i r_i^T)),
r_i = c_i - c (the parallel-axis theorem). Frozen joints (spine, roll, yaw, elbows, wrists) stay
at 0. A dropped sagittal joint (--joints) merges the segments on its two sides.

Joint placements are the mean of both sides' at neutral; bounds are the intersection of both
sides' limits mapped to pinbal's angles (axis 0 -1 0, chain rooted at the foot: leg joints are
traversed from the foot up, so theta = s q with s the sign of the joint axis' y; the shoulder is
traversed downwards, theta = -s q); the torque bound is the sum of both sides' efforts. The foot
box is the sole: the world bounding box of the feet's collision geometry (visual if none).
The push site is at mid-trunk: halfway from the hip axis to the shoulder.

pinbal's controllers linearise about q = 0 as an equilibrium, but at neutral a real body's loads
are not straight above its joints. So the chain's q = 0 is the balanced stance nearest neutral
(g(q) = 0, the arm hanging), a few hundredths of a radian away for the legs: the joint origins
turn each link by it, and the bounds are shifted by it (``Reduction.stance``, neutral = -stance).
"""
from __future__ import annotations

import contextlib
import difflib
import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinbal.errors import InputError
from pinbal.files import atomic_write
from pinbal.model.urdf_check import conforming_urdf

SAGITTAL_JOINTS = ("ankle", "knee", "hip", "shoulder")
LEVEL_OF = {"ankle": 1, "knee": 2, "hip": 3, "shoulder": 4}  # foot 0, shank 1, thigh 2, trunk 3, arm 4
LINK_OF_LEVEL = {1: "shank", 2: "thigh", 3: "trunk", 4: "arm"}
PITCH_COSINE = np.cos(np.radians(30.0))
SHOULDER_SHARE = 0.75
FOOT_TOLERANCE = 0.05  # m: leaves this close to the lowest one are feet
SYMMETRY_TOLERANCE = 1e-3  # m: left and right joint placements may differ by this in x and z
MAX_STANCE = 0.2  # rad: the balanced stance's leg angles may differ from neutral by this
UNLIMITED = 1e10  # Pinocchio's "no limit" is the largest float
# --default: the paper's four-link bounds, its efforts scaled by mass (it weighs 70 kg)
DEFAULT_BOUNDS = {"ankle": (-0.4, 0.8), "knee": (-0.01, 2.5), "hip": (-1.5, 0.1), "shoulder": (-0.5, 2.5)}
DEFAULT_EFFORT_PER_KG = {"ankle": 1.0, "knee": 500 / 70, "hip": 500 / 70, "shoulder": 250 / 70}
REDUCTION_VERSION = 1  # part of the cache folder's name: bump it when the reduction changes


@dataclass
class Reduction:
    """The planar chain, in the full model's world frame at neutral (x forward, z up)."""

    robot: str
    joints: tuple[str, ...]  # the kept sagittal joints, from the foot up
    pivots: dict[str, np.ndarray]  # joint -> its position (3,)
    segments: dict[str, pin.Inertia]  # link -> lumped inertia in the world frame; "foot" first
    lower: dict[str, float]
    upper: dict[str, float]
    effort: dict[str, float]
    sole: tuple[float, float, float]  # x min, x max, z of the sole
    push: np.ndarray
    sides: dict[str, list[tuple[int, float]]]  # joint -> [(full joint id, theta / q), ...] per side
    model: pin.Model  # the full model
    neutral: np.ndarray  # its configuration the reduction was read at (the base turned for iCub)
    filled: list[str] = field(default_factory=list)  # what --default filled in, and bounds widened
    stance: dict[str, float] = field(default_factory=dict)  # angle from neutral of pinbal's upright


def robot_names() -> tuple[str, ...]:
    """The names of the installed example-robot-data's models (none when its loaders, the Python
    module ``example_robot_data``, are not installed)."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:
        return ()
    return tuple(ROBOTS)


def is_robot_name(name: str) -> bool:
    """Whether example-robot-data has a model of that name."""
    return name in robot_names()


def unknown_robot_hint(name: str) -> str:
    """What to add of a name that is no example-robot-data model: ``; `` and the loaders to install,
    or the nearest names ('' if none is near)."""
    names = robot_names()
    if not names:
        return "; example-robot-data's loaders are not installed (pip install example-robot-data-loaders)"
    near = difflib.get_close_matches(name, names, n=3)
    return f"; did you mean {' or '.join(near)}?" if near else ""


def load_robot(name: str):
    """The example-robot-data RobotWrapper of ``name`` (its model, collision and visual models)."""
    if not is_robot_name(name):
        raise InputError(f"unknown robot '{name}': example-robot-data has no such model (pinbal bodies lists its "
                         f"humanoids){unknown_robot_hint(name)}")
    import example_robot_data

    return example_robot_data.load(name)


def humanoids() -> tuple[str, ...]:
    """The installed example-robot-data's bipeds: the models with a free-flyer root whose tree, at
    neutral, stands on a left and a right foot, each leg with hip, knee and ankle pitch joints (the
    legs ``reduce_robot`` finds); from the index pinbal ships for the version it pins
    (``shipped_index``), else found once (``find_humanoids``) and cached in ``cache_folder()``."""
    shipped = shipped_index()
    if shipped is not None:
        return tuple(shipped["humanoids"])
    index = cache_folder() / "humanoids.json"
    with contextlib.suppress(OSError, ValueError):
        return tuple(json.loads(index.read_text()))
    names = find_humanoids()
    with contextlib.suppress(OSError):  # an unwritable cache only costs the next call the same second
        index.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(index, lambda tmp: tmp.write_text(json.dumps(names)))
    return names


def find_humanoids() -> tuple[str, ...]:
    """``humanoids`` read from the installed package itself: only the models' kinematics (no
    meshes), from the URDF, or through the package's loader for the models it builds in code."""
    from example_robot_data.robots_loader import ROBOTS

    return tuple(name for name, loader in ROBOTS.items() if loader.free_flyer and _stands_on_two_legs(name, loader))


def _stands_on_two_legs(name: str, loader) -> bool:
    """Whether the model of ``loader`` (an example-robot-data RobotLoader class) has ``_legs``."""
    from example_robot_data.robots_loader import RobotLoader, getModelPath

    try:
        if any("__init__" in vars(kind) for kind in loader.__mro__ if kind not in (RobotLoader, object)):
            model = loader().robot.model  # built in code (the human's base turned, talos_legs reduced)
        elif loader.urdf_filename:
            relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
            model = pin.buildModelFromUrdf(os.path.join(getModelPath(relative), relative), pin.JointModelFreeFlyer())
        else:
            return False  # an SDF model: Pinocchio's SDF reader is not built in the PyPI wheel
        data = model.createData()
        _place(model, data, pin.neutral(model))
        _legs(name, model, data)
    except (InputError, ImportError, RuntimeError, ValueError, OSError):
        return False
    return True


def reduce_robot(name: str, joints=SAGITTAL_JOINTS, arms: bool = True, default: bool = False, robot=None) -> Reduction:
    """Reduce robot ``name`` (its RobotWrapper ``robot``, loaded if not given); missing data (limits,
    efforts, sole, shoulder) is an InputError naming it, or with ``default`` is filled in (and listed
    in ``Reduction.filled``)."""
    robot = robot or load_robot(name)
    model, data = robot.model, robot.model.createData()
    if model.njoints < 2 or model.joints[1].shortname() != "JointModelFreeFlyer":
        raise InputError(f"{name} has a fixed base: pinbal reduces standing bipeds (a free-flyer root on two legs)")
    neutral = _place(model, data, pin.neutral(model))
    filled: list[str] = []
    legs = _legs(name, model, data)
    if _faces_backward(model, data, legs[0]["knee"]):
        neutral = _place(model, data, pin.neutral(model), turned=True)
    shoulders, shoulder_top = _shoulders(name, model, data, legs)
    kept = _kept_joints(name, joints, arms, shoulders is not None, default, filled)
    sides = {joint: [(j, _angle_sign(model, data, j) * (-1 if joint == "shoulder" else 1))
                     for j in (shoulders if joint == "shoulder" else [leg[joint] for leg in legs])]
             for joint in kept}
    pivots = {joint: _mean_placement(name, model, data, [j for j, _ in sides[joint]]) for joint in kept}
    segments = _segments(name, model, data, legs, shoulders, kept)
    lower, upper, effort = _limits(name, model, sides, sum(i.mass for i in model.inertias), default, filled)
    sole = _sole(name, robot, data, legs, pivots, default, filled)
    top = pivots.get("shoulder", shoulder_top)
    hip = _mean_placement(name, model, data, [leg["hip"] for leg in legs])
    push = (hip + top) / 2 if top is not None else list(segments.values())[-1].lever  # no arms: the trunk's CoM
    reduction = Reduction(name, kept, pivots, segments, lower, upper, effort, sole, push, sides, model, neutral,
                          filled)
    _stand(reduction)
    return reduction


def _stand(reduction: Reduction) -> None:
    """Set pinbal's upright (q = 0) to the balanced stance nearest neutral, where gravity needs no
    torque (g(q) = 0: each segment's load straight above its joint, the arm hanging), as pinbal's
    controllers assume; bounds are shifted by it, and widened to hold it where neutral is at a
    bound (a knee locked straight)."""
    from scipy.optimize import fsolve

    model = pin.buildModelFromXML(urdf_text(reduction))
    data = model.createData()
    guess = np.zeros(model.nq)
    if "shoulder" in reduction.joints:  # start with the arm hanging straight down
        arm = reduction.segments["arm"].lever - reduction.pivots["shoulder"]
        guess[reduction.joints.index("shoulder")] = np.arctan2(-arm[0], -arm[2])
    stance = fsolve(lambda q: pin.computeGeneralizedGravity(model, data, q), guess)
    residual = np.max(np.abs(pin.computeGeneralizedGravity(model, data, stance)))
    legs = [j for j in reduction.joints if j != "shoulder"]
    if residual > 1e-8 or np.max(np.abs(stance[: len(legs)])) > MAX_STANCE:
        raise InputError(f"{reduction.robot}: no balanced stance within {MAX_STANCE} rad of neutral")
    for joint, angle in zip(reduction.joints, stance):
        reduction.stance[joint] = float(angle)
        lower, upper = reduction.lower[joint] - angle, reduction.upper[joint] - angle
        if lower > 0 or upper < 0:
            reduction.filled.append(f"{joint} bounds [{lower:.4f}, {upper:.4f}] (neutral's, from the balanced stance) "
                                    "widened to include 0")
        reduction.lower[joint], reduction.upper[joint] = min(lower, 0.0), max(upper, 0.0)


def _place(model: pin.Model, data: pin.Data, q: np.ndarray, turned: bool = False) -> np.ndarray:
    """Joint placements and Jacobians at ``q`` (returned), the base turned by pi about z if ``turned``."""
    if turned:
        q = q.copy()
        q[3:7] = [0.0, 0.0, 1.0, 0.0]  # the quaternion (x, y, z, w) of a half turn about z
    pin.computeJointJacobians(model, data, q)
    pin.forwardKinematics(model, data, q)
    return q


def _faces_backward(model: pin.Model, data: pin.Data, knee: int) -> bool:
    """A knee flexes forward in pinbal's angles (axis 0 -1 0): a knee whose range is mostly
    negative belongs to a model that faces -x (iCub's root frame)."""
    index = model.joints[knee].idx_q
    lo, hi = _angle_sign(model, data, knee) * np.array([model.lowerPositionLimit[index], model.upperPositionLimit[index]])
    return max(lo, hi) < -min(lo, hi)


def _legs(name: str, model: pin.Model, data: pin.Data) -> list[dict[str, int]]:
    """Hip, knee and ankle joint ids of each leg: the first three pitch joints on the way to a foot."""
    leaves = _leaves(model)
    lowest = min(data.oMi[j].translation[2] for j in leaves)
    feet = [j for j in leaves if data.oMi[j].translation[2] < lowest + FOOT_TOLERANCE]
    if len(feet) != 2 or data.oMi[feet[0]].translation[1] * data.oMi[feet[1]].translation[1] >= 0:
        raise InputError(f"{name} stands on {len(feet)} feet ({', '.join(model.names[j] for j in feet)}): "
                         "pinbal reduces bipeds, with a left and a right foot")
    legs = []
    for foot in feet:
        pitch = [j for j in model.supports[foot][2:] if _angle_sign(model, data, j) != 0]
        if len(pitch) < 3:
            raise InputError(f"{name}: the leg to {model.names[foot]} has {len(pitch)} pitch joints "
                             f"({', '.join(model.names[j] for j in pitch) or 'none'}); it needs hip, knee and ankle")
        legs.append(dict(zip(("hip", "knee", "ankle"), pitch[:3])))
    return legs


def _shoulders(name, model, data, legs) -> tuple[list[int] | None, np.ndarray | None]:
    """The shoulder pitch joint of each arm (None when the arms have none), and where the arms
    leave the trunk (None when the model has no arms)."""
    in_legs = {j for leg in legs for j in model.subtrees[leg["hip"]]}
    hands = [j for j in _leaves(model) if j not in in_legs]
    if not hands:
        return None, None
    left = max(hands, key=lambda j: data.oMi[j].translation[1])
    right = min(hands, key=lambda j: data.oMi[j].translation[1])
    if data.oMi[left].translation[1] * data.oMi[right].translation[1] >= 0:
        return None, None
    paths = [list(model.supports[hand]) for hand in (left, right)]
    common = next(i for i, (a, b) in enumerate(zip(*paths)) if a != b)
    branches = [path[common] for path in paths]
    top = np.mean([data.oMi[j].translation for j in branches], axis=0)
    shoulders = []
    for path, branch in zip(paths, branches):
        pitch = [j for j in path[common:] if _angle_sign(model, data, j) != 0]
        arm_mass = _mass(model, model.subtrees[branch])
        if not pitch or _mass(model, model.subtrees[pitch[0]]) < SHOULDER_SHARE * arm_mass:
            return None, top
        shoulders.append(pitch[0])
    return shoulders, top


def _kept_joints(name, joints, arms, has_shoulder, default, filled) -> tuple[str, ...]:
    unknown = [j for j in joints if j not in SAGITTAL_JOINTS]
    if unknown or "ankle" not in joints:
        raise InputError(f"--joints {','.join(joints)}: choose among {','.join(SAGITTAL_JOINTS)}, ankle included")
    kept = tuple(j for j in SAGITTAL_JOINTS if j in joints and (arms or j != "shoulder"))
    if "shoulder" in kept and not has_shoulder:
        if not default:
            raise InputError(f"{name} has no shoulder pitch joint at its neutral pose (no first pitch joint on "
                             f"the arms that moves {SHOULDER_SHARE:.0%} of the arm): use --no-arms, or --default")
        filled.append("no shoulder pitch joint: the arms are folded into the trunk")
        kept = tuple(j for j in kept if j != "shoulder")
    return kept


def _segments(name, model, data, legs, shoulders, kept) -> dict[str, pin.Inertia]:
    """Each body's level (foot 0 ... arm 4) and the lumped world inertia of each kept link."""
    level = np.full(model.njoints, 3)
    for leg in legs:
        for joint, depth in (("hip", 2), ("knee", 1), ("ankle", 0)):
            level[list(model.subtrees[leg[joint]])] = depth
    for shoulder in shoulders or []:
        level[list(model.subtrees[shoulder])] = 4
    starts = [0] + [LEVEL_OF[j] for j in kept]
    names = ["foot"] + [LINK_OF_LEVEL[LEVEL_OF[j]] for j in kept]
    segments = {}
    for start, end, link in zip(starts, starts[1:] + [5], names):
        total = pin.Inertia.Zero()
        for j in np.flatnonzero((level >= start) & (level < end)).tolist():
            total += data.oMi[j].act(model.inertias[j])
        if total.mass <= 0:
            raise InputError(f"{name}: the {link} segment has no mass")
        segments[link] = total
    return segments


def _limits(name, model, sides, mass, default, filled):
    """Bounds (intersection over sides, in pinbal's angles) and torque bounds (sum over sides)."""
    lower, upper, effort = {}, {}, {}
    for joint, pairs in sides.items():
        bounds, efforts = [], []
        for j, sign in pairs:
            index = model.joints[j].idx_q
            lo, hi = sorted(sign * np.array([model.lowerPositionLimit[index], model.upperPositionLimit[index]]))
            bounds.append((lo, hi))
            efforts.append(model.effortLimit[model.joints[j].idx_v])
        lo, hi = max(b[0] for b in bounds), min(b[1] for b in bounds)
        if not all(abs(b) < UNLIMITED for b in (lo, hi)) or lo > 0 or hi < 0:
            _missing(name, f"usable position limits on {joint} ({_names(model, pairs)}: [{lo:g}, {hi:g}])",
                     default, filled, f"{joint} bounds {DEFAULT_BOUNDS[joint]} rad (the paper's four-link)")
            lo, hi = DEFAULT_BOUNDS[joint]
        total = float(sum(efforts))
        if not all(0 < e < UNLIMITED for e in efforts):
            total = DEFAULT_EFFORT_PER_KG[joint] * mass
            _missing(name, f"effort limits on {joint} ({_names(model, pairs)}: {efforts})",
                     default, filled, f"{joint} torque bound {total:.1f} N m (the four-link's, scaled by mass)")
        lower[joint], upper[joint], effort[joint] = float(lo), float(hi), total
    return lower, upper, effort


def _sole(name, robot, data, legs, pivots, default, filled) -> tuple[float, float, float]:
    """x extent and bottom of the feet's collision (else visual) geometry, world frame at neutral."""
    model = robot.model
    feet = {j for leg in legs for j in model.subtrees[leg["ankle"]]}
    for geometry in (robot.collision_model, robot.visual_model):
        corners = _corners(model, data, geometry, feet)
        if len(corners):
            return float(corners[:, 0].min()), float(corners[:, 0].max()), float(corners[:, 2].min())
    ankle = pivots["ankle"]
    leg = float(np.linalg.norm(_mean_placement(name, model, data, [leg["hip"] for leg in legs]) - ankle))
    _missing(name, "sole (no collision or visual geometry on the feet)", default, filled,
             f"a foot of {0.25 * leg:.3f} m (a quarter of the leg) centred under the ankle, {0.05 * leg:.3f} m below it")
    return float(ankle[0] - 0.125 * leg), float(ankle[0] + 0.125 * leg), float(ankle[2] - 0.05 * leg)


def _corners(model, data, geometry_model, joints) -> np.ndarray:
    """World corners of the bounding boxes of the geometries on ``joints`` (0 rows if none)."""
    geometry_data = geometry_model.createData()
    pin.updateGeometryPlacements(model, data, geometry_model, geometry_data)
    corners = []
    for index, item in enumerate(geometry_model.geometryObjects):
        if item.parentJoint not in joints:
            continue
        item.geometry.computeLocalAABB()
        box = item.geometry.aabb_local
        for corner in np.array(np.meshgrid(*zip(box.min_, box.max_))).reshape(3, -1).T:
            corners.append(geometry_data.oMg[index].act(corner))
    return np.array(corners).reshape(-1, 3)


def _missing(name, what, default, filled, filling) -> None:
    if not default:
        raise InputError(f"{name} has no {what}; pass --default to use {filling}")
    filled.append(f"no {what}: used {filling}")


def _angle_sign(model: pin.Model, data: pin.Data, joint: int) -> int:
    """+1 / -1 when ``joint`` is revolute with its world axis near +y / -y at neutral, else 0."""
    if model.joints[joint].nv != 1 or model.joints[joint].nq != 1:
        return 0
    axis = pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)[3:, model.joints[joint].idx_v]
    norm = np.linalg.norm(axis)
    return int(np.sign(axis[1])) if norm > 0 and abs(axis[1]) >= PITCH_COSINE * norm else 0


def _mean_placement(name, model, data, joints) -> np.ndarray:
    placements = np.array([data.oMi[j].translation for j in joints])
    if np.ptp(placements[:, [0, 2]], axis=0).max() > SYMMETRY_TOLERANCE:
        raise InputError(f"{name}: {_names(model, [(j, 0) for j in joints])} are not left-right symmetric "
                         f"at neutral (x, z differ by more than {SYMMETRY_TOLERANCE} m)")
    return placements.mean(axis=0)


def _leaves(model: pin.Model) -> list[int]:
    parents = set(model.parents[1:])
    return [j for j in range(1, model.njoints) if j not in parents]


def _mass(model: pin.Model, joints) -> float:
    return float(sum(model.inertias[j].mass for j in joints))


def _names(model: pin.Model, pairs) -> str:
    return ", ".join(model.names[j] for j, _ in pairs)


def full_configuration(reduction: Reduction, theta: np.ndarray) -> np.ndarray:
    """The full model's configuration at pinbal angles ``theta`` of the reduced body (both sides alike, the other
    joints at neutral), its base placed so that the left foot keeps its neutral placement."""
    model, data = reduction.model, reduction.model.createData()
    pin.forwardKinematics(model, data, reduction.neutral)
    foot = reduction.sides["ankle"][0][0]
    standing = data.oMi[foot].copy()
    q = reduction.neutral.copy()
    for angle, joint in zip(theta, reduction.joints):
        for j, sign in reduction.sides[joint]:
            q[model.joints[j].idx_q] = sign * (angle + reduction.stance.get(joint, 0.0))
    pin.forwardKinematics(model, data, q)
    base = standing * data.oMi[foot].inverse() * data.oMi[1]  # where the root joint's frame must be
    q[:7] = pin.SE3ToXYZQUAT(model.jointPlacements[1].inverse() * base)
    return q


# ---------------------------------------------------------------- the URDF
COLOURS = {"foot": "0.05 0.05 0.05 1", "shank": "0.15 0.35 0.85 1", "thigh": "0.15 0.35 0.85 1",
           "trunk": "0.9 0.45 0.1 1", "arm": "0.1 0.65 0.3 1"}


def urdf_text(reduction: Reduction) -> str:
    """The planar chain in pinbal's conventions: each link's frame at its joint (world axes at
    neutral), the foot's at the ankle; joint axes 0 -1 0; the push link at mid-trunk."""
    r = reduction
    links = list(r.segments)
    frame = {"foot": r.pivots["ankle"]} | {link: r.pivots[joint] for link, joint in zip(links[1:], r.joints)}
    tops = [r.pivots[joint] for joint in r.joints[1:]] + [None]
    parts = [f'<?xml version="1.0"?>\n<!-- {r.robot} from example-robot-data, reduced by pinbal.model.sagittal '
             f'(version {REDUCTION_VERSION}) at its neutral pose -->\n<robot name="{r.robot}">']
    parts += [f'  <material name="{link}_colour"><color rgba="{COLOURS[link]}"/></material>' for link in links]
    parts.append(_foot_link(r, frame["foot"]))
    for index, (link, joint) in enumerate(zip(links[1:], r.joints)):
        parent = links[index]
        end = tops[index] if tops[index] is not None else frame[link] + 2 * (r.segments[link].lever - frame[link])
        parts.append(_joint(joint, parent, link, frame[link] - frame[parent], r.stance.get(joint, 0.0),
                            r.lower[joint], r.upper[joint], r.effort[joint]))
        parts.append(_link(link, r.segments[link], frame[link], end))
    trunk = next(link for link in reversed(links) if link != "arm")
    parts.append(f'  <joint name="push_site" type="fixed">\n    <parent link="{trunk}"/>\n    <child link="push"/>\n'
                 f'    <origin xyz="{_xyz(r.push - frame[trunk])}"/>\n  </joint>\n  <link name="push"/>\n</robot>\n')
    return "\n".join(parts)


def _foot_link(r: Reduction, ankle: np.ndarray) -> str:
    x_min, x_max, bottom = r.sole
    centre = np.array([(x_min + x_max) / 2, 0.0, (ankle[2] + bottom) / 2]) - ankle * [1, 0, 1]
    size = f"{_g(x_max - x_min)} 0.1 {_g(max(ankle[2] - bottom, 0.01))}"
    box = f'<origin xyz="{_xyz(centre)}"/>\n      <geometry><box size="{size}"/></geometry>'
    return (f'  <link name="foot">\n{_inertial(r.segments["foot"], ankle)}\n'
            f'    <visual>\n      {box}\n      <material name="foot_colour"/>\n    </visual>\n'
            f'    <collision>\n      {box}\n    </collision>\n  </link>')


def _joint(name, parent, child, offset, stance, lower, upper, effort) -> str:
    """The joint at ``offset`` from its parent's frame, turned by ``stance`` about its axis 0 -1 0."""
    return (f'  <joint name="{name}" type="revolute">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
            f'    <origin xyz="{_xyz(offset)}" rpy="0 {_g(-stance)} 0"/>\n    <axis xyz="0 -1 0"/>\n'
            f'    <limit lower="{_g(lower)}" upper="{_g(upper)}" effort="{_g(effort)}" velocity="100"/>\n  </joint>')


def _link(name: str, inertia: pin.Inertia, origin: np.ndarray, end: np.ndarray) -> str:
    """A link with its lumped inertia and, as its visual, a rod from ``origin`` to ``end``."""
    rod = (end - origin) * [1, 0, 1]
    length = max(float(np.linalg.norm(rod)), 0.01)
    pitch = float(np.arctan2(rod[0], rod[2]))
    return (f'  <link name="{name}">\n{_inertial(inertia, origin)}\n    <visual>\n'
            f'      <origin xyz="{_xyz(rod / 2)}" rpy="0 {_g(pitch)} 0"/>\n'
            f'      <geometry><cylinder radius="0.04" length="{_g(length)}"/></geometry>\n'
            f'      <material name="{name}_colour"/>\n    </visual>\n  </link>')


def _inertial(inertia: pin.Inertia, origin: np.ndarray) -> str:
    """The lumped inertia about its centre of mass; the centre projected on the sagittal plane
    (y = 0: neither a pitch torque nor a pitch inertia depends on it)."""
    i = inertia.inertia
    return (f'    <inertial>\n      <origin xyz="{_xyz(inertia.lever - origin)}"/>\n'
            f'      <mass value="{_g(inertia.mass)}"/>\n'
            f'      <inertia ixx="{_g(i[0, 0])}" ixy="{_g(i[0, 1])}" ixz="{_g(i[0, 2])}" iyy="{_g(i[1, 1])}" '
            f'iyz="{_g(i[1, 2])}" izz="{_g(i[2, 2])}"/>\n    </inertial>')


def _xyz(vector: np.ndarray) -> str:
    return f"{_g(vector[0])} 0 {_g(vector[2])}"


def _g(value: float) -> str:
    return repr(float(value))  # shortest text that reads back as the same double


# ---------------------------------------------------------------- files and the cache
def write_sagittal(name: str, out: Path, joints=SAGITTAL_JOINTS, arms: bool = True,
                   default: bool = False) -> Reduction:
    """Reduce ``name``, write the URDF to ``out`` (atomically) and check it: pinbal's URDF checks
    (``conforming_urdf``, as ``load_body`` runs them) and Pinocchio's parse of the result."""
    reduction = reduce_robot(name, joints, arms, default)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(f".{out.stem}.{os.getpid()}.partial.urdf")
    partial.write_text(urdf_text(reduction))
    try:
        model = pin.buildModelFromXML(conforming_urdf(partial).xml)
        if model.nq != len(reduction.joints):
            raise InputError(f"{name}: the reduced chain has {model.nq} joints, not {len(reduction.joints)}")
    except (InputError, RuntimeError, ValueError):
        partial.unlink(missing_ok=True)
        raise
    os.replace(partial, out)
    return reduction


def cache_folder() -> Path:
    """$XDG_CACHE_HOME/pinbal (default ~/.cache/pinbal), one subfolder per reduction and data version."""
    from importlib.metadata import version

    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return root / "pinbal" / f"sagittal-v{REDUCTION_VERSION}-erd{version('example-robot-data')}"


def cached_urdf(name: str) -> Path:
    """The reduced URDF of robot ``name`` (arms if it has a shoulder pitch, --default), made on first use."""
    path = cache_folder() / f"{name}.urdf"
    if not path.is_file():
        reduction = write_sagittal(name, path, default=True)
        for line in reduction.filled:
            print(f"pinbal: {name}: {line}", file=sys.stderr)
    return path


def describe(name: str) -> dict:
    """``pinbal bodies``' row of a humanoid: joints, mass, height (m, sole to top), and the
    sagittal chain (``pinbal.model.body.describe_body`` gives a pinbal body's); from the shipped index
    (``shipped_index``), else described once (``describe_robot``) and cached in ``cache_folder()``."""
    shipped = shipped_index()
    if shipped is not None and name in shipped["rows"]:
        return shipped["rows"][name]
    row_file = cache_folder() / f"{name}.row.json"
    with contextlib.suppress(OSError, ValueError):
        return json.loads(row_file.read_text())
    row = describe_robot(name)
    with contextlib.suppress(OSError):
        row_file.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(row_file, lambda tmp: tmp.write_text(json.dumps(row)))
    return row


def describe_robot(name: str) -> dict:
    """``describe``'s row from the model itself: loaded with its meshes (which take seconds) and reduced."""
    robot = load_robot(name)
    model = robot.model
    try:
        reduction = reduce_robot(name, default=True, robot=robot)
        chain = ", ".join(reduction.joints) + "".join(f"; filled: {line}" for line in reduction.filled)
        data = model.createData()
        pin.forwardKinematics(model, data, reduction.neutral)
        everything = set(range(model.njoints))
        corners = _corners(model, data, robot.visual_model, everything)
        if not len(corners):
            corners = _corners(model, data, robot.collision_model, everything)
        top = corners[:, 2].max() if len(corners) else max(placement.translation[2] for placement in data.oMi)
        height = float(top - reduction.sole[2])
    except InputError as error:
        chain, height = f"not reducible: {error}", float("nan")
    return {"joints": model.nv - 6 if model.joints[1].shortname() == "JointModelFreeFlyer" else model.nv,
            "mass": float(sum(i.mass for i in model.inertias)), "height": height, "chain": chain}


SHIPPED_INDEX = Path(__file__).with_name("humanoids.json")  # made by ``python -m pinbal.model.sagittal``


def index_key() -> dict:
    """What an index of humanoids depends on: the installed example-robot-data's version and its
    loaders' (None where absent), and the reduction's."""
    from importlib.metadata import PackageNotFoundError, version

    def installed(package: str) -> str | None:
        with contextlib.suppress(PackageNotFoundError):
            return version(package)
        return None

    packages = ("example-robot-data", "example-robot-data-loaders")
    return {**{package: installed(package) for package in packages}, "reduction": REDUCTION_VERSION}


def humanoid_index() -> dict:
    """The index of the installed package's humanoids, found and described afresh: ``index_key``,
    the ``humanoids`` and each one's ``describe`` row."""
    names = find_humanoids()
    return {**index_key(), "humanoids": list(names), "rows": {name: describe_robot(name) for name in names}}


def shipped_index() -> dict | None:
    """``SHIPPED_INDEX`` where it was made for the installed example-robot-data and this reduction
    (the versions pinbal pins), else None."""
    with contextlib.suppress(OSError, ValueError):
        index = json.loads(SHIPPED_INDEX.read_text(encoding="utf-8"))
        if {key: index.get(key) for key in index_key()} == index_key():
            return index
    return None


if __name__ == "__main__":  # python -m pinbal.model.sagittal: write SHIPPED_INDEX from the installed package
    atomic_write(SHIPPED_INDEX, lambda tmp: tmp.write_text(json.dumps(humanoid_index(), indent=1) + "\n"))
    print(f"wrote {SHIPPED_INDEX}")
