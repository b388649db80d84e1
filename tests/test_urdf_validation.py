"""Every bad URDF the issue lists gets one clear line naming the file and the fix, status 2.

tests/test_cli.py covers malformed XML, no 'foot', no 'push', a wrong axis, a prismatic joint,
zero mass, lower > upper and no foot box; these are the rest. The CLI runs as a subprocess,
exactly as a user runs it.
"""
import os
import subprocess
import sys
from types import SimpleNamespace

import pytest
from click.testing import CliRunner

from pinbal.body import urdf_path_of

TWO_LINK = urdf_path_of("two_link").read_text()
LIMIT = '<limit lower="-1" upper="1" effort="10" velocity="1"/>'


def pinbal(*args):
    return subprocess.run([sys.executable, "-m", "pinbal.cli", *args], capture_output=True, text=True, timeout=120)


def lqr(path, *extra):
    return pinbal("lqr", "--body", str(path), "--push", "5", *extra)


def assert_one_clear_line(result, path, message):
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("pinbal: error: ") and str(path) in lines[0]
    assert message in lines[0]
    assert "Traceback" not in result.stderr


def base_joint(kind):
    joint = (f'<link name="world"/><joint name="base" type="{kind}"><parent link="world"/>'
             f'<child link="foot"/><axis xyz="0 1 0"/></joint>')
    return lambda s: s.replace('<link name="foot">', joint + '<link name="foot">')


def extra(xml):
    return lambda s: s.replace('<link name="push"/>', '<link name="push"/>' + xml)


MUTATIONS = {
    "floating base": (base_joint("floating"), "joint 'base' gives the foot a floating base"),
    "planar base": (base_joint("planar"), "joint 'base' gives the foot a planar base"),
    "floating joint in the chain": (lambda s: s.replace('type="revolute"', 'type="floating"', 1),
                                    "joint 'ankle' is floating; pinbal bodies use revolute joints only"),
    "continuous joint": (lambda s: s.replace('type="revolute"', 'type="continuous"', 1),
                         "joint 'ankle' is continuous; pinbal bodies use revolute joints only"),
    "axis about z": (lambda s: s.replace('<axis xyz="0 -1 0"/>', '<axis xyz="0 0 1"/>', 1),
                     "joint 'ankle' turns about [0.0, 0.0, 1.0]; use axis '0 -1 0'"),
    "tilted axis": (lambda s: s.replace('<axis xyz="0 -1 0"/>', '<axis xyz="0.6 -0.8 0"/>', 1),
                    "joint 'ankle' turns about [0.6, -0.8, 0.0]"),
    "closed loop (two parents)": (
        extra(f'<joint name="loop" type="revolute"><parent link="torso"/><child link="leg"/>'
              f'<axis xyz="0 -1 0"/>{LIMIT}</joint>'),
        "link 'leg' has two parent joints (a closed loop)"),
    "closed loop (detached cycle)": (
        extra('<link name="a"/><link name="b"/>'
              '<joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
              '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>'),
        "links ['a', 'b'] are not connected to 'foot' by a tree of joints (a closed loop?)"),
    "foot not the root": (
        extra('<link name="ground"/><joint name="g" type="fixed"><parent link="ground"/><child link="foot"/></joint>'),
        "the link 'foot' has a parent joint: it must be the root"),
    "two roots": (extra('<link name="stray"/>'), "the root links are ['foot', 'stray']"),
    "push on a revolute joint": (
        lambda s: s.replace('type="fixed"', 'type="revolute"').replace(
            '<origin xyz="0 0 0.5"/>\n  </joint>', f'<origin xyz="0 0 0.5"/><axis xyz="0 -1 0"/>{LIMIT}</joint>'),
        "the 'push' link must hang on a fixed joint"),
    "negative mass": (lambda s: s.replace('mass value="35"', 'mass value="-3"', 1), "link 'leg' has mass -3.0"),
    "NaN mass": (lambda s: s.replace('mass value="35"', 'mass value="nan"', 1), "link 'leg' has mass nan"),
    "non-numeric mass": (lambda s: s.replace('mass value="35"', 'mass value="heavy"', 1),
                         "could not convert string to float: 'heavy'"),
    "zero inertia": (lambda s: s.replace('iyy="2.9166666666666665"', 'iyy="0"', 1),
                     "link 'leg' has an inertia that is not positive definite"),
    "negative inertia": (lambda s: s.replace('ixx="2.9166666666666665"', 'ixx="-1"', 1),
                         "link 'leg' has an inertia that is not positive definite"),
    "missing effort": (lambda s: s.replace(' effort="70"', ''),
                       "joint 'ankle' has no positive effort limit (its torque bound): set <limit effort=...>"),
    "zero effort": (lambda s: s.replace('effort="70"', 'effort="0"'), "joint 'ankle' has no positive effort limit"),
    "missing limit element": (
        lambda s: s.replace('<limit lower="-0.4" upper="0.8" effort="70" velocity="100"/>', ''),
        "joint 'ankle' has no <limit> element: add lower, upper and effort"),
    "missing lower limit": (lambda s: s.replace('lower="-0.4" ', ''),
                            "joint 'ankle' needs finite lower and upper limits (got lower None, upper 0.8)"),
    "not a robot": (lambda s: "<?xml version='1.0'?><model/>", "the root element is <model>, not <robot>"),
    "empty file": (lambda s: "", "malformed XML (Document is empty"),
}


@pytest.mark.parametrize("name", MUTATIONS)
def test_bad_urdf_is_named(tmp_path, name):
    mutate, message = MUTATIONS[name]
    urdf = tmp_path / "body.urdf"
    text = mutate(TWO_LINK)
    assert text != TWO_LINK
    urdf.write_text(text)
    assert_one_clear_line(lqr(urdf), urdf, message)


def test_missing_file(tmp_path):
    urdf = tmp_path / "nowhere.urdf"
    assert_one_clear_line(lqr(urdf), urdf, "no such URDF file")


def test_folder_instead_of_file(tmp_path):
    folder = tmp_path / "body.urdf"
    folder.mkdir()
    assert_one_clear_line(lqr(folder), folder, "is a folder, not a URDF file")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root reads any file")
def test_unreadable_file(tmp_path):
    urdf = tmp_path / "body.urdf"
    urdf.write_text(TWO_LINK)
    urdf.chmod(0)
    assert_one_clear_line(lqr(urdf), urdf, "cannot read the URDF file")


def test_unreadable_file_in_process(tmp_path, monkeypatch):
    """The same check where the tests run as root (which reads any file): opening fails."""
    import pinbal.urdf_check as urdf_check
    from pinbal.errors import InputError

    urdf = tmp_path / "body.urdf"
    urdf.write_text(TWO_LINK)

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(urdf_check, "open", denied, raising=False)
    with pytest.raises(InputError, match="cannot read the URDF file \\(Permission denied\\); check its permissions"):
        urdf_check.foot_length_of(urdf)


def test_debug_shows_the_traceback(tmp_path):
    urdf = tmp_path / "body.urdf"
    urdf.write_text(TWO_LINK.replace('mass value="35"', 'mass value="-3"', 1))
    result = lqr(urdf, "--debug")
    assert result.returncode == 2
    assert "Traceback" in result.stderr and "InputError" in result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("pinbal: error: ")


def test_the_paper_bodies_still_load():
    from pinbal.body import BUILT_IN_BODIES, load_body

    for name in BUILT_IN_BODIES:
        assert load_body(name).nq == {"one_link": 1, "two_link": 2, "four_link": 4}[name]


def test_a_non_converged_solve_is_a_warning_not_an_error(monkeypatch):
    """The final DDP solve hit a cap: the summary is printed, then one warning line; status 0."""
    import pinbal.cli as cli
    import pinbal.run

    summary = {"body": "two_link", "controller": "ddp", "push": 5.0, "foot_scale": 1.0, "falls": False,
               "strategy": "ankle", "cost": 1.0, "joints": ["ankle", "hip"], "q_min": [0, 0], "q_max": [0, 0],
               "tau_peak": [1, 1], "ankle_saturated": False, "iterations": 300, "seconds": 1.0,
               "converged": False, "solver_reason": "iteration limit",
               "stop_impulse": 0.0, "stops_reached": []}
    run = SimpleNamespace(summary=SimpleNamespace(as_dict=lambda: summary))
    monkeypatch.setattr(pinbal.run, "run_push", lambda *a, **k: run)  # the command imports it when it runs
    result = CliRunner().invoke(cli.cli, ["solve", "--quiet"])  # click >= 8.2: stderr kept apart
    assert result.exit_code == 0, result.output
    assert "two_link (ddp), push +5 N s" in result.stdout
    assert "pinbal: warning: the final DDP solve did not converge (iteration limit)" in result.stderr
    summary["converged"] = True
    result = CliRunner().invoke(cli.cli, ["solve", "--quiet"])
    assert result.exit_code == 0 and "warning" not in result.stderr
