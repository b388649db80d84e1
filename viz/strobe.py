"""Stroboscopic views: copies of the body every dt, fading in with time (later = more opaque).

Two views of the same copies: overlaid on one foot, as the paper draws them, and side by side
along +x on a ground line below, far enough apart that neighbours do not touch.
"""
from __future__ import annotations

from functools import reduce
from pathlib import Path

import meshcat
import meshcat.transformations as tf
import numpy as np

from pinbal.viz.overlay import Page
from pinbal.viz.replay import (
    FOOT_BOTTOM,
    LABEL_DROP,
    Extent,
    Result,
    draw_body,
    draw_ground,
    draw_push_arrow,
    draw_scale,
    extent_of,
    link_colours,
    load_result,
    prepare_scene,
    side_view,
)
from pinbal.viz.server import meshcat_server, write_static_html

FIRST_OPACITY = 0.2  # the first copy's opacity; the last copy is opaque
ROW_GAP = 0.25  # m of air between neighbouring copies side by side
ROW_DROP = 0.5  # m between the top row's ground and the top of the row below
VIEW_GAP = 0.6  # m between the overlay and what is left of it in the top row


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


def show_strobe(viewer: meshcat.Visualizer, result: Result, page: Page, dt: float = 0.25,
                beside: Extent | None = None, node: str = "strobe") -> Extent:
    """Draw copies every ``dt`` s overlaid on one foot (its ground with a scale in metres), and side
    by side on a ground below, each copy's time under it.

    The overlay goes right of ``beside`` (what the top row already holds) or at x = 0; the row is
    centred under the top row. Returns the rectangle both rows cover.
    """
    indices = strobe_indices(result.t, dt)
    offsets = row_offsets([extent_of(result.body, result.q[[i]]) for i in indices])
    overlay = _draw_view(viewer[node]["overlay"], result, indices, np.zeros(len(indices)), page)
    draw_scale(viewer[node]["overlay"]["scale"], overlay, page)
    row = _draw_view(viewer[node]["row"], result, indices, offsets, page)
    for i, dx in zip(indices, offsets):
        page.label(viewer[node]["row"], (dx, -0.21, FOOT_BOTTOM - LABEL_DROP), f"{result.t[i]:.2f} s", "time")
    overlay_x = 0.0 if beside is None else beside.xmax + VIEW_GAP - overlay.xmin
    top = overlay.shifted(overlay_x) if beside is None else beside.union(overlay.shifted(overlay_x))
    row_x = (top.xmin + top.xmax - row.xmin - row.xmax) / 2
    row_z = top.zmin - ROW_DROP - row.zmax
    viewer[node]["overlay"].set_transform(tf.translation_matrix([overlay_x, 0.0, 0.0]))
    viewer[node]["row"].set_transform(tf.translation_matrix([row_x, 0.0, row_z]))
    return top.union(row.shifted(row_x, row_z))


def _draw_view(group: meshcat.Visualizer, result: Result, indices: np.ndarray, offsets: np.ndarray,
               page: Page) -> Extent:
    """Copies at samples ``indices`` shifted by ``offsets`` along x, on a ground; returns their extent."""
    extents = []
    for k, (i, alpha, dx) in enumerate(zip(indices, opacities(result.t[indices]), offsets)):
        copy = group[f"{k:03d}"]
        draw_body(copy, result.body, "body", result.q[i], float(alpha))
        copy.set_transform(tf.translation_matrix([float(dx), 0.0, 0.0]))
        extents.append(extent_of(result.body, result.q[[i]]).shifted(float(dx)))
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
