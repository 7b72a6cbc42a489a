"""Objects to pick: the five shipped ones, any user URDF or mesh, and spawning them into a world.

An ``ObjectSpec`` says everything the task layer needs to know about an object without loading it:
where its URDF is, its mass and friction, its size, how it rests and at what height above the
support a pinch should close. ``spawn`` places the object so that it rests on a surface at the
given point: ``position`` is the point of the supporting surface under the centre of the object's
footprint, so an object spawned at ``conveyor.point_at(...)`` sits on the belt with no drop.

Names accepted by ``resolve_object``: ``dwarf``, ``tap``, ``rabbit``, ``stapler``, ``lion``; a path to
a ``.urdf``; ``pybullet_data:<file>.urdf`` for a file shipped with pybullet; or a path to an
``.obj``/``.stl`` mesh (z-up, metres unless ``mesh_scale`` says otherwise) together with its mass.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import pybullet as p
import pybullet_data

from softsim.errors import Location, SoftsimError
from softsim.physics.engine import connect
from softsim.quiet_output import STDOUT_FD, silenced
from softsim.world.rigid_urdf import rigid_urdf

LIBRARY_DIR = Path(__file__).resolve().parent.parent / "data" / "objects"
"""Where the shipped objects live: one folder per object with its URDF, meshes and spec.json
(built by ``softsim.world.object_library``)."""

SPINNING_FRICTION = 0.001
"""pybullet's torsional friction (N m per N of normal force), a small value that only damps
numerical creep about a contact normal; a solver setting, not material data."""
ROLLING_FRICTION = 0.0
"""Rolling resistance is off: the shipped objects rest on faces and do not roll, and any nonzero
value adds two constraint rows to every contact (about a quarter of pybullet's step in a
default trial, docs/speed.md)."""

PYBULLET_DATA_PREFIX = "pybullet_data:"
"""Prefix naming a file inside pybullet's own data directory."""

USER_GRASP_HEIGHT_FRACTION = 0.5
"""For user objects, a pinch is aimed at half the object's height (no better knowledge)."""

DEFAULT_USER_LATERAL_FRICTION = 0.65
"""Lateral friction given to a user mesh when none is stated: that of printed PLA on rubber."""

@dataclass(frozen=True)
class ObjectSpec:
    """An object ready to spawn: its model file, physical parameters and resting geometry (SI units)."""

    name: str
    urdf_path: Path
    mass_kg: float
    lateral_friction: float
    """Coulomb coefficient of the object's surface; pybullet multiplies it by the other body's."""
    spinning_friction: float
    rolling_friction: float
    size_m: tuple[float, float, float]
    """Axis-aligned extents (x, y, z) of the object in its rest pose, yaw 0."""
    grasp_height_m: float
    """Height above the supporting surface of a good pinch region."""
    convex_part_count: int
    """Convex collision parts (for a URDF: collision elements; a compound mesh counts once)."""
    source_notes: str
    rest_orientation_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    """Orientation of the URDF base when the object rests naturally, before any yaw."""
    base_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """URDF base position relative to the rest point (footprint centre on the support), yaw 0."""

    @property
    def height_m(self) -> float:
        """Height of the object in its rest pose."""
        return self.size_m[2]


def load_library(library_dir: Path = LIBRARY_DIR) -> dict[str, ObjectSpec]:
    """The five shipped objects (dwarf, tap, rabbit, stapler, lion) by name, read from their spec.json."""
    specs = {}
    for spec_path in sorted(library_dir.glob("*/spec.json")):
        record = json.loads(spec_path.read_text())
        specs[record["name"]] = ObjectSpec(
            name=record["name"],
            urdf_path=spec_path.parent / record["urdf"],
            mass_kg=record["mass_kg"],
            lateral_friction=record["lateral_friction"],
            spinning_friction=record["spinning_friction"],
            rolling_friction=record["rolling_friction"],
            size_m=tuple(record["size_m"]),
            grasp_height_m=record["grasp_height_m"],
            convex_part_count=record["convex_part_count"],
            source_notes=(f"{record['description']}; {record['shape_source']}; material "
                          f"{record['material']}, {record['density_kg_m3']:g} kg/m3; "
                          f"{record['material_source']}"),
        )
    if not specs:
        raise SoftsimError(f"no shipped objects found in {library_dir}; run tools/make_objects.py",
                           Location(file=library_dir))
    return specs


def resolve_object(name_or_path: str | Path, mass_kg: float | None = None, friction: float | None = None,
                   cache_dir: Path | None = None, mesh_scale: float = 1.0,
                   rest_rpy_rad: Sequence[float] = (0.0, 0.0, 0.0)) -> ObjectSpec:
    """Turn an object name, URDF path or mesh path into an ObjectSpec, overriding mass and friction if given.

    ``rest_rpy_rad`` is the orientation in which a user URDF or mesh rests naturally (e.g. (pi/2, 0,
    0) for pybullet's y-up duck); shipped objects already rest in the identity orientation.
    ``mesh_scale`` applies to meshes only. A user URDF is merged into one rigid link
    (``rigid_urdf``); meshes are decomposed into convex parts (``mesh_import.import_mesh``);
    both are cached in ``cache_dir`` (default ``object_cache.default_cache_dir``).
    """
    _check_mass_and_friction(mass_kg, friction)
    text = str(name_or_path)
    library = load_library()
    if text in library:
        _refuse_unused(f"shipped object '{text}', which has its own rest pose and size",
                       rest_rpy_rad=tuple(rest_rpy_rad) != (0.0, 0.0, 0.0), mesh_scale=mesh_scale != 1.0)
        return _with_overrides(library[text], mass_kg, friction)
    if text.startswith(PYBULLET_DATA_PREFIX):
        path = Path(pybullet_data.getDataPath()) / text[len(PYBULLET_DATA_PREFIX):]
    else:
        path = Path(text).expanduser()
    suffix = path.suffix.lower()
    if suffix not in (".urdf", ".obj", ".stl"):
        raise SoftsimError(
            f"unknown object '{text}': expected one of {', '.join(sorted(library))}, a .urdf, "
            f".obj or .stl path, or {PYBULLET_DATA_PREFIX}<file>.urdf", field_path="object")
    if not path.is_file():
        raise SoftsimError(f"object file not found: {path}", Location(file=path), "object")
    if suffix == ".urdf":
        _refuse_unused("a URDF object (scale its meshes with their <mesh scale>)", mesh_scale=mesh_scale != 1.0)
        try:
            spec = _probe_urdf(path, rest_rpy_rad, cache_dir)
        except SoftsimError as error:
            # a scenario reports this at its object field with the message alone: keep the
            # URDF's file:line:col in the message
            raise SoftsimError(str(error), field_path="object") from None
        return _with_overrides(spec, mass_kg, friction)
    if mass_kg is None:
        raise SoftsimError("a mesh object needs its mass (mass_kg)", Location(file=path), "mass_kg")
    lateral_friction = DEFAULT_USER_LATERAL_FRICTION if friction is None else friction
    from softsim.world.mesh_import import import_mesh  # trimesh and V-HACD only for user meshes

    imported = import_mesh(path, mass_kg, lateral_friction, SPINNING_FRICTION, ROLLING_FRICTION,
                           mesh_scale=mesh_scale, cache_dir=cache_dir,
                           rest_rpy_rad=tuple(float(angle) for angle in rest_rpy_rad))
    friction_note = "given" if friction is not None else "default (printed PLA on rubber)"
    return ObjectSpec(
        name=imported.urdf_path.stem,
        urdf_path=imported.urdf_path,
        mass_kg=mass_kg,
        lateral_friction=lateral_friction,
        spinning_friction=SPINNING_FRICTION,
        rolling_friction=ROLLING_FRICTION,
        size_m=imported.size_m,
        grasp_height_m=USER_GRASP_HEIGHT_FRACTION * imported.size_m[2],
        convex_part_count=imported.convex_part_count,
        source_notes=(f"user mesh {path} (scale {mesh_scale:g}), {imported.convex_part_count} "
                      f"V-HACD parts; mass given; friction {friction_note}"),
    )


def spawn(physics_client: int, spec: ObjectSpec, position: Sequence[float], yaw_rad: float = 0.0,
          mass_kg: float | None = None, friction: float | None = None) -> int:
    """Load an object so that it rests at ``position`` (a point on the support surface) turned by yaw_rad.

    Sets mass (inertia scaled with it), lateral, spinning and rolling friction; returns the body id.
    """
    _check_mass_and_friction(mass_kg, friction)
    spec = _with_overrides(spec, mass_kg, friction)
    cos_yaw, sin_yaw = math.cos(yaw_rad), math.sin(yaw_rad)
    dx, dy, dz = spec.base_offset_m
    base_position = (position[0] + cos_yaw * dx - sin_yaw * dy,
                     position[1] + sin_yaw * dx + cos_yaw * dy,
                     position[2] + dz)
    yaw_quaternion = (0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0))
    _, orientation = p.multiplyTransforms((0, 0, 0), yaw_quaternion, (0, 0, 0),
                                          spec.rest_orientation_xyzw, physicsClientId=physics_client)
    try:
        with silenced(STDOUT_FD):
            body_id = p.loadURDF(str(spec.urdf_path), base_position, orientation,
                                 flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=physics_client)
    except p.error as error:
        raise SoftsimError(f"pybullet cannot load {spec.urdf_path}: {error}",
                           Location(file=spec.urdf_path)) from error
    loaded_mass_kg, _, loaded_inertia, *_ = p.getDynamicsInfo(body_id, -1, physicsClientId=physics_client)
    mass_ratio = spec.mass_kg / loaded_mass_kg if loaded_mass_kg > 0.0 else 1.0
    p.changeDynamics(body_id, -1, mass=spec.mass_kg,
                     localInertiaDiagonal=[mass_ratio * value for value in loaded_inertia],
                     lateralFriction=spec.lateral_friction, spinningFriction=spec.spinning_friction,
                     rollingFriction=spec.rolling_friction, physicsClientId=physics_client)
    return body_id


@dataclass(frozen=True)
class CollisionHull:
    """The base link's collision geometry as points and spheres whose convex hull it is, in
    pybullet's base frame (the principal inertial frame, m): mesh and hull vertices, box corners,
    capsule end spheres. Its lowest point is exact at any orientation, where pybullet's AABB of a
    compound is the box of its children's boxes turned with the body (up to 11 mm low for a tilted
    dwarf, 35 mm for an L-shaped part)."""

    points: np.ndarray
    """(N, 3) vertices."""
    sphere_centres: np.ndarray
    """(M, 3) centres of the spheres (and capsule ends)."""
    sphere_radii: np.ndarray
    """(M,) their radii."""

    def lowest_z(self, position: Sequence[float], orientation_xyzw: Sequence[float]) -> float:
        """World height (m) of the lowest point with the base frame at this pose."""
        x, y, z, w = orientation_xyzw
        # third row of the rotation matrix: the world z of each base-frame axis
        up = np.array([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)])
        return position[2] + self._lowest_along(up)

    def bounds_m(self, position: Sequence[float],
                 orientation_xyzw: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Exact world axis-aligned box (lowest and highest corner, m) with the base frame at this pose."""
        rows = np.array(p.getMatrixFromQuaternion(orientation_xyzw)).reshape(3, 3)
        low = np.array([position[axis] + self._lowest_along(rows[axis]) for axis in range(3)])
        high = np.array([position[axis] - self._lowest_along(-rows[axis]) for axis in range(3)])
        return low, high

    def _lowest_along(self, direction: np.ndarray) -> float:
        """Least coordinate (m) of the geometry along a unit direction given in the base frame."""
        lowest = np.inf
        if len(self.points):
            lowest = float(np.min(self.points @ direction))
        if len(self.sphere_radii):
            lowest = min(lowest, float(np.min(self.sphere_centres @ direction - self.sphere_radii)))
        return lowest


def collision_hull(physics_client: int, body_id: int) -> CollisionHull:
    """The base link's :class:`CollisionHull`, read from pybullet (meshes, boxes, spheres, capsules;
    a true cylinder, which only ``createCollisionShape`` makes, by 64 points on each rim)."""
    with silenced(STDOUT_FD):  # pybullet prints a line for every shape that is not a mesh
        _, mesh_vertices = p.getMeshData(body_id, -1, physicsClientId=physics_client)
    points = [np.asarray(mesh_vertices, dtype=float).reshape(-1, 3)]
    centres, radii = [], []
    for shape in p.getCollisionShapeData(body_id, -1, physicsClientId=physics_client):
        kind, dimensions, position, orientation = shape[2], shape[3], shape[5], shape[6]
        rotation = np.array(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        if kind == p.GEOM_BOX:
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
            points.append(position + (corners * np.asarray(dimensions) / 2.0) @ rotation.T)
        elif kind == p.GEOM_SPHERE:
            centres.append(position)
            radii.append(dimensions[0])
        elif kind in (p.GEOM_CAPSULE, p.GEOM_CYLINDER):
            length_m, radius_m = dimensions[0], dimensions[1]
            ends = position + np.outer((-length_m / 2.0, length_m / 2.0), rotation[:, 2])
            if kind == p.GEOM_CAPSULE:
                centres += list(ends)
                radii += [radius_m, radius_m]
            else:
                angles = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
                rim = radius_m * (np.outer(np.cos(angles), rotation[:, 0]) + np.outer(np.sin(angles), rotation[:, 1]))
                points += [ends[0] + rim, ends[1] + rim]
    return CollisionHull(np.vstack(points), np.array(centres, dtype=float).reshape(-1, 3), np.array(radii, dtype=float))


def object_pose(physics_client: int, body_id: int) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """Pose (position m, quaternion xyzw) of an object's URDF base frame, the frame its spec describes.

    pybullet's getBasePositionAndOrientation reports the principal inertial frame (centre of mass,
    principal axes); this undoes that offset. At rest the frame's origin is on the support surface
    under the footprint centre (for objects with a zero base_offset_m, such as the shipped ones).
    """
    com_position, com_orientation = p.getBasePositionAndOrientation(body_id, physicsClientId=physics_client)
    inertial_position, inertial_orientation = p.getDynamicsInfo(body_id, -1, physicsClientId=physics_client)[3:5]
    inverse_position, inverse_orientation = p.invertTransform(inertial_position, inertial_orientation,
                                                              physicsClientId=physics_client)
    position, orientation = p.multiplyTransforms(com_position, com_orientation, inverse_position,
                                                 inverse_orientation, physicsClientId=physics_client)
    return tuple(position), tuple(orientation)


def _check_mass_and_friction(mass_kg: float | None, friction: float | None) -> None:
    """Reject a non-positive mass or a negative friction coefficient."""
    if mass_kg is not None and not (math.isfinite(mass_kg) and mass_kg > 0.0):
        raise SoftsimError(f"mass must be a positive number of kg, got {mass_kg}", field_path="mass_kg")
    if friction is not None and not (math.isfinite(friction) and friction >= 0.0):
        raise SoftsimError(f"friction must be a non-negative coefficient, got {friction}",
                           field_path="friction")


def _with_overrides(spec: ObjectSpec, mass_kg: float | None, friction: float | None) -> ObjectSpec:
    """The spec with mass and lateral friction replaced where given."""
    changes = {}
    if mass_kg is not None:
        changes["mass_kg"] = mass_kg
    if friction is not None:
        changes["lateral_friction"] = friction
    return dataclasses.replace(spec, **changes) if changes else spec


def _refuse_unused(what: str, **given: bool) -> None:
    """Refuse a setting this kind of object does not use (``given``: field name -> whether it was
    set), rather than ignore it silently."""
    for field_path, is_given in given.items():
        if is_given:
            raise SoftsimError(f"{field_path} does not apply to {what}", field_path=field_path)


def _probe_urdf(urdf_path: Path, rest_rpy_rad: Sequence[float], cache_dir: Path | None) -> ObjectSpec:
    """Merge a user URDF into one rigid link and load that in a private DIRECT client to read its
    mass, friction, size and footprint (from its exact collision geometry)."""
    rigid_path = rigid_urdf(urdf_path, cache_dir)
    rest_orientation = tuple(p.getQuaternionFromEuler(list(rest_rpy_rad)))
    probe_client = connect()
    try:
        try:
            with silenced(STDOUT_FD):
                body_id = p.loadURDF(str(rigid_path), (0, 0, 0), rest_orientation,
                                     flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=probe_client)
        except p.error as error:
            raise SoftsimError(f"pybullet cannot load this URDF: {error}", Location(file=urdf_path)) from error
        info = p.getDynamicsInfo(body_id, -1, physicsClientId=probe_client)
        part_count = len(p.getCollisionShapeData(body_id, -1, physicsClientId=probe_client))
        pose = p.getBasePositionAndOrientation(body_id, physicsClientId=probe_client)
        low, high = collision_hull(probe_client, body_id).bounds_m(*pose)
    finally:
        p.disconnect(physicsClientId=probe_client)
    size_m = tuple(float(x) for x in high - low)
    return ObjectSpec(
        name=urdf_path.stem,
        urdf_path=rigid_path,
        mass_kg=info[0],
        lateral_friction=info[1],
        spinning_friction=info[7],
        rolling_friction=info[6],
        size_m=size_m,
        grasp_height_m=USER_GRASP_HEIGHT_FRACTION * size_m[2],
        convex_part_count=part_count,
        source_notes=(f"user URDF {urdf_path}, merged into one rigid link ({rigid_path}); mass, "
                      "inertia and friction from the file unless overridden"),
        rest_orientation_xyzw=rest_orientation,
        base_offset_m=(-float(low[0] + high[0]) / 2.0, -float(low[1] + high[1]) / 2.0, -float(low[2])),
    )
