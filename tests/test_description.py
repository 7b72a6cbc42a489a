"""Shipped descriptions compile to one tagged URDF that check_urdf, pybullet and yourdfpy accept."""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yourdfpy

from softsim.description.compiler import compile_file, write_urdf
from softsim.description.model import load_description
from softsim.description.soft_tags import read_soft_tags

DESCRIPTIONS = Path(__file__).resolve().parents[1] / "descriptions"
SHIPPED = sorted(p for p in DESCRIPTIONS.iterdir() if p.name.endswith((".yaml", ".urdf.xacro")))
EXPECTED_SOFT_JOINTS = {
    "pneunet3.yaml": 30,
    "pneunet3.urdf.xacro": 30,
    "two_finger_dh.yaml": 20,
    "four_finger_xarm6.yaml": 64,
}


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """Every shipped description compiled once and written to a temporary folder."""
    out = tmp_path_factory.mktemp("urdf")
    result = {}
    for path in SHIPPED:
        model = compile_file(path)
        result[path.name] = (model, write_urdf(model, out / f"{path.name}.urdf"))
    return result


@contextlib.contextmanager
def _quiet_stdout():
    """Silence pybullet's C-level prints on fd 1."""
    saved = os.dup(1)
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


def _load_in_pybullet(urdf_path: Path):
    import pybullet as p

    with _quiet_stdout():
        client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(urdf_path), useFixedBase=True, physicsClientId=client)
        infos = [p.getJointInfo(body, i, physicsClientId=client) for i in range(p.getNumJoints(body, physicsClientId=client))]
        movable = [info[1].decode() for info in infos if info[2] != p.JOINT_FIXED]
        masses = [p.getDynamicsInfo(body, i, physicsClientId=client)[0] for i in range(len(infos))]
        return movable, masses
    finally:
        p.disconnect(client)


def test_there_are_shipped_descriptions():
    names = {p.name for p in SHIPPED}
    assert set(EXPECTED_SOFT_JOINTS) <= names


@pytest.mark.parametrize("name", sorted(EXPECTED_SOFT_JOINTS))
def test_counts(compiled, name):
    model, _ = compiled[name]
    assert model.arm_joint_count == 6
    assert model.soft_joint_count == EXPECTED_SOFT_JOINTS[name]
    assert model.channel_count >= 1
    assert "6 movable arm joints" in model.summary()


@pytest.mark.skipif(shutil.which("check_urdf") is None, reason="check_urdf (liburdfdom-tools) not installed")
@pytest.mark.parametrize("name", sorted(EXPECTED_SOFT_JOINTS))
def test_check_urdf_accepts(compiled, name):
    _, path = compiled[name]
    run = subprocess.run(["check_urdf", str(path)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Successfully Parsed XML" in run.stdout


@pytest.mark.parametrize("name", sorted(EXPECTED_SOFT_JOINTS))
def test_pybullet_loads_with_six_arm_joints(compiled, name):
    model, path = compiled[name]
    movable, masses = _load_in_pybullet(path)
    soft_names = {t.joint_name for t in model.soft_joints}
    arm = [j for j in movable if j not in soft_names]
    assert len(arm) == 6
    assert set(movable) - set(arm) == soft_names
    assert all(m > 0 for m in masses)


@pytest.mark.parametrize("name", sorted(EXPECTED_SOFT_JOINTS))
def test_yourdfpy_loads(compiled, name):
    _, path = compiled[name]
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
    assert "palm" in robot.link_map
    assert len(robot.actuated_joint_names) == 6 + EXPECTED_SOFT_JOINTS[name]


def test_urdf_loads_from_another_folder(compiled, tmp_path, monkeypatch):
    """Mesh filenames are absolute, so the merged URDF loads from anywhere."""
    _, path = compiled["pneunet3.yaml"]
    moved = tmp_path / "elsewhere.urdf"
    moved.write_text(path.read_text())
    monkeypatch.chdir(tmp_path)
    assert "package://" not in moved.read_text()
    movable, _ = _load_in_pybullet(moved)
    assert len(movable) == 36


def test_yaml_and_xacro_routes_agree(compiled, tmp_path):
    yaml_model, yaml_path = compiled["pneunet3.yaml"]
    xacro_model, xacro_path = compiled["pneunet3.urdf.xacro"]
    assert yaml_model.soft_joints == xacro_model.soft_joints
    assert yaml_model.channels == xacro_model.channels
    assert yaml_model.arm_joint_names == xacro_model.arm_joint_names
    a = yourdfpy.URDF.load(str(yaml_path), load_meshes=False, build_scene_graph=True)
    b = yourdfpy.URDF.load(str(xacro_path), load_meshes=False, build_scene_graph=True)
    assert set(a.joint_map) == set(b.joint_map) and set(a.link_map) == set(b.link_map)
    for name in a.link_map:
        np.testing.assert_allclose(a.get_transform(name), b.get_transform(name), atol=1e-12)
        ia, ib = a.link_map[name].inertial, b.link_map[name].inertial
        if ia is None:  # the arm's bare world link
            assert ib is None
            continue
        assert ia.mass == pytest.approx(ib.mass, rel=1e-12)
        np.testing.assert_allclose(ia.inertia, ib.inertia, rtol=1e-12, atol=1e-20)


def _torsion_constant(a: float, b: float) -> float:
    a, b = max(a, b), min(a, b)
    n = np.arange(1, 4001, 2, dtype=float)
    return a * b**3 / 3 * (1 - 192 * b / (math.pi**5 * a) * np.sum(np.tanh(n * math.pi * a / (2 * b)) / n**5))


def test_tags_round_trip_to_the_formulas(compiled):
    """Tags read back from the URDF equal the beam formulas, computed here independently."""
    model, path = compiled["four_finger_xarm6.yaml"]
    joints, channels = read_soft_tags(path.read_text())
    assert tuple(joints) == model.soft_joints
    e, rho, length, n, w, t, zeta = 1.2e6, 1080.0, 0.09, 8, 0.018, 0.015, 0.15
    ds = length / n
    omega_1 = 1.8751**2 * math.sqrt(e * w * t**3 / 12 / (rho * w * t * length**4))
    expected = {"bend": e * w * t**3 / 12 / ds, "lateral": e * t * w**3 / 12 / ds}
    profile = np.array([1.2, 1.2, 1.1, 1.0, 1.0, 0.9, 0.8, 0.8])
    for tag in joints:
        assert tag.joint_name == f"{tag.finger}_s{tag.segment}_{tag.dof}"
        assert tag.stiffness == pytest.approx(expected[tag.dof], rel=1e-12)
        assert tag.damping == pytest.approx(2 * zeta / omega_1 * expected[tag.dof], rel=1e-12)
        assert tag.rest == 0.0
        if tag.dof != "bend":
            assert tag.bend_share == 0.0
        elif tag.channel == "pair_b":
            assert tag.bend_share == pytest.approx(profile[tag.segment] / profile.sum(), rel=1e-12)
        else:
            assert tag.bend_share == pytest.approx(1 / n, rel=1e-12)
    assert {c.name: c.model for c in channels} == {"pair_a": "poly2", "pair_b": "saturating"}


def test_twist_and_stretch_stiffness(tmp_path):
    path = tmp_path / "d.yaml"
    path.write_text(
        "name: d\narm: {kind: urdf, path: 'pybullet_data:xarm/xarm6_robot.urdf', flange_link: link6}\n"
        "gripper:\n  fingers: [{dofs: [stretch, twist, bend], segments: 4, joint_placement: ends,"
        " stiffness: {bend: 0.7}, damping: {coefficient: {twist: 0.003}}}]\n"
        "actuation: {channels: [{name: c, max_pressure_pa: 5.0e4, calibration: {model: poly1, parameters: [4.0e-5]}}]}\n"
    )
    model = compile_file(path)
    e, nu, w, t, ds = 1.0e6, 0.49, 0.018, 0.015, 0.1 / 4
    by = {(tag.segment, tag.dof): tag for tag in model.soft_joints}
    assert [tag.dof for tag in model.soft_joints[:3]] == ["bend", "twist", "stretch"]
    assert by[0, "bend"].stiffness == 0.7
    assert by[0, "twist"].stiffness == pytest.approx(e / (2 * (1 + nu)) * _torsion_constant(w, t) / ds, rel=1e-9)
    assert by[0, "stretch"].stiffness == pytest.approx(e * w * t / ds, rel=1e-12)
    assert by[2, "twist"].damping == 0.003
    movable, _ = _load_in_pybullet(write_urdf(model, tmp_path / "d.urdf"))
    assert len(movable) == 6 + 12


def test_finger_geometry_midpoint(compiled):
    """Joints at (i + 1/2) ds; root piece ds/2; tip at L; the finger points out of the palm, bends inward."""
    _, path = compiled["pneunet3.yaml"]
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
    palm = robot.get_transform("palm")
    root = np.linalg.inv(palm) @ robot.get_transform("f0_root")
    np.testing.assert_allclose(root[:3, 0], [0, 0, -1], atol=1e-12)  # x out of the palm face
    to_axis = -root[:2, 3] / np.linalg.norm(root[:2, 3])
    np.testing.assert_allclose(root[:2, 1], to_axis, atol=1e-12)  # y toward the gripper axis
    world_root = robot.get_transform("f0_root")
    for i in range(10):
        seg = np.linalg.inv(world_root) @ robot.get_transform(f"f0_seg{i}")
        assert seg[0, 3] == pytest.approx((i + 0.5) * 0.01, abs=1e-12)
    tip = np.linalg.inv(world_root) @ robot.get_transform("f0_tip")
    assert tip[0, 3] == pytest.approx(0.1, abs=1e-12)
    assert robot.link_map["f0_seg9"].inertial.mass == pytest.approx(1070 * 0.005 * 0.018 * 0.015)
    # a positive bend moves the tip toward +y of the root frame (inward)
    cfg = {j: (0.1 if j.startswith("f0_s") else 0.0) for j in robot.actuated_joint_names}
    robot.update_cfg(cfg)
    tip_bent = np.linalg.inv(robot.get_transform("f0_root")) @ robot.get_transform("f0_tip")
    assert tip_bent[1, 3] > 0.02


def test_description_loader_places_fingers_evenly():
    loaded = load_description(DESCRIPTIONS / "pneunet3.yaml")
    angles = sorted(math.atan2(f.root_xyz_m[1], f.root_xyz_m[0]) % (2 * math.pi) for f in loaded.fingers)
    np.testing.assert_allclose(np.diff(angles), 2 * math.pi / 3)
    assert [f.channel for f in loaded.fingers] == ["ch0", "ch1", "ch2"]


def test_dh_arm_forward_kinematics(compiled):
    """The UR5 DH arm's flange at zero joint angles is where UR5's published kinematics put it."""
    _, path = compiled["two_finger_dh.yaml"]
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
    flange = robot.get_transform("flange")
    np.testing.assert_allclose(flange[:3, 3], [-0.81725, -0.19145, -0.005491], atol=1e-6)


def test_modified_dh_matches_standard_for_same_arm(tmp_path):
    """A standard DH table rewritten in modified (Craig) form gives the same flange pose."""
    rows = [(0.0, math.pi / 2, 0.089159), (-0.425, 0.0, 0.0), (-0.39225, 0.0, 0.0),
            (0.0, math.pi / 2, 0.10915), (0.0, -math.pi / 2, 0.09465), (0.0, 0.0, 0.0823)]
    def write(name, convention, table):
        links = "".join(f"    - {{a_m: {a!r}, alpha_rad: {al!r}, d_m: {d!r}}}\n" for a, al, d in table)
        path = tmp_path / f"{name}.yaml"
        path.write_text(
            f"name: {name}\narm:\n  kind: dh\n  convention: {convention}\n  links:\n{links}"
            "gripper: {fingers: {count: 1}}\n"
            "actuation: {channels: [{name: c, max_pressure_pa: 5.0e4, calibration: {model: poly1, parameters: [4.0e-5]}}]}\n"
        )
        return write_urdf(compile_file(path), tmp_path / f"{name}.urdf")
    # modified row i: (a_{i-1}, alpha_{i-1}, d_i); the last standard row's a, alpha are zero here
    modified = [(0.0, 0.0, rows[0][2])] + [(rows[i - 1][0], rows[i - 1][1], rows[i][2]) for i in range(1, 6)]
    std = yourdfpy.URDF.load(str(write("s", "standard", rows)), load_meshes=False, build_scene_graph=True)
    mod = yourdfpy.URDF.load(str(write("m", "modified", modified)), load_meshes=False, build_scene_graph=True)
    q = {f"joint{i + 1}": 0.3 * (i + 1) for i in range(6)}
    std.update_cfg({**{j: 0.0 for j in std.actuated_joint_names}, **q})
    mod.update_cfg({**{j: 0.0 for j in mod.actuated_joint_names}, **q})
    np.testing.assert_allclose(std.get_transform("flange"), mod.get_transform("flange"), atol=1e-9)


def test_a_curvature_profile_is_the_curvature_along_the_finger_whatever_the_segments():
    """Weights are a step function over equal pieces of the finger: another segment count takes
    its mean over each of its own pieces (hand-computed), and the whole stays the whole."""
    from softsim.description.compiler import segment_weights

    profile = (1.0, 2.0, 3.0, 4.0)
    assert segment_weights(profile, 4) == profile
    assert segment_weights(profile, 8) == (1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0)
    assert segment_weights(profile, 2) == pytest.approx((1.5, 3.5))
    assert segment_weights(profile, 3) == pytest.approx((1.25, 2.5, 3.75))
    assert sum(segment_weights(profile, 7)) / 7 == pytest.approx(sum(profile) / 4)
    assert segment_weights(None, 3) == (1.0, 1.0, 1.0)


def test_a_finger_with_a_profile_can_be_cut_into_other_segments_by_the_benches(tmp_path):
    """The four-finger description's channel ch1 carries an 8-weight profile; a bench stand of
    12 segments builds (it raised an IndexError) with the profile's shape spread over them."""
    from softsim.bench.rig import FingerOverrides, finger_model
    from softsim.description.soft_tags import read_soft_tags

    model = finger_model(DESCRIPTIONS / "four_finger_xarm6.yaml", finger=1,
                         overrides=FingerOverrides(segments=12))
    shares = [t.bend_share for t in read_soft_tags(model.urdf_text)[0] if t.dof == "bend"]
    assert len(shares) == 12 and sum(shares) == pytest.approx(1.0)


def _xarm_description(tmp_path, fingers: str, channel: str) -> Path:
    path = tmp_path / "robot.yaml"
    path.write_text(
        "name: r\narm: {kind: urdf, path: 'pybullet_data:xarm/xarm6_robot.urdf', flange_link: link6}\n"
        f"gripper: {{fingers: {fingers}}}\n"
        f"actuation:\n  channels:\n    - {channel}\n"
    )
    return path


def _notes_about(model, field: str) -> list[str]:
    return [note for note in model.notes if f": {field}: " in note]


@pytest.mark.parametrize("max_pressure_pa, noted", [(60000.0, False), (90000.0, True)])
def test_a_channel_driven_past_its_calibration_data_is_noted(tmp_path, max_pressure_pa, noted):
    """pneunet_default.yaml rests on data up to 60 kPa (pressure_range_pa): more is extrapolation."""
    calibration = DESCRIPTIONS / "calibration" / "pneunet_default.yaml"
    path = _xarm_description(tmp_path, "{count: 2, template: {segments: 2}}",
                             f"{{name: c, max_pressure_pa: {max_pressure_pa}, calibration: {{file: '{calibration}'}}}}")
    notes = _notes_about(compile_file(path), "actuation.channels[0].max_pressure_pa")
    column = path.read_text().splitlines()[5].index(str(max_pressure_pa)) + 1
    assert notes == ([f"{path}:6:{column}: actuation.channels[0].max_pressure_pa: the map is extrapolated from 60 kPa to "
                      f"90 kPa: calibration file '{calibration}' was fitted to data up to 60 kPa (its "
                      "pressure_range_pa)"] if noted else [])


@pytest.mark.parametrize("segments, links", [(40, 126), (60, 186)])
def test_a_robot_past_pybullets_link_limit_is_noted_at_compile(tmp_path, segments, links):
    """check passed 3 fingers x 60 segments that every scenario then refused: the merged robot has
    one link per movable joint (6 + 180), pybullet reports at most 128."""
    from softsim.description.fixed_frames import merge_fixed_links

    path = _xarm_description(tmp_path, f"{{count: 3, template: {{segments: {segments}}}}}",
                             "{name: c, max_pressure_pa: 5.0e4, calibration: {model: poly1, parameters: [4.0e-5]}}")
    model = compile_file(path)
    notes = _notes_about(model, "document")
    if links <= 128:
        assert notes == []
        return
    assert notes == [f"{path}:1:1: document: the robot has {links} links once fixed links are merged (180 soft "
                     "joints): a scene cannot load more than 128 (pybullet reports the state of at most 128 links "
                     "per body); use fewer segments, DOFs or fingers"]
    import pybullet as p

    merged = tmp_path / "merged.urdf"
    merged.write_text(merge_fixed_links(model.urdf_text))
    with _quiet_stdout():
        client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(merged), useFixedBase=True, physicsClientId=client)
        assert p.getNumJoints(body, physicsClientId=client) == links  # what a scene counts
    finally:
        p.disconnect(client)
