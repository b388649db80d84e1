"""Replay from Python in memory (pinbal.save_html, pinbal.show): the page of a run in memory is the
page ``pinbal replay`` draws from the same run saved to disk, and a served one is reachable until
closed."""
from __future__ import annotations

import urllib.error
import urllib.request

import pytest
from test_viz_replay import run_replay, scene_commands

import pinbal
from pinbal.study.one_push import save_run
from pinbal.viz.display import result_of

TITLE = "two_link: +15 N s, full foot, lqr: balances, ankle strategy"


@pytest.fixture(scope="module")
def run():
    return pinbal.run_push(pinbal.load_body("two_link"), 15.0, "lqr")


def without_ids(value):
    """A meshcat command with its objects' random uuids left out."""
    if isinstance(value, dict):
        return {key: without_ids(item) for key, item in value.items() if key not in ("uuid", "geometry", "material")
                or not isinstance(item, str)}
    if isinstance(value, list):
        return [without_ids(item) for item in value]
    return value


def test_the_page_of_a_run_in_memory_is_the_page_of_the_run_saved(run, tmp_path):
    save_run(run, tmp_path / "saved")
    assert run_replay(str(tmp_path / "saved"), "--html", str(tmp_path / "disk.html")).exit_code == 0
    assert pinbal.save_html(run, tmp_path / "memory.html") == tmp_path / "memory.html"
    memory, disk = (scene_commands(tmp_path / f"{name}.html") for name in ("memory", "disk"))
    assert len(memory) > 20 and without_ids(memory) == without_ids(disk)
    page = (tmp_path / "memory.html").read_text()
    assert TITLE in page and TITLE in (tmp_path / "disk.html").read_text()


def test_result_of_a_run_holds_its_closed_loop_and_verdict(run, tmp_path):
    result = result_of(run)
    n = run.problem.body.model.nq
    assert result.t is run.simulation.t and (result.q == run.simulation.xs[:, :n]).all()
    assert result.title == TITLE and result.body is run.problem.body
    save_run(run, tmp_path)
    assert result_of(tmp_path).title == TITLE  # a saved run's folder too


def test_no_strobe_draws_the_replay_alone(run, tmp_path):
    commands = scene_commands(pinbal.save_html(run, tmp_path / "p.html", strobe=0))
    assert not any("strobe" in command["path"] for command in commands)
    assert any("strobe" in command["path"] for command in scene_commands(pinbal.save_html(run, tmp_path / "q.html")))


def test_show_serves_the_page_until_closed(run):
    with pinbal.show(run) as replay:
        assert replay.url.startswith("http://127.0.0.1:") and replay.url in replay._repr_html_()
        with urllib.request.urlopen(replay.url, timeout=30) as response:
            assert TITLE in response.read().decode()
    assert replay.server.process.poll() is not None  # the server is gone
    with pytest.raises(urllib.error.URLError):
        urllib.request.urlopen(replay.url, timeout=5)
