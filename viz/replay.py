"""Replay a saved trajectory in meshcat: load the result, draw the body and animate it.

The scene is a side view (camera on -y looking along +y, so +x, the way the body faces, is to
the right and z is up) on a white background, with a grey ground line under the foot.
"""
from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import meshcat
import meshcat.geometry as mg
import meshcat.transformations as tf
import numpy as np
import pinocchio as pin
from lxml import etree
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from pinbal.body import Body, load_body
from pinbal.errors import InputError

TRAJECTORY_FILE = "trajectory.npz"
REQUIRED_KEYS = ("t", "q", "body", "foot_scale", "push")
ARROW_COLOUR = 0xD62728
GROUND_COLOUR = 0x9A9A9A
LINK_MARGIN = 0.06  # m beyond the joint and frame origins: the links' radius and a little air
FOOT_BOTTOM = -0.04  # m: the URDF foot box is 4 cm thick under the ankle
ARROW_SHOWN = 0.5  # s of trajectory time during which the replay shows the push arrow
FINAL_HOLD = 1.0  # s of playback the replay holds the last pose before it loops


@dataclass(frozen=True)
class Result:
    """A saved trajectory: times t (N+1,), configurations q (N+1, n), the body and the push (N s)."""

    source: Path
    body: Body
    t: np.ndarray
    q: np.ndarray
    push: float


def load_result(path: str | Path) -> Result:
    """Load a result directory (holding trajectory.npz) or the .npz file itself.

    Raises InputError naming the file and what is wrong with it.
    """
    path = Path(path)
    npz = path / TRAJECTORY_FILE if path.is_dir() else path
    if not npz.is_file():
        where = f"{path} has no {TRAJECTORY_FILE}" if path.is_dir() else f"{path} does not exist"
        raise InputError(f"cannot replay: {where} (give a result directory or its {TRAJECTORY_FILE})")
    arrays = _read_npz(npz)
    missing = [key for key in REQUIRED_KEYS if key not in arrays]
    if missing:
        raise InputError(f"{npz}: not a pinbal result, it lacks {', '.join(missing)}")
    try:
        t = np.asarray(arrays["t"], dtype=float)
        q = np.asarray(arrays["q"], dtype=float)
        push = float(arrays["push"])
        foot_scale = float(arrays["foot_scale"])
    except (TypeError, ValueError) as error:
        raise InputError(f"{npz}: malformed result ({error})") from error
    try:
        body = load_body(str(arrays["body"]), foot_scale)
    except InputError as error:
        raise InputError(f"{npz}: {error}") from error
    _check_trajectory(npz, body, t, q)
    return Result(source=npz, body=body, t=t, q=q, push=push)


def _read_npz(npz: Path) -> dict[str, np.ndarray]:
    if not zipfile.is_zipfile(npz):
        raise InputError(f"{npz}: not an .npz file (it is not a zip archive)")
    try:
        with np.load(npz, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        raise InputError(f"{npz}: not a readable .npz result ({error})") from error


def _check_trajectory(npz: Path, body: Body, t: np.ndarray, q: np.ndarray) -> None:
    if t.ndim != 1 or len(t) < 2:
        raise InputError(f"{npz}: t must be a vector of at least two times, its shape is {t.shape}")
    if q.shape != (len(t), body.nq):
        raise InputError(f"{npz}: q has shape {q.shape}, expected {(len(t), body.nq)} for {len(t)} times of body {body.name}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q)) and np.all(np.diff(t) > 0)):
        raise InputError(f"{npz}: t must increase and t, q must be finite")


@dataclass(frozen=True)
class Extent:
    """An x-z rectangle in the sagittal plane (m)."""

    xmin: float
    xmax: float
    zmin: float
    zmax: float

    def shifted(self, dx: float, dz: float = 0.0) -> Extent:
        return Extent(self.xmin + dx, self.xmax + dx, self.zmin + dz, self.zmax + dz)

    def union(self, other: Extent) -> Extent:
        return Extent(min(self.xmin, other.xmin), max(self.xmax, other.xmax),
                      min(self.zmin, other.zmin), max(self.zmax, other.zmax))


def extent_of(body: Body, qs: np.ndarray) -> Extent:
    """The rectangle holding the body, foot included, at every configuration of ``qs``."""
    data = body.model.createData()
    points = []
    for q in qs:
        pin.framesForwardKinematics(body.model, data, q)
        points.extend(frame.translation for frame in data.oMf)
    points = np.array(points)
    half_foot = body.foot_length / 2
    return Extent(
        float(min(points[:, 0].min() - LINK_MARGIN, -half_foot)),
        float(max(points[:, 0].max() + LINK_MARGIN, half_foot)),
        FOOT_BOTTOM,
        float(points[:, 2].max() + LINK_MARGIN),
    )


def visual_model(body: Body) -> pin.GeometryModel:
    """The URDF's visual geometry, the foot scaled along x by the body's foot scale."""
    geometry = pin.buildGeomFromUrdfString(body.model, body.urdf_xml, pin.GeometryType.VISUAL,
                                           package_dirs=[str(body.urdf_path.parent)])
    visuals = len(etree.fromstring(body.urdf_xml).findall("link/visual"))
    if geometry.ngeoms != visuals:
        raise InputError(f"{body.urdf_path}: Pinocchio loaded {geometry.ngeoms} of its {visuals} <visual> elements")
    for item in geometry.geometryObjects:
        if item.parentJoint == 0:
            item.meshScale = np.array([body.foot_scale, 1.0, 1.0])
    return geometry


def draw_body(viewer: meshcat.Visualizer, body: Body, node: str, q: np.ndarray,
              opacity: float = 1.0) -> MeshcatVisualizer:
    """Draw ``body`` at configuration ``q`` under meshcat node ``node``, in its URDF colours."""
    geometry = visual_model(body)
    for item in geometry.geometryObjects:
        item.meshColor = np.array([*item.meshColor[:3], opacity], dtype=float)
    drawing = MeshcatVisualizer(body.model, None, geometry)
    drawing.initViewer(viewer=viewer)
    drawing.loadViewerModel(rootNodeName=node)
    drawing.display(np.asarray(q, dtype=float))
    return drawing


def draw_push_arrow(node: meshcat.Visualizer, body: Body, q: np.ndarray, push: float,
                    length: float = 0.45) -> Extent:
    """A red arrow whose head touches the push site at ``q``, pointing the way of the push.

    Draws nothing for a zero push. Returns the rectangle the arrow covers.
    """
    data = body.model.createData()
    pin.framesForwardKinematics(body.model, data, np.asarray(q, dtype=float))
    direction = math.copysign(1.0, push)
    tip = data.oMf[body.push_frame].translation - np.array([direction * LINK_MARGIN, 0.0, 0.0])
    if push == 0:
        return Extent(float(tip[0]), float(tip[0]), float(tip[2]), float(tip[2]))
    tail = float(tip[0] - direction * length)
    head = 0.12
    # meshcat cylinders run along their y axis: turn y onto the push direction (+x or -x)
    turn = tf.rotation_matrix(-direction * math.pi / 2, [0, 0, 1])
    parts = {
        "shaft": (mg.Cylinder(length - head, radius=0.018), tip[0] - direction * (head + (length - head) / 2)),
        "head": (mg.Cylinder(head, radiusTop=0.0, radiusBottom=0.05), tip[0] - direction * head / 2),
    }
    for name, (shape, x) in parts.items():
        node[name].set_object(shape, mg.MeshLambertMaterial(color=ARROW_COLOUR))
        node[name].set_transform(tf.translation_matrix([float(x), 0.0, float(tip[2])]) @ turn)
    return Extent(min(tail, float(tip[0])), max(tail, float(tip[0])), float(tip[2]) - 0.05, float(tip[2]) + 0.05)


def draw_ground(node: meshcat.Visualizer, extent: Extent) -> None:
    """A thin grey slab under the foot, spanning ``extent`` along x."""
    width = extent.xmax - extent.xmin + 0.4
    node.set_object(mg.Box([width, 0.4, 0.02]), mg.MeshLambertMaterial(color=GROUND_COLOUR))
    node.set_transform(tf.translation_matrix([(extent.xmin + extent.xmax) / 2, 0.0, FOOT_BOTTOM - 0.01]))


def prepare_scene(viewer: meshcat.Visualizer) -> None:
    """Clear the scene: white background, no grid, no axes."""
    viewer.delete()
    viewer["/Grid"].set_property("visible", False)
    viewer["/Axes"].set_property("visible", False)
    viewer["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
    viewer["/Background"].set_property("bottom_color", [1.0, 1.0, 1.0])


def side_view(viewer: meshcat.Visualizer, extent: Extent, aspect: float = 16 / 9, fov: float = 30.0) -> None:
    """Centre ``extent`` on the origin, which the camera orbits, and look at it along +y.

    The camera is as far as it needs to be for ``extent`` to fill a window of the given aspect.
    """
    half_height = 0.55 * max(extent.zmax - extent.zmin, (extent.xmax - extent.xmin) / aspect)
    distance = half_height / math.tan(math.radians(fov) / 2)
    centre = [(extent.xmin + extent.xmax) / 2, 0.0, (extent.zmin + extent.zmax) / 2]
    viewer.set_transform(tf.translation_matrix([-c for c in centre]))
    camera = viewer["/Cameras/default/rotated/<object>"]
    camera.set_property("fov", fov)
    camera.set_property("far", 4 * distance)
    # the camera's frame is three.js's y-up frame: (a, b, c) there is (a, -c, b) in the world
    camera.set_property("position", [0.0, 0.0, distance])


def show_replay(viewer: meshcat.Visualizer, result: Result, speed: float = 1.0, node: str = "replay") -> Extent:
    """Draw the body and the push arrow, and start a looping animation at ``speed`` x real time.

    Returns the rectangle the animation sweeps.
    """
    body, q = result.body, result.q
    drawing = draw_body(viewer, body, node, q[0])
    extent = extent_of(body, q).union(draw_push_arrow(viewer[node]["push"], body, q[0], result.push))
    draw_ground(viewer[node]["ground"], extent)
    viewer.set_animation(record_animation(drawing, result, speed, node), play=True, repetitions=math.inf)
    return extent


def record_animation(drawing: MeshcatVisualizer, result: Result, speed: float,
                     node: str) -> Animation:
    """Key frames of every moving geometry at the result's times, played at ``speed`` x real time.

    The push arrow shows for the first ARROW_SHOWN s; the last pose is held FINAL_HOLD s.
    """
    animation = Animation(default_framerate=1)  # key frames are numbered in seconds of playback
    playback = (result.t - result.t[0]) / speed
    end = float(playback[-1] + FINAL_HOLD)
    model, data = drawing.model, drawing.data
    geometry, placements = drawing.visual_model, drawing.visual_data
    moving = [(i, drawing.getViewerNodeName(item, pin.GeometryType.VISUAL))
              for i, item in enumerate(geometry.geometryObjects) if item.parentJoint != 0]
    for time, q in zip([*playback, end], [*result.q, result.q[-1]]):
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geometry, placements)
        with animation.at_frame(drawing.viewer, float(time)) as frame:
            for i, name in moving:
                frame[name].set_transform(placements.oMg[i].homogeneous)
    for time, shown in ((0.0, True), (min(ARROW_SHOWN / speed, end), False), (end, False)):
        with animation.at_frame(drawing.viewer, time) as frame:
            frame[node]["push"].set_property("visible", "boolean", shown)
    return animation
