"""User objects (URDF and mesh files): mass properties held to analytic answers, bad files refused
at their line:col."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import trimesh
from click.testing import CliRunner

from softsim.cli.main import cli
from softsim.errors import SoftsimError
from softsim.task.scenario import load_scenario
from softsim.world.objects import resolve_object, spawn

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
INERTIA = '<inertia ixx="{}" iyy="{}" izz="{}" ixy="0" ixz="0" iyz="0"/>'


@pytest.fixture
def physics_client():
    """A fresh DIRECT pybullet world, disconnected after the test."""
    client = p.connect(p.DIRECT)
    yield client
    p.disconnect(physicsClientId=client)


def _box_inertia(mass_kg: float, size_m) -> np.ndarray:
    """Inertia matrix (kg m^2) of a solid box about its centre."""
    x, y, z = size_m
    return mass_kg / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


def _box_link(name: str, mass_kg: float, size_m, contact: str = "") -> str:
    """A URDF link: a solid box of the given mass, centred on the link frame."""
    inertia = INERTIA.format(*np.diag(_box_inertia(mass_kg, size_m)))
    box = " ".join(str(x) for x in size_m)
    return (f'<link name="{name}">{contact}<inertial><mass value="{mass_kg}"/>{inertia}</inertial>'
            f'<collision><geometry><box size="{box}"/></geometry></collision></link>')


def _hammer_urdf(head_xyz_m=(0.0, 0.0, 0.035), joint_type: str = "fixed", head_contact: str = "") -> str:
    """A handle (0.03 x 0.03 x 0.05 m, 0.05 kg) and a head (0.05 x 0.05 x 0.02 m, 0.15 kg) on a joint."""
    xyz = " ".join(str(x) for x in head_xyz_m)
    grip = ('<contact><lateral_friction value="0.7"/><rolling_friction value="0.011"/>'
            '<spinning_friction value="0.022"/></contact>')
    return (f'<robot name="hammer">{_box_link("handle", 0.05, (0.03, 0.03, 0.05), grip)}'
            f'{_box_link("head", 0.15, (0.05, 0.05, 0.02), head_contact)}\n'
            f'<joint name="neck" type="{joint_type}"><parent link="handle"/><child link="head"/>'
            f'<origin xyz="{xyz}"/><axis xyz="0 0 1"/>'
            f'<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>')


def _write(folder: Path, name: str, text: str) -> Path:
    """Write a file (its folder made if missing) and return its path."""
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _loaded_inertia(client: int, body: int) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass (kg), centre of mass (m) and inertia matrix (kg m^2, URDF base axes) of a loaded body."""
    mass, _, diagonal, centre, orientation = p.getDynamicsInfo(body, -1, physicsClientId=client)[:5]
    rotation = np.array(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    return mass, np.array(centre), rotation @ np.diag(diagonal) @ rotation.T


# ---- URDF objects: inertia, merged links ------------------------------------------------------

def test_urdf_inertia_is_the_files(physics_client, tmp_path):
    """pybullet would use the box's bounding-box inertia (3.47e-5, 3.47e-5, 2.13e-5) instead."""
    urdf = _write(tmp_path, "tube.urdf", f'<robot name="tube"><link name="base"><inertial><mass value="0.08"/>'
                  f'{INERTIA.format(2e-5, 2e-5, 1e-5)}</inertial><collision><geometry>'
                  f'<box size="0.04 0.04 0.06"/></geometry></collision></link></robot>')
    spec = resolve_object(urdf, cache_dir=tmp_path / "cache")
    mass, _, inertia = _loaded_inertia(physics_client, spawn(physics_client, spec, (0.0, 0.0, 0.0)))
    assert mass == pytest.approx(0.08)
    assert np.diag(inertia) == pytest.approx([2e-5, 2e-5, 1e-5], rel=1e-9)
    assert spec.size_m == pytest.approx((0.04, 0.04, 0.06), abs=1e-12)
    assert spec.base_offset_m == pytest.approx((0.0, 0.0, 0.03), abs=1e-12)


@pytest.mark.parametrize("moments, message", [
    ((1e-5, 1e-5, 3e-5), "the largest must be at most the sum of the other two"),
    ((1e-5, 1e-5, 0.0), "a solid body's are all > 0"),
])
def test_an_inertia_no_body_has_is_refused_at_its_line(tmp_path, moments, message):
    urdf = _write(tmp_path, "odd.urdf", f'<robot name="odd">\n<link name="base">\n<inertial><mass value="0.08"/>'
                  f'{INERTIA.format(*moments)}</inertial>\n<collision><geometry><box size="0.04 0.04 0.06"/>'
                  f'</geometry></collision></link></robot>')
    with pytest.raises(SoftsimError, match=message) as raised:
        resolve_object(urdf, cache_dir=tmp_path / "cache")
    assert f"{urdf}:3:31: link[base].inertial.inertia: principal moments" in str(raised.value)


@pytest.mark.parametrize("head_xyz_m", [(0.0, 0.0, 0.035), (0.02, 0.0, 0.035)], ids=["in line", "offset"])
def test_fixed_links_become_one_body_with_the_combined_mass_centre_and_inertia(physics_client, tmp_path,
                                                                                head_xyz_m):
    """The offset head tilts the principal axes 51 deg, which pybullet's own merge of fixed links
    loses (it puts the combined moments on the handle's axes)."""
    spec = resolve_object(_write(tmp_path, "hammer.urdf", _hammer_urdf(head_xyz_m)), cache_dir=tmp_path / "cache")
    head = np.array(head_xyz_m)
    centre = 0.15 * head / 0.2
    inertia = sum(_box_inertia(mass, size) + mass * (offset @ offset * np.eye(3) - np.outer(offset, offset))
                  for mass, size, offset in ((0.05, (0.03, 0.03, 0.05), -centre),
                                             (0.15, (0.05, 0.05, 0.02), head - centre)))
    body = spawn(physics_client, spec, (0.0, 0.0, 0.0))
    mass, loaded_centre, loaded_inertia = _loaded_inertia(physics_client, body)
    assert p.getNumJoints(body, physicsClientId=physics_client) == 0 and spec.convex_part_count == 2
    assert spec.mass_kg == pytest.approx(0.2) and mass == pytest.approx(0.2)
    assert loaded_centre == pytest.approx(centre, abs=1e-12)
    assert loaded_inertia == pytest.approx(inertia, abs=1e-12 * np.max(inertia))
    assert spec.base_offset_m[2] == pytest.approx(0.025)   # the handle's bottom on the surface
    assert spec.size_m[2] == pytest.approx(0.07)


def test_mass_and_friction_overrides_apply_to_the_whole_object(physics_client, tmp_path):
    spec = resolve_object(_write(tmp_path, "hammer.urdf", _hammer_urdf()), cache_dir=tmp_path / "cache")
    assert (spec.lateral_friction, spec.rolling_friction, spec.spinning_friction) == pytest.approx(
        (0.7, 0.011, 0.022))   # the root link's <contact>
    body = spawn(physics_client, spec, (0.0, 0.0, 0.0), mass_kg=0.4, friction=0.9)
    info = p.getDynamicsInfo(body, -1, physicsClientId=physics_client)
    assert info[0] == pytest.approx(0.4) and info[1] == pytest.approx(0.9)
    assert p.getNumJoints(body, physicsClientId=physics_client) == 0


def test_a_movable_joint_or_a_second_friction_is_refused(tmp_path):
    with pytest.raises(SoftsimError, match=r"hinge.urdf:2:\d+: joint\[neck\].type: objects must be rigid: "
                                           "joint 'neck' is revolute"):
        resolve_object(_write(tmp_path, "hinge.urdf", _hammer_urdf(joint_type="revolute")), cache_dir=tmp_path)
    slippery = _hammer_urdf(head_contact='<contact><lateral_friction value="0.2"/></contact>')
    with pytest.raises(SoftsimError, match=r"link\[head\].contact: an object's friction is its root link 'handle'"):
        resolve_object(_write(tmp_path, "slippery.urdf", slippery), cache_dir=tmp_path)


def test_a_link_with_geometry_and_no_inertial_is_refused_an_empty_frame_link_adds_no_mass(physics_client,
                                                                                          tmp_path):
    bare = _write(tmp_path, "bare.urdf", '<robot name="bare">\n  <link name="block"><collision><geometry>'
                  '<box size="0.04 0.04 0.06"/></geometry></collision></link></robot>')
    with pytest.raises(SoftsimError, match=r"bare.urdf:2:3: link\[block\]: link 'block' has <collision> "
                                           "geometry but no <inertial>: pybullet would give it 1 kg"):
        resolve_object(bare, cache_dir=tmp_path)
    framed = _write(tmp_path, "framed.urdf", f'<robot name="framed"><link name="base_link"/>'
                    f'{_box_link("body", 0.1, (0.04, 0.04, 0.04))}<joint name="mount" type="fixed">'
                    f'<parent link="base_link"/><child link="body"/><origin xyz="0 0 0.02"/></joint></robot>')
    spec = resolve_object(framed, cache_dir=tmp_path)
    mass, centre, _ = _loaded_inertia(physics_client, spawn(physics_client, spec, (0.0, 0.0, 0.0)))
    assert spec.mass_kg == pytest.approx(0.1) and mass == pytest.approx(0.1)   # pybullet alone: 1.1 kg
    assert centre == pytest.approx((0.0, 0.0, 0.02), abs=1e-12)
    assert spec.base_offset_m == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_broken_urdfs_say_where(tmp_path):
    unclosed = _write(tmp_path, "unclosed.urdf", '<robot name="u">\n  <link name="base">\n'
                      f'    <inertial><mass value="0.1"/>{INERTIA.format(1e-5, 1e-5, 1e-5)}</inertial>\n</robot>\n')
    with pytest.raises(SoftsimError, match=r"unclosed.urdf:4:3: document: not valid XML: mismatched tag"):
        resolve_object(unclosed, cache_dir=tmp_path)
    missing = _write(tmp_path / "parts", "missing.urdf", '<robot name="m"><link name="base">\n'
                     f'<inertial><mass value="0.1"/>{INERTIA.format(1e-5, 1e-5, 1e-5)}</inertial>\n'
                     '<collision><geometry><mesh filename="sub/nothere.obj"/></geometry></collision></link></robot>')
    with pytest.raises(SoftsimError, match=r"missing.urdf:3:22: link\[base\].collision.geometry.mesh.filename: "
                                           "mesh file not found: .*parts/sub/nothere.obj"):
        resolve_object(missing, cache_dir=tmp_path)


def test_mesh_paths_are_taken_from_the_urdf_folder(tmp_path, monkeypatch):
    """A path relative to the URDF's folder, and a ROS-style package:// path (found, as pybullet
    finds it, in a folder above the URDF's), whatever the working directory."""
    (tmp_path / "pkg" / "meshes").mkdir(parents=True)
    trimesh.creation.box(extents=(0.03, 0.02, 0.01)).export(tmp_path / "pkg" / "meshes" / "plate.obj")
    monkeypatch.chdir(tmp_path / "pkg" / "meshes")
    inertial = f'<inertial><mass value="0.01"/>{INERTIA.format(1e-7, 1e-7, 1e-7)}</inertial>'
    for name, filename in (("plain.urdf", "../meshes/plate.obj"), ("ros.urdf", "package://pkg/meshes/plate.obj")):
        urdf = _write(tmp_path / "pkg" / "urdf", name, f'<robot name="p"><link name="base">{inertial}'
                      f'<collision><geometry><mesh filename="{filename}"/></geometry></collision></link></robot>')
        spec = resolve_object(urdf, cache_dir=tmp_path / "cache")
        assert spec.size_m == pytest.approx((0.03, 0.02, 0.01), abs=1e-6)


def test_a_scenario_shows_where_its_urdf_is_broken(tmp_path):
    urdf = _write(tmp_path, "unclosed.urdf", '<robot name="u">\n  <link name="base">\n</robot>\n')
    text = (SCENARIOS / "quick.yaml").read_text().replace("{object: dwarf}", f"{{object: {urdf}}}")
    text = text.replace("../descriptions/", str(SCENARIOS.parent / "descriptions") + "/")
    scenario = _write(tmp_path, "broken.yaml", text)
    with pytest.raises(SoftsimError) as raised:
        load_scenario(scenario)
    assert raised.value.field_path == "objects[0].object"
    assert f"{urdf}:3:3: document: not valid XML: mismatched tag" in raised.value.message
    result = CliRunner().invoke(cli, ["run", str(scenario), "--out", str(tmp_path / "out"), "--no-progress"])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert f"objects[0].object: {urdf}:3:3: document: not valid XML" in result.output


# ---- settings that do not apply ---------------------------------------------------------------

def test_mesh_scale_and_rest_pose_are_refused_where_they_do_not_apply(tmp_path):
    with pytest.raises(SoftsimError, match="mesh_scale does not apply to shipped object 'dwarf'"):
        resolve_object("dwarf", mesh_scale=3.0)
    with pytest.raises(SoftsimError, match="rest_rpy_rad does not apply to shipped object 'dwarf'"):
        resolve_object("dwarf", rest_rpy_rad=(0.0, 0.0, 1.0))
    with pytest.raises(SoftsimError, match="mesh_scale does not apply to a URDF object"):
        resolve_object(_write(tmp_path, "hammer.urdf", _hammer_urdf()), mesh_scale=0.5, cache_dir=tmp_path)


# ---- meshes -----------------------------------------------------------------------------------

BOX_SIZE_M = (0.04, 0.03, 0.02)


@pytest.mark.parametrize("damage", ["open top", "inverted"])
def test_a_repairable_mesh_gets_the_solids_exact_mass_properties(physics_client, tmp_path, damage):
    """Before: the open box's izz came out 75 % high and the inverted box's 3.2 % (from V-HACD hulls)."""
    box = trimesh.creation.box(extents=BOX_SIZE_M)
    if damage == "open top":
        box = trimesh.Trimesh(box.vertices, box.faces[box.face_normals[:, 2] < 0.5], process=False)
    else:
        box.invert()
    box.export(tmp_path / "box.stl")
    spec = resolve_object(tmp_path / "box.stl", mass_kg=0.05, cache_dir=tmp_path / "cache")
    mass, centre, inertia = _loaded_inertia(physics_client, spawn(physics_client, spec, (0.0, 0.0, 0.0)))
    assert mass == pytest.approx(0.05)
    assert centre == pytest.approx((0.0, 0.0, BOX_SIZE_M[2] / 2.0), abs=1e-7)
    assert inertia == pytest.approx(_box_inertia(0.05, BOX_SIZE_M), rel=1e-5, abs=1e-12)


def test_a_mesh_that_stays_open_is_refused(tmp_path):
    cylinder = trimesh.creation.cylinder(radius=0.02, height=0.07)
    trimesh.Trimesh(cylinder.vertices, cylinder.faces[6:], process=False).export(tmp_path / "holed.stl")
    with pytest.raises(SoftsimError, match="not a closed solid: 6 open edges .* would be those of a shell"):
        resolve_object(tmp_path / "holed.stl", mass_kg=0.1, cache_dir=tmp_path / "cache")
    assert not (tmp_path / "cache").exists(), "refused before V-HACD"


def test_mesh_size_limits_are_inclusive_and_say_which_way(tmp_path):
    """A 5 mm cube in float32 STL is 0.0049999999 m across: inside the 5 mm limit."""
    for edge_m in (0.005, 0.004, 3.0):
        trimesh.creation.box(extents=(edge_m,) * 3).export(tmp_path / f"cube_{edge_m}.stl")
    spec = resolve_object(tmp_path / "cube_0.005.stl", mass_kg=0.001, cache_dir=tmp_path / "cache")
    assert 0.005 * (1.0 - 1e-6) < max(spec.size_m) < 0.005
    with pytest.raises(SoftsimError, match=r"mesh is 0.004 m across after scaling by 1: too small to grasp "
                                           r"\(an object's largest extent must be 0.005-2 m") as raised:
        resolve_object(tmp_path / "cube_0.004.stl", mass_kg=0.001, cache_dir=tmp_path / "cache")
    assert "millimetres" not in str(raised.value)
    with pytest.raises(SoftsimError, match=r"mesh is 3 m across .* too big .* millimetres\? then pass "
                                           "mesh_scale=0.001"):
        resolve_object(tmp_path / "cube_3.0.stl", mass_kg=0.001, cache_dir=tmp_path / "cache")
