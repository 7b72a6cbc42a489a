"""The arm part of a compiled URDF: generated from a DH table, or merged from a URDF file.

DH arms: link ``link{i}`` is the frame moved by joint ``joint{i}`` (i = 1..6) and carries a
solid cylinder from its origin to the next joint's origin (a sphere-like short cylinder when
they coincide), mass from the arm's density unless given, and the cylinder's inertia. Standard
DH: joint i+1 sits at Tz(d_i) Tx(a_i) Rx(alpha_i) in link i; modified (Craig) DH: joint i sits at
Rx(alpha_{i-1}) Tx(a_{i-1}) Tz(d_i) in link i-1. ``theta_offset_rad`` turns the joint's zero.
The flange link ``flange`` is fixed at the end of the last row.

URDF arms: their links and joints are checked as a URDF description's are
(:func:`~softsim.description.urdf_source.check_elements`, problems at the arm file's
``line:col``), ``<gazebo>`` and ``<transmission>`` elements are dropped, mesh filenames
(``package://PKG/...``, relative, ``file://``) become absolute paths, links outside
``base_link``'s subtree are dropped, and joint limits are overridden where asked.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from softsim.description import urdf_elements as ue
from softsim.description.model import DhArm, LoadedDescription, UrdfArm
from softsim.description.urdf_source import check_elements, parse_urdf, repair_inertias
from softsim.errors import Location
from softsim.source import read_text

ARM_JOINT_COUNT = 6
DH_BASE_LINK = "base_link"
DH_FLANGE_LINK = "flange"
MOVABLE_TYPES = ("revolute", "continuous", "prismatic")
_PACKAGE_SEARCH_DEPTH = 4


@dataclass(frozen=True)
class ArmParts:
    """URDF elements of an arm (materials, links, joints) and the names the gripper needs."""

    elements: tuple[ET.Element, ...]
    flange_link: str
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    notes: tuple[str, ...] = ()
    """What was changed from the arm file (inertias no body has, :func:`repair_inertias`)."""


@dataclass(frozen=True)
class JointLimits:
    """A movable joint's limits as its URDF ``<limit>`` states them: position (rad, or m for a
    prismatic joint; a continuous joint has -inf and +inf), effort (N m or N) and speed."""

    lower: float
    upper: float
    effort: float
    velocity: float


def joint_limits(joint: ET.Element) -> JointLimits:
    """The limits of a URDF joint element (pybullet itself reports a continuous joint with
    limits 0 > -1 and effort and speed 0, whatever its ``<limit>`` says)."""
    limit = joint.find("limit")
    attrib = limit.attrib if limit is not None else {}
    bounded = joint.attrib.get("type") != "continuous"
    return JointLimits(
        lower=float(attrib.get("lower", 0.0)) if bounded else -math.inf,
        upper=float(attrib.get("upper", 0.0)) if bounded else math.inf,
        effort=float(attrib.get("effort", 0.0)),
        velocity=float(attrib.get("velocity", 0.0)),
    )


def motor_limit_problem(name: str, limits: JointLimits) -> str | None:
    """What is wrong with an arm joint's effort and speed limits, or None: the joint's position
    motor is capped by the effort and the planner times its motions by the speed."""
    if limits.effort > 0 and limits.velocity > 0:
        return None
    return (f"arm joint {name!r} has effort {limits.effort:g} and velocity {limits.velocity:g}: both must "
            "be > 0 (its position motor is capped by the effort, its motions are timed by the speed)")


def build_dh_arm(arm: DhArm) -> ArmParts:
    """Links and joints of an arm given by its DH table."""
    elements: list[ET.Element] = [ue.material("softsim_arm", (0.9, 0.45, 0.1, 1.0))]
    base_radius_m = 1.5 * arm.link_radius_m
    base_height_m = 0.05
    elements.append(
        ue.link(
            DH_BASE_LINK,
            arm.base_mass_kg,
            ue.cylinder_inertia_kg_m2(arm.base_mass_kg, base_radius_m, base_height_m),
            (0.0, 0.0, -base_height_m / 2),
            geometry=ue.cylinder(base_radius_m, base_height_m),
            material="softsim_arm",
        )
    )
    rows = arm.links
    # in_parent[i]: pose of joint i+1's frame in its parent link (base for i = 0)
    if arm.convention == "standard":
        fixed = [ue.transform((row.a_m, 0.0, row.d_m), (row.alpha_rad, 0.0, 0.0)) for row in rows]
        in_parent = [np.eye(4)] + fixed[:-1]
        flange = fixed[-1]
    else:
        in_parent = [
            ue.transform((row.a_m, 0.0, 0.0), (row.alpha_rad, 0.0, 0.0)) @ ue.transform((0.0, 0.0, row.d_m))
            for row in rows
        ]
        flange = np.eye(4)
    ends = in_parent[1:] + [flange]
    parent = DH_BASE_LINK
    joint_names = []
    for index, row in enumerate(rows):
        name = f"link{index + 1}"
        joint_name = f"joint{index + 1}"
        # the link frame turns with the whole joint angle q + theta_offset
        pose = in_parent[index] @ ue.transform(rpy=(0.0, 0.0, row.theta_offset_rad))
        elements.append(_dh_link(name, ends[index][:3, 3], row.radius_m or arm.link_radius_m, row.mass_kg,
                                 arm.link_density_kg_m3))
        xyz, rpy = ue.pose_of(pose)
        elements.append(
            ue.joint(joint_name, "revolute", parent, name, xyz, rpy, (0.0, 0.0, 1.0),
                     (row.lower_rad, row.upper_rad, row.effort_nm, row.velocity_rad_s), damping=0.0)
        )
        joint_names.append(joint_name)
        parent = name
    elements.append(ue.link(DH_FLANGE_LINK))
    xyz, rpy = ue.pose_of(ends[-1])
    elements.append(ue.joint("flange_joint", "fixed", parent, DH_FLANGE_LINK, xyz, rpy))
    link_names = (DH_BASE_LINK,) + tuple(f"link{i + 1}" for i in range(len(rows))) + (DH_FLANGE_LINK,)
    return ArmParts(tuple(elements), DH_FLANGE_LINK, tuple(joint_names), link_names)


def _dh_link(name: str, end_m: np.ndarray, radius_m: float, mass_kg: float | None,
             density_kg_m3: float) -> ET.Element:
    """A DH link: a solid cylinder from the link origin to ``end_m`` (at least 2 radii long)."""
    span_m = float(np.linalg.norm(end_m))
    length_m = max(span_m, 2 * radius_m)
    if span_m > 1e-9:
        axis = end_m / span_m
        helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(helper, axis)
        x /= np.linalg.norm(x)
        rotation = np.column_stack([x, np.cross(axis, x), axis])
        rpy = ue.rpy_from_matrix(rotation)
    else:
        rpy = (0.0, 0.0, 0.0)
    centre = tuple(float(v) for v in end_m / 2)
    mass = mass_kg if mass_kg is not None else density_kg_m3 * math.pi * radius_m**2 * length_m
    return ue.link(
        name,
        mass,
        ue.cylinder_inertia_kg_m2(mass, radius_m, length_m),
        centre,
        rpy,
        geometry=ue.cylinder(radius_m, length_m),
        material="softsim_arm",
    )


def merge_urdf_arm(arm: UrdfArm, loaded: LoadedDescription) -> ArmParts:
    """The arm's elements from its URDF file, cleaned, with absolute mesh paths and overrides."""
    document = loaded.document
    path = loaded.resolve_path(arm.path)
    source = parse_urdf(read_text(path), Location(path), text_is_the_file=True)
    robot = source.root
    if robot.tag != "robot":
        raise document.error(("arm", "path"), f"{path} is not a URDF (root element <{robot.tag}>)")
    links = check_elements(source)
    notes = repair_inertias(source)
    drop_simulator_elements(robot)
    packages = {name: loaded.resolve_path(folder) for name, folder in arm.packages.items()}
    missing = rewrite_mesh_filenames(robot, [path.parent], packages)
    if missing:
        raise document.error(
            ("arm", "path"),
            f"mesh {missing[0]!r} not found; give its package folder in arm.packages",
        )
    joints = robot.findall("joint")
    children = {j.find("child").attrib["link"] for j in joints if j.find("child") is not None}
    roots = [name for name in links if name not in children]
    if arm.base_link is not None and arm.base_link not in links:
        raise document.error(("arm", "base_link"), f"link {arm.base_link!r} is not in {path.name}")
    if arm.base_link is None and len(roots) != 1:
        raise document.error(("arm", "path"), f"{path.name} has {len(roots)} root links, expected 1")
    base = arm.base_link or roots[0]
    keep_links = _subtree(base, joints)
    if arm.flange_link not in links:
        raise document.error(("arm", "flange_link"), f"link {arm.flange_link!r} is not in {path.name}")
    if arm.flange_link not in keep_links:
        raise document.error(("arm", "flange_link"), f"link {arm.flange_link!r} is not below {base!r}")
    kept_joints = [j for j in joints if j.find("child").attrib["link"] in keep_links]
    movable = [j.attrib["name"] for j in kept_joints if j.attrib.get("type") in MOVABLE_TYPES]
    if len(movable) != ARM_JOINT_COUNT:
        raise document.error(
            ("arm", "path"), f"the arm has {len(movable)} movable joints, softsim needs {ARM_JOINT_COUNT}"
        )
    by_name = {j.attrib["name"]: j for j in kept_joints}
    for name, override in arm.joints.items():
        if name not in movable:
            raise document.error(("arm", "joints", name), f"no movable arm joint named {name!r}", key=True)
        _override_limits(by_name[name], override.model_dump(), document, ("arm", "joints", name))
    for name in movable:
        problem = motor_limit_problem(name, joint_limits(by_name[name]))
        if problem:
            raise document.error(("arm", "joints", name) if name in arm.joints else ("arm", "path"),
                                 f"{problem}; set them with arm.joints.{name}.effort_nm and velocity_rad_s")
    elements = [e for e in robot if e.tag == "material"]
    elements += [links[name] for name in links if name in keep_links]
    elements += kept_joints
    return ArmParts(tuple(elements), arm.flange_link, tuple(movable), tuple(n for n in links if n in keep_links),
                    notes)


def drop_simulator_elements(robot: ET.Element) -> None:
    """Remove ``<gazebo>`` and ``<transmission>`` children of ``robot`` (ROS-only noise)."""
    for element in list(robot):
        if element.tag in ("gazebo", "transmission"):
            robot.remove(element)


def rewrite_mesh_filenames(robot: ET.Element, search_dirs: Iterable[Path],
                           packages: Mapping[str, Path]) -> list[str]:
    """Make every mesh filename absolute; return the filenames that could not be found.

    ``package://PKG/rest`` resolves against ``packages[PKG]``, else a folder named PKG in one of
    ``search_dirs`` or up to four folders above them (or such a folder itself); relative names
    resolve against the first search folder.
    """
    search_dirs = list(search_dirs)
    missing = []
    for mesh in robot.iter("mesh"):
        filename = mesh.attrib.get("filename", "")
        resolved = _resolve_mesh(filename, search_dirs, packages)
        if resolved is None:
            missing.append(filename)
        else:
            mesh.attrib["filename"] = str(resolved)
    return missing


def _resolve_mesh(filename: str, search_dirs: list[Path], packages: Mapping[str, Path]) -> Path | None:
    """Absolute existing path of a mesh filename, or None."""
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        candidates = [packages[package] / rest] if package in packages else []
        for directory in search_dirs:
            for folder in [directory, *directory.parents][:_PACKAGE_SEARCH_DEPTH + 1]:
                if folder.name == package:
                    candidates.append(folder / rest)
                candidates.append(folder / package / rest)
    else:
        path = Path(filename)
        candidates = [path] if path.is_absolute() else [d / path for d in search_dirs]
    for candidate in candidates:
        if candidate.is_file():
            return candidate.resolve()
    return None


def _subtree(base: str, joints: list[ET.Element]) -> set[str]:
    """Names of ``base`` and every link below it."""
    children: dict[str, list[str]] = {}
    for j in joints:
        children.setdefault(j.find("parent").attrib["link"], []).append(j.find("child").attrib["link"])
    keep, stack = set(), [base]
    while stack:
        name = stack.pop()
        if name not in keep:
            keep.add(name)
            stack.extend(children.get(name, []))
    return keep


def _override_limits(joint_element: ET.Element, override: dict, document, where) -> None:
    """Write the set fields of a JointOverride into a URDF joint's ``<limit>``."""
    limit = joint_element.find("limit")
    if limit is None:
        limit = ET.SubElement(joint_element, "limit", {"effort": "0", "velocity": "0"})
    for field, attribute in (("lower_rad", "lower"), ("upper_rad", "upper"),
                             ("effort_nm", "effort"), ("velocity_rad_s", "velocity")):
        if override[field] is not None:
            limit.attrib[attribute] = ue.number(override[field])
    if float(limit.attrib.get("lower", "0")) >= float(limit.attrib.get("upper", "0")) and \
            joint_element.attrib.get("type") != "continuous":
        raise document.error(where, "lower limit must be < upper limit")
    if joint_element.attrib.get("type") == "continuous" and ("lower" in limit.attrib):
        joint_element.attrib["type"] = "revolute"
