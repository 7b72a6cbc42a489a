"""URDF element builders and rigid-body formulas shared by the arm and gripper builders and by
the merges of rigidly joined links (the robot's fixed links, a user object's links).

Numbers are written with ``repr`` so that a compiled URDF keeps full double precision. Inertias
are about the body's centre of mass in the body's principal axes (box and cylinder formulas).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from xml.etree import ElementTree as ET

import numpy as np

TINY_MASS_KG = 1e-6
TINY_INERTIA_KG_M2 = 1e-12


def number(value: float) -> str:
    """Full-precision text of a float; -0.0 written as 0.0."""
    value = float(value)
    return repr(value + 0.0)


def numbers(values: Sequence[float]) -> str:
    """Space-separated full-precision text of floats."""
    return " ".join(number(v) for v in values)


def box_inertia_kg_m2(mass_kg: float, size_m: Sequence[float]) -> tuple[float, float, float]:
    """Principal moments (ixx, iyy, izz) of a solid box of size (x, y, z) about its centre."""
    x, y, z = size_m
    return (mass_kg * (y * y + z * z) / 12, mass_kg * (x * x + z * z) / 12, mass_kg * (x * x + y * y) / 12)


def cylinder_inertia_kg_m2(mass_kg: float, radius_m: float, length_m: float) -> tuple[float, float, float]:
    """Principal moments (ixx, iyy, izz) of a solid cylinder along z about its centre."""
    transverse = mass_kg * (3 * radius_m**2 + length_m**2) / 12
    return (transverse, transverse, mass_kg * radius_m**2 / 2)


def origin(xyz: Sequence[float] = (0.0, 0.0, 0.0), rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> ET.Element:
    """An ``<origin>`` element."""
    return ET.Element("origin", {"xyz": numbers(xyz), "rpy": numbers(rpy)})


def box(size_m: Sequence[float]) -> ET.Element:
    """A ``<geometry>`` holding a box of size (x, y, z)."""
    geometry = ET.Element("geometry")
    ET.SubElement(geometry, "box", {"size": numbers(size_m)})
    return geometry


def cylinder(radius_m: float, length_m: float) -> ET.Element:
    """A ``<geometry>`` holding a cylinder along z."""
    geometry = ET.Element("geometry")
    ET.SubElement(geometry, "cylinder", {"radius": number(radius_m), "length": number(length_m)})
    return geometry


def link(
    name: str,
    mass_kg: float = TINY_MASS_KG,
    inertia_kg_m2: Sequence[float] = (TINY_INERTIA_KG_M2,) * 3,
    body_xyz: Sequence[float] = (0.0, 0.0, 0.0),
    body_rpy: Sequence[float] = (0.0, 0.0, 0.0),
    geometry: ET.Element | None = None,
    material: str | None = None,
) -> ET.Element:
    """A ``<link>`` whose body (centre of mass, visual and collision) sits at ``body_xyz/rpy``.

    Without ``geometry`` the link has only its inertial (tiny by default): a frame.
    """
    element = ET.Element("link", {"name": name})
    element.append(inertial(mass_kg, inertia_kg_m2, body_xyz, body_rpy))
    if geometry is not None:
        for kind in ("visual", "collision"):
            part = ET.SubElement(element, kind)
            part.append(origin(body_xyz, body_rpy))
            part.append(geometry)
            if kind == "visual" and material is not None:
                ET.SubElement(part, "material", {"name": material})
    return element


def inertial(mass_kg: float = TINY_MASS_KG, inertia_kg_m2: Sequence[float] = (TINY_INERTIA_KG_M2,) * 3,
             xyz: Sequence[float] = (0.0, 0.0, 0.0), rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> ET.Element:
    """An ``<inertial>`` with principal moments (ixx, iyy, izz) on axes at ``xyz/rpy`` (tiny by default)."""
    element = ET.Element("inertial")
    element.append(origin(xyz, rpy))
    ET.SubElement(element, "mass", {"value": number(mass_kg)})
    ixx, iyy, izz = inertia_kg_m2
    ET.SubElement(
        element,
        "inertia",
        {"ixx": number(ixx), "ixy": "0.0", "ixz": "0.0", "iyy": number(iyy), "iyz": "0.0", "izz": number(izz)},
    )
    return element


def joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: Sequence[float] = (0.0, 0.0, 0.0),
    rpy: Sequence[float] = (0.0, 0.0, 0.0),
    axis: Sequence[float] | None = None,
    limit: tuple[float, float, float, float] | None = None,
    damping: float | None = None,
) -> ET.Element:
    """A ``<joint>``; ``limit`` is (lower, upper, effort, velocity) in SI units."""
    element = ET.Element("joint", {"name": name, "type": kind})
    element.append(origin(xyz, rpy))
    ET.SubElement(element, "parent", {"link": parent})
    ET.SubElement(element, "child", {"link": child})
    if axis is not None:
        ET.SubElement(element, "axis", {"xyz": numbers(axis)})
    if limit is not None:
        lower, upper, effort, velocity = limit
        ET.SubElement(
            element,
            "limit",
            {"lower": number(lower), "upper": number(upper), "effort": number(effort), "velocity": number(velocity)},
        )
    if damping is not None:
        ET.SubElement(element, "dynamics", {"damping": number(damping), "friction": "0.0"})
    return element


def material(name: str, rgba: Sequence[float]) -> ET.Element:
    """A top-level ``<material>`` with a colour."""
    element = ET.Element("material", {"name": name})
    ET.SubElement(element, "color", {"rgba": numbers(rgba)})
    return element


def matrix_from_rpy(rpy: Sequence[float]) -> np.ndarray:
    """Rotation matrix Rz(yaw) Ry(pitch) Rx(roll), the URDF convention."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rpy_from_matrix(rotation: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a rotation matrix (yaw set to 0 at gimbal lock)."""
    sin_pitch = -float(rotation[2, 0])
    pitch = math.asin(max(-1.0, min(1.0, sin_pitch)))
    if abs(sin_pitch) < 1 - 1e-12:
        roll = math.atan2(rotation[2, 1], rotation[2, 2])
        yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    else:
        sign = 1.0 if sin_pitch > 0 else -1.0
        roll = math.atan2(sign * rotation[0, 1], rotation[1, 1])
        yaw = 0.0
    return (roll, pitch, yaw)


def transform(xyz: Sequence[float] = (0.0, 0.0, 0.0), rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Homogeneous 4x4 transform of a translation then an rpy rotation (a URDF origin)."""
    result = np.eye(4)
    result[:3, :3] = matrix_from_rpy(rpy)
    result[:3, 3] = xyz
    return result


def pose_of(matrix: np.ndarray) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(xyz, rpy) of a homogeneous transform."""
    xyz = tuple(float(v) for v in matrix[:3, 3])
    return xyz, rpy_from_matrix(matrix[:3, :3])


def origin_transform(element: ET.Element) -> np.ndarray:
    """The 4x4 transform of ``element``'s ``<origin>`` (identity where it has none), read from a
    URDF already checked (a compiled one)."""
    origin_element = element.find("origin")
    if origin_element is None:
        return np.eye(4)
    return transform(*([float(v) for v in origin_element.get(key, "0 0 0").split()] for key in ("xyz", "rpy")))


def inertia_matrix(inertia: ET.Element | None) -> np.ndarray:
    """The symmetric 3x3 matrix (kg m^2) of an ``<inertia>`` element; zero where it is absent."""
    value = {} if inertia is None else {key: float(text) for key, text in inertia.attrib.items()}
    xx, yy, zz = (value.get(key, 0.0) for key in ("ixx", "iyy", "izz"))
    xy, xz, yz = (value.get(key, 0.0) for key in ("ixy", "ixz", "iyz"))
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


RigidPart = tuple[float, np.ndarray, np.ndarray]
"""A rigid part's mass (kg), centre of mass (m) and inertia about it (kg m^2), in one frame."""


def placed_part(mass_kg: float, inertia_kg_m2: np.ndarray, frame: np.ndarray) -> RigidPart:
    """A part whose inertial frame is ``frame`` (4x4) in the common frame."""
    rotation = frame[:3, :3]
    return mass_kg, frame[:3, 3], rotation @ inertia_kg_m2 @ rotation.T


def combined_inertial(parts: Sequence[RigidPart]) -> ET.Element:
    """The ``<inertial>`` of rigidly joined parts: masses summed, inertias moved to the common
    centre of mass (parallel axes) and summed; the full matrix is written, pybullet finds its
    principal axes. Parts of no mass in all (pybullet_data's kuka_iiwa base has 0 kg) have no
    centre of mass: they give pybullet's static inertial, 0 kg and zero inertia at the origin
    (dividing by the 0 kg wrote NaN, and the robot's joints went NaN)."""
    mass_kg = sum(mass for mass, _, _ in parts)
    if mass_kg <= 0.0:
        return inertial(0.0, (0.0, 0.0, 0.0))
    centre_m = sum(mass * centre for mass, centre, _ in parts) / mass_kg
    inertia = sum(tensor + mass * (np.dot(centre - centre_m, centre - centre_m) * np.eye(3)
                                   - np.outer(centre - centre_m, centre - centre_m))
                  for mass, centre, tensor in parts)
    element = ET.Element("inertial")
    element.append(origin(centre_m))
    ET.SubElement(element, "mass", {"value": number(mass_kg)})
    ET.SubElement(element, "inertia", {f"i{'xyz'[row]}{'xyz'[column]}": number(inertia[row, column])
                                       for row in range(3) for column in range(row, 3)})
    return element


def nearest_real_inertia(inertia_kg_m2: np.ndarray) -> np.ndarray | None:
    """None for an inertia matrix whose principal moments each are at most the sum of the other
    two (as every real body's); else the nearest matrix that has that (least squares over the
    principal moments, the same principal axes): the largest moment lowered and the other two
    raised by a third of the excess each, plus a 1e-6 relative margin, since pybullet replaces
    a matrix that fails by even a rounding error with zero inertia."""
    moments, axes = np.linalg.eigh(inertia_kg_m2)
    excess = moments[2] - moments[0] - moments[1]
    if excess <= 0.0:
        return None
    shift = (excess + 1e-6 * moments[2]) / 3.0
    return axes @ np.diag(moments + np.array([shift, shift, -shift])) @ axes.T


def placed_copy(element: ET.Element, pose: np.ndarray) -> ET.Element:
    """A copy of a ``<visual>`` or ``<collision>`` with its ``<origin>`` replaced by ``pose`` (4x4)."""
    placed = copy.deepcopy(element)
    for old in placed.findall("origin"):
        placed.remove(old)
    placed.insert(0, origin(*pose_of(pose)))
    return placed


def joint_chains(base: str, joints: list[ET.Element]) -> dict[str, list[ET.Element]]:
    """``base`` and every link below it, each with the joints from ``base`` down to it (a link
    reached twice, in a loop, keeps its first chain)."""
    children: dict[str, list[ET.Element]] = {}
    for j in joints:
        children.setdefault(j.find("parent").get("link"), []).append(j)
    chains: dict[str, list[ET.Element]] = {}
    stack: list[tuple[str, list[ET.Element]]] = [(base, [])]
    while stack:
        name, chain = stack.pop()
        if name not in chains:  # a loop, which check_structure refuses
            chains[name] = chain
            stack.extend((j.find("child").get("link"), chain + [j]) for j in children.get(name, []))
    return chains
