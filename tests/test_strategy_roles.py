"""Strategy labels by joint role, not name, in the 0 -1 0 sign whatever the URDF's axes.

The same body written with other joint names (roles declared), in another element order, or with
axes 0 1 0 (limits flipped to match) is the same physics: same labels, same costs, same solution.
Short horizons keep the solves to a second or two.
"""
import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

from pinbal.control.strategy import strategy_of
from pinbal.model.body import load_body, urdf_path_of
from pinbal.settings import BalanceSettings
from pinbal.study.one_push import run_push


def written(tmp_path, name, text):
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    return path


def renamed(body, names):
    text = urdf_path_of(body).read_text()
    for old, new in names.items():
        assert text.count(f'joint name="{old}"') == 1
        text = text.replace(f'joint name="{old}"', f'joint name="{new}"')
    return text


def flipped(body, joints):
    """The same body with these joints about 0 1 0: their limits are negated and swapped."""
    robot = etree.fromstring(urdf_path_of(body).read_bytes())
    for joint in joints:
        element = robot.find(f"joint[@name='{joint}']")
        element.find("axis").set("xyz", "0 1 0")
        limit = element.find("limit")
        lower, upper = float(limit.get("lower")), float(limit.get("upper"))
        limit.set("lower", repr(-upper))
        limit.set("upper", repr(-lower))
    return etree.tostring(robot, encoding="unicode")


def without_roles(text):
    robot = etree.fromstring(text.encode())
    for tag in robot.findall("joint/pinbal"):
        tag.getparent().remove(tag)
    return etree.tostring(robot, encoding="unicode")


def ddp(body, push, velocity_weight=None):
    return run_push(body, push, "ddp", BalanceSettings(horizon=1.0, velocity_weight=velocity_weight))


# --- the rule on hand-made trajectories ----------------------------------------------------------

def test_the_rule_reads_roles_in_any_joint_order():
    t = np.linspace(0.0, 1.0, 11)[:, None]
    knee, hip = 0.5 * t, -0.5 * t  # knee flexed, hip flexed by more than SQUAT_ANGLE at the end
    ankle = 0.02 * t  # against a forward push: the hip strategy's counter-rotation
    assert strategy_of(("ankle", "knee", "hip"), np.hstack((ankle, knee, hip)), 5.0) == "squat"
    assert strategy_of(("ankle", "hip", "knee"), np.hstack((ankle, hip, knee)), 5.0) == "squat"
    assert strategy_of(("ankle", "", "hip"), np.hstack((ankle, knee, hip)), 5.0) == "hip"  # no knee, no squat
    assert strategy_of(("ankle", "", ""), np.hstack((ankle, knee, hip)), 5.0) == "ankle"  # no hip, no hip strategy
    assert strategy_of(("ankle", "hip"), np.hstack((ankle, hip)), -5.0) == "ankle"  # with a backward push


def test_a_trajectory_that_falls_is_labelled_fall_before_any_strategy():
    t = np.linspace(0.0, 1.0, 101)[:, None]
    ankle, knee, hip = -0.05 * t, 0.5 * t, -0.5 * t  # a squat's knee and hip
    q, roles = np.hstack((ankle, knee, hip)), ("ankle", "knee", "hip")
    assert strategy_of(roles, q, 5.0) == "squat"
    assert strategy_of(roles, q, 5.0, falls=True) == "fall"
    assert strategy_of(roles, q, 5.0, falls=False) == "squat"


def test_an_arm_raised_past_one_radian_is_the_arm_strategy_only_on_the_shoulder():
    q = np.zeros((5, 3))
    q[2, 2] = 1.2
    assert strategy_of(("ankle", "hip", "shoulder"), q, 5.0) == "arm"
    assert strategy_of(("ankle", "shoulder", "hip"), q, 5.0) == "ankle"


# --- roles from the structure and the URDF -------------------------------------------------------

def test_the_paper_bodies_declare_their_roles():
    assert load_body("two_link").joint_roles == ("ankle", "hip")
    assert load_body("four_link").joint_roles == ("ankle", "knee", "hip", "shoulder")


def test_the_ankle_is_the_joint_on_the_foot_whatever_its_name_and_place_in_the_file(tmp_path):
    robot = etree.fromstring(renamed("two_link", {"ankle": "j1", "hip": "j2"}).encode())
    ankle = robot.find("joint[@name='j1']")
    robot.remove(ankle)
    robot.append(ankle)  # j1 is now the last element of the file
    body = load_body(written(tmp_path, "reordered", etree.tostring(robot, encoding="unicode")))
    assert body.joint_names == ("j1", "j2") and body.joint_roles == ("ankle", "hip")


def test_without_declarations_the_naming_rule_gives_the_roles(tmp_path):
    plain = load_body(written(tmp_path, "plain", without_roles(urdf_path_of("four_link").read_text())))
    assert plain.joint_roles == ("ankle", "knee", "hip", "shoulder")
    names = {"ankle": "j1", "knee": "j2", "hip": "j3", "shoulder": "j4"}
    anonymous = load_body(written(tmp_path, "anonymous", without_roles(renamed("four_link", names))))
    assert anonymous.joint_roles == ("ankle", "", "", "")


# --- renamed and flipped bodies: same physics, same labels, same costs ---------------------------

def test_renamed_and_flipped_two_link_bodies_give_the_hip_strategy_and_the_same_cost(tmp_path):
    built_in = ddp(load_body("two_link"), 17.5).summary.as_dict()
    assert built_in["strategy"] == "hip" and not built_in["falls"]
    variants = {
        "renamed": renamed("two_link", {"ankle": "j1", "hip": "j2"}),
        "flipped": flipped("two_link", ["ankle", "hip"]),
    }
    for name, text in variants.items():
        summary = ddp(load_body(written(tmp_path, name, text)), 17.5).summary.as_dict()
        assert summary["strategy"] == "hip", name
        assert summary["cost"] == pytest.approx(built_in["cost"], rel=1e-9), name
        assert summary["q_min"] == pytest.approx(built_in["q_min"], abs=1e-9), name
        assert summary["tau_peak"] == pytest.approx(built_in["tau_peak"], rel=1e-9), name


def test_a_four_link_body_with_flipped_knee_and_shoulder_solves_the_same(tmp_path):
    """The knee's bounds (-0.01, 2.5) are far from symmetric and the knee flexes +0.048 rad: a bound
    left unflipped, or a sign lost in q, v or tau, changes this solution. The velocity weight is
    given: by default it is 1 for the body named four_link only."""
    built_in = ddp(load_body("four_link"), 10.0, velocity_weight=1.0)
    body = load_body(written(tmp_path, "flipped", flipped("four_link", ["knee", "shoulder"])))
    assert body.q_lower == pytest.approx([-0.4, -0.01, -1.5, -0.5])
    run = ddp(body, 10.0, velocity_weight=1.0)
    assert run.summary.strategy == built_in.summary.strategy
    assert run.summary.cost == pytest.approx(built_in.summary.cost, rel=1e-9)
    assert run.simulation.q == pytest.approx(built_in.simulation.q, abs=1e-9)


def test_the_normalised_angles_are_the_files_angles_negated(tmp_path):
    """Physics check of the sign rule, with Pinocchio reading the flipped file itself: at the
    file's (q, v, a) = -(normalised ones) on the flipped joints, the push site is at the same place
    and the joint torques are the negated ones."""
    path = written(tmp_path, "flipped", flipped("four_link", ["knee", "shoulder"]))
    normalised, raw = load_body(path).model, pin.buildModelFromUrdf(str(path))
    sign = np.array([1.0, -1.0, 1.0, -1.0])
    rng = np.random.default_rng(3)
    q, v, a = rng.normal(size=(3, 4))
    sites = []
    for model, state in ((normalised, (q, v, a)), (raw, (sign * q, sign * v, sign * a))):
        data = model.createData()
        pin.framesForwardKinematics(model, data, state[0])
        sites.append((data.oMf[model.getFrameId("push")].translation.copy(), pin.rnea(model, data, *state).copy()))
    assert sites[1][0] == pytest.approx(sites[0][0], abs=1e-12)
    assert sites[1][1] == pytest.approx(sign * sites[0][1], abs=1e-9)
