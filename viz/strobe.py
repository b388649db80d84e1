"""Stroboscopic views: copies of the body every dt, fading in with time (later = more opaque).

Two views of the same copies: overlaid on one foot, as the paper draws them, and side by side
along +x, far enough apart that neighbours do not touch. The page is laid out to fill a 16:9
window: the view beside (the replay) on the left, the overlay right of it, then the copies side by
side, wrapped into lines on grounds of their own (as many lines as make the scene largest); the
view beside is zoomed to the height of the lines, its ground scale zoomed with it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import reduce
from pathlib import Path

import meshcat
import meshcat.transformations as tf
import numpy as np

from pinbal.viz.overlay import Page
from pinbal.viz.replay import (
    FOOT_BOTTOM,
    GROUND_OVERHANG,
    LABEL_DROP,
    Extent,
    Result,
    draw_body,
    draw_ground,
    draw_push_arrow,
    draw_scale,
    extent_of,
    framed,
    link_colours,
    load_result,
    prepare_scene,
    side_view,
    view_half_height,
)
from pinbal.viz.server import meshcat_server, write_static_html

FIRST_OPACITY = 0.2  # the first copy's opacity; the last copy is opaque
ROW_GAP = 0.25  # m of air between neighbouring copies side by side
ROW_DROP = 0.5  # m between a line's ground and the top of the line below (the time labels' room)
VIEW_GAP = 0.6  # m between the view beside, the overlay and the copies
ASPECT = 16 / 9  # the window the layout fills (width / height)


def strobe_indices(t: np.ndarray, dt: float) -> np.ndarray:
    """Indices of the samples nearest to t[0], t[0] + dt, t[0] + 2 dt, ... up to t[-1]."""
    wanted = np.arange(t[0], t[-1] + 1e-9, dt)
    return np.unique(np.abs(t[None, :] - wanted[:, None]).argmin(axis=1))


def opacities(t: np.ndarray) -> np.ndarray:
    """Opacity ramping linearly from FIRST_OPACITY at t[0] to 1 at t[-1]."""
    span = t[-1] - t[0]
    return np.ones(len(t)) if span == 0 else FIRST_OPACITY + (1 - FIRST_OPACITY) * (t - t[0]) / span


def row_offsets(extents: list[Extent]) -> np.ndarray:
    """Evenly spaced x offsets that leave at least ROW_GAP between neighbouring copies."""
    overlaps = [left.xmax - right.xmin for left, right in zip(extents, extents[1:])]
    return (max(overlaps, default=0.0) + ROW_GAP) * np.arange(len(extents))


@dataclass(frozen=True)
class Layout:
    """Where the strobe's views go (m, in the scene): the copies' origins (x, z) side by side, by
    line; the overlay's x; the view beside's zoom and the (x, z) of its origin; the whole extent."""

    lines: list[list[tuple[float, float]]]
    overlay_x: float
    zoom: float
    beside_at: tuple[float, float]
    extent: Extent


def strobe_layout(copies: list[Extent], overlay: Extent, beside: Extent | None = None,
                  aspect: float = ASPECT) -> Layout:
    """The layout, of every number of lines, that shows the scene largest in a window of ``aspect``
    (fewer lines on a tie). ``copies`` are the copies' extents about their own origins, the first's
    with the push arrow; ``overlay`` the overlay's; ``beside`` the view beside's, unzoomed."""
    layouts = [_layout(lines, copies, overlay, beside) for lines in range(1, len(copies) + 1)]
    return min((layout for layout in layouts if layout is not None),
               key=lambda layout: (round(view_half_height(framed(layout.extent), aspect), 9), len(layout.lines)))


def _layout(lines: int, copies: list[Extent], overlay: Extent, beside: Extent | None) -> Layout | None:
    """The overlay then the copies in ``lines`` lines of evenly spaced columns, the overlay taking
    the first columns of the first line; None when the overlay would leave that line no copy."""
    pitch = row_offsets(copies)[1] if len(copies) > 1 else copies[0].xmax - copies[0].xmin + ROW_GAP
    left = min(extent.xmin for extent in copies)
    overlay_x = left - overlay.xmin
    # columns the overlay and a gap take before the first copy (which carries the push arrow)
    taken = math.ceil((overlay_x + overlay.xmax + VIEW_GAP - copies[0].xmin) / pitch - 1e-9)
    columns = math.ceil((taken + len(copies)) / lines)
    if columns <= taken:
        return None
    first = columns - taken
    groups = [list(range(first))] + [list(range(k, min(k + columns, len(copies))))
                                     for k in range(first, len(copies), columns)]
    placed, extents, bottom = [], [overlay.shifted(overlay_x)], 0.0
    for number, members in enumerate(groups):
        top = max(copies[i].zmax for i in members)
        z = 0.0 if number == 0 else bottom - ROW_DROP - top
        start = taken if number == 0 else 0
        line = [((start + k) * pitch, z) for k in range(len(members))]
        extents += [copies[i].shifted(x, z) for i, (x, _) in zip(members, line)]
        placed.append(line)
        bottom = z + min(copies[i].zmin for i in members)
    grid = reduce(Extent.union, extents)
    grid = Extent(grid.xmin - GROUND_OVERHANG, grid.xmax + GROUND_OVERHANG, grid.zmin, grid.zmax)  # the grounds' ends
    if beside is None:
        return Layout(placed, overlay_x, 1.0, (0.0, 0.0), grid)
    zoom = max(1.0, (grid.zmax - grid.zmin) / (beside.zmax - beside.zmin))
    # its ground, zoomed too, reaches GROUND_OVERHANG zoomed beyond it
    xmin, xmax = zoom * (beside.xmin - GROUND_OVERHANG), zoom * (beside.xmax + GROUND_OVERHANG)
    at = (grid.xmin - VIEW_GAP - xmax, grid.zmin - zoom * beside.zmin)
    zoomed = Extent(xmin, xmax, zoom * beside.zmin, zoom * beside.zmax).shifted(*at)
    return Layout(placed, overlay_x, zoom, at, grid.union(zoomed))


def show_strobe(viewer: meshcat.Visualizer, result: Result, page: Page, dt: float = 0.25,
                beside: Extent | None = None, node: str = "strobe", beside_node: str = "replay") -> Extent:
    """Draw copies every ``dt`` s overlaid on one foot (its ground with a scale in metres), and side
    by side in lines (``strobe_layout``), each line on a ground, each copy's time under it.

    ``beside`` is the extent of what the scene already holds at node ``beside_node`` (the replay),
    which is zoomed and placed left of the overlay. Returns the rectangle the whole scene covers.
    """
    indices = strobe_indices(result.t, dt)
    group = viewer[node]
    overlay = _draw_overlay(group["overlay"], result, indices, page)
    draw_scale(group["overlay"]["scale"], overlay, page)
    copies = [extent_of(result.body, result.q[[i]]) for i in indices]
    arrow = draw_push_arrow(group["row"]["000"]["push"], result.body, result.q[indices[0]], result.push, page)
    copies[0] = copies[0].union(arrow)
    layout = strobe_layout(copies, overlay, beside)
    alphas, k = opacities(result.t[indices]), 0
    for number, line in enumerate(layout.lines):
        members = range(k, k + len(line))
        for j, (x, z) in zip(members, line):
            copy = group["row"][f"{j:03d}"]
            draw_body(copy, result.body, "body", result.q[indices[j]], float(alphas[j]))
            copy.set_transform(tf.translation_matrix([x, 0.0, z]))
            page.label(group["row"], (x, -0.21, z + FOOT_BOTTOM - LABEL_DROP), f"{result.t[indices[j]]:.2f} s", "time")
        ground = group["row"]["ground"][f"{number:02d}"]  # the line's ground, at the line's height
        ground.set_transform(tf.translation_matrix([0.0, 0.0, line[0][1]]))
        draw_ground(ground["slab"], reduce(Extent.union, [copies[j].shifted(x) for j, (x, _) in zip(members, line)]))
        k += len(line)
    group["overlay"].set_transform(tf.translation_matrix([layout.overlay_x, 0.0, 0.0]))
    if beside is not None:  # zoomed in the drawing's plane only: its ground keeps its depth along y
        zoom = np.diag([layout.zoom, 1.0, layout.zoom, 1.0])
        viewer[beside_node].set_transform(tf.translation_matrix([layout.beside_at[0], 0.0, layout.beside_at[1]]) @ zoom)
    return layout.extent


def _draw_overlay(group: meshcat.Visualizer, result: Result, indices: np.ndarray, page: Page) -> Extent:
    """Copies at samples ``indices`` on one foot, with the push arrow, on a ground; returns their extent."""
    extents = []
    for k, (i, alpha) in enumerate(zip(indices, opacities(result.t[indices]))):
        draw_body(group[f"{k:03d}"], result.body, "body", result.q[i], float(alpha))
        extents.append(extent_of(result.body, result.q[[i]]))
    extents.append(draw_push_arrow(group["000"]["push"], result.body, result.q[indices[0]], result.push, page))
    extent = reduce(Extent.union, extents)
    draw_ground(group["ground"], extent)
    return extent


def write_strobe_html(result_dir_or_npz: str | Path, html_path: str | Path, strobe_dt: float = 0.25) -> Path:
    """Write a self-contained HTML page (opens offline) of the result's strobe views; returns its path."""
    result = load_result(result_dir_or_npz)
    page = Page(result.title, link_colours(result.body))
    with meshcat_server() as server:
        viewer = server.visualizer()
        prepare_scene(viewer)
        side_view(viewer, show_strobe(viewer, result, page, strobe_dt))
        return write_static_html(viewer, html_path, page.html())
