"""Turn a triangle mesh into a pybullet-ready object: convex parts, mass properties and a URDF.

Two users: the object generator (``object_library``), which builds the shipped objects, and
``objects.resolve_object``, which imports a user's OBJ/STL file on the fly. A user mesh is split into
convex hulls by pybullet's V-HACD (``p.vhacd``) and the result is cached on disk, keyed by a hash
of the file's bytes and every parameter that changes the output; a second import of the same file
with the same parameters reads the cache and does not run V-HACD again.

Every object URDF written here has the same layout: the base frame sits at the centre of the
object's footprint with z = 0 at its lowest point, so the object rests on a plane at z = 0 in the
identity orientation; one ``<collision>`` element per convex part (so pybullet's
``getCollisionShapeData`` counts the parts); the inertial block holds the mass, the centre of mass
and the principal inertia (with its rotation), to be loaded with ``URDF_USE_INERTIA_FROM_FILE``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import pybullet as p
import trimesh
from scipy.spatial.transform import Rotation

from softsim.errors import Location, SoftsimError
from softsim.quiet_output import STDOUT_FD, silenced
from softsim.world.object_cache import cache_entry

CACHE_FORMAT_VERSION = 2
"""Bumped whenever the cached output changes, so stale cache entries are not reused (2: an open
mesh is repaired or refused, where 1 gave it the inertia of its V-HACD hulls)."""

MIN_OBJECT_EXTENT_M = 0.005
MAX_OBJECT_EXTENT_M = 2.0
"""Range of an imported object's largest extent: below it there is nothing to grasp, above it the
mesh units are wrong."""
EXTENT_TOLERANCE = 1e-6
"""Relative slack of that range, so that a 5 mm part stored in float32 (0.0049999999 m) passes."""
MIN_OBJECT_VOLUME_M3 = 1e-9
"""Least convex-hull volume (1 mm^3) of an object mesh: below it the mesh is a sheet or a line."""


@dataclass(frozen=True)
class VhacdSettings:
    """The V-HACD parameters softsim passes to ``p.vhacd`` (pybullet's names and meanings)."""

    resolution: int = 100_000
    """Voxels used to discretise the mesh; more is finer and slower."""
    concavity: float = 0.0025
    """Largest allowed concavity of a part (relative to the mesh size)."""
    max_vertices_per_hull: int = 64
    min_volume_per_hull: float = 0.0001
    """Smallest part volume (relative); smaller parts are merged away."""


@dataclass(frozen=True)
class MassProperties:
    """Mass, centre of mass and principal inertia of a rigid body, in its own frame."""

    mass_kg: float
    centre_of_mass_m: tuple[float, float, float]
    principal_inertia_kg_m2: tuple[float, float, float]
    principal_axes_rpy_rad: tuple[float, float, float]
    """URDF roll-pitch-yaw of the principal axes frame relative to the body frame."""


@dataclass(frozen=True)
class ImportedMesh:
    """The outcome of importing a user mesh: the URDF written in the cache and how it was made."""

    urdf_path: Path
    convex_part_count: int
    size_m: tuple[float, float, float]
    """Axis-aligned extents of the object in its rest frame."""
    cache_hit: bool
    """True when the cached decomposition was reused and V-HACD did not run."""
    vhacd_time_s: float
    """Wall-clock time of the V-HACD run (0.0 on a cache hit)."""


def run_vhacd(mesh: trimesh.Trimesh, settings: VhacdSettings = VhacdSettings()) -> list[trimesh.Trimesh]:
    """Split a mesh into convex hulls with pybullet's V-HACD and return the hulls (same units as the mesh)."""
    with tempfile.TemporaryDirectory(prefix="softsim_vhacd_") as work_dir:
        source_path = Path(work_dir) / "source.obj"
        result_path = Path(work_dir) / "parts.obj"
        log_path = Path(work_dir) / "vhacd.log"
        source_path.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=False,
                                                              include_texture=False))
        with silenced(STDOUT_FD):
            p.vhacd(str(source_path), str(result_path), str(log_path),
                    resolution=settings.resolution, concavity=settings.concavity,
                    maxNumVerticesPerCH=settings.max_vertices_per_hull,
                    minVolumePerCH=settings.min_volume_per_hull)
        if not result_path.exists():
            raise SoftsimError("V-HACD produced no convex parts for this mesh")
        hulls = read_obj_parts(result_path)
    if not hulls:
        raise SoftsimError("V-HACD produced no convex parts for this mesh")
    return hulls


def read_obj_parts(obj_path: Path) -> list[trimesh.Trimesh]:
    """Read an OBJ file whose ``o`` groups are separate convex parts (V-HACD's output format).

    Each part becomes the convex hull of its vertices, so every returned mesh is watertight.
    """
    vertices: list[list[float]] = []
    part_vertex_ids: list[set[int]] = []
    for line in obj_path.read_text().splitlines():
        fields = line.split()
        if not fields:
            continue
        if fields[0] == "o" or (fields[0] == "f" and not part_vertex_ids):
            part_vertex_ids.append(set())
        if fields[0] == "v":
            vertices.append([float(value) for value in fields[1:4]])
        elif fields[0] == "f":
            for corner in fields[1:]:
                part_vertex_ids[-1].add(int(corner.split("/")[0]) - 1)
    points = np.asarray(vertices)
    hulls = []
    for ids in part_vertex_ids:
        if len(ids) >= 4:
            hull = trimesh.Trimesh(points[sorted(ids)]).convex_hull
            if hull.volume > 0.0:
                hulls.append(hull)
    return hulls


def mass_properties(solid: trimesh.Trimesh, mass_kg: float) -> MassProperties:
    """Mass properties of a watertight solid of uniform density scaled to the given mass."""
    if not solid.is_volume or solid.volume <= 0.0:
        raise SoftsimError("mesh is not a closed solid; its mass properties are undefined")
    density_kg_m3 = mass_kg / solid.volume
    inertia_kg_m2 = solid.moment_inertia * density_kg_m3
    principal_kg_m2, axes = _principal_axes_near_identity(inertia_kg_m2)
    roll, pitch, yaw = Rotation.from_matrix(axes).as_euler("xyz")
    return MassProperties(
        mass_kg=mass_kg,
        centre_of_mass_m=tuple(float(x) for x in solid.center_mass),
        principal_inertia_kg_m2=tuple(float(x) for x in principal_kg_m2),
        principal_axes_rpy_rad=(float(roll), float(pitch), float(yaw)),
    )


def _principal_axes_near_identity(inertia_kg_m2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments and axes (columns, a proper rotation) ordered and signed to be closest to identity.

    pybullet reports a body's pose as that of its principal inertial frame, so keeping that frame
    close to the body frame keeps reported orientations readable (a few degrees off, not 90).
    """
    moments, axes = np.linalg.eigh(inertia_kg_m2)
    best_order = max(itertools.permutations(range(3)),
                     key=lambda order: sum(abs(axes[axis, column]) for axis, column in enumerate(order)))
    moments = moments[list(best_order)]
    axes = axes[:, list(best_order)]
    axes = axes * np.sign(np.where(np.diag(axes) == 0.0, 1.0, np.diag(axes)))
    if np.linalg.det(axes) < 0.0:
        axes[:, 2] = -axes[:, 2]
    return moments, axes


def rest_on_ground(mesh: trimesh.Trimesh) -> np.ndarray:
    """Translation that puts a mesh's footprint centre at the origin and its lowest point at z = 0."""
    low, high = mesh.bounds
    return -np.array([(low[0] + high[0]) / 2.0, (low[1] + high[1]) / 2.0, low[2]])


def write_object_urdf(out_dir: Path, name: str, visual: trimesh.Trimesh,
                      convex_parts: Sequence[trimesh.Trimesh], inertial: MassProperties,
                      lateral_friction: float, spinning_friction: float, rolling_friction: float,
                      rgba: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)) -> Path:
    """Write ``<name>.urdf``, ``visual.obj`` and one ``collision_NN.obj`` per convex part into out_dir.

    Meshes are taken as already in the object's rest frame (metres); returns the URDF path.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.glob("collision_*.obj"):
        stale.unlink()
    _write_obj(out_dir / "visual.obj", visual)
    collision_xml = []
    for index, part in enumerate(convex_parts):
        file_name = f"collision_{index:02d}.obj"
        _write_obj(out_dir / file_name, part)
        collision_xml.append(
            f'    <collision>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
            f'      <geometry><mesh filename="{file_name}" scale="1 1 1"/></geometry>\n'
            f"    </collision>")
    com = " ".join(f"{x:.9g}" for x in inertial.centre_of_mass_m)
    rpy = " ".join(f"{x:.9g}" for x in inertial.principal_axes_rpy_rad)
    ixx, iyy, izz = (f"{x:.9g}" for x in inertial.principal_inertia_kg_m2)
    colour = " ".join(f"{x:.3g}" for x in rgba)
    collisions = "\n".join(collision_xml)
    urdf_text = f"""<?xml version="1.0"?>
<!-- Written by softsim.world.mesh_import; regenerate instead of editing. -->
<robot name="{name}">
  <link name="base">
    <contact>
      <lateral_friction value="{lateral_friction:.6g}"/>
      <spinning_friction value="{spinning_friction:.6g}"/>
      <rolling_friction value="{rolling_friction:.6g}"/>
    </contact>
    <inertial>
      <origin xyz="{com}" rpy="{rpy}"/>
      <mass value="{inertial.mass_kg:.9g}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="visual.obj" scale="1 1 1"/></geometry>
      <material name="{name}_colour"><color rgba="{colour}"/></material>
    </visual>
{collisions}
  </link>
</robot>
"""
    urdf_path = out_dir / f"{name}.urdf"
    urdf_path.write_text(urdf_text)
    return urdf_path


def _write_obj(path: Path, mesh: trimesh.Trimesh) -> None:
    """Write a mesh as a compact OBJ (6 significant digits, no normals or texture)."""
    lines = [f"v {x:.6g} {y:.6g} {z:.6g}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path.write_text("\n".join(lines) + "\n")


def load_mesh(mesh_path: Path, mesh_scale: float = 1.0) -> trimesh.Trimesh:
    """Load an OBJ or STL file as one closed triangle mesh in metres (:func:`closed_solid`), or
    raise SoftsimError saying why not."""
    location = Location(file=mesh_path)
    if not mesh_path.is_file():
        raise SoftsimError(f"mesh file not found: {mesh_path}", location)
    if mesh_path.suffix.lower() not in (".obj", ".stl"):
        raise SoftsimError("mesh must be an .obj or .stl file", location)
    if not mesh_scale > 0.0:
        raise SoftsimError(f"mesh scale must be positive, got {mesh_scale}", location, "mesh_scale")
    try:
        mesh = trimesh.load(mesh_path, force="mesh", process=True)
    except Exception as error:  # trimesh raises many types for unreadable files
        raise SoftsimError(f"cannot read this file as a triangle mesh (trimesh: {error})", location) from error
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise SoftsimError("mesh has no triangles", location)
    mesh.apply_scale(mesh_scale)
    _check_extent(mesh, mesh_scale, location)
    # V-HACD never returns on a mesh with no volume (a single sheet): refuse it first.
    if _hull_volume_m3(mesh) < MIN_OBJECT_VOLUME_M3:
        raise SoftsimError("mesh encloses no volume (a flat sheet or a line?): an object to grasp "
                           "needs a solid", location)
    return closed_solid(mesh, location)


def _check_extent(mesh: trimesh.Trimesh, mesh_scale: float, location: Location) -> None:
    """Refuse a mesh whose largest extent (m, after scaling) is outside the graspable range."""
    largest_extent_m = float(np.max(mesh.extents))
    allowed = (f"an object's largest extent must be {MIN_OBJECT_EXTENT_M:g}-{MAX_OBJECT_EXTENT_M:g} m, "
               "and mesh_scale multiplies the file's coordinates")
    size = f"mesh is {largest_extent_m:.6g} m across after scaling by {mesh_scale:g}"
    if largest_extent_m > MAX_OBJECT_EXTENT_M * (1.0 + EXTENT_TOLERANCE):
        raise SoftsimError(f"{size}: too big ({allowed}; is the file in millimetres? then pass "
                           "mesh_scale=0.001)", location, "mesh_scale")
    if largest_extent_m < MIN_OBJECT_EXTENT_M * (1.0 - EXTENT_TOLERANCE):
        raise SoftsimError(f"{size}: too small to grasp ({allowed})", location, "mesh_scale")


def closed_solid(mesh: trimesh.Trimesh, location: Location) -> trimesh.Trimesh:
    """The mesh itself when it is a closed solid, else a copy repaired where the repair is exact
    (trimesh: holes of one triangle or one quad filled, winding made consistent and normals
    outward), else a SoftsimError: an open mesh's volume integrals are a shell's, not a solid's."""
    if mesh.is_volume:
        return mesh
    repaired = mesh.copy()
    trimesh.repair.fill_holes(repaired)
    trimesh.repair.fix_normals(repaired)
    if repaired.is_volume:
        return repaired
    _, faces_per_edge = np.unique(repaired.edges_sorted, axis=0, return_counts=True)
    raise SoftsimError(
        f"mesh is not a closed solid: {int(np.sum(faces_per_edge == 1))} open edges and "
        f"{int(np.sum(faces_per_edge > 2))} edges shared by more than two faces after trimesh's "
        "repair (normals, one-triangle and quad holes); its mass properties would be those of a "
        "shell: close it, or give a URDF with its inertia", location)


def _hull_volume_m3(mesh: trimesh.Trimesh) -> float:
    """Volume of the mesh's convex hull (m^3); 0 where the points span no volume (qhull refuses)."""
    try:
        with np.errstate(invalid="ignore", divide="ignore"):
            return float(mesh.convex_hull.volume)
    except Exception:  # scipy's QhullError for flat or collinear points
        return 0.0


def import_mesh(mesh_path: Path, mass_kg: float, lateral_friction: float,
                spinning_friction: float, rolling_friction: float, mesh_scale: float = 1.0,
                rest_rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0),
                cache_dir: Path | None = None,
                settings: VhacdSettings = VhacdSettings()) -> ImportedMesh:
    """Decompose a user mesh into convex parts and write an object URDF for it, using the cache.

    The mesh is turned by rest_rpy_rad (URDF roll-pitch-yaw; zero for a z-up file) into the pose in
    which it rests, then moved so that its footprint centre is at the origin and its lowest point
    at z = 0. Its mass properties are those of the closed solid (:func:`closed_solid`) of uniform
    density and mass mass_kg.
    """
    mesh = load_mesh(Path(mesh_path), mesh_scale)
    source_bytes = Path(mesh_path).read_bytes()
    parameters = {"format": CACHE_FORMAT_VERSION, "mass_kg": mass_kg, "lateral_friction": lateral_friction,
                  "spinning_friction": spinning_friction, "rolling_friction": rolling_friction,
                  "mesh_scale": mesh_scale, "rest_rpy_rad": list(rest_rpy_rad), "vhacd": settings.__dict__, "suffix": Path(mesh_path).suffix.lower()}
    digest = hashlib.sha256(source_bytes + json.dumps(parameters, sort_keys=True).encode()).hexdigest()
    entry_dir = cache_entry(digest, cache_dir)
    name = _urdf_safe_name(Path(mesh_path).stem)
    urdf_path = entry_dir / f"{name}.urdf"
    summary_path = entry_dir / "summary.json"
    if urdf_path.is_file() and summary_path.is_file():
        summary = json.loads(summary_path.read_text())
        return ImportedMesh(urdf_path, summary["convex_part_count"], tuple(summary["size_m"]),
                            cache_hit=True, vhacd_time_s=0.0)
    rotation = np.eye(4)
    rotation[:3, :3] = Rotation.from_euler("xyz", rest_rpy_rad).as_matrix()
    mesh.apply_transform(rotation)
    mesh.apply_translation(rest_on_ground(mesh))
    started_s = time.perf_counter()
    hulls = run_vhacd(mesh, settings)
    vhacd_time_s = time.perf_counter() - started_s
    inertial = mass_properties(mesh, mass_kg)
    write_object_urdf(entry_dir, name, mesh, hulls, inertial, lateral_friction, spinning_friction,
                      rolling_friction)
    size_m = tuple(float(x) for x in mesh.extents)
    summary_path.write_text(json.dumps({"convex_part_count": len(hulls), "size_m": size_m,
                                        "source": str(mesh_path), "parameters": parameters}, indent=2))
    return ImportedMesh(urdf_path, len(hulls), size_m, cache_hit=False, vhacd_time_s=vhacd_time_s)


def _urdf_safe_name(stem: str) -> str:
    """A robot/file name made of letters, digits and underscores only."""
    cleaned = "".join(ch if ch.isalnum() else "_" for ch in stem)
    return cleaned or "object"
