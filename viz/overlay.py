"""The HTML overlay on a replay page: a title, a legend of link colours, play/pause, a time scrubber
and readout, and text labels (ground scale, push size, strobe times) pinned to points of the scene.

meshcat draws the scene in a WebGL canvas; the overlay is plain HTML over it, driven by a script
that reads meshcat's ``viewer`` (its animator, camera and scene tree) every frame. A label's point
is given in the frame of a meshcat node and projected through the camera onto the page.
"""
from __future__ import annotations

import html
import json
from dataclasses import asdict, dataclass, field

import meshcat


@dataclass(frozen=True)
class Label:
    """``text`` at ``at`` (m, in the frame of the meshcat node ``node``), of CSS class ``kind``,
    hidden from playback time ``until`` (s) on, when the push arrow it names is hidden."""

    text: str
    node: list[str]
    at: tuple[float, float, float]
    kind: str
    until: float | None = None


@dataclass(frozen=True)
class Clock:
    """How playback time p (s) maps to trajectory time: t = start + min(p speed, span)."""

    start: float
    span: float
    speed: float
    duration: float  # s of playback in one loop, the final hold included


@dataclass
class Page:
    """What the overlay shows; drawing functions add labels as they place things."""

    title: str
    legend: dict[str, str]  # link name: CSS colour
    clock: Clock | None = None  # None: no animation (a strobe-only page)
    labels: list[Label] = field(default_factory=list)

    def label(self, node: meshcat.Visualizer, at, text: str, kind: str, until: float | None = None) -> None:
        """Pin ``text`` at ``at`` in the frame of the scene node ``node`` (shown until ``until`` s)."""
        self.labels.append(Label(text, list(node.path.entries), tuple(float(c) for c in at), kind, until))

    def html(self) -> str:
        """The overlay's elements, style and script, to insert before the page's ``</body>``."""
        spec = json.dumps({"clock": None if self.clock is None else asdict(self.clock),
                           "labels": [asdict(label) for label in self.labels]}).replace("</", "<\\/")
        legend = "".join(f'<li><span style="background:{colour}"></span>{html.escape(link)}</li>'
                         for link, colour in self.legend.items())
        controls = "" if self.clock is None else (
            f'<div id="pinbal-controls"><button id="pinbal-play" type="button">pause</button>'
            f'<input id="pinbal-scrub" type="range" min="0" max="{self.clock.duration:.3f}" step="0.01" value="0">'
            f'<span id="pinbal-time">t = {self.clock.start:.2f} s</span></div>')
        return (f'<style>{STYLE}</style><div id="pinbal-overlay"><h1 id="pinbal-title">{html.escape(self.title)}</h1>'
                f'{controls}<ul id="pinbal-legend">{legend}</ul></div>'
                f'<script id="pinbal-spec" type="application/json">{spec}</script>'
                f'<script>{SCRIPT}</script>')


STYLE = """
#pinbal-overlay { position: fixed; top: 8px; left: 12px; font: 15px sans-serif; color: #222; pointer-events: none; }
#pinbal-title { font-size: 20px; margin: 0 0 6px 0; }
#pinbal-controls { pointer-events: auto; display: flex; gap: 8px; align-items: center; }
#pinbal-scrub { width: 320px; }
#pinbal-time { font-variant-numeric: tabular-nums; min-width: 7em; }
#pinbal-legend { list-style: none; padding: 0; margin: 6px 0 0 0; }
#pinbal-legend span { display: inline-block; width: 12px; height: 12px; margin-right: 6px; border: 1px solid #555; }
.pinbal-label { position: fixed; transform: translate(-50%, 0); font: 13px sans-serif; color: #222;
                white-space: nowrap; pointer-events: none; }
.pinbal-label.push { color: #d62728; font-weight: bold; transform: translate(-50%, -130%); }
"""

SCRIPT = """
(function () {
  const spec = JSON.parse(document.getElementById("pinbal-spec").textContent);
  const clock = spec.clock, animator = viewer.animator;
  const readout = document.getElementById("pinbal-time");
  const scrub = document.getElementById("pinbal-scrub");
  const button = document.getElementById("pinbal-play");
  const labels = spec.labels.map(function (label) {
    const element = document.createElement("div");
    element.className = "pinbal-label " + label.kind;
    element.textContent = label.text;
    document.body.appendChild(element);
    return [label, element];
  });
  function trajectoryTime(playback) {
    return clock.start + Math.min(playback * clock.speed, clock.span);
  }
  function place(label, element, playback) {
    const point = new MeshCat.THREE.Vector3(label.at[0], label.at[1], label.at[2]);
    viewer.scene_tree.find(label.node).object.localToWorld(point);
    point.project(viewer.camera);
    const canvas = viewer.renderer.domElement.getBoundingClientRect();
    element.style.left = (canvas.left + (point.x + 1) / 2 * canvas.width) + "px";
    element.style.top = (canvas.top + (1 - point.y) / 2 * canvas.height) + "px";
    element.style.display = label.until === null || playback < label.until ? "" : "none";
  }
  function frame() {
    const playback = clock ? animator.time : 0;
    if (clock) {
      readout.textContent = "t = " + trajectoryTime(playback).toFixed(2) + " s";
      if (document.activeElement !== scrub) scrub.value = playback;
      button.textContent = animator.playing ? "pause" : "play";
    }
    labels.forEach(function (pair) { place(pair[0], pair[1], playback); });
    requestAnimationFrame(frame);
  }
  if (clock) {
    button.addEventListener("click", function () { animator.playing ? animator.pause() : animator.play(); });
    scrub.addEventListener("input", function () {
      animator.pause();
      animator.seek(Number(scrub.value));
      animator.display_progress(Number(scrub.value));
    });
  }
  requestAnimationFrame(frame);
})();
"""
