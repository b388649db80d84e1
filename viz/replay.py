"""Replay a saved trajectory in meshcat: load the result, draw the body and animate it.

The scene is a side view (camera on -y looking along +y, so +x, the way the body faces, is to
the right and z is up) on a white background, with a grey ground line under the foot.
"""
from __future__ import annotations

import colorsys
import json
import math
import shutil
import tempfile
import weakref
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

from pinbal.errors import InputError
from pinbal.model.body import Body, load_body
from pinbal.study.trajectory_file import read_trajectory
from pinbal.viz.overlay import Clock, Page

TRAJECTORY_FILE = "trajectory.npz"
ARROW_COLOUR = 0xD62728
GROUND_COLOUR = 0x9A9A9A
SCALE_COLOUR = 0x333333
SCALE_STEP = 0.5  # m between the ground scale's ticks
GROUND_OVERHANG = 0.2  # m the ground reaches beyond what stands on it, at either end
# links without a <material>: distinct colours, none of them the arrow's red or the ground's grey
LINK_PALETTE = ((0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.58, 0.4, 0.74),
                (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.74, 0.74, 0.13), (0.09, 0.75, 0.81))
LINK_MARGIN = 0.06  # m beyond the joint and frame origins: the links' radius and a little air
FOOT_BOTTOM = -0.04  # m: the URDF foot box is 4 cm thick under the ankle
LABEL_DROP = 0.08  # m from the foot's bottom down to the labels under the ground
LABEL_ROOM = 0.15  # m the view keeps under the lowest ground for its labels
TITLE_ROOM = 0.2  # of the scene's height the view keeps above it for the overlay
ARROW_SHOWN = 0.5  # s of trajectory time during which the replay shows the push arrow
FINAL_HOLD = 1.0  # s of playback the replay holds the last pose before it loops


@dataclass(frozen=True)
class Result:
    """A saved trajectory: times t (N+1,), configurations q (N+1, n), the body, the push (N s) and
    the controller. The body is loaded from the URDF text inside the file, written to a temporary
    file that lives as long as the body."""

    source: Path
    body: Body
    t: np.ndarray
    q: np.ndarray
    push: float
    controller: str
    falls: bool | None = None  # the run's verdict and strategy, from its summary; None: not recorded
    strategy: str | None = None

    @property
    def title(self) -> str:
        """Body, push, foot, controller and verdict, as the page's title shows them:
        "two_link: +22 N s, full foot, ddp: balances, hip strategy" (or ": FALLS")."""
        scale = self.body.foot_scale
        foot = {1.0: "full foot", 0.5: "half foot"}.get(scale, f"foot x{scale:g}")
        controller = self.controller or "controller not recorded"
        title = f"{self.body.name}: {self.push:+g} N s, {foot}, {controller}"
        if self.falls or self.strategy == "fall":
            return f"{title}: FALLS"
        verdict = [] if self.falls is None else ["balances"]
        verdict += [f"{self.strategy} strategy"] if self.strategy else []
        return f"{title}: {', '.join(verdict)}" if verdict else title


def load_result(path: str | Path) -> Result:
    """Load a result directory (holding trajectory.npz) or the .npz file itself, its body from
    the URDF stored inside (the original URDF may be gone).

    Raises InputError naming the file and what is wrong with it.
    """
    path = Path(path)
    npz = path / TRAJECTORY_FILE if path.is_dir() else path
    if not npz.is_file():
        where = f"{path} has no {TRAJECTORY_FILE}" if path.is_dir() else f"{path} does not exist"
        raise InputError(f"cannot replay: {where} (give a result directory or its {TRAJECTORY_FILE})")
    trajectory = read_trajectory(npz)
    folder = Path(tempfile.mkdtemp(prefix="pinbal-replay-"))
    urdf = folder / f"{Path(trajectory.body).stem}.urdf"
    urdf.write_text(trajectory.urdf, encoding="utf-8")
    try:
        body = load_body(urdf, trajectory.foot_scale)
    except InputError as error:
        shutil.rmtree(folder, ignore_errors=True)
        raise InputError(f"{npz}: {str(error).replace(str(urdf), 'its stored URDF')}") from error
    weakref.finalize(body, shutil.rmtree, folder, ignore_errors=True)  # the URDF file lives as long as the body
    _check_trajectory(npz, body, trajectory.t, trajectory.q)
    summary = _summary_of(npz, trajectory.push, trajectory.controller)
    falls, strategy = summary.get("falls"), summary.get("strategy")
    return Result(source=npz, body=body, t=trajectory.t, q=trajectory.q, push=trajectory.push,
                  controller=trajectory.controller, falls=falls if isinstance(falls, bool) else None,
                  strategy=strategy if isinstance(strategy, str) and strategy else None)


def _summary_of(npz: Path, push: float, controller: str) -> dict:
    """The summary written beside the trajectory file: ``<stem>.json`` (a reproduction's cache
    entry) or ``summary.json`` (``pinbal solve --out DIR``); {} when there is none, it is not
    JSON, or it is another run's (its push or controller differ)."""
    for path in (npz.with_suffix(".json"), npz.parent / "summary.json"):
        try:
            summary = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if (isinstance(summary, dict) and summary.get("push") == push
                and summary.get("controller", controller) == controller):
            return summary
    return {}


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
        """The extent moved by (dx, dz), m."""
        return Extent(self.xmin + dx, self.xmax + dx, self.zmin + dz, self.zmax + dz)

    def union(self, other: Extent) -> Extent:
        """The smallest extent holding both."""
        return Extent(min(self.xmin, other.xmin), max(self.xmax, other.xmax),
                      min(self.zmin, other.zmin), max(self.zmax, other.zmax))


def extent_of(body: Body, qs: np.ndarray) -> Extent:
    """The rectangle holding the body, foot included, at every configuration of ``qs``: its frames'
    origins LINK_MARGIN wide and the corners of its visual shapes' bounding boxes."""
    geometry = visual_model(body)
    data, placements = body.model.createData(), geometry.createData()
    corners = [_box_corners(item) for item in geometry.geometryObjects]
    frames, shapes = [], []
    for q in qs:
        pin.framesForwardKinematics(body.model, data, q)
        pin.updateGeometryPlacements(body.model, data, geometry, placements)
        frames.extend(frame.translation for frame in data.oMf)
        shapes.extend(placement.act(corner) for placement, box in zip(placements.oMg, corners) for corner in box)
    frames = np.array(frames)
    low, high = frames.min(axis=0) - LINK_MARGIN, frames.max(axis=0) + LINK_MARGIN
    if shapes:
        low, high = np.minimum(low, np.min(shapes, axis=0)), np.maximum(high, np.max(shapes, axis=0))
    half_foot = body.foot_length / 2
    return Extent(float(min(low[0], -half_foot)), float(max(high[0], half_foot)), FOOT_BOTTOM, float(high[2]))


def _box_corners(item: pin.GeometryObject) -> np.ndarray:
    """The 8 corners (8, 3) of a visual shape's bounding box in its own frame, scaled as drawn."""
    item.geometry.computeLocalAABB()
    low, high = item.geometry.aabb_local.min_, item.geometry.aabb_local.max_
    grid = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])
    return grid * item.meshScale


def visual_model(body: Body) -> pin.GeometryModel:
    """The URDF's visual geometry, the foot scaled along x by the body's foot scale, and every link
    in a colour of its own (``_paint_distinct``): the links without a colour, and those whose
    colour an earlier link already has (a shared material), in free colours of LINK_PALETTE."""
    geometry = pin.buildGeomFromUrdfString(body.model, body.urdf_xml, pin.GeometryType.VISUAL,
                                           package_dirs=[str(body.urdf_path.parent)])
    robot = etree.fromstring(body.urdf_xml.encode())
    visuals = len(robot.findall("link/visual"))
    if geometry.ngeoms != visuals:
        raise InputError(f"{body.urdf_path}: Pinocchio loaded {geometry.ngeoms} of its {visuals} <visual> elements")
    visuals_of: dict[str, list[pin.GeometryObject]] = {}  # link name: its visuals, in the URDF's order
    for item in geometry.geometryObjects:
        if item.parentJoint == 0:
            item.meshScale = np.array([body.foot_scale, 1.0, 1.0])
        visuals_of.setdefault(body.model.frames[item.parentFrame].name, []).append(item)
    _paint_distinct(visuals_of, set(_links_without_colour(robot)))
    return geometry


DISTINCT = 0.3  # RGB distance (0-1 scale) under which a free colour is too near one already shown
RESERVED = (tuple(((ARROW_COLOUR >> s) & 255) / 255 for s in (16, 8, 0)),
            tuple(((GROUND_COLOUR >> s) & 255) / 255 for s in (16, 8, 0)), (1.0, 1.0, 1.0))  # arrow, ground, background


def _paint_distinct(visuals_of: dict[str, list[pin.GeometryObject]], uncoloured: set[str]) -> None:
    """Paint each link's visuals so that no two links look alike: a link keeps its URDF colour (its
    first visual's) unless it has none or an earlier link shows the same; then it takes the first
    colour of LINK_PALETTE (then of further hues) far from every link's URDF colour, every colour
    given so far and the arrow's, ground's and background's."""
    def rgb(item: pin.GeometryObject) -> tuple[float, ...]:
        return tuple(round(255 * float(c)) / 255 for c in item.meshColor[:3])
    own = {link: rgb(items[0]) for link, items in visuals_of.items() if link not in uncoloured}
    shown: list[tuple[float, ...]] = []
    for link, items in visuals_of.items():
        colour = own.get(link)
        if colour is None or colour in shown:
            free = _free_colour([*RESERVED, *own.values(), *shown])
            for item in items:
                if colour is None or rgb(item) == colour:
                    item.meshColor = np.array([*free, item.meshColor[3] if colour is not None else 1.0])
            colour = tuple(round(255 * c) / 255 for c in free)
        shown.append(colour)


def _free_colour(taken: list[tuple[float, ...]]) -> tuple[float, float, float]:
    """The first of LINK_PALETTE, then of hues a golden angle apart, at least DISTINCT from every
    colour ``taken``; if none is, the one farthest from them."""
    hues = [colorsys.hsv_to_rgb((0.1 + 0.618034 * k) % 1.0, 0.7, 0.75) for k in range(64)]
    candidates = [tuple(c) for c in (*LINK_PALETTE, *hues)]
    distance = [min(math.dist(c, t) for t in taken) for c in candidates]
    return next((c for c, d in zip(candidates, distance) if d >= DISTINCT), candidates[int(np.argmax(distance))])


def _links_without_colour(robot: etree._Element) -> list[str]:
    """Names of the links whose visuals have no <material> with a colour, inline or by name."""
    named = {m.get("name") for m in robot.findall("material") if m.find("color") is not None}

    def coloured(material) -> bool:
        return material is not None and (material.find("color") is not None or material.get("name") in named)
    return [link.get("name") for link in robot.findall("link")
            if link.findall("visual") and not any(coloured(v.find("material")) for v in link.findall("visual"))]


def link_colours(body: Body) -> dict[str, str]:
    """Each link's colour on the page (CSS hex), as visual_model paints it: the legend."""
    colours = {}
    for item in visual_model(body).geometryObjects:
        red, green, blue = (int(round(255 * float(c))) for c in item.meshColor[:3])
        colours.setdefault(body.model.frames[item.parentFrame].name, f"#{red:02x}{green:02x}{blue:02x}")
    return colours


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


def draw_push_arrow(node: meshcat.Visualizer, body: Body, q: np.ndarray, push: float, page: Page,
                    until: float | None = None, length: float = 0.45) -> Extent:
    """A red arrow whose head touches the push site at ``q``, pointing the way of the push, labelled
    with the push's size on ``page`` (hidden from playback time ``until`` on, as the arrow).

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
    page.label(node, (tip[0] - direction * length / 2, 0.0, tip[2] + 0.06), f"push {push:+g} N s", "push", until)
    return Extent(min(tail, float(tip[0])), max(tail, float(tip[0])), float(tip[2]) - 0.05, float(tip[2]) + 0.05)


def draw_ground(node: meshcat.Visualizer, extent: Extent) -> None:
    """A thin grey slab under the foot, spanning ``extent`` along x."""
    width = extent.xmax - extent.xmin + 2 * GROUND_OVERHANG
    node.set_object(mg.Box([width, 0.4, 0.02]), mg.MeshLambertMaterial(color=GROUND_COLOUR))
    node.set_transform(tf.translation_matrix([(extent.xmin + extent.xmax) / 2, 0.0, FOOT_BOTTOM - 0.01]))


def draw_scale(node: meshcat.Visualizer, extent: Extent, page: Page) -> None:
    """Ticks on the front of the ground every SCALE_STEP m from x = 0 (the ankle), labelled in metres."""
    first, last = math.ceil(extent.xmin / SCALE_STEP), math.floor(extent.xmax / SCALE_STEP)
    for k in range(first, last + 1):
        x = k * SCALE_STEP
        tick = node[f"{k - first:02d}"]
        tick.set_object(mg.Box([0.008, 0.01, 0.06]), mg.MeshLambertMaterial(color=SCALE_COLOUR))
        tick.set_transform(tf.translation_matrix([x, -0.21, FOOT_BOTTOM - 0.03]))
        page.label(node, (x, -0.21, FOOT_BOTTOM - LABEL_DROP), f"{x:g} m", "scale")


def prepare_scene(viewer: meshcat.Visualizer) -> None:
    """Clear the scene: white background, no grid, no axes."""
    viewer.delete()
    viewer["/Grid"].set_property("visible", False)
    viewer["/Axes"].set_property("visible", False)
    viewer["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
    viewer["/Background"].set_property("bottom_color", [1.0, 1.0, 1.0])


def framed(extent: Extent) -> Extent:
    """``extent`` with the room the view keeps below it for the labels under the grounds and above
    it for the overlay's title and legend."""
    height = extent.zmax - extent.zmin
    return Extent(extent.xmin, extent.xmax, extent.zmin - LABEL_ROOM, extent.zmax + TITLE_ROOM * height)


def view_half_height(framed_extent: Extent, aspect: float = 16 / 9) -> float:
    """Half the height (m) a window of ``aspect`` shows at the distance that fits the extent in it,
    with a margin: the smaller, the larger the scene on the page."""
    width, height = framed_extent.xmax - framed_extent.xmin, framed_extent.zmax - framed_extent.zmin
    return 0.55 * max(height, width / aspect)


def side_view(viewer: meshcat.Visualizer, extent: Extent, aspect: float = 16 / 9, fov: float = 30.0) -> None:
    """Centre ``extent`` on the origin, which the camera orbits, and look at it along +y.

    The camera is as far as it needs to be for ``extent`` to fill a window of the given aspect,
    with room below for the labels under the grounds and above for the overlay's title and legend.
    """
    extent = framed(extent)
    distance = view_half_height(extent, aspect) / math.tan(math.radians(fov) / 2)
    centre = [(extent.xmin + extent.xmax) / 2, 0.0, (extent.zmin + extent.zmax) / 2]
    viewer.set_transform(tf.translation_matrix([-c for c in centre]))
    camera = viewer["/Cameras/default/rotated/<object>"]
    camera.set_property("fov", fov)
    camera.set_property("far", 4 * distance)
    # the camera's frame is three.js's y-up frame: (a, b, c) there is (a, -c, b) in the world
    camera.set_property("position", [0.0, 0.0, distance])


def show_replay(viewer: meshcat.Visualizer, result: Result, page: Page, speed: float = 1.0,
                node: str = "replay") -> Extent:
    """Draw the body, the push arrow and a ground with a scale, and start a looping animation at
    ``speed`` x real time, whose clock the page's readout shows. Returns the rectangle it sweeps.
    """
    body, q = result.body, result.q
    drawing = draw_body(viewer, body, node, q[0])
    arrow = draw_push_arrow(viewer[node]["push"], body, q[0], result.push, page, until=ARROW_SHOWN / speed)
    extent = extent_of(body, q).union(arrow)
    draw_ground(viewer[node]["ground"], extent)
    draw_scale(viewer[node]["scale"], extent, page)
    span = float(result.t[-1] - result.t[0])
    page.clock = Clock(start=float(result.t[0]), span=span, speed=speed, duration=span / speed + FINAL_HOLD)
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
