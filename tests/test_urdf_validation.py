"""Every bad URDF the issue lists gets one clear line naming the file and the fix, status 2.

tests/test_cli.py covers malformed XML, no 'foot', no 'push', a wrong axis, a prismatic joint,
zero mass, lower > upper and no foot box; these are the rest, then the physics errors
(PHYSICS_ERRORS: a push that moves nothing, a massless link, limits in degrees, no axis), the
joint roles, urdfdom's messages, the filled-in velocity and ``pinbal template``. The CLI runs as a
subprocess, exactly as a user runs it.
"""
import json
import os
import subprocess
import sys
from types import SimpleNamespace

import pytest
from click.testing import CliRunner

from pinbal.model.body import urdf_path_of

TWO_LINK = urdf_path_of("two_link").read_text()
LIMIT = '<limit lower="-1" upper="1" effort="10" velocity="1"/>'


def pinbal(*args):
    return subprocess.run([sys.executable, "-m", "pinbal.cli", *args], capture_output=True, text=True, timeout=120)


def lqr(path, *extra):
    return pinbal("lqr", "--body", str(path), "--push", "5", *extra)


def solve(path, *extra):
    return pinbal("solve", "--body", str(path), "--push", "5", "--horizon", "1", *extra)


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
                         "link 'leg' <mass> value='heavy' is not a number"),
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


def joint_gets(joint, xml):
    """Put ``xml`` first inside the <joint> element named ``joint``."""
    start = f'<joint name="{joint}" type="revolute">'
    return lambda s: s.replace(start, start + xml)


def on_four_link(mutate):
    return lambda s: mutate(urdf_path_of("four_link").read_text())


def without_inertial(link):
    def mutate(text):
        start = text.index(f'<link name="{link}">')
        begin, end = text.index("<inertial>", start), text.index("</inertial>", start) + len("</inertial>")
        return text[:begin] + text[end:]
    return mutate


SECOND_LEG = ('<joint name="other_ankle" type="revolute"><parent link="foot"/><child link="other_leg"/>'
              f'<axis xyz="0 -1 0"/>{LIMIT}</joint><link name="other_leg"><inertial><mass value="1"/>'
              '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>')

PHYSICS_ERRORS = {
    "push site fixed to the foot": (
        lambda s: s.replace('<parent link="torso"/>\n    <child link="push"/>',
                            '<parent link="foot"/>\n    <child link="push"/>'),
        "the 'push' link is attached rigidly to the foot (no revolute joint between them), so a push there "
        "moves nothing: hang it on a link that a joint moves"),
    "a moving link without <inertial>": (
        without_inertial("torso"),
        "link 'torso' has no <inertial>: it would move as a massless link; give it a <mass> and <inertia> "
        "(only 'push' and links fixed to the foot may have none)"),
    "limits in degrees": (
        lambda s: s.replace('lower="-1.5" upper="0.1"', 'lower="-90" upper="10"'),
        "joint 'hip' has limits -90 to 10, beyond +-2 pi: they look like degrees; URDF angles are radians "
        "(-1.571 to 0.1745)"),
    "one limit beyond 2 pi": (lambda s: s.replace('upper="0.8"', 'upper="6.3"'),
                              "joint 'ankle' has limits -0.4 to 6.3"),
    "missing axis": (
        lambda s: s.replace('<axis xyz="0 -1 0"/>', '', 1),
        "joint 'ankle' has no <axis xyz=...> (URDF would turn it about 1 0 0, out of the sagittal plane): "
        'add <axis xyz="0 -1 0"/>'),
    "urdfdom cannot parse an origin": (
        lambda s: s.replace('<origin xyz="0 0 1.0"/>', '<origin xyz="0 0 abc"/>', 1),
        "Pinocchio cannot load it (urdfdom: Unable to parse component [abc] to a double (while parsing a vector "
        "value); Malformed parent origin element for joint [hip]; joint xml is not initialized correctly)"),
    "unknown role": (lambda s: s.replace('<pinbal role="hip"/>', '<pinbal role="waist"/>'),
                     "joint 'hip' declares <pinbal role='waist'/>: a role is one of ankle, knee, hip, shoulder"),
    "two roles on one joint": (joint_gets("hip", '<pinbal role="knee"/>'),
                               "joint 'hip' declares 2 roles (knee, hip); give it one <pinbal role=.../>"),
    "one role on two joints": (on_four_link(lambda s: s.replace('<pinbal role="knee"/>', '<pinbal role="hip"/>')),
                               "joints ['knee', 'hip'] all have the role hip; give it to one"),
    "the ankle with another role": (joint_gets("ankle", '<pinbal role="hip"/>'),
                                    "joint 'ankle' declares the role hip, but it is the joint on the foot: the ankle"),
    "the role ankle away from the foot": (
        lambda s: s.replace('<pinbal role="hip"/>', '<pinbal role="ankle"/>'),
        "joint 'hip' declares the role ankle, but the ankle is 'ankle', the joint on the foot"),
    "a role on a fixed joint": (
        lambda s: s.replace('type="fixed">', 'type="fixed"><pinbal role="knee"/>'),
        "joint 'push_site' is fixed: only a revolute joint can have a role"),
    "two joints on the foot": (extra(SECOND_LEG), "joints ['ankle', 'other_ankle'] all move on the foot; "
                               "a pinbal body has one ankle"),
    "two links of one name": (extra('<link name="torso"/>'), "two links are named 'torso' (lines 51 and 70)"),
}


@pytest.mark.parametrize("run, name", [(lqr, name) for name in MUTATIONS] + [(solve, name) for name in PHYSICS_ERRORS])
def test_bad_urdf_is_named(tmp_path, run, name):
    mutate, message = {**MUTATIONS, **PHYSICS_ERRORS}[name]
    urdf = tmp_path / "body.urdf"
    text = mutate(TWO_LINK)
    assert text != TWO_LINK
    urdf.write_text(text)
    assert_one_clear_line(run(urdf), urdf, message)


def lqr_summary(path):
    result = pinbal("lqr", "--body", str(path), "--push", "5", "--quiet", "--json", "-")
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout), result.stderr


def test_a_missing_velocity_is_filled_in_silently(tmp_path):
    """urdfdom refuses a <limit> without velocity= (four 'Could not parse limit element' lines, then
    no model); pinbal, which never uses it, fills it in: same cost as the body with velocities."""
    urdf = tmp_path / "body.urdf"
    urdf.write_text(TWO_LINK.replace(' velocity="100"', ''))
    assert 'velocity' not in urdf.read_text()
    summary, stderr = lqr_summary(urdf)
    reference, _ = lqr_summary(urdf_path_of("two_link"))
    assert summary["cost"] == reference["cost"] and summary["falls"] is False
    assert "rror" not in stderr and "urdfdom" not in stderr and "warning" not in stderr


def test_urdfdom_messages_on_a_loaded_body_are_one_warning_line(tmp_path):
    """A visual urdfdom cannot read: the model loads without it, and what urdfdom wrote on file
    descriptor 2 comes out as one warning line (no 'Error:' or 'at line N in link.cpp' lines)."""
    urdf = tmp_path / "body.urdf"
    urdf.write_text(TWO_LINK.replace('<cylinder radius="0.04" length="1.0"/>', '<cylinder radius="0.04"/>', 1))
    result = lqr(urdf, "--quiet")
    assert result.returncode == 0, result.stderr
    assert result.stderr.splitlines() == [
        f"pinbal: warning: {urdf}: urdfdom: Cylinder shape must have both length and radius attributes; "
        "Could not parse visual element for Link [leg]"]


def test_the_template_loads_and_solves_as_printed(tmp_path):
    from pinbal.model.body import load_body

    printed = pinbal("template")
    assert printed.returncode == 0 and printed.stderr == ""
    urdf = tmp_path / "body.urdf"
    urdf.write_text(printed.stdout)
    result = solve(urdf)
    assert result.returncode == 0, result.stderr
    assert "balances" in result.stdout and "cost" in result.stdout
    body = load_body(urdf)
    assert body.joint_roles == ("ankle", "knee", "hip") and body.total_mass == pytest.approx(70.0)
    assert body.foot_length == pytest.approx(0.2)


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
    import pinbal.model.urdf_check as urdf_check
    from pinbal.errors import InputError

    urdf = tmp_path / "body.urdf"
    urdf.write_text(TWO_LINK)

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(urdf_check, "open", denied, raising=False)
    with pytest.raises(InputError, match="cannot read the URDF file \\(Permission denied\\); check its permissions"):
        urdf_check.conforming_urdf(urdf)


def test_debug_shows_the_traceback(tmp_path):
    urdf = tmp_path / "body.urdf"
    urdf.write_text(TWO_LINK.replace('mass value="35"', 'mass value="-3"', 1))
    result = lqr(urdf, "--debug")
    assert result.returncode == 2
    assert "Traceback" in result.stderr and "InputError" in result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("pinbal: error: ")


def test_the_paper_bodies_still_load():
    from pinbal.model.body import BUILT_IN_BODIES, load_body

    for name in BUILT_IN_BODIES:
        assert load_body(name).nq == {"one_link": 1, "two_link": 2, "four_link": 4}[name]


def test_a_non_converged_solve_is_a_warning_not_an_error(monkeypatch):
    """The final DDP solve hit a cap: the summary is printed, then one warning line; status 0."""
    import pinbal.cli as cli
    import pinbal.study.one_push

    summary = {"body": "two_link", "controller": "ddp", "push": 5.0, "foot_scale": 1.0, "falls": False,
               "strategy": "ankle", "cost": 1.0, "joints": ["ankle", "hip"], "q_min": [0, 0], "q_max": [0, 0],
               "tau_peak": [1, 1], "ankle_saturated": False, "iterations": 300, "seconds": 1.0,
               "converged": False, "solver_reason": "iteration limit",
               "stop_impulse": 0.0, "stops_reached": []}
    run = SimpleNamespace(summary=SimpleNamespace(as_dict=lambda: summary))
    monkeypatch.setattr(pinbal.study.one_push, "run_push", lambda *a, **k: run)  # the command imports it when it runs
    result = CliRunner().invoke(cli.cli, ["solve", "--quiet"])  # click >= 8.2: stderr kept apart
    assert result.exit_code == 0, result.output
    assert "two_link (ddp), push +5 N s" in result.stdout
    assert "pinbal: warning: the final DDP solve did not converge (iteration limit)" in result.stderr
    summary["converged"] = True
    result = CliRunner().invoke(cli.cli, ["solve", "--quiet"])
    assert result.exit_code == 0 and "warning" not in result.stderr
