"""The replay pages in real headless Chromium: the static page offline, the served page, the strobe.

A screenshot must show the links in their URDF colours (leg blue, torso orange, arm green) and many
colours in all: a page whose WebGL failed is one colour. Chromium runs with the flags of
DESIGN.md: software WebGL (SwiftShader), a fresh profile, virtual time, no network.
"""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_viz_replay import run_replay, serving, write_result

from pinbal.viz.strobe import write_strobe_html

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (apt-get install -y chromium)")

# hue (degrees) of the URDF materials: leg_blue 0.15 0.35 0.85, torso_orange 0.9 0.45 0.1,
# arm_green 0.1 0.65 0.3; and the push arrow, red
HUES = {"leg": 223, "torso": 26, "arm": 142, "arrow": 359}
# pixels of a colour in a 1280 x 720 screenshot: a link's colour covers thousands, the thin arrows hundreds
ENOUGH_PIXELS = {"leg": 300, "torso": 300, "arm": 300, "arrow": 100}


def screenshot(url: str, png: Path, profile: Path) -> Path:
    """Render ``url`` in headless Chromium, 2.5 s of virtual time, kept off the network."""
    profile.mkdir()
    command = [
        str(CHROMIUM), "--headless=new", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader", f"--user-data-dir={profile}", "--virtual-time-budget=2500",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-default-apps", "--disable-extensions", "--no-first-run", "--no-pings",
        "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE localhost , EXCLUDE 127.0.0.1",
        "--window-size=1280,720", "--hide-scrollbars", f"--screenshot={png}", url,
    ]
    completed = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0 and png.exists(), completed.stderr[-2000:]
    return png


def pixels_of_hue(png: Path, hue: float, saturation: tuple[float, float] = (0.4, 1.0)) -> int:
    """How many pixels have this hue (within 15 degrees) and a saturation in the given range."""
    hsv = np.asarray(Image.open(png).convert("HSV"), dtype=float) / 255
    distance = np.abs(hsv[..., 0] * 360 - hue)
    near = np.minimum(distance, 360 - distance) < 15
    low, high = saturation
    return int(np.sum(near & (hsv[..., 1] >= low) & (hsv[..., 1] <= high) & (hsv[..., 2] > 0.2)))


def assert_drawn(png: Path, parts: tuple[str, ...]) -> None:
    colours = len(np.unique(np.asarray(Image.open(png).convert("RGB")).reshape(-1, 3), axis=0))
    assert colours > 100, f"{png}: {colours} colours, the scene was not drawn"
    counts = {part: pixels_of_hue(png, HUES[part]) for part in parts}
    assert all(counts[part] >= ENOUGH_PIXELS[part] for part in parts), f"{png}: pixels per part {counts}"


def test_static_page_draws_the_body_offline(tmp_path):
    page = tmp_path / "four_link.html"
    assert run_replay(write_result(tmp_path / "r", "four_link"), "--html", page, "--strobe", 0.5).exit_code == 0
    assert not re.findall(r"""(?:src|href)\s*=\s*["']?(?:https?:)?//""", page.read_text())  # nothing to fetch
    png = screenshot(page.as_uri(), tmp_path / "static.png", tmp_path / "profile")
    assert_drawn(png, ("leg", "torso", "arm", "arrow"))


def test_served_page_draws_the_body(tmp_path):
    with serving(write_result(tmp_path / "r", "two_link"), "--speed", "0.5") as (_, url):
        png = screenshot(url, tmp_path / "served.png", tmp_path / "profile")
    assert_drawn(png, ("leg", "torso", "arrow"))


def test_strobe_page_shows_faint_early_copies_and_an_opaque_last_one(tmp_path):
    page = write_strobe_html(write_result(tmp_path / "r", "four_link"), tmp_path / "strobe.html")
    png = screenshot(page.as_uri(), tmp_path / "strobe.png", tmp_path / "profile")
    assert_drawn(png, ("leg", "torso", "arm", "arrow"))
    # the early copies are blended with the white background: the same hue, paler
    faint, full = (pixels_of_hue(png, HUES["leg"], band) for band in ((0.1, 0.45), (0.6, 1.0)))
    assert faint >= ENOUGH_PIXELS["leg"] and full >= ENOUGH_PIXELS["leg"], (faint, full)
