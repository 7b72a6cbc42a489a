"""pybullet bodies as a tree of named frames, and their poses read in one batch per sample.

Frames are the URDF link frames (not pybullet's centre-of-mass frames): a body's base frame is
a child of ``world``, every other link frame a child of its parent link's frame, as in the URDF,
so a viewer can show the scene in any link's frame. Quaternions are (x, y, z, w), as pybullet
and Foxglove use them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

WORLD_FRAME = "world"
RENAMED_WORLD_LINK = "base_world"


@dataclass(frozen=True)
class BodyFrames:
    """The frames of one body: names, parents and how to read their world poses."""

    body: int
    links: tuple[int, ...]  # pybullet link index of each frame; -1 is the base
    frame_ids: tuple[str, ...]
    parent_frame_ids: tuple[str, ...]
    parent_rows: np.ndarray  # row of the parent frame in this body's poses, -1 for world
    base_inertial_inverse: tuple[tuple[float, ...], tuple[float, ...]]


def body_frames(client: int, body: int, link_names: dict[int, str]) -> BodyFrames:
    """Describe the frames of ``body``; ``link_names`` maps link index (-1 base) to frame id.

    A link called ``world`` (as robot URDFs often name their base) becomes ``base_world`` so
    that it does not collide with the world frame.
    """
    links = sorted(link_names)
    frame_ids = tuple(RENAMED_WORLD_LINK if link_names[link] == WORLD_FRAME else link_names[link]
                      for link in links)
    row_of = {link: row for row, link in enumerate(links)}
    parents, parent_rows = [], []
    for link in links:
        parent = -2 if link == -1 else p.getJointInfo(body, link, physicsClientId=client)[16]
        parent_rows.append(row_of[parent] if parent in row_of else -1)
        parents.append(frame_ids[row_of[parent]] if parent in row_of else WORLD_FRAME)
    inertial_position, inertial_orientation = p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]
    inverse = p.invertTransform(inertial_position, inertial_orientation, physicsClientId=client)
    return BodyFrames(body, tuple(links), frame_ids, tuple(parents), np.array(parent_rows, dtype=int),
                      (tuple(inverse[0]), tuple(inverse[1])))


def world_poses(client: int, frames: BodyFrames) -> tuple[np.ndarray, np.ndarray]:
    """World positions (n, 3) in m and orientations (n, 4) of every frame of the body."""
    poses = _world_pose_rows(client, frames)
    return (np.array([pose[0] for pose in poses], dtype=float).reshape(-1, 3),
            np.array([pose[1] for pose in poses], dtype=float).reshape(-1, 4))


@dataclass(frozen=True)
class FrameTree:
    """The frames of several bodies in one table, so a sample reads and relates them in one pass."""

    bodies: tuple[BodyFrames, ...]
    frame_ids: tuple[str, ...]
    parent_frame_ids: tuple[str, ...]
    parent_rows: np.ndarray  # row of the parent frame in the table, -1 for world


def frame_tree(bodies: list[BodyFrames]) -> FrameTree:
    """The frames of ``bodies`` in order, parent rows shifted to the table's rows."""
    rows, offset = [], 0
    for frames in bodies:
        rows.append(np.where(frames.parent_rows >= 0, frames.parent_rows + offset, -1))
        offset += len(frames.links)
    return FrameTree(tuple(bodies), tuple(f for frames in bodies for f in frames.frame_ids),
                     tuple(f for frames in bodies for f in frames.parent_frame_ids), np.concatenate(rows))


def relative_poses(client: int, tree: FrameTree) -> tuple[np.ndarray, np.ndarray]:
    """Every frame's pose in its parent frame: positions (n, 3) in m, orientations (n, 4)."""
    poses = np.array([position + orientation for frames in tree.bodies
                      for position, orientation in _world_pose_rows(client, frames)], dtype=float)
    return parent_relative(tree, poses[:, :3], poses[:, 3:])


def _world_pose_rows(client: int, frames: BodyFrames) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    """(position, orientation) of each frame in the world, as pybullet returns them (one call per body)."""
    poses = []
    if frames.links and frames.links[0] == -1:  # links are sorted: the base comes first
        com_position, com_orientation = p.getBasePositionAndOrientation(frames.body, physicsClientId=client)
        poses.append(p.multiplyTransforms(com_position, com_orientation, *frames.base_inertial_inverse,
                                          physicsClientId=client))
    child_links = frames.links[len(poses):]
    if child_links:
        states = p.getLinkStates(frames.body, child_links, computeForwardKinematics=True, physicsClientId=client)
        poses += [(state[4], state[5]) for state in states]
    return poses


def parent_relative(frames: BodyFrames | FrameTree, position: np.ndarray,
                    orientation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each frame's pose in its parent frame, from world poses (frames whose parent is world keep theirs)."""
    # the world frame as an extra last row, which parent row -1 picks
    parent_position = np.vstack([position, np.zeros(3)])[frames.parent_rows]
    parent_orientation = np.vstack([orientation, (0.0, 0.0, 0.0, 1.0)])[frames.parent_rows]
    inverse = quaternion_conjugate(parent_orientation)
    return rotate(inverse, position - parent_position), quaternion_multiply(inverse, orientation)


# Hamilton product a b, component c = sum over terms k of sign[k, c] a[A[k, c]] b[B[k, c]]:
#   x = aw bx + ax bw + ay bz - az by      y = aw by - ax bz + ay bw + az bx
#   z = aw bz + ax by - ay bx + az bw      w = aw bw - ax bx - ay by - az bz
_PRODUCT_A = np.array([[3, 3, 3, 3], [0, 0, 0, 0], [1, 1, 1, 1], [2, 2, 2, 2]])
_PRODUCT_B = np.array([[0, 1, 2, 3], [3, 2, 1, 0], [2, 3, 0, 1], [1, 0, 3, 2]])
_PRODUCT_SIGN = np.array([[1.0, 1.0, 1.0, 1.0], [1.0, -1.0, 1.0, -1.0], [1.0, 1.0, -1.0, -1.0],
                          [-1.0, 1.0, 1.0, -1.0]])


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Hamilton product a b of (n, 4) xyzw quaternions.

    All sixteen products in one gather (a handful of numpy calls instead of forty, which
    matters on the few dozen rows of a sample), summed term by term in the order written above.
    """
    terms = a.take(_PRODUCT_A, axis=1) * b.take(_PRODUCT_B, axis=1) * _PRODUCT_SIGN
    return terms[:, 0] + terms[:, 1] + terms[:, 2] + terms[:, 3]


def quaternion_conjugate(q: np.ndarray) -> np.ndarray:
    """Row-wise conjugate (the inverse, for unit quaternions)."""
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate the rows of ``v`` (n, 3) by the unit quaternions ``q`` (n, 4)."""
    u, w = q[:, :3], q[:, 3:]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def quaternions_from_x_to(direction: np.ndarray) -> np.ndarray:
    """Unit quaternions (n, 4) turning +x onto each unit row of ``direction`` (n, 3)."""
    # the shortest arc: axis x cross d = (0, -dz, dy), w = 1 + x . d, then normalised
    q = np.zeros((len(direction), 4))
    q[:, 1] = -direction[:, 2]
    q[:, 2] = direction[:, 1]
    q[:, 3] = 1.0 + direction[:, 0]
    q[q[:, 3] < 1e-9] = (0.0, 0.0, 1.0, 0.0)  # +x onto -x: any half turn about an axis normal to x
    return q / np.linalg.norm(q, axis=1, keepdims=True)


_NEXT_AXIS = np.array([1, 2, 0])  # component i of a x b is a[i+1] b[i+2] - a[i+2] b[i+1] (mod 3)
_AXIS_AFTER_NEXT = np.array([2, 0, 1])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays (np.cross costs more on small arrays)."""
    return (a.take(_NEXT_AXIS, axis=1) * b.take(_AXIS_AFTER_NEXT, axis=1)
            - a.take(_AXIS_AFTER_NEXT, axis=1) * b.take(_NEXT_AXIS, axis=1))
