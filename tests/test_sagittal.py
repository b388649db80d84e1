"""example-robot-data humanoids reduced to sagittal chains (pinbal.model.sagittal), checked against the
full models through Pinocchio: mass, centre of mass, gravity torques; the URDF, the CLI, balance."""
import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from pinbal.errors import InputError
from pinbal.model.body import load_body
from pinbal.model.sagittal import full_configuration, reduce_robot, write_sagittal
from pinbal.settings import BalanceSettings
from pinbal.study.one_push import run_push

# the full models' pitch joints, by name (left, right): the reduction must find them by itself
PITCH_JOINTS = {
    "human": {"ankle": ("left_ankle_Z", "right_ankle_Z"), "knee": ("left_knee_Z", "right_knee_Z"),
              "hip": ("left_hip_Z", "right_hip_Z"), "shoulder": ("left_shoulder_Z", "right_shoulder_Z")},
    "talos": {"ankle": ("leg_left_5_joint", "leg_right_5_joint"), "knee": ("leg_left_4_joint", "leg_right_4_joint"),
              "hip": ("leg_left_3_joint", "leg_right_3_joint")},
    "g1": {"ankle": ("left_ankle_pitch_joint", "right_ankle_pitch_joint"),
           "knee": ("left_knee_joint", "right_knee_joint"), "hip": ("left_hip_pitch_joint", "right_hip_pitch_joint")},
    "romeo": {"ankle": ("LAnklePitch", "RAnklePitch"), "knee": ("LKneePitch", "RKneePitch"),
              "hip": ("LHipPitch", "RHipPitch")},
}
COM_TOLERANCE = 1e-9  # m: the reduction only regroups bodies, so the centre of mass moves by rounding only


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    """Per robot: its Reduction (with the full model) and the written, loaded pinbal body."""
    folder = tmp_path_factory.mktemp("sagittal")
    cache = {}

    def get(name):
        if name not in cache:
            reduction = write_sagittal(name, folder / f"{name}.urdf", default=True)
            cache[name] = reduction, load_body(folder / f"{name}.urdf")
        return cache[name]
    return get


def whole_com(model: pin.Model, q: np.ndarray) -> tuple[float, np.ndarray]:
    """Mass and centre of mass of every inertia, the root link's (Pinocchio's inertias[0]) included."""
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    masses = np.array([inertia.mass for inertia in model.inertias])
    centres = np.array([data.oMi[j].act(model.inertias[j].lever) for j in range(model.njoints)])
    return masses.sum(), masses @ centres / masses.sum()


def joint_id(model, name):
    assert model.existJointName(name), name
    return model.getJointId(name)


@pytest.mark.parametrize("name", ["human", "talos", "g1", "romeo"])
def test_mass_and_centre_of_mass_height_at_neutral(reduced, name):
    reduction, body = reduced(name)
    full = reduction.model
    data = full.createData()
    full_com = pin.centerOfMass(full, data, reduction.neutral)
    ankle = data.oMi[joint_id(full, PITCH_JOINTS[name]["ankle"][0])].translation  # the body's origin
    full_mass = sum(inertia.mass for inertia in full.inertias)
    assert body.total_mass == pytest.approx(full_mass, rel=0, abs=1e-9)
    neutral = -np.array([reduction.stance[j] for j in body.joint_names])  # pinbal's 0 is the balanced stance
    mass, com = whole_com(body.model, neutral)
    assert mass == pytest.approx(full_mass, abs=1e-9)
    assert com[2] == pytest.approx(full_com[2] - ankle[2], abs=COM_TOLERANCE)
    assert com[0] == pytest.approx(full_com[0] - ankle[0], abs=COM_TOLERANCE)
    assert com[2] > 0.3  # a standing body: the centre of mass well above the ankle


@pytest.mark.parametrize("name", ["human", "talos"])
def test_joints_found_and_gravity_torques_match_the_full_model(reduced, name):
    """At random symmetric poses within the bounds, feet on the ground: pinbal's generalized gravity
    equals the moment about each pitch axis of the full model's bodies beyond both sides' joints."""
    reduction, body = reduced(name)
    full, names = reduction.model, PITCH_JOINTS[name]
    assert body.joint_names == tuple(names)
    for joint, sides in reduction.sides.items():
        assert [full.names[j] for j, _ in sides] == list(names[joint])
    standing = full.createData()
    pin.forwardKinematics(full, standing, reduction.neutral)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(np.maximum(body.q_lower, -0.5), np.minimum(body.q_upper, 0.5))
        q_full = full_configuration(reduction, q)
        data = full.createData()
        pin.forwardKinematics(full, data, q_full)
        for side in (0, 1):  # both feet flat at their neutral placement
            foot = joint_id(full, names["ankle"][side])
            assert np.allclose(data.oMi[foot].homogeneous, standing.oMi[foot].homogeneous, atol=1e-12)
        centres = {j: data.oMi[j].act(full.inertias[j].lever) for j in range(full.njoints)}
        expected = []
        for joint in body.joint_names:
            beyond = {j for joint_name in names[joint] for j in full.subtrees[joint_id(full, joint_name)]}
            if joint != "shoulder":  # the legs' joints carry everything but what hangs below them
                beyond = set(range(full.njoints)) - beyond
            pivot = data.oMi[joint_id(full, names[joint][0])].translation
            gravity = -full.gravity.linear[2]
            expected.append(sum(full.inertias[j].mass * gravity * (centres[j][0] - pivot[0]) for j in beyond))
        torques = pin.computeGeneralizedGravity(body.model, body.model.createData(), q)
        assert torques == pytest.approx(np.array(expected), rel=1e-6, abs=1e-6 * np.max(np.abs(expected)))
        full_com = pin.centerOfMass(full, data, q_full) - data.oMi[joint_id(full, names["ankle"][0])].translation
        assert whole_com(body.model, q)[1][[0, 2]] == pytest.approx(full_com[[0, 2]], abs=1e-9)


def test_upright_is_balanced_and_limits_come_from_both_sides(reduced):
    reduction, body = reduced("talos")
    data = body.model.createData()
    assert np.abs(pin.computeGeneralizedGravity(body.model, data, np.zeros(body.nq))).max() < 1e-8
    # talos' knee: effort 300 N m a side, limits [0, 2.618] (shifted by the stance, widened to hold 0)
    knee = body.joint_names.index("knee")
    assert body.tau_limit[knee] == pytest.approx(600.0)
    assert body.q_upper[knee] == pytest.approx(2.618 - reduction.stance["knee"])
    assert body.q_lower[knee] <= 0.0 <= body.q_upper[knee]
    assert body.foot_length == pytest.approx(reduction.sole[1] - reduction.sole[0])
    assert 0.15 < body.foot_length < 0.35


def test_a_widened_bound_says_it_now_includes_0(reduced):
    """talos' knee is locked straight at neutral (bounds [0, 2.618]); shifted by the stance, 0 is
    outside them, and the line that says so names what widening them does."""
    reduction, _ = reduced("talos")
    knee = [line for line in reduction.filled if line.startswith("knee bounds")]
    assert len(knee) == 1 and knee[0].endswith("widened to include 0"), knee


def test_written_urdf_round_trips_through_yourdfpy(reduced, tmp_path):
    reduction, body = reduced("human")
    robot = yourdfpy.URDF.load(str(body.urdf_path), load_meshes=False, build_scene_graph=False)
    again = tmp_path / "human_again.urdf"
    again.write_bytes(robot.write_xml_string())
    twin = load_body(again)
    assert twin.joint_names == body.joint_names
    assert np.allclose(twin.q_lower, body.q_lower) and np.allclose(twin.q_upper, body.q_upper)
    assert np.allclose(twin.tau_limit, body.tau_limit)
    for a, b in zip(twin.model.inertias, body.model.inertias):
        assert a.mass == pytest.approx(b.mass) and np.allclose(a.lever, b.lever) and np.allclose(a.inertia, b.inertia)
    assert twin.foot_length == pytest.approx(body.foot_length)


@pytest.mark.parametrize("name", ["human", "talos"])
def test_lqr_and_optimum_balance_a_small_push(reduced, name):
    _, body = reduced(name)
    for push in (5.0, -5.0):
        assert run_push(body, push, "lqr", BalanceSettings(horizon=2.0)).summary.falls is False
    assert run_push(body, 5.0, "ddp", BalanceSettings(horizon=1.0)).summary.falls is False


def test_missing_data_is_named_and_default_fills_it():
    with pytest.raises(InputError, match="talos has no shoulder pitch joint.*--no-arms"):
        reduce_robot("talos")
    assert reduce_robot("talos", arms=False).joints == ("ankle", "knee", "hip")
    with pytest.raises(InputError, match="simple_humanoid has no sole"):
        reduce_robot("simple_humanoid")
    filled = reduce_robot("simple_humanoid", default=True).filled
    assert any(line.startswith("no sole") for line in filled)


def test_dropped_joint_merges_segments():
    reduction = reduce_robot("human", joints=("ankle", "hip"), arms=False)
    assert reduction.joints == ("ankle", "hip") and list(reduction.segments) == ["foot", "shank", "trunk"]
    full = reduce_robot("human")
    assert reduction.segments["shank"].mass == pytest.approx(full.segments["shank"].mass + full.segments["thigh"].mass)


def pinbal(*args, env=None):
    return subprocess.run([sys.executable, "-m", "pinbal.cli", *args], capture_output=True, text=True,
                          timeout=300, env=env)


@pytest.mark.parametrize("robot, message", [
    ("nosuchrobot", "unknown robot 'nosuchrobot'"),
    ("solo12", "solo12 stands on 4 feet"),  # a quadruped
    ("ur5", "ur5 has a fixed base"),  # an arm
])
def test_bad_robots_give_one_line_and_status_2(tmp_path, robot, message):
    result = pinbal("sagittal", robot, "--out", str(tmp_path / "x.urdf"))
    assert result.returncode == 2
    assert result.stderr.startswith(f"pinbal: error: {message}") and result.stderr.count("\n") == 1
    assert not (tmp_path / "x.urdf").exists()


def test_body_name_is_reduced_once_into_the_cache(tmp_path):
    import os

    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    first = pinbal("lqr", "--body", "talos", "--push", "5", "--horizon", "1", "--quiet", "--json", "-", env=env)
    assert first.returncode == 0, first.stderr
    assert "balances" in first.stderr and "no shoulder pitch joint" in first.stderr
    assert json.loads(first.stdout)["body"] == "talos"  # the robot's name, not its cached URDF's path
    cached = list(tmp_path.glob("pinbal/sagittal-*/talos.urdf"))
    assert len(cached) == 1
    second = pinbal("lqr", "--body", "talos", "--push", "5", "--horizon", "1", "--quiet", env=env)
    assert second.returncode == 0 and "no shoulder pitch joint" not in second.stderr  # read from the cache
    bad = pinbal("lqr", "--body", "nosuchrobot", env=env)
    assert bad.returncode == 2 and "unknown body 'nosuchrobot'" in bad.stderr


def test_bodies_lists_built_ins_and_humanoids_with_their_full_mass():
    import example_robot_data

    result = pinbal("bodies")
    assert result.returncode == 0, result.stderr
    rows = {line.split()[0]: line.split() for line in result.stdout.splitlines()[1:]}
    assert rows["four_link"][1:3] == ["4", "70.00"]
    talos = example_robot_data.load("talos").model
    assert rows["talos"][1] == str(talos.nv - 6)
    assert float(rows["talos"][2]) == pytest.approx(sum(i.mass for i in talos.inertias), abs=0.005)
    assert 1.5 < float(rows["human"][3]) < 2.0  # the human model's height, sole to the top of the head


def test_reproduce_rejects_an_unknown_body():
    result = pinbal("reproduce", "--body", "nosuchrobot", "--out", "/nonexistent/never")
    assert result.returncode == 2 and result.stderr.startswith("pinbal: error: unknown body 'nosuchrobot'")


def test_reproduce_plans_tasks_for_a_robot_body():
    from pinbal.study.reproduce import tasks_for

    assert tasks_for(False, ("four_link", "human")) == [
        ("four_link", 1.0, -1), ("four_link", 1.0, 1), ("four_link", 0.5, -1), ("four_link", 0.5, 1),
        ("human", 1.0, -1), ("human", 1.0, 1), ("human", 0.5, -1), ("human", 0.5, 1)]
