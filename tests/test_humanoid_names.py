"""Body names after a plain install: the humanoids found in the installed example-robot-data,
and a name pinbal cannot resolve answered in one line (status 2), with the loaders or without."""
import json
import math
import os
import subprocess
import sys

from pinbal.model import sagittal
from pinbal.model.sagittal import humanoids, robot_names

WITHOUT_LOADERS = "import sys; sys.modules['example_robot_data'] = None; from pinbal.cli import main; main()"


def pinbal_without_loaders(*args, env=None):
    """`pinbal ARGS` in a process where ``import example_robot_data`` fails, as after an install of
    example-robot-data 6, which ships the robot files but no Python module."""
    return subprocess.run([sys.executable, "-c", WITHOUT_LOADERS, *args], capture_output=True, text=True,
                          timeout=120, env=env)


def test_the_humanoids_are_the_installed_packages_bipeds(tmp_path, monkeypatch):
    """Found in the installed package (the shipped index set aside), then read from the cache."""
    from example_robot_data.robots_loader import ROBOTS

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(sagittal, "shipped_index", lambda: None)
    found = humanoids()
    assert {"human", "talos", "g1", "icub", "romeo"} <= set(found)  # human: a model its loader builds in code
    assert not {"solo12", "anymal", "go2", "hyq", "panda", "ur5"} & set(found)  # quadrupeds and arms
    assert set(found) <= set(ROBOTS)
    assert json.loads(next(tmp_path.glob("pinbal/*/humanoids.json")).read_text()) == list(found)
    assert humanoids() == found  # the second call reads the cache


def same_rows(a: dict, b: dict) -> bool:
    """Rows equal, a height of nan (not reducible) equal to nan."""
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) for k in a)


def test_the_shipped_index_is_what_the_installed_package_gives():
    """pinbal/humanoids.json, made for the pinned example-robot-data, equals the index found and
    described afresh from the installed package (python -m pinbal.model.sagittal remakes it)."""
    shipped = sagittal.shipped_index()
    assert shipped is not None, "the shipped index is not for the installed example-robot-data"
    fresh = sagittal.humanoid_index()
    assert shipped["humanoids"] == fresh["humanoids"] and shipped["rows"].keys() == fresh["rows"].keys()
    assert all(same_rows(shipped["rows"][name], fresh["rows"][name]) for name in fresh["rows"])


def test_an_index_of_another_version_is_not_used(monkeypatch):
    monkeypatch.setattr(sagittal, "index_key", lambda: {"example-robot-data": "4.3.0",
                                                       "example-robot-data-loaders": None, "reduction": 1})
    assert sagittal.shipped_index() is None


def test_bodies_from_a_cold_cache_reads_the_shipped_index_and_loads_no_model(tmp_path):
    """An empty cache: the rows are the shipped ones, and nothing is reduced or cached."""
    environment = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    code = ("import sys, pinbal.model.sagittal as s; s.load_robot = None; s.find_humanoids = None; "
            "from pinbal.cli import main; main()")
    result = subprocess.run([sys.executable, "-c", code, "bodies"], capture_output=True, text=True, timeout=120,
                            env=environment)
    assert result.returncode == 0, result.stderr
    rows = {line.split()[0]: line for line in result.stdout.splitlines()[1:]}
    shipped = sagittal.shipped_index()
    assert list(rows)[3:] == shipped["humanoids"]
    assert f"{shipped['rows']['human']['mass']:>10.2f}" in rows["human"]
    assert not any(tmp_path.rglob("*"))


def test_a_typo_of_a_built_in_body_is_one_line_with_the_nearest_name():
    result = subprocess.run([sys.executable, "-m", "pinbal.cli", "solve", "--body", "two_lnk", "--push", "10"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.splitlines() == [
        "pinbal: error: unknown body 'two_lnk': use one of one_link, two_link, four_link, an example-robot-data "
        "humanoid (pinbal bodies) or a path to a URDF file; did you mean two_link?"]


def test_a_typo_of_a_robot_names_the_nearest_robots():
    result = subprocess.run([sys.executable, "-m", "pinbal.cli", "sagittal", "humn"], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1
    assert "unknown robot 'humn'" in result.stderr and "did you mean human" in result.stderr


def test_without_the_loaders_names_fail_in_one_line_and_files_and_built_ins_work(tmp_path):
    typo = pinbal_without_loaders("solve", "--body", "two_lnk", "--push", "10")
    assert typo.returncode == 2 and len(typo.stderr.splitlines()) == 1, typo.stderr
    assert "did you mean two_link?" in typo.stderr
    human = pinbal_without_loaders("lqr", "--body", "human", "--push", "5")
    assert human.returncode == 2 and len(human.stderr.splitlines()) == 1, human.stderr
    assert "pip install example-robot-data-loaders" in human.stderr
    sagittal = pinbal_without_loaders("sagittal", "human", "--out", str(tmp_path / "human.urdf"))
    assert sagittal.returncode == 2 and "pip install example-robot-data-loaders" in sagittal.stderr
    built_in = pinbal_without_loaders("lqr", "--body", "one_link", "--push", "5", "--horizon", "1", "--quiet")
    assert built_in.returncode == 0 and "balances" in built_in.stdout, built_in.stderr
    (tmp_path / "mine.urdf").write_text(subprocess.run([sys.executable, "-m", "pinbal.cli", "template"],
                                                       capture_output=True, text=True, check=True).stdout)
    own = pinbal_without_loaders("lqr", "--body", str(tmp_path / "mine.urdf"), "--push", "5", "--horizon", "1")
    assert own.returncode == 0, own.stderr
    bodies = pinbal_without_loaders("bodies")
    assert bodies.returncode == 0 and "two_link" in bodies.stdout
    assert "loaders are not installed" in bodies.stderr


def test_robot_names_is_empty_without_the_loaders(monkeypatch):
    monkeypatch.setitem(sys.modules, "example_robot_data", None)
    monkeypatch.delitem(sys.modules, "example_robot_data.robots_loader", raising=False)
    assert robot_names() == ()
