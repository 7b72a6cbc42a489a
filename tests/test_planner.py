"""The planner's IK: on the arm-only model, converged, within the joint limits, deterministic, and
the robot's own kinematics."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from scipy.spatial.transform import Rotation

from softsim.errors import SoftsimError
from softsim.task import planner
from softsim.task.planner import HOME_RAD, IK_STOP_M, IK_STOP_RAD, Kinematics, Waypoint, task_geometry
from softsim.task.scenario import load_scenario
from softsim.task.trial import object_spec
from softsim.world.scene import compile_robot, connect, load_robot

QUICK = Path(__file__).resolve().parent.parent / "scenarios" / "quick.yaml"


@pytest.fixture(scope="module")
def quick():
    return load_scenario(QUICK)


@pytest.fixture(scope="module")
def kinematics(quick):
    return planner._kinematics(quick.robot, quick.world.gravity_m_s2)


@pytest.fixture(scope="module")
def robot(quick):
    """The full robot (fingers and all) in a client of its own, as a trial loads it."""
    client = connect(quick.robot.dt_s, quick.world.gravity_m_s2)
    yield load_robot(client, compile_robot(quick.robot), quick.robot.base_xyz_m, quick.robot.pad_contact())
    p.disconnect(physicsClientId=client)


def _angle_rad(a_xyzw, b_xyzw) -> float:
    """Angle between two orientations (not an arccos of their dot product: on pybullet's float32
    link orientations that is off by up to 1e-3 rad)."""
    return float((Rotation.from_quat(a_xyzw) * Rotation.from_quat(b_xyzw).inv()).magnitude())


def _palm_at(robot, q_rad):
    for j, q in zip(robot.arm_joints, q_rad):
        p.resetJointState(robot.body, j, float(q), physicsClientId=robot.client)
    return robot.palm_pose()


def _waypoints(scenario, index: int, kinematics) -> list[Waypoint]:
    geometry = task_geometry(scenario, index, object_spec(scenario.objects[index]))
    return [getattr(geometry, f.name) for f in dataclasses.fields(geometry)]


def test_arm_only_model_has_the_robots_kinematics(kinematics, robot):
    """At any joints within the limits, the arm-only body puts the palm where the full robot does
    (to pybullet's float32 link states)."""
    rng = np.random.default_rng(3)
    for q in rng.uniform(robot.lower_limits_rad, robot.upper_limits_rad, (20, 6)):
        (position, orientation), (expected_position, expected_orientation) = kinematics.forward(q), _palm_at(robot, q)
        np.testing.assert_allclose(position, expected_position, rtol=0.0, atol=1e-6)
        assert _angle_rad(orientation, expected_orientation) < 1e-6


def test_every_waypoint_is_reached_converged_within_limits(quick, kinematics, robot):
    """Each object's waypoints, each seeded by the previous one: the IK stops converged, inside
    the joint limits, and the full robot at the answer has its palm at the waypoint."""
    for index in range(len(quick.objects)):
        q = kinematics.home_rad
        for waypoint in _waypoints(quick, index, kinematics):
            q, position_error, angle_error = kinematics.solve(waypoint, q)
            assert position_error <= IK_STOP_M and angle_error <= IK_STOP_RAD, waypoint
            assert np.all(q >= robot.lower_limits_rad) and np.all(q <= robot.upper_limits_rad)
            position, orientation = kinematics.palm_pose(waypoint)
            got_position, got_orientation = _palm_at(robot, q)
            np.testing.assert_allclose(got_position, position, rtol=0.0, atol=2 * IK_STOP_M)
            assert _angle_rad(got_orientation, orientation) <= 2 * IK_STOP_RAD


def test_the_answer_depends_only_on_the_waypoint_and_the_seed(quick, kinematics):
    waypoints = _waypoints(quick, 0, kinematics)
    grasp, transfer = waypoints[1], waypoints[3]
    first = kinematics.solve(grasp, kinematics.home_rad)
    kinematics.solve(transfer, first[0])  # moves the arm-only body elsewhere
    again = kinematics.solve(grasp, kinematics.home_rad)
    assert np.array_equal(first[0], again[0]) and first[1:] == again[1:]


def test_joint_limits_hold_and_a_waypoint_only_reachable_past_them_is_refused(quick, kinematics):
    """The approach needs joint 1 at about +90 deg; with joint 1 limited to 1 rad the IK stays
    inside the limit and the waypoint is refused."""
    upper = kinematics.robot.upper_limits_rad.copy()
    upper[0] = 1.0
    limited = Kinematics(dataclasses.replace(kinematics.robot, upper_limits_rad=upper), kinematics.body, HOME_RAD)
    approach = _waypoints(quick, 0, kinematics)[0]
    q, position_error, _ = limited.solve(approach, limited.home_rad)
    assert q[0] <= 1.0 and position_error > 0.01
    with pytest.raises(SoftsimError, match="cannot reach waypoint 'approach'") as raised:
        limited.reach(approach, limited.home_rad)
    assert raised.value.field_path == "approach"


def test_an_unreachable_waypoint_is_a_clear_error(kinematics):
    far = Waypoint("transfer", (2.0, 0.0, 0.3), 0.0)
    with pytest.raises(SoftsimError) as raised:
        kinematics.reach(far, kinematics.home_rad)
    assert raised.value.field_path == "transfer"
    assert raised.value.message.startswith("the arm cannot reach waypoint 'transfer' at (2.000, 0.000, 0.300) m")
    assert "IK residual" in raised.value.message


def _xarm_with(tmp_path: Path, joint: str, edit) -> Path:
    """A copy of the default description whose xArm URDF has ``edit(joint block)`` applied."""
    import shutil

    import pybullet_data

    arm_dir = tmp_path / "xarm"
    shutil.copytree(Path(pybullet_data.getDataPath()) / "xarm", arm_dir)
    urdf = arm_dir / "xarm6_robot.urdf"
    text = urdf.read_text()
    start = text.index(f'<joint name="{joint}"')
    end = text.index("</joint>", start)
    urdf.write_text(text[:start] + edit(text[start:end]) + text[end:])
    descriptions = QUICK.parent.parent / "descriptions"
    description = (descriptions / "pneunet3.yaml").read_text()
    description = description.replace("pybullet_data:xarm/xarm6_robot.urdf", str(urdf))
    description = description.replace("file: calibration/", f"file: {descriptions / 'calibration'}/")
    path = tmp_path / "robot.yaml"
    path.write_text(description)
    return path


def test_a_continuous_arm_joint_is_unbounded_and_driven(tmp_path):
    """pybullet reports a continuous joint as limited to 0 > -1 with no effort: the planner would
    clip every solution to -1 rad and the motor would hold nothing. The compiled URDF's own
    limits are used instead, and the default scenario's waypoints are all reached."""
    import re

    def continuous(block: str) -> str:
        return re.sub(r'(lower|upper)="[^"]*"\s*', "", block.replace('type="revolute"', 'type="continuous"'))

    description = _xarm_with(tmp_path, "joint1", continuous)
    scenario_text = QUICK.read_text()
    scenario_text = re.sub(r"description: .*", f"description: {description}", scenario_text)
    scenario_path = tmp_path / "quick.yaml"
    scenario_path.write_text(scenario_text)
    scenario = load_scenario(scenario_path)  # checks every waypoint's reach
    kinematics = planner._kinematics(scenario.robot, scenario.world.gravity_m_s2)
    assert kinematics.robot.lower_limits_rad[0] == -np.inf and kinematics.robot.upper_limits_rad[0] == np.inf
    assert kinematics.robot.effort_limits_n_m[0] == pytest.approx(50.0)
    assert planner.plan_for(scenario, 0).descend.q_rad.shape[1] == 6


def test_an_arm_joint_without_effort_is_a_clear_error(tmp_path):
    from click.testing import CliRunner

    from softsim.cli.main import cli

    description = _xarm_with(tmp_path, "joint2", lambda block: block.replace('effort="50.0"', 'effort="0"'))
    result = CliRunner().invoke(cli, ["check", str(description)])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert "robot.yaml:" in result.output and ": arm.path: arm joint 'joint2' has effort 0" in result.output
    assert "arm.joints.joint2.effort_nm" in result.output


def _with_description(scenario, tmp_path, old: str, new: str, source: str = "pneunet3.yaml"):
    """The scenario on a copy of a shipped description with one edit."""
    descriptions = Path(__file__).resolve().parent.parent / "descriptions"
    if not (tmp_path / "calibration").exists():
        (tmp_path / "calibration").symlink_to(descriptions / "calibration")
    text = (descriptions / source).read_text()
    assert old in text
    (tmp_path / source).write_text(text.replace(old, new))
    robot = scenario.robot.model_copy(update={"description": str(tmp_path / source)})
    return scenario.model_copy(update={"robot": robot})


def _fingertip_centre(robot, q_rad) -> np.ndarray:
    from softsim.description.fixed_frames import carried_frames
    from softsim.world.scene import frame_pose

    _palm_at(robot, q_rad)
    frames = carried_frames(robot.compiled.urdf_text)
    links = {p.getJointInfo(robot.body, j, physicsClientId=robot.client)[12].decode(): j
             for j in range(p.getNumJoints(robot.body, physicsClientId=robot.client))}
    tips = [frames[name] for name in frames if name.endswith("_tip")]
    return np.mean([frame_pose(robot.client, robot.body, links[t.carrier], t)[0] for t in tips], axis=0)


def test_the_fingertips_reach_the_tcp_whatever_the_palm_is_turned_to_at_the_arms_zero(quick, tmp_path):
    """The tip depth was read along the world's z with the arm at zero: a gripper mounted tilted
    on the flange (or an arm whose flange is not down at zero) put its fingertips 15 mm off."""
    scenario = _with_description(quick, tmp_path, "rpy_rad: [3.141592653589793, 0.0, 0.0]",
                                 "rpy_rad: [3.141592653589793, 0.5, 0.0]")
    kinematics = planner._kinematics(scenario.robot, scenario.world.gravity_m_s2)
    client = connect(scenario.robot.dt_s, scenario.world.gravity_m_s2)
    robot = load_robot(client, compile_robot(scenario.robot), scenario.robot.base_xyz_m, scenario.robot.pad_contact())
    waypoint = _waypoints(scenario, 0, kinematics)[1]  # the grasp
    q = kinematics.reach_anyhow(waypoint, kinematics.home_rad)
    np.testing.assert_allclose(_fingertip_centre(robot, q), waypoint.tcp_xyz_m, rtol=0.0, atol=1e-5)
    p.disconnect(physicsClientId=client)


def test_an_arm_the_home_pose_does_not_suit_plans_from_restarts(quick):
    """The shipped UR5 (DH) description: from the xArm's home pose its first waypoint's IK does
    not converge; the planner tries fixed restarts and every object's plan is made."""
    descriptions = Path(__file__).resolve().parent.parent / "descriptions"
    robot = quick.robot.model_copy(update={"description": str(descriptions / "two_finger_dh.yaml")})
    scenario = quick.model_copy(update={"robot": robot})
    kinematics = planner._kinematics(scenario.robot, scenario.world.gravity_m_s2)
    first = _waypoints(scenario, 0, kinematics)[0]
    _, position_error, _ = kinematics.solve(first, kinematics.home_rad)
    assert position_error > planner.IK_TOLERANCE_M  # the case the restarts are for
    for index in range(len(scenario.objects)):
        planner.plan_for(scenario, index)
