"""Recipes for the five shipped objects of the paper (dwarf, tap, rabbit, stapler, lion) and their builder.

Four objects are unions of convex primitives built with trimesh; their convex parts are those
primitives themselves, so the collision geometry is an exact convex decomposition with no V-HACD
error. The rabbit is the bunny mesh shipped in pybullet_data, turned z-up, scaled to real size and
split into convex parts by V-HACD. Every object is written in its rest frame (footprint centre at
the origin, lowest point at z = 0), with mass and inertia from its closed visual solid at the
stated density of its material.

Regenerate the shipped files with ``python tools/make_objects.py`` (see docs/world.md); a rebuild
reproduces the shipped files byte for byte (checked on this machine, V-HACD included).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pybullet_data
import trimesh

from softsim.world.mesh_import import (mass_properties, rest_on_ground, run_vhacd,
                                       write_object_urdf)
from softsim.world.objects import LIBRARY_DIR, ROLLING_FRICTION, SPINNING_FRICTION


@dataclass(frozen=True)
class Material:
    """A printing plastic with the density and friction softsim assumes for it, and where they come from."""

    name: str
    density_kg_m3: float
    lateral_friction: float
    """Coulomb coefficient against a rubber-like counter-surface (belt, silicone finger)."""
    source: str


PLA = Material(
    name="PLA (FDM-printed, 100 % infill)",
    density_kg_m3=1240.0,
    lateral_friction=0.65,
    source=("density 1.24 g/cm3: PLA resin data sheets (e.g. NatureWorks Ingeo 3D850/4043D); "
            "friction 0.62-0.76 measured for 100 %-infill FDM PLA against a rubber-lined wheel "
            "(78-85 Shore A), Materials Science-Poland 2025, doi 10.2478/msp-2025-0039; "
            "0.65 taken as typical"),
)

ABS = Material(
    name="ABS (moulded or FDM-printed, solid)",
    density_kg_m3=1050.0,
    lateral_friction=0.55,
    source=("density 1.04-1.06 g/cm3: ABS resin data sheets (e.g. INEOS Terluran, Stratasys "
            "ABS-M30 1.04 g/cm3); friction: dry ABS on rubber is commonly given as 0.5-0.6 in "
            "engineering tables, softsim takes 0.55 (an estimate, not a measurement)"),
)

@dataclass(frozen=True)
class ObjectRecipe:
    """How to build one shipped object: its shape, material, colour and good pinch height."""

    name: str
    description: str
    material: Material
    grasp_height_fraction: float
    """Height of a good pinch region as a fraction of the object's height."""
    rgba: tuple[float, float, float, float]
    build_parts: Callable[[], list[trimesh.Trimesh]] | None
    """Convex primitives whose union is the object (None: the rabbit, from pybullet's bunny)."""


def _cylinder(radius_m: float, z0_m: float, z1_m: float, x_m: float = 0.0, y_m: float = 0.0) -> trimesh.Trimesh:
    """A vertical cylinder from z0 to z1 with its axis at (x, y)."""
    part = trimesh.creation.cylinder(radius=radius_m, height=z1_m - z0_m, sections=32)
    part.apply_translation([x_m, y_m, (z0_m + z1_m) / 2.0])
    return part


def _rod(radius_m: float, start_m: tuple[float, float, float], end_m: tuple[float, float, float]) -> trimesh.Trimesh:
    """A cylinder of the given radius between two points."""
    return trimesh.creation.cylinder(radius=radius_m, segment=np.array([start_m, end_m]), sections=24)


def _frustum(radius_bottom_m: float, radius_top_m: float, z0_m: float, z1_m: float,
             x_m: float = 0.0) -> trimesh.Trimesh:
    """A vertical truncated cone (or a cone when the top radius is 0)."""
    angles = np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    bottom = np.column_stack([x_m + radius_bottom_m * ring, np.full(len(ring), z0_m)])
    top_radius = max(radius_top_m, 1e-4)
    top = np.column_stack([x_m + top_radius * ring, np.full(len(ring), z1_m)])
    return trimesh.Trimesh(np.vstack([bottom, top])).convex_hull


def _ellipsoid(radii_m: tuple[float, float, float], centre_m: tuple[float, float, float]) -> trimesh.Trimesh:
    """An ellipsoid with the given semi-axes (x, y, z) at a centre."""
    part = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    part.apply_scale(radii_m)
    part.apply_translation(centre_m)
    return part


def _box(extents_m: tuple[float, float, float], centre_m: tuple[float, float, float]) -> trimesh.Trimesh:
    """An axis-aligned box."""
    part = trimesh.creation.box(extents=extents_m)
    part.apply_translation(centre_m)
    return part


def dwarf_parts() -> list[trimesh.Trimesh]:
    """A garden dwarf about 100 mm tall: pedestal, coat (frustum), beard, head, pointed hat."""
    return [
        _cylinder(0.024, 0.000, 0.006),
        _frustum(0.022, 0.014, 0.006, 0.052),
        _ellipsoid((0.008, 0.011, 0.012), (0.011, 0.0, 0.050)),
        _ellipsoid((0.014, 0.014, 0.014), (0.0, 0.0, 0.064)),
        _frustum(0.015, 0.0, 0.072, 0.100),
    ]


def tap_parts() -> list[trimesh.Trimesh]:
    """A single-lever water tap about 100 mm tall: flange, column, spout with downturn, lever."""
    return [
        _cylinder(0.025, 0.000, 0.008),
        _cylinder(0.012, 0.008, 0.078),
        _rod(0.007, (0.006, 0.0, 0.066), (0.064, 0.0, 0.066)),
        _rod(0.007, (0.067, 0.0, 0.048), (0.067, 0.0, 0.066)),
        _ellipsoid((0.007, 0.007, 0.007), (0.065, 0.0, 0.066)),
        _cylinder(0.010, 0.078, 0.088),
        _box((0.030, 0.010, 0.007), (-0.017, 0.0, 0.086)),
    ]


def stapler_parts() -> list[trimesh.Trimesh]:
    """A desk stapler about 115 mm long: base plate, hinge block, rounded top arm."""
    return [
        _box((0.115, 0.030, 0.010), (0.0, 0.0, 0.005)),
        _box((0.020, 0.026, 0.014), (-0.045, 0.0, 0.017)),
        _box((0.105, 0.028, 0.012), (0.0035, 0.0, 0.030)),
        _rod(0.012, (-0.049, 0.0, 0.033), (0.056, 0.0, 0.033)),
    ]


def lion_parts() -> list[trimesh.Trimesh]:
    """A standing lion figurine about 105 mm long: body, four legs, mane, head, tail."""
    legs = [_cylinder(0.0075, 0.000, 0.032, x_m=x, y_m=y) for x in (-0.028, 0.020) for y in (-0.012, 0.012)]
    return legs + [
        _ellipsoid((0.038, 0.019, 0.018), (-0.005, 0.0, 0.040)),
        _ellipsoid((0.014, 0.023, 0.023), (0.030, 0.0, 0.054)),
        _ellipsoid((0.014, 0.013, 0.014), (0.042, 0.0, 0.056)),
        _rod(0.003, (-0.040, 0.0, 0.042), (-0.056, 0.0, 0.060)),
    ]


RABBIT_SOURCE = ("pybullet_data/bunny.obj (low-poly bunny), rotated y-up to z-up and scaled to "
                 "95 mm long")
RABBIT_LENGTH_M = 0.095


def rabbit_mesh() -> trimesh.Trimesh:
    """The bunny from pybullet_data, turned z-up (its file is y-up), long axis along x, 95 mm long."""
    mesh = trimesh.load(Path(pybullet_data.getDataPath()) / "bunny.obj", force="mesh", process=True)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2.0, [1.0, 0.0, 0.0]))
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2.0, [0.0, 0.0, 1.0]))
    mesh.apply_scale(RABBIT_LENGTH_M / float(np.max(mesh.extents)))
    return mesh


RECIPES: dict[str, ObjectRecipe] = {
    recipe.name: recipe
    for recipe in (
        ObjectRecipe("dwarf", "garden dwarf figurine", PLA, 0.50, (0.75, 0.15, 0.12, 1.0), dwarf_parts),
        ObjectRecipe("tap", "single-lever water tap model", ABS, 0.55, (0.75, 0.76, 0.78, 1.0), tap_parts),
        ObjectRecipe("rabbit", "rabbit figurine (bunny mesh)", PLA, 0.45, (0.92, 0.90, 0.85, 1.0), None),
        ObjectRecipe("stapler", "desk stapler model", ABS, 0.60, (0.12, 0.12, 0.14, 1.0), stapler_parts),
        ObjectRecipe("lion", "standing lion figurine", PLA, 0.55, (0.85, 0.62, 0.25, 1.0), lion_parts),
    )
}
"""The five objects of the paper, by name."""


def build_object(recipe: ObjectRecipe, out_dir: Path) -> dict:
    """Build one object into out_dir/<name>/ (URDF, meshes, spec.json) and return its spec record."""
    if recipe.build_parts is None:
        visual = rabbit_mesh()
        visual.apply_translation(rest_on_ground(visual))
        convex_parts = run_vhacd(visual)
        shape_source = RABBIT_SOURCE + "; convex parts by pybullet V-HACD (default softsim settings)"
    else:
        convex_parts = recipe.build_parts()
        visual = trimesh.boolean.union(convex_parts, engine="manifold")
        shift = rest_on_ground(visual)
        visual.apply_translation(shift)
        for part in convex_parts:
            part.apply_translation(shift)
        shape_source = ("procedural union of convex primitives (softsim.world.object_library); "
                        "the primitives are the convex parts")
    mass_kg = float(visual.volume * recipe.material.density_kg_m3)
    inertial = mass_properties(visual, mass_kg)
    object_dir = out_dir / recipe.name
    urdf_path = write_object_urdf(object_dir, recipe.name, visual, convex_parts, inertial,
                                  recipe.material.lateral_friction, SPINNING_FRICTION,
                                  ROLLING_FRICTION, recipe.rgba)
    size_m = [round(float(x), 6) for x in visual.extents]
    record = {
        "name": recipe.name,
        "description": recipe.description,
        "urdf": urdf_path.name,
        "mass_kg": round(mass_kg, 6),
        "material": recipe.material.name,
        "density_kg_m3": recipe.material.density_kg_m3,
        "lateral_friction": recipe.material.lateral_friction,
        "spinning_friction": SPINNING_FRICTION,
        "rolling_friction": ROLLING_FRICTION,
        "size_m": size_m,
        "grasp_height_m": round(recipe.grasp_height_fraction * size_m[2], 6),
        "convex_part_count": len(convex_parts),
        "shape_source": shape_source,
        "material_source": recipe.material.source,
    }
    (object_dir / "spec.json").write_text(json.dumps(record, indent=2) + "\n")
    return record


def build_library(out_dir: Path = LIBRARY_DIR) -> list[dict]:
    """Build all five shipped objects into out_dir and return their spec records."""
    return [build_object(recipe, out_dir) for recipe in RECIPES.values()]
