"""The finger test stand: one finger of a description (or its whole gripper) on a fixed base.

The finger is built by the same compiler code as the full robot (``finger_elements``), on a
fixed base link, with its root frame equal to the world frame: x along the unbent finger, y the
bending direction, z the bend axis. Benches and validation tests load it, set a tip load or a
pressure, and hold the solver to the analytic references.
"""

from __future__ import annotations

import collections
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pybullet as p
from pydantic import ValidationError

from softsim.description import urdf_elements as ue
from softsim.description.compiler import PALM_LINK, compile_description, finger_elements, is_yaml_description
from softsim.description.model import FingerTemplate, PlacedFinger, load_description
from softsim.description.soft_tags import channel_element, read_soft_tags, urdf_text
from softsim.errors import Location, SoftsimError
from softsim.physics.engine import connect
from softsim.physics.soft_joints import build_table, link_indices_by_name
from softsim.physics.solver import ExternalForce, SoftJointSolver, SolverSettings
from softsim.source import first_problem


OVERRIDE_OPTIONS = {"segments": "--segments", "damping.ratio": "--damping-ratio"}
"""The bench option that sets each overridden finger field, for messages."""


@dataclass(frozen=True)
class FingerOverrides:
    """Changes to a description's finger for a bench (None keeps the description's value)."""

    segments: int | None = None
    youngs_modulus_pa: float | None = None
    density_kg_m3: float | None = None
    damping_ratio: float | None = None
    joint_placement: str | None = None

    def apply(self, spec: FingerTemplate) -> FingerTemplate:
        """The finger spec with these overrides, validated like a description."""
        material = spec.material.model_copy(
            update={k: v for k, v in (("youngs_modulus_pa", self.youngs_modulus_pa),
                                      ("density_kg_m3", self.density_kg_m3)) if v is not None}
        )
        damping = spec.damping
        if self.damping_ratio is not None:
            damping = damping.model_copy(update={"ratio": self.damping_ratio})
        update = {"material": material, "damping": damping}
        if self.segments is not None:
            update["segments"] = self.segments
        if self.joint_placement is not None:
            update["joint_placement"] = self.joint_placement
        data = {**spec.model_dump(), **_dumped(update)}
        try:
            return FingerTemplate.model_validate(data)
        except ValidationError as error:
            field, message = first_problem(error, data)
            raise SoftsimError(message, field_path=OVERRIDE_OPTIONS.get(field, field)) from None


def _dumped(update: dict) -> dict:
    return {k: (v.model_dump() if hasattr(v, "model_dump") else v) for k, v in update.items()}


@dataclass(frozen=True)
class FingerModel:
    """A stand-alone finger: its URDF and the numbers the references need."""

    urdf_text: str
    name: str
    length_m: float
    bending_stiffness_nm2: float  # E I about the bend axis
    mass_per_length_kg_m: float
    spec: FingerTemplate


def finger_model(description_path: str | Path, finger: int = 0,
                 overrides: FingerOverrides = FingerOverrides()) -> FingerModel:
    """Finger number ``finger`` of a description alone on a fixed stand, root frame = world."""
    loaded = _yaml_description(description_path)
    if not 0 <= finger < len(loaded.fingers):
        raise SoftsimError(f"finger {finger} does not exist; the description has "
                           f"{len(loaded.fingers)} (0..{len(loaded.fingers) - 1})",
                           field_path="--finger")
    placed = loaded.fingers[finger]
    spec = overrides.apply(placed.spec)
    if "bend" not in spec.dofs:  # every finger bench loads, bends or vibrates the bend DOFs
        raise SoftsimError(f"finger {placed.name!r} has no bend DOF (dofs: {', '.join(spec.dofs)}): the finger "
                           "benches measure bending", Location(description_path), "dofs")
    stand = PlacedFinger(placed.name, spec, placed.channel, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), placed.field_path)
    return _stand(loaded, [stand])


def gripper_model(description_path: str | Path) -> FingerModel:
    """The whole gripper of a description on a fixed palm (palm frame = world; fingers hang
    along -z when gravity is on); numbers are those of its first finger."""
    loaded = _yaml_description(description_path)
    return _stand(loaded, list(loaded.fingers))


def _yaml_description(path: str | Path):
    """The loaded YAML description; a .urdf or .urdf.xacro is refused plainly: a stand is built
    from the description's finger templates, which a compiled URDF no longer holds."""
    if not is_yaml_description(path):
        stem = Path(path).name.removesuffix(".xacro").removesuffix(".urdf")
        twin = Path(path).with_name(f"{stem}.yaml")
        named = f" ({twin} is there)" if twin.is_file() else ""
        raise SoftsimError("the finger benches build their stand from a YAML description's finger "
                           f"templates; give the YAML twin of this description{named}", Location(path))
    return load_description(path)


def _stand(loaded, fingers: list[PlacedFinger]) -> FingerModel:
    """URDF of ``fingers`` on a fixed base link named like the palm, with their channels."""
    profiles = {c.name: c.curvature_profile for c in loaded.description.actuation.channels}
    used = {f.channel for f in fingers}
    robot = ET.Element("robot", {"name": f"{loaded.description.name}_stand"})
    for channel in compile_description(loaded).channels:
        if channel.name in used:
            robot.append(channel_element(channel))
    robot.append(ue.link(PALM_LINK, 1.0, (1e-3, 1e-3, 1e-3)))
    for finger in fingers:
        robot.extend(finger_elements(finger, profiles[finger.channel]))
    text = urdf_text(robot)
    spec = fingers[0].spec
    ds = spec.length_m / spec.segments
    bend = [t for t in read_soft_tags(text)[0] if t.dof == "bend"]
    return FingerModel(
        urdf_text=text,
        name=fingers[0].name,
        length_m=spec.length_m,
        bending_stiffness_nm2=bend[0].stiffness * ds if bend else math.nan,
        mass_per_length_kg_m=spec.material.density_kg_m3 * spec.width_m * spec.thickness_m,
        spec=spec,
    )


class FingerRig:
    """A finger model loaded in its own pybullet world, with its solver."""

    def __init__(self, model: FingerModel, settings: SolverSettings = SolverSettings(),
                 gravity_m_s2: float = 0.0):
        self.model = model
        self.client = connect()
        p.setGravity(0.0, 0.0, -gravity_m_s2, physicsClientId=self.client)
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "finger.urdf")
            Path(path).write_text(model.urdf_text)
            self.body = p.loadURDF(path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                                   physicsClientId=self.client)
        tags, channels = read_soft_tags(model.urdf_text)
        self.solver = SoftJointSolver(self.client, build_table(self.client, self.body, tags, channels),
                                      settings)
        self.tip_link = link_indices_by_name(self.client, self.body)[f"{model.name}_tip"]

    def close(self) -> None:
        p.disconnect(self.client)

    def __enter__(self) -> FingerRig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def set_tip_force(self, force_n: float) -> None:
        """A constant tip force (N) along +y, perpendicular to the unbent finger."""
        self.solver.external_forces[:] = [ExternalForce(self.tip_link, (0.0, float(force_n), 0.0))]

    def bend_statically(self, tip_force_n: float) -> None:
        """Put the finger at rest in its linear static shape under a tip force (N, +y).

        Each bend joint takes F (L - x_joint) / k: a smooth initial shape that excites the
        first mode, not the chain's highest ones, and needs no settling run.
        """
        spec = self.model.spec
        n, ds = spec.segments, spec.length_m / spec.segments
        offset = 0.5 if spec.joint_placement == "midpoint" else 0.0
        solver = self.solver
        bend = [i for i, dof in enumerate(solver.table.dofs) if dof == "bend"]
        for i, x in zip(bend, (np.arange(n) + offset) * ds):
            angle = tip_force_n * (spec.length_m - x) / solver.stiffness[i]
            p.resetJointState(self.body, int(solver.table.joint_index[i]), angle, 0.0,
                              physicsClientId=self.client)
        solver.sync()

    def tip_position_m(self) -> np.ndarray:
        """Tip position (m) in the finger's root frame."""
        state = p.getLinkState(self.body, self.tip_link, computeForwardKinematics=True,
                               physicsClientId=self.client)
        return np.array(state[4])

    def centreline_m(self) -> np.ndarray:
        """(x, y) of the root, every soft joint and the tip, in the root frame (m)."""
        links = [int(j) for j in self.solver.table.joint_index] + [self.tip_link]
        states = p.getLinkStates(self.body, links, computeForwardKinematics=True,
                                 physicsClientId=self.client)
        return np.array([[0.0, 0.0]] + [list(s[4][:2]) for s in states])

    def tip_angle_rad(self) -> float:
        """Angle of the tip's x axis from the root's x axis, in the bending plane."""
        state = p.getLinkState(self.body, self.tip_link, computeForwardKinematics=True,
                               physicsClientId=self.client)
        axis = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)[:, 0]
        return math.atan2(axis[1], axis[0])

    def run(self, duration_s: float) -> None:
        """Step for ``duration_s`` of simulated time."""
        for _ in range(max(1, round(duration_s / self.solver.settings.dt_s))):
            self.solver.step()

    def settle(self, max_time_s: float = 30.0) -> float | None:
        """Step until the finger is at rest (:class:`RestDetector`, over a period of its slowest
        mode as modelled); the time it took, or None if it still moves after ``max_time_s``."""
        start = self.solver.time_s
        dt = self.solver.settings.dt_s
        slowest_hz = float(np.min(self.solver.first_frequency_hz))  # per finger
        rest = RestDetector(self.solver.q, dt, 1.0 / slowest_hz)
        while self.solver.time_s - start < max_time_s:
            self.solver.step()
            if rest.still(self.solver.q):
                return self.solver.time_s - start
        return None


REST_FRACTION = 1e-6
"""How far a chain may still move over a window, as a fraction of how far it moved from its
start, and be at rest (a damped mode at ratio 0.1 then lies within about 2e-6 of its rest)."""
REST_FLOOR_RAD = 1e-12
"""Absolute floor of that bound (rad): a chain that does not move at all is at rest."""


class RestDetector:
    """Decides when a chain has come to rest: over the last window, one period of its slowest
    mode (at least 50 ms and 4 steps), no joint's positions spread over more than
    :data:`REST_FRACTION` of the chain's largest move from its start.

    Relative, over a whole period: an absolute speed bound (1e-5 rad/s for 50 ms, before) called
    a tiny load's finger settled at 93 % of its deflection, and a coarse step's turning point
    settled too.
    """

    def __init__(self, q_start: np.ndarray, dt_s: float, period_s: float):
        self.q_start = np.array(q_start, dtype=float)
        self.window = max(4, math.ceil(max(0.05, period_s) / dt_s))
        self.history: collections.deque = collections.deque(maxlen=self.window + 1)

    def still(self, q: np.ndarray) -> bool:
        """Record this step's joint positions; whether the chain is at rest now."""
        q = np.array(q, dtype=float)
        self.history.append(q)
        if len(self.history) <= self.window:
            return False
        moved = float(np.max(np.abs(q - self.q_start)))
        # the spread over the window, not the change across it: an oscillation at the window's
        # own period comes back to where it was a period ago (the 40-segment finger was called
        # at rest 7 um from its rest, more than its discretisation error)
        change = float(np.max(np.ptp(np.asarray(self.history), axis=0)))
        return change <= REST_FRACTION * moved + REST_FLOOR_RAD
