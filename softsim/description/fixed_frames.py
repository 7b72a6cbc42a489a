"""Where each URDF link's frame ends up when pybullet merges fixed links.

Loading with ``URDF_MERGE_FIXED_LINKS`` folds every link joined to its parent by a fixed joint
into that parent (its shapes become children of the parent's compound, its mass is added), so
fewer links are stepped (docs/speed.md). A merged link has no index of its own any more: its
frame (the palm, a finger's root or tip) is then a fixed pose in the frame of the link that
carries it. :func:`carried_frames` gives that pose for every link of a URDF, from the URDF alone.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import pybullet as p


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
                position, orientation = p.multiplyTransforms(above.xyz_m, above.quat_xyzw, xyz, quat)
                frames[link] = CarriedFrame(above.carrier, tuple(position), tuple(orientation))
        return frames[link]

    for link in robot.iter("link"):
        frame_of(link.get("name"))
    return frames
