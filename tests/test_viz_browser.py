"""The replay pages in real headless Chromium: the static page offline, the served page, the strobe.

A screenshot must show the links in their URDF colours (leg blue, torso orange, arm green) and many
colours in all: a page whose WebGL failed is one colour. The page's DOM, as Chromium leaves it after
some virtual time, must hold the overlay: the title, a time readout that moves, the legend and the
labels the overlay's script placed. Chromium runs with the flags of DESIGN.md: software WebGL
(SwiftShader), a fresh profile, virtual time, no network.
"""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_viz_replay import lqr_result, plain_urdf, run_replay, serving, with_summary, write_result

from pinbal.viz.replay import LINK_PALETTE
from pinbal.viz.server import with_overlay
from pinbal.viz.strobe import write_strobe_html

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium (apt-get install -y chromium)")

# hue (degrees) of the URDF materials: leg_blue 0.15 0.35 0.85, torso_orange 0.9 0.45 0.1,
# arm_green 0.1 0.65 0.3; and the push arrow, red
HUES = {"leg": 223, "torso": 26, "arm": 142, "arrow": 359}
# pixels of a colour in a 1280 x 720 screenshot: a link's colour covers thousands, the thin arrows hundreds
ENOUGH_PIXELS = {"leg": 300, "torso": 300, "arm": 300, "arrow": 100}


def chromium(url: str, profile: Path, action: str, budget_ms: int = 2500) -> subprocess.CompletedProcess:
    """Open ``url`` in headless Chromium for ``budget_ms`` of virtual time, kept off the network,
    then do ``action`` (--screenshot=FILE or --dump-dom)."""
    profile.mkdir()
    command = [
        str(CHROMIUM), "--headless=new", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader", f"--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-default-apps", "--disable-extensions", "--no-first-run", "--no-pings",
        "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE localhost , EXCLUDE 127.0.0.1",
        "--window-size=1280,720", "--hide-scrollbars", action, url,
    ]
    completed = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr[-2000:]
    return completed


def screenshot(url: str, png: Path, profile: Path) -> Path:
    """Render ``url`` in headless Chromium after 2.5 s of virtual time."""
    chromium(url, profile, f"--screenshot={png}")
    assert png.exists()
    return png


def rendered_dom(url: str, profile: Path, budget_ms: int) -> str:
    """The page's DOM after ``budget_ms`` of virtual time, the overlay's script having run."""
    return chromium(url, profile, "--dump-dom", budget_ms).stdout


def element_text(dom: str, element_id: str) -> str:
    found = re.search(rf'id="{element_id}"[^>]*>([^<]*)<', dom)
    assert found, f"no element #{element_id} in the page"
    return found.group(1)


def readout_seconds(dom: str) -> float:
    found = re.fullmatch(r"t = (\d+\.\d\d) s", element_text(dom, "pinbal-time"))
    assert found, element_text(dom, "pinbal-time")
    return float(found.group(1))


def assert_clock_moves(early: str, late: str, span: float) -> None:
    """The readouts of two loads, after less and more virtual time, lie in [0, span] and differ: the
    replay plays. (Their order is not checked: on a loaded machine the page may take long enough to
    start that the looping clock wraps before the shorter budget ends.)"""
    readouts = readout_seconds(early), readout_seconds(late)
    assert all(0.0 <= t <= span for t in readouts) and readouts[0] != readouts[1], readouts


def placed_labels(dom: str) -> dict[str, tuple[float, float]]:
    """The overlay's labels (text: left, top in px) as its script placed them over the scene."""
    pattern = r'<div class="pinbal-label (\w+)" style="left: ([\d.-]+)px; top: ([\d.-]+)px;[^"]*">([^<]*)<'
    found = re.findall(pattern, dom)
    return {text: (float(left), float(top)) for kind, left, top, text in found}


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


@pytest.mark.slow  # a minute of chromium: in CI's slow run
def test_static_page_shows_a_title_a_moving_time_readout_a_legend_and_labels(tmp_path):
    page = tmp_path / "four_link.html"
    assert run_replay(write_result(tmp_path / "r", "four_link", 12.5), "--html", page, "--strobe", 1.0).exit_code == 0
    early, late = (rendered_dom(page.as_uri(), tmp_path / f"profile{ms}", ms) for ms in (600, 2400))
    for dom in (early, late):
        assert element_text(dom, "pinbal-title") == "four_link: +12.5 N s, full foot, ddp"
        assert re.search(r'id="pinbal-play"[^>]*>(play|pause)<', dom) and 'id="pinbal-scrub"' in dom
    assert_clock_moves(early, late, 4.0)
    legend = re.findall(r'<li><span style="background:\s*([^"]+)"></span>(\w+)</li>', late)
    # four_link.urdf's links and their materials' rgba: foot_black, leg_blue (calf, thigh), torso_orange,
    # arm_green; the thigh, whose leg_blue the calf already shows, in LINK_PALETTE's brown
    rgba = {"foot": (0.05, 0.05, 0.05), "calf": (0.15, 0.35, 0.85), "thigh": LINK_PALETTE[4],
            "torso": (0.9, 0.45, 0.1), "arm": (0.1, 0.65, 0.3)}
    assert [link for _, link in legend] == list(rgba)
    for colour, link in legend:
        shown = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
        assert np.abs(shown - 255 * np.array(rgba[link])).max() <= 1, (link, colour)
    labels = placed_labels(late)
    assert {"0.00 s", "1.00 s", "2.00 s", "3.00 s", "4.00 s", "0 m", "push +12.5 N s"} <= set(labels), labels
    # the strobe times lie on one line under the copies, left to right, inside the window
    times = [labels[f"{k}.00 s"] for k in range(5)]
    assert all(0 < left < 1280 and 0 < top < 720 for left, top in times), times
    assert np.all(np.diff([left for left, _ in times]) > 20) and np.ptp([top for _, top in times]) < 1
    png = screenshot(page.as_uri(), tmp_path / "overlay.png", tmp_path / "profile")
    assert_drawn(png, ("leg", "torso", "arm", "arrow"))


def test_served_page_carries_the_overlay(tmp_path):
    result = with_summary(write_result(tmp_path / "r", "two_link"), falls=False, strategy="hip")
    with serving(result, "--strobe", "0") as (_, url):
        dom = rendered_dom(url, tmp_path / "profile", 2000)
    assert element_text(dom, "pinbal-title") == "two_link: +10 N s, full foot, ddp: balances, hip strategy"
    assert readout_seconds(dom) > 0.0


def test_links_without_a_material_get_distinct_colours(tmp_path):
    urdf = plain_urdf(tmp_path / "plain.urdf")
    page = tmp_path / "plain.html"
    assert run_replay(lqr_result(tmp_path / "run", urdf), "--html", page, "--strobe", 0).exit_code == 0
    png = screenshot(page.as_uri(), tmp_path / "plain.png", tmp_path / "profile")
    # LINK_PALETTE's first three: foot blue (hue 205), leg orange (28), torso green (120)
    counts = {hue: pixels_of_hue(png, hue) for hue in (205, 28, 120)}
    assert all(count >= 100 for count in counts.values()), counts


def test_the_scrubber_pauses_the_replay_at_the_chosen_time(tmp_path):
    page = tmp_path / "two_link.html"
    assert run_replay(write_result(tmp_path / "r"), "--html", page, "--strobe", 0, "--speed", 0.5).exit_code == 0
    # what a user's drag does: the slider moves to 3 s of playback (1.5 s of trajectory at half speed)
    drag = ('<script>setTimeout(function () { var s = document.getElementById("pinbal-scrub"); s.value = 3;'
            ' s.dispatchEvent(new Event("input")); }, 400);</script>')
    page.write_text(with_overlay(page.read_text(), drag))
    dom = rendered_dom(page.as_uri(), tmp_path / "profile", 2400)
    assert element_text(dom, "pinbal-time") == "t = 1.50 s"  # and there it stays: paused
    assert re.search(r'id="pinbal-play"[^>]*>play<', dom)  # the button now offers to play


@pytest.mark.slow  # a minute of chromium: in CI's slow run
def test_the_page_uses_its_width(tmp_path):
    """A two-link 4 s replay with its strobe every 0.25 s (17 copies) at 1280 x 720: the scene's links
    are drawn across the page, in each third of its width above and below its middle (under the
    title and legend); the copies' times lie inside the window, none over another."""
    page = tmp_path / "two_link.html"
    assert run_replay(write_result(tmp_path / "r", "two_link", 22.0), "--html", page, "--strobe", 0.25).exit_code == 0
    png = screenshot(page.as_uri(), tmp_path / "wide.png", tmp_path / "profile")
    image = np.asarray(Image.open(png).convert("HSV"), dtype=float) / 255
    hue, saturation, value = image[..., 0] * 360, image[..., 1], image[..., 2]

    def near(target: float) -> np.ndarray:
        return np.minimum(np.abs(hue - target), 360 - np.abs(hue - target)) < 15

    links = (near(HUES["leg"]) | near(HUES["torso"])) & (saturation > 0.25) & (value > 0.2)
    links[:150] = False  # the title, controls and legend's swatches
    # the old layout (the replay and the overlay small above the middle, the copies in one line below)
    # left the upper thirds at either side without a link pixel
    cells = {(row, column): int(links[top:bottom, left:left + 427].sum())
             for row, (top, bottom) in enumerate(((150, 360), (360, 720))) for column, left in enumerate((0, 427, 853))}
    assert all(count >= 300 for count in cells.values()), f"link pixels by (row, third): {cells}"
    labels = placed_labels(rendered_dom(page.as_uri(), tmp_path / "dom", 2400))
    times = [labels[f"{0.25 * k:.2f} s"] for k in range(17)]
    assert all(0 < left < 1280 and 0 < top < 720 for left, top in times), times
    assert all(abs(a[0] - b[0]) > 40 or abs(a[1] - b[1]) > 12 for i, a in enumerate(times) for b in times[i + 1:]), times


@pytest.fixture(scope="module")
def run_in_memory():
    import pinbal

    return pinbal.run_push(pinbal.load_body("two_link"), 15.0, "lqr")


@pytest.mark.slow  # a minute of chromium: in CI's slow run
def test_save_html_of_a_run_in_memory_draws_its_title_clock_and_body(run_in_memory, tmp_path):
    import pinbal

    page = pinbal.save_html(run_in_memory, tmp_path / "memory.html")
    early, late = (rendered_dom(page.as_uri(), tmp_path / f"profile{ms}", ms) for ms in (600, 2400))
    assert element_text(late, "pinbal-title") == "two_link: +15 N s, full foot, lqr: balances, ankle strategy"
    assert_clock_moves(early, late, 4.0)
    assert_drawn(screenshot(page.as_uri(), tmp_path / "memory.png", tmp_path / "profile"), ("leg", "torso", "arrow"))


def test_show_serves_a_run_in_memory_that_chromium_draws(run_in_memory, tmp_path):
    import pinbal

    with pinbal.show(run_in_memory, strobe=0) as replay:
        dom = rendered_dom(replay.url, tmp_path / "profile-dom", 2000)
        png = screenshot(replay.url, tmp_path / "shown.png", tmp_path / "profile")
    assert element_text(dom, "pinbal-title") == "two_link: +15 N s, full foot, lqr: balances, ankle strategy"
    assert readout_seconds(dom) > 0.0
    assert_drawn(png, ("leg", "torso"))  # no strobe: the arrow, shown for the first 0.5 s, is gone by then
