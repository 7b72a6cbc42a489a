"""Fixed links folded into the links that carry them, and where their frames end up.

The robot is loaded with every link joined to its parent by a fixed joint folded into that
parent (its shapes join the parent's, its mass is added), so fewer links are stepped
(docs/speed.md). :func:`merge_fixed_links` does the folding on the URDF text, exactly. A merged
link has no index of its own any more: its frame (the palm, a finger's root or tip) is then a
fixed pose in the frame of the link that carries it. :func:`carried_frames` gives that pose for
every link of a URDF, from the URDF alone.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pybullet as p

from softsim.description import urdf_elements as ue
from softsim.description import soft_tags


Pose = tuple[tuple[float, float, float], tuple[float, float, float, float]]
"""A position (m) and an xyzw orientation quaternion."""


def compose_poses(first: Pose, second: Pose) -> Pose:
    """Pose ``second``, given in the frame of pose ``first``, in the frame ``first`` is given in,
    in double precision (pybullet's multiplyTransforms and invertTransform round to float32: a
    fingertip 0.12 m below the palm read 0.12000000477 m)."""
    (position, (x1, y1, z1, w1)), (offset, (x2, y2, z2, w2)) = first, second
    moved = np.asarray(position, float) + _rotation(first[1]) @ np.asarray(offset, float)
    turned = (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
              w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)
    return tuple(float(v) for v in moved), tuple(float(v) for v in turned)


def inverse_pose(pose: Pose) -> Pose:
    """The pose that :func:`compose_poses` undoes ``pose`` with, in double precision."""
    position, (x, y, z, w) = pose
    return tuple(float(v) for v in -_rotation(pose[1]).T @ np.asarray(position, float)), (-x, -y, -z, w)


def _rotation(quat_xyzw) -> np.ndarray:
    """The 3x3 rotation matrix of an xyzw quaternion (pybullet's, in double precision)."""
    return np.reshape(p.getMatrixFromQuaternion(quat_xyzw), (3, 3))


PYBULLET_MAX_LINKS = 128
"""pybullet's MAX_DEGREE_OF_FREEDOM (SharedMemoryPublic.h): a body with more links loads, but
reading its link or joint states fails (``getLinkState failed``)."""


def link_limit_problem(links: int, soft_joint_count: int) -> str | None:
    """What is wrong with a robot of ``links`` links once its fixed links are merged, or None
    within pybullet's limit."""
    if links <= PYBULLET_MAX_LINKS:
        return None
    return (f"the robot has {links} links once fixed links are merged ({soft_joint_count} soft joints): a scene "
            f"cannot load more than {PYBULLET_MAX_LINKS} (pybullet reports the state of at most "
            f"{PYBULLET_MAX_LINKS} links per body); use fewer segments, DOFs or fingers")


def merged_link_count(robot: ET.Element) -> int:
    """How many links a URDF robot has besides its base once its fixed links are merged: one per
    joint that is not fixed (what pybullet's ``getNumJoints`` gives for the merged robot)."""
    return sum(joint.get("type") != "fixed" for joint in robot.findall("joint"))


@dataclass(frozen=True)
class CarriedFrame:
    """A link frame as a fixed pose in the frame of the link that carries it after merging."""

    carrier: str
    """Name of the nearest ancestor (or the link itself) that is not joined by a fixed joint."""
    xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


def _origin(joint: ET.Element) -> tuple[tuple[float, ...], tuple[float, ...]]:
    origin = joint.find("origin")
    attributes = {} if origin is None else origin.attrib
    xyz = tuple(float(v) for v in attributes.get("xyz", "0 0 0").split())
    rpy = [float(v) for v in attributes.get("rpy", "0 0 0").split()]
    return xyz, p.getQuaternionFromEuler(rpy)


def carried_frames(urdf_text: str) -> dict[str, CarriedFrame]:
    """Every link of the URDF by name: its carrier link after fixed-link merging and its pose there."""
    robot = ET.fromstring(urdf_text)
    fixed_parent = {}
    for joint in robot.iter("joint"):
        if joint.get("type") == "fixed":
            fixed_parent[joint.find("child").get("link")] = (joint.find("parent").get("link"), _origin(joint))
    frames: dict[str, CarriedFrame] = {}

    def frame_of(link: str) -> CarriedFrame:
        if link not in frames:
            if link not in fixed_parent:
                frames[link] = CarriedFrame(link)
            else:
                parent, (xyz, quat) = fixed_parent[link]
                above = frame_of(parent)
                position, orientation = compose_poses((above.xyz_m, above.quat_xyzw), (xyz, quat))
                frames[link] = CarriedFrame(above.carrier, position, orientation)
        return frames[link]

    for link in robot.iter("link"):
        frame_of(link.get("name"))
    return frames


def merge_fixed_links(urdf_text: str) -> str:
    """The URDF with every link joined by a fixed joint folded into its carrier: the carrier's
    ``<inertial>`` the exact combination of the links' (masses, centres of mass and inertias,
    parallel axes), their visuals and collisions moved into its frame, and the movable joints
    below a folded link hung from the carrier at the composed pose.

    Not pybullet's ``URDF_MERGE_FIXED_LINKS``: it takes the carrier's own mass to sit at the
    carrier's frame origin, not at its centre of mass. Each finger's last segment then had its
    1.4 g at its joint, 2.5 mm from where it is (a fingertip frame is merged into it), and the
    palm link's centre of mass was 0.7 mm off with its inertia 13 % low.
    """
    robot = ET.fromstring(urdf_text)
    frames = carried_frames(urdf_text)
    links = {link.get("name"): link for link in robot.findall("link")}
    parts: dict[str, list[ue.RigidPart]] = {}
    for name, link in links.items():
        carrier, pose = frames[name].carrier, _matrix(frames[name])
        inertial = link.find("inertial")
        if inertial is not None:
            mass_kg = float(inertial.find("mass").get("value"))
            frame = pose @ ue.origin_transform(inertial)
            parts.setdefault(carrier, []).append(ue.placed_part(mass_kg, ue.inertia_matrix(inertial.find("inertia")), frame))
        if carrier != name:
            links[carrier].extend(ue.placed_copy(shape, pose @ ue.origin_transform(shape))
                                  for shape in link if shape.tag in ("visual", "collision"))
            robot.remove(link)
    for carrier, carried in parts.items():
        own = links[carrier].find("inertial")
        if len(carried) > (own is not None):  # it received a folded link's mass
            if own is not None:
                links[carrier].remove(own)
            links[carrier].insert(0, ue.combined_inertial(carried))
    for joint in robot.findall("joint"):
        parent = joint.find("parent")
        if joint.get("type") == "fixed":
            robot.remove(joint)
        elif frames[parent.get("link")].carrier != parent.get("link"):
            frame = frames[parent.get("link")]
            placed = _matrix(frame) @ ue.origin_transform(joint)
            for old in joint.findall("origin"):
                joint.remove(old)
            joint.insert(0, ue.origin(*ue.pose_of(placed)))
            parent.set("link", frame.carrier)
    return soft_tags.urdf_text(robot)


def _matrix(frame: CarriedFrame) -> np.ndarray:
    """The 4x4 transform of a carried frame in its carrier."""
    matrix = np.eye(4)
    matrix[:3, :3] = _rotation(frame.quat_xyzw)
    matrix[:3, 3] = frame.xyz_m
    return matrix
