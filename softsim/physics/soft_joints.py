"""The soft joints of a loaded pybullet body, as arrays the solver's kernels work on.

The table is built once per loaded model from the compiled URDF's tags (see
``softsim.description.soft_tags``) and never changes during a run: all per-step state lives in
the solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from softsim.description.soft_tags import ChannelTag, SoftJointTag
from softsim.errors import SoftsimError


@dataclass(frozen=True)
class SoftJointTable:
    """Soft-joint DOFs of one body: pybullet indices and per-DOF parameters (SI units).

    Arrays are indexed by soft DOF (in the order of the URDF's tags). ``finger_of[i]`` and
    ``channel_of[i]`` index ``fingers`` and ``channels``.
    """

    body: int
    joint_index: np.ndarray  # pybullet joint index of each soft DOF
    names: tuple[str, ...]
    dofs: tuple[str, ...]
    stiffness: np.ndarray  # N m/rad (N/m for stretch)
    damping: np.ndarray  # N m s/rad (N s/m for stretch)
    rest: np.ndarray  # rad (m), at zero pressure
    bend_share: np.ndarray  # fraction of the channel's tip angle this DOF takes
    segment: np.ndarray
    finger_of: np.ndarray
    channel_of: np.ndarray
    fingers: tuple[str, ...]
    channels: tuple[ChannelTag, ...]

    @property
    def count(self) -> int:
        """Number of soft DOFs."""
        return len(self.names)

    def finger_dofs(self, finger: int) -> np.ndarray:
        """Indices (into this table) of the soft DOFs of finger number ``finger``."""
        return np.flatnonzero(self.finger_of == finger)


def joint_indices_by_name(physics_client: int, body: int) -> dict[str, int]:
    """Map each joint name of ``body`` to its pybullet joint index."""
    return {
        p.getJointInfo(body, j, physicsClientId=physics_client)[1].decode(): j
        for j in range(p.getNumJoints(body, physicsClientId=physics_client))
    }


def movable_joints(physics_client: int, body: int) -> list[int]:
    """Joint indices of ``body`` with a DOF (not fixed), in the order pybullet's dynamics and IK
    calls expect."""
    return [
        j
        for j in range(p.getNumJoints(body, physicsClientId=physics_client))
        if p.getJointInfo(body, j, physicsClientId=physics_client)[2] != p.JOINT_FIXED
    ]


def link_indices_by_name(physics_client: int, body: int) -> dict[str, int]:
    """Map each link name of ``body`` to its pybullet link index (the base is -1)."""
    names = {p.getBodyInfo(body, physicsClientId=physics_client)[0].decode(): -1}
    for j in range(p.getNumJoints(body, physicsClientId=physics_client)):
        names[p.getJointInfo(body, j, physicsClientId=physics_client)[12].decode()] = j
    return names


def build_table(
    physics_client: int,
    body: int,
    soft_joints: tuple[SoftJointTag, ...] | list[SoftJointTag],
    channels: tuple[ChannelTag, ...] | list[ChannelTag],
) -> SoftJointTable:
    """Match the tags of a compiled model to the joints of the loaded ``body``."""
    index = joint_indices_by_name(physics_client, body)
    missing = [t.joint_name for t in soft_joints if t.joint_name not in index]
    if missing:
        raise SoftsimError(f"soft joints not in the loaded body: {', '.join(missing[:5])}")
    fingers = tuple(dict.fromkeys(t.finger for t in soft_joints))
    channel_names = [c.name for c in channels]
    unknown = sorted({t.channel for t in soft_joints} - set(channel_names))
    if unknown:
        raise SoftsimError(f"soft joints name channels with no channel tag: {', '.join(unknown)}")
    return SoftJointTable(
        body=body,
        joint_index=np.array([index[t.joint_name] for t in soft_joints], dtype=int),
        names=tuple(t.joint_name for t in soft_joints),
        dofs=tuple(t.dof for t in soft_joints),
        stiffness=np.array([t.stiffness for t in soft_joints], dtype=float),
        damping=np.array([t.damping for t in soft_joints], dtype=float),
        rest=np.array([t.rest for t in soft_joints], dtype=float),
        bend_share=np.array([t.bend_share for t in soft_joints], dtype=float),
        segment=np.array([t.segment for t in soft_joints], dtype=int),
        finger_of=np.array([fingers.index(t.finger) for t in soft_joints], dtype=int),
        channel_of=np.array([channel_names.index(t.channel) for t in soft_joints], dtype=int),
        fingers=fingers,
        channels=tuple(channels),
    )
