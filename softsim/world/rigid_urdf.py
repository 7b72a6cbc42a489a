"""A user's object URDF as one rigid link, with its mass, inertia and friction belonging to the
whole object (pybullet then loads it with URDF_USE_INERTIA_FROM_FILE)."""

from __future__ import annotations

import copy
import hashlib
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from softsim.atomic_file import write_atomically
from softsim.description import urdf_elements as ue
from softsim.description.urdf_source import UrdfSource, check_inertial, check_structure, parse_urdf
from softsim.errors import Location
from softsim.source import ROOT_FIELD, read_text
from softsim.world.object_cache import cache_entry

URI_PREFIXES = ("package://", "model://")
"""Mesh file name prefixes pybullet drops before it looks for the file."""


def rigid_urdf(urdf_path: Path, cache_dir: Path | None = None) -> Path:
    """A one-link copy of a user's object URDF, written into the object cache, to be loaded with
    URDF_USE_INERTIA_FROM_FILE; a URDF pybullet would load wrongly is refused at its line:col.

    Every link's visuals and collisions are moved into the root link's frame, mesh paths made
    absolute, and the links' masses and inertias combined exactly (parallel-axis sum), so that
    mass, inertia and friction belong to the whole object. Not pybullet's URDF_MERGE_FIXED_LINKS:
    it gives a link with no ``<inertial>`` 1 kg (so an empty ``base_link`` weighs 1 kg) and it
    keeps the merged principal moments but not their axes (the merged inertia is diagonal in the
    root link's frame, 51 deg off for a head offset from its handle).

    Refused: what :func:`~softsim.description.urdf_source.check_structure` refuses, a joint that
    is not fixed (objects are rigid), an inertia no real body has, a link with collision geometry
    but no ``<inertial>`` (a link without collisions may omit it: it adds no mass), a mesh file
    that does not exist, a link whose ``<contact>`` differs from the root link's, and a URDF with
    no collision geometry.
    """
    source = parse_urdf(read_text(urdf_path), Location(urdf_path), text_is_the_file=True)
    check_structure(source)
    robot = ET.Element("robot", {"name": source.root.get("name") or urdf_path.stem})
    robot.append(ET.Comment(f" {urdf_path} as one rigid link, written by softsim.world.rigid_urdf "))
    robot.extend(copy.deepcopy(material) for material in source.root.findall("material"))
    robot.append(_one_link(source, urdf_path.parent))
    text = ET.tostring(robot, encoding="unicode")
    rigid_path = cache_entry(hashlib.sha256(text.encode()).hexdigest(), cache_dir) / f"{urdf_path.stem}.urdf"
    if not rigid_path.is_file():
        write_atomically(rigid_path, text.encode())
    return rigid_path


def _one_link(source: UrdfSource, folder: Path) -> ET.Element:
    """The URDF's links as one ``<link>`` in the root link's frame: the root's ``<contact>``, the
    combined ``<inertial>`` and every link's visuals and collisions (mesh paths from ``folder``)."""
    links = {link.get("name"): link for link in source.root.findall("link")}
    root_name, poses = _link_poses(source)
    _check_one_surface(source, links, root_name)
    parts, geometry = [], []
    for name, link in links.items():
        part = _link_mass(source, link, name, poses[name])
        parts += [part] if part is not None else []
        geometry += _moved_geometry(source, link, name, poses[name], folder)
    # every link with collisions has an <inertial> (_link_mass), so there is mass where there is geometry
    if not any(element.tag == "collision" for element in geometry):
        raise source.error(source.root, ROOT_FIELD, "no link has <collision> geometry: there is nothing to grasp")
    merged = ET.Element("link", {"name": root_name})
    contact = links[root_name].find("contact")
    if contact is not None:
        merged.append(copy.deepcopy(contact))
    merged.append(ue.combined_inertial(parts))
    merged.extend(geometry)
    return merged


def _link_poses(source: UrdfSource) -> tuple[str, dict[str, np.ndarray]]:
    """The root link's name and every link's pose (4x4) in the root link's frame; a joint that is
    not fixed is refused (the URDF is already known to be one tree)."""
    parent_joint = {}
    for joint in source.root.findall("joint"):
        name = joint.get("name")
        kind = source.text(joint, "type", f"joint[{name}]")
        if kind != "fixed":
            raise source.error(joint, f"joint[{name}].type", f"objects must be rigid: joint {name!r} is {kind}")
        parent_joint[joint.find("child").get("link")] = joint
    poses: dict[str, np.ndarray] = {}

    def pose(link_name: str) -> np.ndarray:
        if link_name not in poses:
            joint = parent_joint.get(link_name)
            poses[link_name] = np.eye(4) if joint is None else (
                pose(joint.find("parent").get("link"))
                @ _origin(source, joint.find("origin"), f"joint[{joint.get('name')}].origin"))
        return poses[link_name]

    names = [link.get("name") for link in source.root.findall("link")]
    for name in names:
        pose(name)
    return next(name for name in names if name not in parent_joint), poses


def _origin(source: UrdfSource, origin: ET.Element | None, where: str) -> np.ndarray:
    """The 4x4 transform of an ``<origin>`` (identity where there is none)."""
    return ue.transform(source.vector(origin, "xyz", where), source.vector(origin, "rpy", where))


def _check_one_surface(source: UrdfSource, links: dict[str, ET.Element], root_name: str) -> None:
    """A rigid object has one surface friction, its root link's ``<contact>``: refuse another link's
    ``<contact>`` that says something else."""
    def values(link: ET.Element) -> list:
        contact = link.find("contact")
        return [] if contact is None else [(entry.tag, sorted(entry.attrib.items())) for entry in contact]

    for name, link in links.items():
        if name != root_name and link.find("contact") is not None and values(link) != values(links[root_name]):
            raise source.error(link.find("contact"), f"link[{name}].contact",
                               f"an object's friction is its root link {root_name!r}'s <contact>; "
                               "this one differs: move it there")


def _link_mass(source: UrdfSource, link: ET.Element, name: str,
               pose: np.ndarray) -> ue.RigidPart | None:
    """The link's mass (kg), centre of mass (m) and inertia matrix (kg m^2) in the root link's
    frame; None for a link without ``<inertial>`` and without collisions (a frame)."""
    inertial = check_inertial(source, link, f"link[{name}].inertial", solid=True)
    if inertial is None:
        if link.find("collision") is not None:
            raise source.error(link, f"link[{name}]", f"link {name!r} has <collision> geometry but no "
                               "<inertial>: pybullet would give it 1 kg; give its mass and inertia")
        return None
    mass_kg, inertia_kg_m2 = inertial
    return ue.placed_part(mass_kg, inertia_kg_m2, pose @ _origin(source, link.find("inertial").find("origin"),
                                                                f"link[{name}].inertial.origin"))


def _moved_geometry(source: UrdfSource, link: ET.Element, name: str, pose: np.ndarray,
                    folder: Path) -> list[ET.Element]:
    """Copies of the link's ``<visual>`` and ``<collision>`` elements placed in the root link's
    frame, with absolute mesh paths."""
    moved = []
    for part in link:
        if part.tag not in ("visual", "collision"):
            continue
        where = f"link[{name}].{part.tag}"
        placed = ue.placed_copy(part, pose @ _origin(source, part.find("origin"), f"{where}.origin"))
        for mesh, placed_mesh in zip(part.iter("mesh"), placed.iter("mesh")):
            placed_mesh.set("filename", str(_mesh_file(source, mesh, f"{where}.geometry.mesh", folder)))
        moved.append(placed)
    return moved


def _mesh_file(source: UrdfSource, mesh: ET.Element, where: str, folder: Path) -> Path:
    """The file a ``<mesh filename>`` names, looked for as pybullet does: a ``package://`` or
    ``model://`` prefix dropped, a relative path taken from the URDF's folder, then from each
    folder above it."""
    filename = source.text(mesh, "filename", where)
    relative = next((filename[len(prefix):] for prefix in URI_PREFIXES if filename.startswith(prefix)), filename)
    found = next((base / relative for base in (folder, *folder.parents) if (base / relative).is_file()), None)
    if found is None:
        raise source.error(mesh, f"{where}.filename", f"mesh file not found: {folder / relative} "
                                                       "(a relative path is taken from the URDF's folder)")
    return found.resolve()
