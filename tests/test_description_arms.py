"""URDF arms: the arm is the chain from ``base_link`` to ``flange_link``, and what softsim changes in
an arm file (links cut off, a missing inertial, masses merged) is exact and said."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from click.testing import CliRunner

from softsim.cli.main import cli
from softsim.description import urdf_elements as ue
from softsim.description.compiler import compile_file
from softsim.description.fixed_frames import merge_fixed_links
from softsim.errors import SoftsimError
from softsim.physics.engine import connect

INERTIA = 'ixx="{0}" iyy="{0}" izz="{0}" ixy="0" ixz="0" iyz="0"'
LIMIT = '<limit lower="-3" upper="3" effort="10" velocity="2"/>'


def _link(name: str, mass_kg: float | None = 1.0, moments: str | None = None) -> str:
    """A link with a small body, or without ``<inertial>`` when ``mass_kg`` is None."""
    if mass_kg is None:
        return f'<link name="{name}"/>'
    inertia = moments or INERTIA.format(0.001)
    return (f'<link name="{name}"><inertial><origin xyz="0 0 0.05"/><mass value="{mass_kg}"/>'
            f"<inertia {inertia}/></inertial></link>")


def _joint(name: str, parent: str, child: str, kind: str = "revolute") -> str:
    limit = LIMIT if kind != "fixed" else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>{limit}</joint>')


def _six_joint_arm(*extra: str, masses: dict[str, float | None] | None = None) -> str:
    """A URDF: ``base``, ``link1..link6`` moved by ``joint1..joint6`` (1 kg each unless ``masses``
    says otherwise, None for no ``<inertial>``), and the ``extra`` elements."""
    masses = masses or {}
    elements = [_link("base", masses.get("base", 1.0))]
    for i in range(1, 7):
        elements += [_link(f"link{i}", masses.get(f"link{i}", 1.0)),
                     _joint(f"joint{i}", "base" if i == 1 else f"link{i - 1}", f"link{i}")]
    return '<robot name="arm">\n' + "\n".join(elements + list(extra)) + "\n</robot>\n"


def _description(tmp_path: Path, arm_path: str, urdf_text: str | None = None, **arm_fields) -> Path:
    """A two-finger description on the arm at ``arm_path`` (written first when ``urdf_text`` is given)."""
    if urdf_text is not None:
        (tmp_path / arm_path).write_text(urdf_text)
    arm = {"kind": "urdf", "path": arm_path, "flange_link": "link6", **arm_fields}
    path = tmp_path / "robot.yaml"
    path.write_text(
        "name: r\n"
        f"arm: {json.dumps(arm)}\n"
        "gripper: {fingers: {count: 2, template: {segments: 3}}}\n"
        "actuation: {channels: [{name: c, max_pressure_pa: 5.0e4, calibration: {model: poly1, parameters: [4.0e-5]}}]}\n"
    )
    return path


def _refusal(path: Path) -> str:
    with pytest.raises(SoftsimError) as error:
        compile_file(path)
    return str(error.value)


def _links_and_joints(urdf_text: str) -> tuple[set[str], set[str]]:
    robot = ET.fromstring(urdf_text)
    return {e.get("name") for e in robot.findall("link")}, {e.get("name") for e in robot.findall("joint")}


# ---------------------------------------------------------------------------------------------
# Problem: NaN from merging fixed links of no mass in all


def test_fixed_links_of_no_mass_in_all_merge_into_a_static_inertial_that_pybullet_steps(tmp_path):
    """pybullet_data's kuka_iiwa base has 0 kg; a 0 kg plate fixed to it divided 0 by 0 (NaN)."""
    urdf = ('<robot name="r">\n'
            f'<link name="base"><inertial><origin xyz="-0.1 0 0.07"/><mass value="0.0"/><inertia {INERTIA.format(0.05)}/>'
            "</inertial></link>\n"
            f'<link name="plate"><inertial><mass value="0.0"/><inertia {INERTIA.format(0)}/></inertial></link>\n'
            + _joint("plate_fix", "base", "plate", "fixed") + "\n" + _link("arm") + "\n" + _joint("j", "base", "arm")
            + "\n</robot>\n")
    merged = merge_fixed_links(urdf)
    assert "nan" not in merged.lower()
    base = ET.fromstring(merged).find("link[@name='base']/inertial")
    assert float(base.find("mass").get("value")) == 0.0
    np.testing.assert_array_equal(ue.inertia_matrix(base.find("inertia")), np.zeros((3, 3)))
    assert ue.origin_transform(base)[:3, 3].tolist() == [0.0, 0.0, 0.0]
    client = connect()
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=client)
        (tmp_path / "merged.urdf").write_text(merged)
        body = p.loadURDF(str(tmp_path / "merged.urdf"), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                          physicsClientId=client)
        p.resetJointState(body, 0, 0.5, physicsClientId=client)
        p.setJointMotorControl2(body, 0, p.VELOCITY_CONTROL, force=0, physicsClientId=client)
        for _ in range(240):
            p.stepSimulation(physicsClientId=client)
        position, velocity = p.getJointState(body, 0, physicsClientId=client)[:2]
    finally:
        p.disconnect(client)
    assert math.isfinite(position) and math.isfinite(velocity) and position != 0.5  # it swung, finite


# ---------------------------------------------------------------------------------------------
# Problem: base_link kept the joint into it


def test_base_link_drops_the_joint_into_it(tmp_path):
    """kuka_iiwa has 7 joints; from link_1 on, joints 2..7 are the arm (it was refused: joint_1's
    parent link_0 "does not exist")."""
    model = compile_file(_description(tmp_path, "pybullet_data:kuka_iiwa/model.urdf",
                                      flange_link="lbr_iiwa_link_7", base_link="lbr_iiwa_link_1"))
    assert model.arm_joint_names == tuple(f"lbr_iiwa_joint_{i}" for i in range(2, 8))
    links, joints = _links_and_joints(model.urdf_text)
    assert "lbr_iiwa_link_0" not in links and "lbr_iiwa_joint_1" not in joints


def test_notes_are_only_for_the_links_kept(tmp_path):
    """A link above base_link with an inertia no body has is dropped, not noted."""
    stand = _link("stand", 1.0, 'ixx="0.001" iyy="0.001" izz="0.005" ixy="0" ixz="0" iyz="0"')
    urdf = _six_joint_arm(stand, _joint("stand_joint", "stand", "base"))
    model = compile_file(_description(tmp_path, "arm.urdf", urdf, base_link="base"))
    assert model.notes == () and model.arm_joint_names == tuple(f"joint{i}" for i in range(1, 7))


# ---------------------------------------------------------------------------------------------
# Problem: joints below the flange, and beside the chain


def test_a_gripper_below_the_flange_is_dropped_with_a_note(tmp_path):
    """xarm6_with_gripper's six gripper joints hang below link6: the palm takes their place."""
    model = compile_file(_description(tmp_path, "pybullet_data:xarm/xarm6_with_gripper.urdf"))
    plain = compile_file(_description(tmp_path, "pybullet_data:xarm/xarm6_robot.urdf"))
    assert model.arm_joint_names == plain.arm_joint_names == tuple(f"joint{i}" for i in range(1, 7))
    assert _links_and_joints(model.urdf_text)[0] == _links_and_joints(plain.urdf_text)[0]
    dropped = [note for note in model.notes if ": arm.flange_link: " in note]
    assert len(dropped) == 1 and dropped[0].startswith(f"{tmp_path / 'robot.yaml'}:2:")
    assert "dropped the 7 links below 'link6' in xarm6_with_gripper.urdf with their joints (movable: drive_joint, " in dropped[0]


def test_a_flange_before_the_last_joint_drops_the_rest_and_is_refused_naming_them(tmp_path):
    """flange_link: link3 on the xArm was accepted, joints 4..6 dangling beside the palm."""
    message = _refusal(_description(tmp_path, "pybullet_data:xarm/xarm6_robot.urdf", flange_link="link3"))
    assert ("arm.path: the arm from 'world' to 'link3' has 3 movable joints (joint1, joint2, joint3), softsim "
            "needs 6: choose base_link and flange_link so that six lie between them (joint4, joint5, joint6 below "
            "flange_link 'link3' are dropped)") in message


def test_a_movable_joint_beside_the_chain_is_refused(tmp_path):
    camera = _link("camera") + _joint("camera_pan", "link1", "camera")
    message = _refusal(_description(tmp_path, "arm.urdf", _six_joint_arm(camera)))
    assert "arm.path: joint 'camera_pan' moves link 'camera', beside the chain from 'base' to 'link6'" in message
    fixed = _link("camera") + _joint("camera_mount", "link1", "camera", "fixed")  # a fixed one stays, merged
    assert "camera" in _links_and_joints(compile_file(_description(tmp_path, "arm.urdf", _six_joint_arm(fixed))).urdf_text)[0]


# ---------------------------------------------------------------------------------------------
# Problem: "7 movable joints, softsim needs 6" named no joint and no remedy


def test_too_many_joints_are_named_in_order_with_a_remedy_at_the_arm_path(tmp_path):
    source = _description(tmp_path, "pybullet_data:franka_panda/panda.urdf", flange_link="panda_hand")
    result = CliRunner().invoke(cli, ["check", str(source)])
    assert result.exit_code == 2
    joints = ", ".join(f"panda_joint{i}" for i in range(1, 8))
    column = source.read_text().splitlines()[1].index('"pybullet_data:') + 1
    assert (f"error: {source}:2:{column}: arm.path: the arm from 'panda_link0' to 'panda_hand' has 7 movable joints "
            f"({joints}), softsim needs 6: choose base_link and flange_link so that six lie between them, or make 1 "
            'of them fixed (type="fixed") in a copy of panda.urdf (panda_finger_joint1, panda_finger_joint2 below '
            "flange_link 'panda_hand' are dropped)") in result.stderr


# ---------------------------------------------------------------------------------------------
# Problem: a link without <inertial> weighed 1 kg when it moved, nothing when merged


def test_a_moving_link_without_an_inertial_is_massless_and_noted(tmp_path):
    cover = _link("cover", None) + _joint("cover_fix", "link2", "cover", "fixed")
    urdf = _six_joint_arm(cover, masses={"base": None, "link3": None})
    model = compile_file(_description(tmp_path, "arm.urdf", urdf))
    line = urdf.splitlines().index('<link name="link3"/>') + 1
    assert model.notes == (f"{tmp_path / 'arm.urdf'}:{line}:1: link[link3]: has no <inertial>, so it is massless "
                           "(pybullet would give it 1 kg and 1 kg m2); using 1e-06 kg and 1e-12 kg m2, for joint "
                           "'joint3' to move it",)  # not the fixed base, not the merged cover
    (tmp_path / "robot.urdf").write_text(model.urdf_text)
    client = connect()
    try:
        body = p.loadURDF(str(tmp_path / "robot.urdf"), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                          physicsClientId=client)
        names = {p.getJointInfo(body, j, physicsClientId=client)[12].decode(): j
                 for j in range(p.getNumJoints(body, physicsClientId=client))}
        mass_kg, _, moments = p.getDynamicsInfo(body, names["link3"], physicsClientId=client)[:3]
    finally:
        p.disconnect(client)
    assert mass_kg == ue.TINY_MASS_KG and moments == pytest.approx((ue.TINY_INERTIA_KG_M2,) * 3)
    link2 = ET.fromstring(merge_fixed_links(model.urdf_text)).find("link[@name='link2']/inertial/mass")
    assert float(link2.get("value")) == 1.0  # the cover, merged, adds nothing


def test_a_tagged_urdfs_moving_link_without_an_inertial_is_massless_and_its_arm_joints_named(tmp_path):
    """The same holds for a compiled (tagged) .urdf given as the description."""
    text = compile_file(Path(__file__).resolve().parents[1] / "descriptions" / "pneunet3.yaml").urdf_text
    robot = ET.fromstring(text)
    link3 = robot.find("link[@name='link3']")
    link3.remove(link3.find("inertial"))
    (tmp_path / "robot.urdf").write_text(ET.tostring(robot, encoding="unicode"))
    model = compile_file(tmp_path / "robot.urdf")
    assert [note.split(": ")[1] for note in model.notes] == ["link[link3]"]  # link2, link3 repaired before
    mass = ET.fromstring(model.urdf_text).find("link[@name='link3']/inertial/mass")
    assert float(mass.get("value")) == ue.TINY_MASS_KG
    robot.find("joint[@name='joint6']").set("type", "fixed")
    (tmp_path / "five.urdf").write_text(ET.tostring(robot, encoding="unicode"))
    assert ("document: the robot's arm has 5 movable joints (joint1, joint2, joint3, joint4, joint5), softsim "
            "needs 6") in _refusal(tmp_path / "five.urdf")
