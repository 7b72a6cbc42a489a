"""Fixed links merged into their carriers keep the robot's dynamics exactly (pybullet's own
merge does not), and arm inertias no body has are replaced by the nearest that one has."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from softsim.description import urdf_elements as ue
from softsim.description.compiler import compile_file
from softsim.description.fixed_frames import merge_fixed_links
from softsim.physics.engine import connect
from softsim.world.scene import load_robot_body

DESCRIPTIONS = Path(__file__).resolve().parents[1] / "descriptions"

# A revolute link whose centre of mass is off its joint, a fixed child with its own mass hung
# turned and offset, and a revolute grandchild below the fixed link (re-hung on the carrier).
CHAIN = """<robot name="chain">
  <link name="base"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/></joint>
  <link name="arm"><inertial><origin xyz="0.1 0.02 0" rpy="0.3 0 0"/><mass value="1.0"/>
    <inertia ixx="0.002" iyy="0.01" izz="0.011" ixy="0.001" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.02 0.02"/></geometry></collision></link>
  <joint name="bolt" type="fixed"><parent link="arm"/><child link="block"/><origin xyz="0.2 0 0.01" rpy="0 0.5 0.2"/></joint>
  <link name="block"><inertial><origin xyz="0.01 0 0.03"/><mass value="0.5"/>
    <inertia ixx="0.001" iyy="0.002" izz="0.0025" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.01 0 0.03"/><geometry><box size="0.04 0.04 0.04"/></geometry></collision></link>
  <joint name="j2" type="revolute"><parent link="block"/><child link="tip"/><origin xyz="0.05 0 0" rpy="0.1 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="10"/></joint>
  <link name="tip"><inertial><origin xyz="0.05 0 0"/><mass value="0.2"/>
    <inertia ixx="1e-4" iyy="2e-4" izz="2e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>
</robot>"""


def _load(client: int, text: str, path: Path, flags: int = 0) -> int:
    path.write_text(text)
    return p.loadURDF(str(path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE | flags,
                      physicsClientId=client)


def _dynamics(client: int, body: int, q: list[float], qd: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Mass matrix and the torques holding the body still against gravity and its own motion."""
    mass = np.array(p.calculateMassMatrix(body, q, physicsClientId=client))
    bias = np.array(p.calculateInverseDynamics(body, q, qd, [0.0] * len(q), physicsClientId=client))
    return mass, bias


@pytest.fixture
def client():
    client = connect()
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    yield client
    p.disconnect(client)


def test_merged_chain_has_the_unmerged_chains_dynamics_where_pybullets_merge_does_not(client, tmp_path):
    p.setGravity(0, -9.81, 0, physicsClientId=client)  # across the first joint's axis
    plain = _load(client, CHAIN, tmp_path / "plain.urdf")
    merged = _load(client, merge_fixed_links(CHAIN), tmp_path / "merged.urdf")
    pybullets = _load(client, CHAIN, tmp_path / "pybullet.urdf", p.URDF_MERGE_FIXED_LINKS)
    assert p.getNumJoints(plain, physicsClientId=client) == 3
    assert p.getNumJoints(merged, physicsClientId=client) == p.getNumJoints(pybullets, physicsClientId=client) == 2
    rng = np.random.default_rng(0)
    for _ in range(3):
        q, qd = list(rng.uniform(-1, 1, 2)), list(rng.uniform(-2, 2, 2))
        mass, bias = _dynamics(client, plain, q, qd)
        ours = _dynamics(client, merged, q, qd)
        # to pybullet's diagonalisation of an inertia matrix (Jacobi sweeps to a 1e-6 threshold)
        np.testing.assert_allclose(ours[0], mass, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(ours[1], bias, rtol=1e-6, atol=1e-8)
    # pybullet's merge puts the arm's own kilogram at its joint: inertia and gravity torque too low
    pybullet_mass, pybullet_bias = _dynamics(client, pybullets, q, qd)
    assert pybullet_mass[0, 0] < 0.9 * mass[0, 0]
    assert abs(pybullet_bias[0]) < 0.9 * abs(bias[0])


def test_the_loaded_robot_has_the_compiled_urdfs_dynamics(client, tmp_path):
    compiled = compile_file(DESCRIPTIONS / "pneunet3.yaml")
    plain = _load(client, compiled.urdf_text, tmp_path / "plain.urdf")
    robot = load_robot_body(client, compiled)
    dofs = [j for j in range(p.getNumJoints(plain, physicsClientId=client))
            if p.getJointInfo(plain, j, physicsClientId=client)[2] != p.JOINT_FIXED]
    assert p.getNumJoints(robot, physicsClientId=client) == len(dofs)
    rng = np.random.default_rng(1)
    q, qd = list(rng.uniform(-0.5, 0.5, len(dofs))), list(rng.uniform(-1, 1, len(dofs)))
    mass, bias = _dynamics(client, plain, q, qd)
    ours = _dynamics(client, robot, q, qd)
    # the arm links lose the collisions that can touch nothing, not mass; equal to pybullet's
    # diagonalisation of an inertia matrix (Jacobi sweeps to a 1e-6 threshold)
    np.testing.assert_allclose(ours[0], mass, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(ours[1], bias, rtol=1e-6, atol=1e-9)


def _principal(matrix: np.ndarray) -> np.ndarray:
    return np.linalg.eigvalsh(matrix)


def test_the_nearest_real_inertia_is_a_bodys_on_the_same_axes():
    rotation = ue.matrix_from_rpy((0.4, -0.2, 1.1))
    bad = rotation @ np.diag([0.002023, 0.0043, 0.007306]) @ rotation.T  # xArm 6 link3
    fixed = ue.nearest_real_inertia(bad)
    low, middle, high = _principal(fixed)
    assert high <= low + middle
    assert high == pytest.approx(low + middle, rel=1e-5)  # moved no further than needed
    excess = 0.007306 - 0.002023 - 0.0043
    np.testing.assert_allclose(_principal(fixed), np.array([0.002023, 0.0043, 0.007306]) + excess / 3 * np.array([1, 1, -1]),
                               rtol=1e-5)
    np.testing.assert_allclose(rotation.T @ fixed @ rotation, np.diag(np.diag(rotation.T @ fixed @ rotation)), atol=1e-12)
    assert ue.nearest_real_inertia(np.diag([1.0, 2.0, 3.0])) is None  # a thin plate's is kept


def test_the_xarms_bad_inertias_are_replaced_noted_and_loaded_by_pybullet(client):
    compiled = compile_file(DESCRIPTIONS / "pneunet3.yaml")
    assert [note.split(": ")[1] for note in compiled.notes] == ["link[link2].inertial.inertia",
                                                                "link[link3].inertial.inertia"]
    assert all(note.split(":")[0].endswith("xarm6_robot.urdf") and note.split(":")[1].isdigit()
               for note in compiled.notes)
    robot = load_robot_body(client, compiled)
    names = {p.getJointInfo(robot, j, physicsClientId=client)[12].decode(): j
             for j in range(p.getNumJoints(robot, physicsClientId=client))}
    for link in ("link2", "link3"):
        moments = p.getDynamicsInfo(robot, names[link], physicsClientId=client)[2]
        assert min(moments) > 1e-3  # pybullet zeroes an inertia no body has
        assert max(moments) <= sum(moments) - max(moments)
