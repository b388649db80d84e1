"""Body names after a plain install: the humanoids found in the installed example-robot-data,
and a name pinbal cannot resolve answered in one line (status 2), with the loaders or without."""
import json
import subprocess
import sys

from pinbal.sagittal import humanoids, robot_names

WITHOUT_LOADERS = "import sys; sys.modules['example_robot_data'] = None; from pinbal.cli import main; main()"


def pinbal_without_loaders(*args, env=None):
    """`pinbal ARGS` in a process where ``import example_robot_data`` fails, as after an install of
    example-robot-data 6, which ships the robot files but no Python module."""
    return subprocess.run([sys.executable, "-c", WITHOUT_LOADERS, *args], capture_output=True, text=True,
                          timeout=120, env=env)


def test_the_humanoids_are_the_installed_packages_bipeds(tmp_path, monkeypatch):
    from example_robot_data.robots_loader import ROBOTS

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    found = humanoids()
    assert {"human", "talos", "g1", "icub", "romeo"} <= set(found)  # human: a model its loader builds in code
    assert not {"solo12", "anymal", "go2", "hyq", "panda", "ur5"} & set(found)  # quadrupeds and arms
    assert set(found) <= set(ROBOTS)
    assert json.loads(next(tmp_path.glob("pinbal/*/humanoids.json")).read_text()) == list(found)
    assert humanoids() == found  # the second call reads the cache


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
