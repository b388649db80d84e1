"""The replay command, its strobe views and its loopback server, checked through the scene meshcat
receives: a static page holds every meshcat command of its scene, which these tests decode.

The helpers here (write_result, scene_commands, serving) are also used by test_viz_browser.py.
"""
from __future__ import annotations

import base64
import json
import math
import re
import shutil
import signal
import socket
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import psutil
import pytest
import umsgpack
from click.testing import CliRunner

from pinbal.cli import cli
from pinbal.model.body import load_body, urdf_path_of
from pinbal.settings import BalanceSettings
from pinbal.study.reproduce import run_task, task_dir
from pinbal.study.trajectory_file import read_trajectory, write_trajectory
from pinbal.viz.command import replay
from pinbal.viz.replay import (
    FOOT_BOTTOM,
    GROUND_OVERHANG,
    LABEL_DROP,
    LINK_PALETTE,
    Extent,
    extent_of,
    framed,
    link_colours,
    load_result,
    view_half_height,
    visual_model,
)
from pinbal.viz.strobe import (
    ROW_DROP,
    ROW_GAP,
    VIEW_GAP,
    row_offsets,
    strobe_indices,
    strobe_layout,
    write_strobe_html,
)

DURATION, DT = 4.0, 0.01
# joint angles at the deepest point of the lean: ankle, then hip (two-link) or knee, hip, shoulder
LEAN = {"one_link": [-0.1], "two_link": [-0.1, -0.5], "four_link": [-0.1, 0.4, -0.6, 0.8]}


def write_result(directory: Path, body: str = "two_link", push: float = 10.0, /, **replaced) -> Path:
    """A result as `pinbal solve --out DIR` writes it (pinbal.study.trajectory_file): the body leans
    forward and comes back in 4 s, under controller "ddp".

    Keyword arguments replace (or, given None, remove) arrays of trajectory.npz after writing.
    """
    t = np.arange(0.0, DURATION + DT / 2, DT)
    q = np.outer(np.sin(np.pi * t / DURATION), LEAN[body])
    n = q.shape[1]
    sim = SimpleNamespace(t=t, q=q, v=np.gradient(q, t, axis=0), tau=np.zeros((len(t) - 1, n)))
    joints = ["ankle", "hip"] if n == 2 else [f"joint{i}" for i in range(n)]
    summary = {"body": body, "push": push, "foot_scale": 1.0, "controller": "ddp", "cost": 1.5,
               "optimized_cost": 1.25, "joints": joints}
    directory.mkdir(parents=True, exist_ok=True)
    npz = directory / "trajectory.npz"
    write_trajectory(npz, sim, summary, np.zeros((len(t) - 1, n, 2 * n)))
    if replaced:
        with np.load(npz) as data:
            arrays = {key: data[key] for key in data.files} | replaced
        np.savez(npz, **{key: value for key, value in arrays.items() if value is not None})
    (directory / "summary.json").write_text(json.dumps(summary))
    return directory


def scene_commands(html_path: Path) -> list[dict]:
    """The meshcat commands a static page replays when it opens, decoded."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html_path.read_text())
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in blobs]


def commands_at(commands: list[dict], kind: str, pattern: str) -> dict[str, dict]:
    """The commands of type ``kind`` whose path matches ``pattern``, by path."""
    return {c["path"]: c for c in commands if c["type"] == kind and re.fullmatch(pattern, c["path"])}


@contextmanager
def serving(result: Path, *options: str):
    """`replay RESULT --serve` in a child process: yields (process, url), then presses Ctrl-C."""
    process = subprocess.Popen(
        [sys.executable, "-c", "from pinbal.viz.command import replay; replay()", str(result), "--serve", *options],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()
        url = re.search(r"http://\S+", line)
        assert url, f"no URL in {line!r}; stderr: {process.stderr.read() if process.poll() is not None else ''}"
        yield process, url.group(0)
    finally:
        process.send_signal(signal.SIGINT)
        process.wait(timeout=20)


def run_replay(*arguments: str):
    return CliRunner().invoke(replay, [str(a) for a in arguments])


def test_load_result_reads_a_directory_or_its_npz(tmp_path):
    directory = write_result(tmp_path / "run", "four_link", -5.0)
    for path in (directory, directory / "trajectory.npz"):
        result = load_result(path)
        assert result.body.name == "four_link"
        assert result.q.shape == (401, 4) and result.t[-1] == pytest.approx(DURATION)
        assert result.push == -5.0


def _not_a_zip(path: Path) -> Path:
    path.write_text("t,q\n0,0\n")
    return path


@pytest.mark.parametrize("make, message", [
    (lambda tmp: tmp / "nowhere", "does not exist"),
    (lambda tmp: tmp, "has no trajectory.npz"),
    (lambda tmp: _not_a_zip(tmp / "trajectory.npz"), "not an .npz file"),
    (lambda tmp: write_result(tmp / "r", q=None), "lacks q"),
    (lambda tmp: write_result(tmp / "r", q=np.zeros((401, 3)), v=np.zeros((401, 3)), tau=np.zeros((400, 3))),
     "q has shape (401, 3), expected (401, 2)"),
    (lambda tmp: write_result(tmp / "r", tau=np.zeros((401, 2))), "tau has shape (401, 2), expected (400, 2)"),
    (lambda tmp: write_result(tmp / "r", q=np.zeros((400, 2))), "q has shape (400, 2), expected (401, n)"),
    (lambda tmp: write_result(tmp / "r", urdf=np.array("<robot name='x'>")), "its stored URDF"),
    (lambda tmp: write_result(tmp / "r", format=np.array("pinbal-trajectory-9")), "this pinbal reads"),
    (lambda tmp: write_old_result(tmp / "r", "five_link"), "unknown body 'five_link'"),
    (lambda tmp: write_result(tmp / "r", t=np.zeros(401)), "t must increase"),
    (lambda tmp: write_result(tmp / "r", foot_scale=np.array([1.0, 0.5])), "malformed trajectory"),
])
def test_a_bad_result_exits_2_with_one_line_naming_the_problem(tmp_path, make, message):
    path = make(tmp_path)
    outcome = run_replay(path, "--html", tmp_path / "page.html")
    assert outcome.exit_code == 2
    assert outcome.stderr.startswith("pinbal: error: "), outcome.stderr
    assert message in outcome.stderr and outcome.stderr.count("\n") == 1, outcome.stderr
    assert "Traceback" not in outcome.output and not (tmp_path / "page.html").exists()


def test_a_busy_port_exits_2_naming_the_port(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        outcome = run_replay(write_result(tmp_path / "r"), "--serve", "--port", port)
    assert outcome.exit_code == 2
    assert f"port {port} on 127.0.0.1 is busy" in outcome.stderr and outcome.stderr.count("\n") == 1
    assert outcome.stderr.startswith("pinbal: error: ")


def write_old_result(directory: Path, body: str = "two_link") -> Path:
    """A result in the layout of pinbal before the URDF was stored (t, q, tau, body, push, foot_scale)."""
    t = np.arange(0.0, DURATION + DT / 2, DT)
    q = np.outer(np.sin(np.pi * t / DURATION), [-0.1, -0.5])
    directory.mkdir(parents=True, exist_ok=True)
    np.savez(directory / "trajectory.npz", t=t, q=q, tau=np.zeros((len(t) - 1, 2)), body=np.array(body),
             push=np.array(10.0), foot_scale=np.array(1.0))
    return directory


def with_summary(directory: Path, **fields) -> Path:
    """The result in ``directory`` with its summary.json's ``fields`` replaced (None: removed)."""
    path = directory / "summary.json"
    summary = json.loads(path.read_text()) | fields
    path.write_text(json.dumps({key: value for key, value in summary.items() if value is not None}))
    return directory


@pytest.mark.parametrize("foot, fields, title", [
    (1.0, {"falls": False, "strategy": "hip"}, "two_link: +22 N s, full foot, ddp: balances, hip strategy"),
    (0.5, {"falls": False, "strategy": "ankle"}, "two_link: +22 N s, half foot, ddp: balances, ankle strategy"),
    (0.7, {"falls": True, "strategy": "fall"}, "two_link: +22 N s, foot x0.7, ddp: FALLS"),
    (1.0, {"falls": True, "strategy": "hip"}, "two_link: +22 N s, full foot, ddp: FALLS"),  # falls wins
    (1.0, {"falls": False}, "two_link: +22 N s, full foot, ddp: balances"),
    (1.0, {}, "two_link: +22 N s, full foot, ddp"),  # an older summary, without the verdict
])
def test_the_title_gives_the_verdict_and_the_strategy(tmp_path, foot, fields, title):
    directory = with_summary(write_result(tmp_path / "r", "two_link", 22.0, foot_scale=np.array(foot)),
                             foot_scale=foot, **fields)
    assert load_result(directory).title == title
    assert load_result(directory / "trajectory.npz").title == title


def test_the_title_without_a_summary_or_with_another_push_s_leaves_the_verdict_out(tmp_path):
    directory = with_summary(write_result(tmp_path / "r"), falls=False, strategy="hip")
    assert load_result(directory).title == "two_link: +10 N s, full foot, ddp: balances, hip strategy"
    with_summary(directory, push=20.0)  # a summary.json left from another run: not this trajectory's
    assert load_result(directory).title == "two_link: +10 N s, full foot, ddp"
    (directory / "summary.json").write_text("{not json")
    assert load_result(directory).title == "two_link: +10 N s, full foot, ddp"
    (directory / "summary.json").unlink()
    assert load_result(directory).title == "two_link: +10 N s, full foot, ddp"


def test_an_old_result_of_a_built_in_body_still_replays(tmp_path):
    result = load_result(write_old_result(tmp_path / "old"))
    assert result.body.name == "two_link" and result.body.joint_names == ("ankle", "hip")
    assert result.q.shape == (401, 2) and result.controller == ""
    assert "controller not recorded" in result.title


def plain_urdf(path: Path) -> Path:
    """The two-link URDF with every <material> removed: links without a colour of their own."""
    text = re.sub(r"<material[^>]*?(/>|>.*?</material>)", "", urdf_path_of("two_link").read_text(), flags=re.S)
    assert "material" not in text
    path.write_text(text)
    return path


def lqr_result(out: Path, body: str | Path = "two_link") -> Path:
    """`pinbal lqr --body BODY --push 5 --out OUT`: a real result, in a few seconds."""
    made = CliRunner().invoke(cli, ["lqr", "--body", str(body), "--push", "5", "--out", str(out), "--quiet"])
    assert made.exit_code == 0, made.output
    return out


def test_a_result_replays_from_a_moved_folder_after_its_urdf_is_deleted(tmp_path):
    urdf = plain_urdf(tmp_path / "my_body.urdf")
    lqr_result(tmp_path / "run", urdf)
    moved = tmp_path / "elsewhere" / "run"
    shutil.move(tmp_path / "run", moved)
    urdf.unlink()
    page = tmp_path / "page.html"
    outcome = run_replay(moved, "--html", page, "--strobe", 0)
    assert outcome.exit_code == 0, outcome.output
    html = page.read_text()
    assert "my_body: +5 N s, full foot, lqr: balances, ankle strategy" in html
    # the links without a material are drawn in distinct palette colours, not meshcat's default grey
    colours = {path.rsplit("/", 1)[1]: c["object"]["materials"][0]["color"]
               for path, c in commands_at(scene_commands(page), "set_object", "/meshcat/replay/visuals/.*").items()}
    rgb = {link: np.array([c >> 16, (c >> 8) & 255, c & 255]) / 255 for link, c in colours.items()}
    assert set(rgb) == {"foot_0", "leg_0", "torso_0"}
    nearest = lambda value: min(range(len(LINK_PALETTE)), key=lambda k: np.abs(LINK_PALETTE[k] - value).max())  # noqa: E731
    used = [nearest(value) for value in rgb.values()]
    assert all(np.abs(LINK_PALETTE[k] - value).max() <= 1 / 255 for k, value in zip(used, rgb.values())), colours
    assert len(set(used)) == 3, colours


def template_urdf(path: Path) -> Path:
    """`pinbal template > PATH`: a three-link body whose shank and thigh share the material leg_blue."""
    made = CliRunner().invoke(cli, ["template"])
    assert made.exit_code == 0, made.output
    path.write_text(made.output)
    return path


@pytest.mark.parametrize("body", ["four_link", "template"])
def test_links_sharing_a_material_get_their_own_legend_colours(tmp_path, body):
    body = load_body(template_urdf(tmp_path / "body.urdf") if body == "template" else body)
    colours = link_colours(body)
    moving = [frame.name for frame in body.model.frames
              if frame.type == pin.FrameType.BODY and frame.parentJoint != 0 and frame.name in colours]
    assert len(moving) == body.nq, colours  # every moving link is in the legend
    assert len(set(colours.values())) == len(colours), colours  # each in a colour of its own
    shared = ("calf", "thigh") if body.name == "four_link" else ("shank", "thigh")
    assert colours[shared[0]] == "#2659d9"  # the first keeps the URDF's colour (leg_blue 0.15 0.35 0.85)
    # the scene paints each link as its legend says
    painted = {item.name.rsplit("_", 1)[0]: item.meshColor[:3] for item in visual_model(body).geometryObjects}
    assert {link: "#%02x%02x%02x" % tuple(round(255 * c) for c in rgb) for link, rgb in painted.items()} == colours


def test_the_stored_trajectory_names_its_joints_units_costs_and_body(tmp_path):
    lqr_result(tmp_path / "run")
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    with np.load(tmp_path / "run" / "trajectory.npz") as data:
        assert data["joint_names"].tolist() == ["ankle", "hip"] == summary["joints"]
        assert json.loads(str(data["units"]))["tau"] == "N m" and str(data["trajectory"]) == "closed_loop"
        assert data["urdf"].item() == urdf_path_of("two_link").read_text()
        assert data["tau"].shape == (len(data["t"]) - 1, 2) and data["q"].shape == (len(data["t"]), 2)
        assert float(data["cost"]) == summary["cost"] and str(data["controller"]) == "lqr"
        assert np.isnan(data["optimized_cost"])  # lqr follows no plan
        assert data["tau"][0].tolist() == summary["tau0"]


def test_the_page_animates_every_link_at_the_requested_speed(tmp_path):
    page = tmp_path / "page.html"
    assert run_replay(write_result(tmp_path / "r"), "--html", page, "--speed", 0.5, "--strobe", 0).exit_code == 0
    commands = scene_commands(page)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    assert animation["options"]["repetitions"] == math.inf
    clips = {a["path"]: {track["name"]: track["keys"] for track in a["clip"]["tracks"]} for a in animation["animations"]}
    assert set(clips) == {"/meshcat/replay/visuals/leg_0", "/meshcat/replay/visuals/torso_0", "/meshcat/replay/push"}
    torso = clips["/meshcat/replay/visuals/torso_0"][".quaternion"]
    # 4 s at half speed, then the last pose held 1 s
    assert torso[-1]["time"] == pytest.approx(2 * DURATION + 1.0)
    # t = 2 s, 4 s of playback: the torso is pitched by ankle + hip = -0.6 rad about -y, +0.6 about +y
    middle = min(torso, key=lambda key: abs(key["time"] - 4.0))
    assert middle["value"] == pytest.approx([0.0, math.sin(0.3), 0.0, math.cos(0.3)], abs=1e-6)
    arrow = clips["/meshcat/replay/push"][".visible"]
    assert [(k["time"], k["value"]) for k in arrow] == [(0.0, True), (1.0, False), (9.0, False)]
    assert not commands_at(commands, "set_object", "/meshcat/strobe/.*")
    spec = overlay_spec(page)
    clock = {"start": 0.0, "span": pytest.approx(DURATION), "speed": 0.5, "duration": pytest.approx(9.0)}
    assert spec["clock"] == clock
    (push,) = [label for label in spec["labels"] if label["kind"] == "push"]
    assert push["text"] == "push +10 N s" and push["until"] == 1.0 and push["node"] == ["meshcat", "replay", "push"]
    scale = {label["text"]: label["at"][0] for label in spec["labels"] if label["kind"] == "scale"}
    assert all(text == f"{x:g} m" for text, x in scale.items()) and "0 m" in scale  # labelled where they are
    assert np.diff(sorted(scale.values())) == pytest.approx(0.5) and len(scale) >= 2


def overlay_spec(html_path: Path) -> dict:
    """The overlay's title, clock and labels, as the page's script reads them."""
    found = re.search(r'<script id="pinbal-spec" type="application/json">(.*?)</script>', html_path.read_text(), re.S)
    return json.loads(found.group(1))


@pytest.mark.parametrize("push", [10.0, -10.0])
def test_the_push_arrow_touches_the_push_site_pointing_the_way_of_the_push(tmp_path, push):
    page = tmp_path / "page.html"
    assert run_replay(write_result(tmp_path / "r", "two_link", push), "--html", page, "--strobe", 0).exit_code == 0
    placed = commands_at(scene_commands(page), "set_transform", "/meshcat/replay/push/(head|shaft)")
    head, shaft = (np.array(placed[f"/meshcat/replay/push/{part}"]["matrix"]).reshape(4, 4).T for part in ("head", "shaft"))
    assert np.sign(head[0, 3] - shaft[0, 3]) == np.sign(push)
    assert head[2, 3] == pytest.approx(1.5)  # mid-torso of the upright two-link body
    assert abs(head[0, 3]) < 0.2  # the head ends at the torso, not far off
    assert head[:3, 1] == pytest.approx([np.sign(push), 0.0, 0.0])  # the cone's axis (its y) along the push


def test_strobe_page_holds_fading_copies_every_dt_overlaid_and_side_by_side(tmp_path):
    page = write_strobe_html(write_result(tmp_path / "r", "four_link"), tmp_path / "strobe.html", strobe_dt=0.5)
    commands = scene_commands(page)
    assert not [c for c in commands if c["type"] == "set_animation"]
    for view in ("overlay", "row"):
        torsos = commands_at(commands, "set_object", f"/meshcat/strobe/{view}/\\d+/body/visuals/torso_0")
        assert len(torsos) == 9  # t = 0, 0.5, ..., 4 s
        opacity = [torsos[path]["object"]["materials"][0].get("opacity", 1.0) for path in sorted(torsos)]
        assert opacity[0] == pytest.approx(0.2) and opacity[-1] == 1.0 and np.all(np.diff(opacity) > 0)
    placed = commands_at(commands, "set_transform", "/meshcat/strobe/row/\\d+")
    x, z = (np.array([placed[path]["matrix"][k] for path in sorted(placed)]) for k in (12, 14))
    # side by side in lines, top line first, each left to right in columns of one pitch
    lines = [np.flatnonzero(z == height) for height in sorted(set(z), reverse=True)]
    assert len(lines) >= 1 and np.concatenate(lines).tolist() == list(range(9))
    pitch = np.diff(x[lines[-1]])[0] if len(lines[-1]) > 1 else np.diff(x[lines[0]])[0]
    assert pitch > 0.2 and all(np.allclose(np.diff(x[line]), pitch) for line in lines)
    assert all(np.allclose(x[line] / pitch, np.round(x[line] / pitch)) for line in lines)
    times = [label for label in overlay_spec(page)["labels"] if label["kind"] == "time"]
    assert [label["text"] for label in times] == [f"{0.5 * k:.2f} s" for k in range(9)]
    assert [label["at"][0] for label in times] == pytest.approx(x)  # under each copy
    assert [label["at"][2] for label in times] == pytest.approx(z + FOOT_BOTTOM - LABEL_DROP)
    grounds = commands_at(commands, "set_transform", "/meshcat/strobe/row/ground/\\d+")
    assert sorted(c["matrix"][14] for c in grounds.values()) == sorted(set(z))  # a ground under each line
    assert overlay_spec(page)["clock"] is None  # no animation on a strobe-only page


def test_strobe_samples_every_dt_from_the_start():
    t = np.arange(0.0, DURATION + DT / 2, DT)
    assert strobe_indices(t, 0.25).tolist() == list(range(0, 401, 25))
    assert strobe_indices(t, 10.0).tolist() == [0]


def test_the_view_holds_the_whole_body_not_only_its_joints():
    body = load_body("two_link")
    extent = extent_of(body, np.zeros((1, 2)))
    # two_link.urdf: a 1 m leg and a 1 m torso, 4 cm cylinders; the push site is mid-torso at 1.5 m
    assert extent.zmax == pytest.approx(2.0) and extent.xmax >= 0.1 and extent.xmin <= -0.1


def test_row_offsets_keep_neighbours_apart():
    extents = [Extent(-0.1, 0.1, 0, 2), Extent(-0.1, 0.9, 0, 2), Extent(-0.6, 0.1, 0, 2), Extent(-0.1, 0.1, 0, 2)]
    offsets = row_offsets(extents)
    placed = [extent.shifted(dx) for extent, dx in zip(extents, offsets)]
    gaps = [right.xmin - left.xmax for left, right in zip(placed, placed[1:])]
    assert min(gaps) == pytest.approx(ROW_GAP)


@pytest.mark.parametrize("copies, width", [(17, 0.5), (9, 0.9), (5, 0.9), (17, 2.2), (1, 0.5)])
def test_the_strobe_layout_fills_a_wide_window_without_overlaps(copies, width):
    """The replay beside, the overlay, then the copies in lines: nothing overlaps, the replay is as tall
    as the lines, and the scene shows larger than with the copies in one line under the other two."""
    upright = Extent(-width / 2, width / 2, FOOT_BOTTOM, 2.0)
    extents = [upright.union(Extent(-0.6, 0.0, 1.45, 1.55))] + [upright] * (copies - 1)  # the first: the arrow
    overlay, replay = Extent(-0.6, max(0.5, width), FOOT_BOTTOM, 2.0), Extent(-0.6, 0.5, FOOT_BOTTOM, 2.0)
    layout = strobe_layout(extents, overlay, replay)
    placed = [[extent.shifted(x, z) for extent, (x, z) in zip(extents[first:], line)]
              for first, line in zip(np.cumsum([0] + [len(line) for line in layout.lines]), layout.lines)]
    assert sum(len(line) for line in placed) == copies
    for line in placed:  # neighbours ROW_GAP apart at least, the lines ROW_DROP apart
        assert all(right.xmin - left.xmax >= ROW_GAP - 1e-9 for left, right in zip(line, line[1:]))
    for upper, lower in zip(placed, placed[1:]):
        assert min(e.zmin for e in upper) - max(e.zmax for e in lower) >= ROW_DROP - 1e-9
    shown_overlay = overlay.shifted(layout.overlay_x)
    assert placed[0][0].xmin - shown_overlay.xmax >= VIEW_GAP - 1e-9  # the overlay, then the copies
    grid = Extent(min(e.xmin for line in placed for e in line), max(e.xmax for line in placed for e in line),
                  min(e.zmin for line in placed for e in line), max(e.zmax for line in placed for e in line))
    grid = grid.union(shown_overlay)
    zoom, (bx, bz) = layout.zoom, layout.beside_at
    assert zoom >= 1 and bx + zoom * replay.xmax <= grid.xmin - VIEW_GAP + 1e-9  # the replay on the left
    assert bz + zoom * replay.zmin == pytest.approx(grid.zmin)
    assert zoom == 1 or bz + zoom * replay.zmax == pytest.approx(grid.zmax)  # as tall as the lines
    # against the old layout, the replay and the overlay side by side above the copies in one line:
    # more of the window filled (the views' rectangles), the copies about as large or larger
    row = sum(e.xmax - e.xmin for e in extents) + ROW_GAP * (copies - 1)
    old = Extent(-GROUND_OVERHANG, max(row, replay.xmax - replay.xmin + VIEW_GAP + overlay.xmax - overlay.xmin)
                 + GROUND_OVERHANG, FOOT_BOTTOM - 2.0 - ROW_DROP, 2.0)  # the grounds' ends included, as in the layout
    area = lambda e: (e.xmax - e.xmin) * (e.zmax - e.zmin)  # noqa: E731
    window = lambda e: 4 * view_half_height(framed(e)) ** 2 * 16 / 9  # noqa: E731
    content = sum(map(area, extents)) + area(overlay)
    filled, filled_before = (content + zoom ** 2 * area(replay)) / window(layout.extent), (content + area(replay)) / window(old)
    larger = view_half_height(framed(old)) / view_half_height(framed(layout.extent))
    assert filled > 1.2 * filled_before and larger > 0.9, (filled, filled_before, larger)
    if copies == 17 and width == 0.5:  # a two-link 4 s run every 0.25 s: wrapped, the copies larger, the replay 2x
        assert len(layout.lines) == 2 and larger > 1.1 and zoom > 2 and filled > 1.5 * filled_before


def test_the_server_listens_on_127_0_0_1_only_and_stops_on_ctrl_c(tmp_path):
    with serving(write_result(tmp_path / "r")) as (process, url):
        port = int(re.search(r":(\d+)/", url).group(1))
        tree = [psutil.Process(process.pid), *psutil.Process(process.pid).children(recursive=True)]
        listening = [c.laddr for p in tree for c in p.net_connections("inet") if c.status == psutil.CONN_LISTEN]
        assert port in [address.port for address in listening]
        assert {address.ip for address in listening} == {"127.0.0.1"}
        others = [a.address for addresses in psutil.net_if_addrs().values() for a in addresses
                  if a.family == socket.AF_INET and not a.address.startswith("127.")]
        for address in others:
            with pytest.raises(ConnectionRefusedError):
                socket.create_connection((address, port), timeout=2).close()
    assert process.returncode == 0
    assert not any(p.is_running() for p in tree[1:])


def test_a_reproduce_cache_entry_is_a_trajectory_file_that_replays(tmp_path):
    run_task("one_link", 1.0, 1, tmp_path, BalanceSettings(grid_step=5.0, largest_push=10.0))
    entry = task_dir(tmp_path, "one_link", 1.0, 1) / "+05.000_library.npz"
    summary = json.loads(entry.with_suffix(".json").read_text())
    stored = read_trajectory(entry)
    assert stored.controller == "library" and stored.joint_names == ("ankle",)
    assert stored.cost == summary["cost"] and stored.optimized_cost == summary["optimized_cost"]
    assert stored.tau.shape == (len(stored.t) - 1, 1) and stored.tau[0].tolist() == summary["tau0"]
    page = tmp_path / "page.html"
    assert run_replay(entry, "--html", page, "--strobe", 0).exit_code == 0
    assert "one_link: +5 N s, full foot, library: balances, ankle strategy" in page.read_text()
