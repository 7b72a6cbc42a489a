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
(``package://PKG/...``, relative, ``file://``) become absolute paths, and joint limits are
overridden where asked. The arm is the chain of joints from ``base_link`` to ``flange_link``:
links outside ``base_link``'s subtree and the joint into it are dropped, and so is everything
below ``flange_link`` when a joint moves some of it (a gripper in the arm's file), with a note;
a movable joint beside that chain is refused, and the chain must have six.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from softsim.description import urdf_elements as ue
from softsim.description.model import DhArm, LoadedDescription, UrdfArm
from softsim.description.urdf_source import (
    UrdfSource, check_elements, fill_missing_inertials, parse_urdf, repair_inertias,
)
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


def joint_count_problem(what: str, names: Sequence[str]) -> str | None:
    """What is wrong with ``what`` (the arm, from base to flange) having the movable joints
    ``names`` (in order), or None when they are six."""
    if len(names) == ARM_JOINT_COUNT:
        return None
    return f"{what} has {len(names)} movable joints ({', '.join(names) or 'none'}), softsim needs {ARM_JOINT_COUNT}"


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
    """The arm's elements from its URDF file: the chain from base to flange (and the fixed links
    beside it), cleaned, with absolute mesh paths and overrides; notes on what was changed."""
    document = loaded.document
    path = loaded.resolve_path(arm.path)
    source = parse_urdf(read_text(path), Location(path), text_is_the_file=True)
    robot = source.root
    if robot.tag != "robot":
        raise document.error(("arm", "path"), f"{path} is not a URDF (root element <{robot.tag}>)")
    links = check_elements(source)
    drop_simulator_elements(robot)
    chain = _keep_the_arm(arm, source, links, loaded, path)
    movable = [j.get("name") for j in chain.joints if j.get("type") in MOVABLE_TYPES]
    _check_joint_count(movable, chain, arm, loaded, path)
    notes = chain.notes + repair_inertias(source) + fill_missing_inertials(source)  # of the links kept
    packages = {name: loaded.resolve_path(folder) for name, folder in arm.packages.items()}
    missing = rewrite_mesh_filenames(robot, [path.parent], packages)
    if missing:
        raise document.error(
            ("arm", "path"),
            f"mesh {missing[0]!r} not found; give its package folder in arm.packages",
        )
    by_name = {j.get("name"): j for j in chain.joints}
    for name, override in arm.joints.items():
        if name not in movable:
            raise document.error(("arm", "joints", name), f"no movable arm joint named {name!r}", key=True)
        _override_limits(by_name[name], override.model_dump(), document, ("arm", "joints", name))
    for name in movable:
        problem = motor_limit_problem(name, joint_limits(by_name[name]))
        if problem:
            raise document.error(("arm", "joints", name) if name in arm.joints else ("arm", "path"),
                                 f"{problem}; set them with arm.joints.{name}.effort_nm and velocity_rad_s")
    elements = [e for tag in ("material", "link", "joint") for e in robot.findall(tag)]
    return ArmParts(tuple(elements), arm.flange_link, tuple(movable),
                    tuple(link.get("name") for link in robot.findall("link")), notes)


@dataclass(frozen=True)
class _ArmChain:
    """The chain of joints from an arm's base link to its flange link, and what was cut off."""

    base: str
    joints: list[ET.Element]
    dropped: list[str]
    """The movable joints dropped below the flange."""
    notes: tuple[str, ...]


def _keep_the_arm(arm: UrdfArm, source: UrdfSource, links: dict[str, ET.Element], loaded: LoadedDescription,
                  path: Path) -> _ArmChain:
    """Cut the URDF down to the arm: ``base_link``'s subtree, joints with both links in it (not
    the joint into ``base_link``), less everything below ``flange_link`` when a joint moves some
    of it (a gripper in the arm's file: the palm takes its place). A movable joint beside the
    chain from base to flange is refused: it would count as an arm joint and dangle by the palm."""
    robot, document = source.root, loaded.document
    joints = robot.findall("joint")
    base = _base_link(arm, links, joints, loaded, path)
    chains = ue.joint_chains(base, joints)
    if arm.flange_link not in links:
        raise document.error(("arm", "flange_link"), f"link {arm.flange_link!r} is not in {path.name}")
    if arm.flange_link not in chains:
        raise document.error(("arm", "flange_link"), f"link {arm.flange_link!r} is not below {base!r}")
    chain = chains[arm.flange_link]
    below = {name for name, joints_to in chains.items() if joints_to[:len(chain)] == chain} - {arm.flange_link}
    dropped = [j.get("name") for j in joints if j.find("child").get("link") in below and j.get("type") in MOVABLE_TYPES]
    keep = set(chains) - (below if dropped else set())
    for element in robot.findall("link") + robot.findall("joint"):
        ends = ("parent", "child") if element.tag == "joint" else ()
        names = {element.find(end).get("link") for end in ends} or {element.get("name")}
        if not names <= keep:
            robot.remove(element)
    beside = [j for j in robot.findall("joint") if j.get("type") in MOVABLE_TYPES and j not in chain]
    if beside:
        raise document.error(("arm", "path"), (
            f"joint {beside[0].get('name')!r} moves link {beside[0].find('child').get('link')!r}, beside the chain "
            f"from {base!r} to {arm.flange_link!r} that the arm must be: choose base_link and flange_link to leave "
            f"it out (a joint below flange_link is dropped), or make it fixed in a copy of {path.name}"))
    notes = (str(document.error(("arm", "flange_link"), (
        f"dropped the {len(below)} links below {arm.flange_link!r} in {path.name} with their joints (movable: "
        f"{', '.join(dropped)}): the palm takes their place on {arm.flange_link!r}"))),) if dropped else ()
    return _ArmChain(base, chain, dropped, notes)


def _base_link(arm: UrdfArm, links: dict[str, ET.Element], joints: list[ET.Element], loaded: LoadedDescription,
               path: Path) -> str:
    """The arm's base: ``arm.base_link``, else the URDF's only root link."""
    if arm.base_link is not None:
        if arm.base_link not in links:
            raise loaded.document.error(("arm", "base_link"), f"link {arm.base_link!r} is not in {path.name}")
        return arm.base_link
    children = {j.find("child").get("link") for j in joints}
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise loaded.document.error(("arm", "path"), f"{path.name} has {len(roots)} root links, expected 1")
    return roots[0]


def _check_joint_count(movable: list[str], chain: _ArmChain, arm: UrdfArm, loaded: LoadedDescription,
                       path: Path) -> None:
    """Refuse an arm of other than six movable joints from base to flange, naming them and saying
    how to proceed."""
    problem = joint_count_problem(f"the arm from {chain.base!r} to {arm.flange_link!r}", movable)
    if problem is None:
        return
    remedy = "choose base_link and flange_link so that six lie between them"
    if len(movable) > ARM_JOINT_COUNT:
        remedy += f", or make {len(movable) - ARM_JOINT_COUNT} of them fixed (type=\"fixed\") in a copy of {path.name}"
    if chain.dropped:
        remedy += f" ({', '.join(chain.dropped)} below flange_link {arm.flange_link!r} are dropped)"
    raise loaded.document.error(("arm", "path"), f"{problem}: {remedy}")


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
