"""Tests of the world layer: conveyor belt, box, shipped and user objects."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest
import trimesh

from softsim.errors import SoftsimError
from softsim.world.box import Box, BoxSpec
from softsim.world.conveyor import Conveyor, ConveyorSpec
from softsim.world.mesh_import import import_mesh

from softsim.world.objects import ROLLING_FRICTION, SPINNING_FRICTION, load_library, object_pose, resolve_object, spawn

TIME_STEP_S = 1.0 / 240.0
BELT_SPEED_M_S = 0.1
LIBRARY_NAMES = ("dwarf", "tap", "rabbit", "stapler", "lion")


@pytest.fixture
def physics_client():
    """A fresh DIRECT pybullet world with gravity, disconnected after the test."""
    client = p.connect(p.DIRECT)
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
    p.setTimeStep(TIME_STEP_S, physicsClientId=client)
    yield client
    p.disconnect(physicsClientId=client)


def _step(client: int, seconds: float, conveyor: Conveyor | None = None) -> None:
    """Advance the world by a number of seconds at TIME_STEP_S."""
    for _ in range(round(seconds / TIME_STEP_S)):
        p.stepSimulation(physicsClientId=client)
        if conveyor is not None:
            conveyor.step(TIME_STEP_S)


def _ground_plane(client: int) -> int:
    """A static plane at z = 0."""
    return p.createMultiBody(0.0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client),
                             physicsClientId=client)


def _conveyor(client: int, belt_friction: float = 1.0, direction_xy=(1.0, 0.0)) -> Conveyor:
    """A 1.2 m x 0.3 m conveyor at 0.1 m/s, belt surface 0.5 m up, planned for 20 s."""
    return Conveyor(client, ConveyorSpec(length_m=1.2, width_m=0.3, height_m=0.5,
                                         belt_speed_m_s=BELT_SPEED_M_S, direction_xy=direction_xy,
                                         belt_friction=belt_friction, episode_duration_s=20.0))


def _small_box_on(client: int, position, mass_kg: float = 0.1, half_m: float = 0.02) -> int:
    """A 40 mm cube of the given mass resting at a point of a surface."""
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[half_m] * 3, physicsClientId=client)
    body = p.createMultiBody(mass_kg, shape, basePosition=[position[0], position[1], position[2] + half_m],
                             physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=0.6, physicsClientId=client)
    return body


def _tilt_deg(orientation_xyzw) -> float:
    """Angle between a body's z axis and the world z axis."""
    z_axis_z = np.asarray(p.getMatrixFromQuaternion(orientation_xyzw)).reshape(3, 3)[2, 2]
    return math.degrees(math.acos(min(1.0, z_axis_z)))


# ---- conveyor ---------------------------------------------------------------------------------

@pytest.mark.parametrize("direction_xy", [(1.0, 0.0), (0.6, 0.8)])
def test_box_on_belt_reaches_belt_speed_by_friction(physics_client, direction_xy):
    conveyor = _conveyor(physics_client, direction_xy=direction_xy)
    body = _small_box_on(physics_client, conveyor.point_at(0.2))
    _step(physics_client, 1.0, conveyor)
    velocity = np.asarray(p.getBaseVelocity(body, physicsClientId=physics_client)[0])
    assert np.linalg.norm(velocity - np.asarray(conveyor.belt_velocity_m_s)) < 1e-3
    start = np.asarray(conveyor.point_at(0.2))
    position = np.asarray(p.getBasePositionAndOrientation(body, physicsClientId=physics_client)[0])
    travelled_m = float(np.dot(position[:2] - start[:2], direction_xy))
    assert travelled_m == pytest.approx(BELT_SPEED_M_S * 1.0, abs=0.003)


def test_frictionless_belt_does_not_carry(physics_client):
    conveyor = _conveyor(physics_client, belt_friction=0.0)
    body = _small_box_on(physics_client, conveyor.point_at(0.2))
    _step(physics_client, 1.0, conveyor)
    velocity = np.asarray(p.getBaseVelocity(body, physicsClientId=physics_client)[0])
    assert np.linalg.norm(velocity[:2]) < 1e-6


def test_belt_velocity_persists_without_per_step_calls(physics_client):
    conveyor = _conveyor(physics_client)
    _step(physics_client, 1.0)
    assert p.getBaseVelocity(conveyor.belt_id, physicsClientId=physics_client)[0][0] == pytest.approx(BELT_SPEED_M_S)


def test_duck_is_carried(physics_client):
    conveyor = _conveyor(physics_client)
    duck = resolve_object("pybullet_data:duck_vhacd.urdf", rest_rpy_rad=(math.pi / 2.0, 0.0, 0.0))
    body = spawn(physics_client, duck, conveyor.point_at(0.2), yaw_rad=0.0)
    _step(physics_client, 1.5, conveyor)
    velocity = np.asarray(p.getBaseVelocity(body, physicsClientId=physics_client)[0])
    assert np.linalg.norm(velocity - np.asarray(conveyor.belt_velocity_m_s)) < 1e-3


def test_point_at_and_arrival_time(physics_client):
    conveyor = _conveyor(physics_client, direction_xy=(0.0, 1.0))
    assert conveyor.point_at(0.0) == pytest.approx((0.0, -0.6, 0.5))
    assert conveyor.point_at(1.2, lateral_m=0.1) == pytest.approx((-0.1, 0.6, 0.5))
    assert conveyor.surface_height_m == 0.5
    assert conveyor.arrival_time_s(0.1, 0.9) == pytest.approx(8.0)
    with pytest.raises(SoftsimError):
        conveyor.arrival_time_s(0.9, 0.1)
    with pytest.raises(SoftsimError):
        conveyor.point_at(1.5)


def test_scheduled_arrival_matches_simulated_object(physics_client):
    conveyor = _conveyor(physics_client)
    library = load_library()
    body = spawn(physics_client, library["dwarf"], conveyor.point_at(0.1))
    conveyor.match_belt_velocity(body)
    _step(physics_client, conveyor.arrival_time_s(0.1, 0.5), conveyor)
    position, _ = object_pose(physics_client, body)
    assert position[0] == pytest.approx(conveyor.point_at(0.5)[0], abs=0.002)


def test_plate_pulls_back_when_empty_and_refuses_when_loaded(physics_client):
    conveyor = Conveyor(physics_client, ConveyorSpec(length_m=0.6, width_m=0.3, height_m=0.3,
                                                     belt_speed_m_s=0.5, episode_duration_s=0.5))
    _step(physics_client, 0.6, conveyor)
    assert conveyor.travel_left_m > 0.0
    _small_box_on(physics_client, conveyor.point_at(0.3))
    with pytest.raises(SoftsimError, match="ran out"):
        _step(physics_client, 0.6, conveyor)


def test_bad_conveyor_input():
    with pytest.raises(SoftsimError):
        ConveyorSpec(length_m=1.0, width_m=0.3, height_m=0.5, belt_speed_m_s=-0.1)
    with pytest.raises(SoftsimError):
        ConveyorSpec(length_m=1.0, width_m=0.3, height_m=0.5, belt_speed_m_s=0.1, direction_xy=(1.0, 1.0))


# ---- box --------------------------------------------------------------------------------------

def test_box_contains(physics_client):
    box = Box(physics_client, BoxSpec(inner_size_m=(0.2, 0.1, 0.08), position_m=(0.5, 0.2, 0.0),
                                      yaw_rad=math.pi / 2.0))
    assert box.contains((0.5, 0.2, 0.04))
    assert box.contains((0.5 + 0.04, 0.2 + 0.09, 0.04))
    assert not box.contains((0.5 + 0.09, 0.2, 0.04))
    assert not box.contains((0.5, 0.2, 0.1))
    assert not box.contains((0.5, 0.2 + 0.09, 0.04), margin_m=0.02)
    low, high = box.inner_aabb
    assert low == pytest.approx((0.45, 0.1, 0.0))
    assert high == pytest.approx((0.55, 0.3, 0.08))


def test_objects_dropped_into_box_stay_inside(physics_client):
    _ground_plane(physics_client)
    box = Box(physics_client, BoxSpec(inner_size_m=(0.3, 0.3, 0.12), position_m=(0.0, 0.0, 0.005)))
    library = load_library()
    bodies = [spawn(physics_client, library[name], (x, y, 0.06 + 0.13 * index), yaw_rad=index)
              for index, (name, x, y) in enumerate(
                  [("dwarf", -0.07, -0.07), ("tap", 0.07, -0.07), ("rabbit", -0.07, 0.07),
                   ("stapler", 0.07, 0.07), ("lion", 0.0, 0.0)])]
    _step(physics_client, 3.0)
    for body in bodies:
        position, _ = p.getBasePositionAndOrientation(body, physicsClientId=physics_client)
        assert box.contains(position)


# ---- shipped objects --------------------------------------------------------------------------

def test_library_has_the_five_paper_objects():
    assert set(load_library()) == set(LIBRARY_NAMES)


@pytest.mark.parametrize("name", LIBRARY_NAMES)
def test_shipped_object_is_real_sized_and_rests_stably(physics_client, name):
    spec = load_library()[name]
    assert 0.050 <= max(spec.size_m) <= 0.120
    assert 0.030 <= spec.mass_kg <= 0.300
    assert 0.0 < spec.grasp_height_m < spec.height_m
    _ground_plane(physics_client)
    body = spawn(physics_client, spec, (0.0, 0.0, 0.0), yaw_rad=0.4)
    assert len(p.getCollisionShapeData(body, -1, physicsClientId=physics_client)) == spec.convex_part_count > 1
    assert p.getDynamicsInfo(body, -1, physicsClientId=physics_client)[0] == pytest.approx(spec.mass_kg)
    _step(physics_client, 2.0)
    linear, angular = p.getBaseVelocity(body, physicsClientId=physics_client)
    assert np.linalg.norm(linear) < 1e-3 and np.linalg.norm(angular) < 1e-2
    position, orientation = object_pose(physics_client, body)
    assert _tilt_deg(orientation) < 2.0
    assert abs(position[2]) < 0.003
    assert np.linalg.norm(position[:2]) < 0.003


def test_spawn_overrides_mass_and_friction(physics_client):
    spec = load_library()["lion"]
    body = spawn(physics_client, spec, (0.0, 0.0, 0.0), mass_kg=2.0 * spec.mass_kg, friction=0.9)
    default_body = spawn(physics_client, spec, (0.3, 0.0, 0.0))
    info = p.getDynamicsInfo(body, -1, physicsClientId=physics_client)
    default_info = p.getDynamicsInfo(default_body, -1, physicsClientId=physics_client)
    assert info[0] == pytest.approx(2.0 * spec.mass_kg)
    assert info[1] == pytest.approx(0.9)
    assert np.asarray(info[2]) == pytest.approx(2.0 * np.asarray(default_info[2]))


# ---- user objects -----------------------------------------------------------------------------

def _l_shaped_mesh(path) -> None:
    """Write a small non-convex L-shaped block (60 x 40 x 30 mm) as an OBJ file."""
    leg = trimesh.creation.box(extents=(0.06, 0.02, 0.03))
    leg.apply_translation((0.0, -0.01, 0.0))
    foot = trimesh.creation.box(extents=(0.02, 0.04, 0.03))
    foot.apply_translation((0.02, 0.0, 0.0))
    trimesh.boolean.union([leg, foot], engine="manifold").export(path)


def test_user_mesh_is_decomposed_cached_and_spawns(physics_client, tmp_path):
    mesh_path = tmp_path / "bracket.obj"
    _l_shaped_mesh(mesh_path)
    cache_dir = tmp_path / "cache"
    first = import_mesh(mesh_path, 0.05, 0.6, SPINNING_FRICTION, ROLLING_FRICTION, cache_dir=cache_dir)
    second = import_mesh(mesh_path, 0.05, 0.6, SPINNING_FRICTION, ROLLING_FRICTION, cache_dir=cache_dir)
    assert not first.cache_hit and second.cache_hit and second.vhacd_time_s == 0.0
    assert first.urdf_path == second.urdf_path and first.convex_part_count > 1
    spec = resolve_object(mesh_path, mass_kg=0.05, friction=0.6, cache_dir=cache_dir)
    assert spec.urdf_path == first.urdf_path
    assert spec.size_m == pytest.approx((0.06, 0.04, 0.03), abs=1e-6)
    _ground_plane(physics_client)
    body = spawn(physics_client, spec, (0.0, 0.0, 0.0))
    _step(physics_client, 1.0)
    assert p.getDynamicsInfo(body, -1, physicsClientId=physics_client)[0] == pytest.approx(0.05)
    assert np.linalg.norm(p.getBaseVelocity(body, physicsClientId=physics_client)[0]) < 1e-3


def test_cache_dir_from_environment(tmp_path, monkeypatch):
    mesh_path = tmp_path / "bracket.stl"
    _l_shaped_mesh(mesh_path)
    monkeypatch.setenv("SOFTSIM_CACHE_DIR", str(tmp_path / "env_cache"))
    spec = resolve_object(mesh_path, mass_kg=0.05)
    assert (tmp_path / "env_cache") in spec.urdf_path.parents


def test_vhacd_keeps_stdout_clean(tmp_path, capfd):
    mesh_path = tmp_path / "bracket.obj"
    _l_shaped_mesh(mesh_path)
    import_mesh(mesh_path, 0.05, 0.6, 0.001, 0.0001, cache_dir=tmp_path / "cache")
    assert capfd.readouterr().out == ""


# ---- bad input --------------------------------------------------------------------------------

def test_unknown_object_name():
    with pytest.raises(SoftsimError, match="unknown object 'unicorn'"):
        resolve_object("unicorn")


def test_missing_files(tmp_path):
    with pytest.raises(SoftsimError, match="not found"):
        resolve_object(tmp_path / "missing.urdf")
    with pytest.raises(SoftsimError, match="not found"):
        resolve_object(tmp_path / "missing.stl", mass_kg=0.1)


def test_bad_mass_and_friction(physics_client):
    with pytest.raises(SoftsimError, match="mass"):
        resolve_object("dwarf", mass_kg=-0.1)
    with pytest.raises(SoftsimError, match="friction"):
        resolve_object("dwarf", friction=-1.0)
    with pytest.raises(SoftsimError, match="mass"):
        spawn(physics_client, load_library()["tap"], (0.0, 0.0, 0.0), mass_kg=0.0)


def test_bad_meshes(tmp_path):
    mesh_path = tmp_path / "bracket.obj"
    _l_shaped_mesh(mesh_path)
    with pytest.raises(SoftsimError, match="needs its mass"):
        resolve_object(mesh_path)
    with pytest.raises(SoftsimError, match="millimetres"):
        resolve_object(mesh_path, mass_kg=0.1, mesh_scale=1000.0, cache_dir=tmp_path)
    garbage = tmp_path / "garbage.obj"
    garbage.write_text("this is not a mesh\n")
    with pytest.raises(SoftsimError):
        resolve_object(garbage, mass_kg=0.1, cache_dir=tmp_path)


def test_a_flat_mesh_is_refused_before_vhacd(tmp_path):
    """V-HACD never returns on a single sheet: a triangle, and a tilted square, are refused."""
    triangle = tmp_path / "triangle.obj"
    triangle.write_text("v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n")
    tilted = tmp_path / "tilted.obj"
    tilted.write_text("v 0 0 0\nv 0.05 0 0.05\nv 0 0.05 0\nv 0.05 0.05 0.05\nf 1 2 3\nf 2 4 3\n")
    for sheet in (triangle, tilted):
        with pytest.raises(SoftsimError, match="encloses no volume"):
            resolve_object(sheet, mass_kg=0.1, cache_dir=tmp_path)
    assert not any(tmp_path.glob("*/summary.json")), "nothing cached"


L_SHAPE_URDF = """<robot name="l_shape"><link name="base">
  <inertial><origin xyz="0.01 0 0.01"/><mass value="0.1"/>
    <inertia ixx="2e-5" iyy="3e-5" izz="2e-5" ixy="0" ixz="5e-6" iyz="0"/></inertial>
  <collision><origin xyz="0.03 0 0.005"/><geometry><box size="0.06 0.03 0.01"/></geometry></collision>
  <collision><origin xyz="0.005 0 0.025"/><geometry><box size="0.01 0.03 0.05"/></geometry></collision>
  <collision><origin xyz="0.03 0 0.06"/><geometry><sphere radius="0.008"/></geometry></collision>
</link></robot>"""


def test_collision_hull_finds_the_lowest_point_where_the_aabb_of_a_tilted_compound_does_not(physics_client, tmp_path):
    from softsim.world.objects import collision_hull

    urdf = tmp_path / "l_shape.urdf"
    urdf.write_text(L_SHAPE_URDF)
    position, orientation = (0.1, -0.2, 0.5), p.getQuaternionFromEuler([0.4, -0.7, 0.3])
    body = p.loadURDF(str(urdf), position, orientation, flags=p.URDF_USE_INERTIA_FROM_FILE,
                      physicsClientId=physics_client)
    rotation = np.array(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) / 2.0
    boxes = [((0.03, 0, 0.005), (0.06, 0.03, 0.01)), ((0.005, 0, 0.025), (0.01, 0.03, 0.05))]
    exact = min(min(position[2] + (rotation @ (np.add(centre, corners * size).T))[2]) for centre, size in boxes)
    exact = min(exact, position[2] + (rotation @ np.array([0.03, 0, 0.06]))[2] - 0.008)   # the sphere
    hull = collision_hull(physics_client, body)
    com_position, com_orientation = p.getBasePositionAndOrientation(body, physicsClientId=physics_client)
    assert hull.lowest_z(com_position, com_orientation) == pytest.approx(exact, abs=1e-9)
    assert p.getAABB(body, -1, physicsClientId=physics_client)[0][2] < exact - 0.002   # why the hull is needed


def test_a_user_urdf_rests_on_its_exact_lowest_point(physics_client, tmp_path):
    """The L shape's product of inertia tilts its principal axes, and pybullet's AABB turns with
    them (31 mm too low at rest): the size and footprint come from the exact collision geometry."""
    from softsim.world.objects import collision_hull

    urdf = tmp_path / "l_shape.urdf"
    urdf.write_text(L_SHAPE_URDF)
    spec = resolve_object(urdf, cache_dir=tmp_path / "cache")
    assert spec.size_m == pytest.approx((0.06, 0.03, 0.068), abs=1e-9)
    assert spec.base_offset_m == pytest.approx((-0.03, 0.0, 0.0), abs=1e-9)
    body = spawn(physics_client, spec, (0.1, 0.2, 0.3), yaw_rad=0.7)
    pose = p.getBasePositionAndOrientation(body, physicsClientId=physics_client)
    assert collision_hull(physics_client, body).lowest_z(*pose) == pytest.approx(0.3, abs=1e-9)
