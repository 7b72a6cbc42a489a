"""Compile a description to one URDF with soft-joint tags: the stage between input and world.

The compiled URDF is one kinematic tree: the arm, a fixed ``palm`` link on the arm's flange (the
mount pose), and per finger ``F``:

- ``F_root`` fixed on the palm at the finger's root; x along the unbent finger (out of the palm
  face), y the bending direction (toward the gripper axis), z the bend axis.
- N soft joints, segment length ds = L / N. ``midpoint`` placement: joint i at x = (i + 1/2) ds,
  bodies ds long, the last ds / 2, ``F_root`` carrying the first half segment. ``ends``: joint i
  at x = i ds, bodies ds long, ``F_root`` without a body.
- Each DOF of soft joint i is the URDF joint ``F_s{i}_{dof}`` (bend: revolute about +z, lateral:
  revolute about +y, twist: revolute about +x, stretch: prismatic along +x), chained in the order
  bend, lateral, twist, stretch through massless-looking links ``F_s{i}_{dof}_link``
  (1e-6 kg, 1e-12 kg m^2); the last DOF's child is the segment body ``F_seg{i}``, a box of
  length x thickness x width (frame at the joint, box centred half a length along x).
- ``F_tip``, a frame at x = L.

Each soft joint carries a ``<softsim:soft_joint>`` tag (stiffness and damping from
:mod:`softsim.description.mechanics`, ``bend_share`` the channel's curvature weight of the
segment), and every channel a ``<softsim:channel>`` tag under ``<robot>``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from softsim.description import urdf_elements as ue
from softsim.description.arm import (
    ARM_JOINT_COUNT, MOVABLE_TYPES, ArmParts, JointLimits, build_dh_arm, joint_count_problem, joint_limits,
    merge_urdf_arm, motor_limit_problem,
)
from softsim.description.mechanics import (
    first_bending_omega_rad_s,
    proportional_damping,
    segment_stiffness,
)
from softsim.description.model import (
    BoxPalm,
    Channel,
    CylinderPalm,
    DhArm,
    FileCalibration,
    LoadedDescription,
    PlacedFinger,
    load_description,
    palm_height_m,
)
from softsim.description import soft_tags
from softsim.description.soft_tags import (
    DOFS,
    ChannelTag,
    SoftJointTag,
    channel_element,
    register_namespace,
    soft_joint_element,
    soft_tags_of,
    urdf_text,
)
from softsim.description.fixed_frames import link_limit_problem, merged_link_count
from softsim.description.urdf_source import (
    UrdfSource, check_structure, fill_missing_inertials, parse_urdf, repair_inertias,
)
from softsim.atomic_file import write_atomically
from softsim.errors import Location
from softsim.physics.bending_map import CalibrationFile
from softsim.source import ROOT_FIELD, load_model, read_text

PALM_LINK = "palm"
SOFT_REVOLUTE_LIMIT_RAD = math.pi
SOFT_STRETCH_LIMIT_FRACTION = 0.5
SOFT_JOINT_EFFORT = 1e6
SOFT_JOINT_VELOCITY = 1e6
_AXES = {"bend": (0.0, 0.0, 1.0), "lateral": (0.0, 1.0, 0.0), "twist": (1.0, 0.0, 0.0),
         "stretch": (1.0, 0.0, 0.0)}


@dataclass(frozen=True)
class CompiledModel:
    """A compiled robot: the URDF text and the solver's tables read back from it."""

    name: str
    urdf_text: str
    soft_joints: tuple[SoftJointTag, ...]
    channels: tuple[ChannelTag, ...]
    arm_joint_names: tuple[str, ...]
    arm_joint_limits: tuple[JointLimits, ...]
    """Limits of the arm joints, in the order of ``arm_joint_names``."""
    link_count: int
    joint_count: int
    notes: tuple[str, ...] = ()
    """What compiling changed from its inputs or what a scene will make of them, one located line
    each: arm links dropped below the flange, inertias no body has, links without an inertial, a
    channel driven past its calibration's data, more links than a scene can load."""

    @property
    def arm_joint_count(self) -> int:
        """Number of movable arm joints (every movable joint without a soft-joint tag)."""
        return len(self.arm_joint_names)

    @property
    def soft_joint_count(self) -> int:
        """Number of soft URDF joints (one per DOF per segment)."""
        return len(self.soft_joints)

    @property
    def channel_count(self) -> int:
        """Number of air channels."""
        return len(self.channels)

    def summary(self) -> str:
        """One line: robot name and its counts."""
        counts = ((self.link_count, "link"), (self.joint_count, "joint"), (self.arm_joint_count, "movable arm joint"),
                  (self.soft_joint_count, "soft joint"), (self.channel_count, "channel"))
        return f"{self.name}: " + ", ".join(f"{n} {name}{'' if n == 1 else 's'}" for n, name in counts)


URDF_SUFFIXES = (".xacro", ".urdf")
"""Description files compiled from URDF text (through xacro, or a tagged URDF as it is); any
other file is a YAML description."""


def is_yaml_description(path: str | Path) -> bool:
    """Whether a description file is YAML (editable: overrides, sweeps and the finger benches need
    its templates) rather than URDF text (``.urdf``, ``.urdf.xacro``)."""
    return Path(path).suffix.lower() not in URDF_SUFFIXES


def compile_file(path: str | Path) -> CompiledModel:
    """Compile a description file: YAML, ``.xacro`` (through xacro), or an already tagged ``.urdf``."""
    from softsim.description.xacro_input import process_xacro

    path = Path(path)
    if path.suffix == ".xacro":
        return compiled_from_urdf(process_xacro(path), Location(path))
    if path.suffix == ".urdf":
        return compiled_from_urdf(read_text(path), Location(path), text_is_the_file=True)
    return compile_description(load_description(path))


def compile_description(loaded: LoadedDescription) -> CompiledModel:
    """Compile a loaded YAML description to a CompiledModel."""
    description = loaded.description
    arm = description.arm
    parts = build_dh_arm(arm) if isinstance(arm, DhArm) else merge_urdf_arm(arm, loaded)
    register_namespace()
    robot = ET.Element("robot", {"name": description.name})
    channels = [_channel_tag(channel, index, loaded) for index, channel in enumerate(description.actuation.channels)]
    for tag, _ in channels:
        robot.append(channel_element(tag))
    robot.extend(parts.elements)
    robot.append(ue.material("softsim_palm", (0.3, 0.3, 0.35, 1.0)))
    robot.append(ue.material("softsim_finger", (0.95, 0.95, 0.9, 1.0)))
    _check_names_free(parts, loaded)
    robot.append(palm_link(description.gripper.palm))
    robot.append(
        ue.joint("palm_joint", "fixed", parts.flange_link, PALM_LINK, description.mount.xyz_m, description.mount.rpy_rad)
    )
    profiles = {c.name: c.curvature_profile for c in description.actuation.channels}
    for finger in loaded.fingers:
        robot.extend(finger_elements(finger, profiles[finger.channel]))
    notes = parts.notes + tuple(note for _, note in channels if note)
    return compiled_from_urdf(urdf_text(robot), loaded.document.locate(()), notes=notes)


def _channel_tag(channel: Channel, index: int, loaded: LoadedDescription) -> tuple[ChannelTag, str | None]:
    """The channel's tag, its bending map read from the calibration file where it names one, and
    a note when ``max_pressure_pa`` goes past the pressures that file's fit rests on."""
    note = None
    if isinstance(channel.calibration, FileCalibration):
        calibration = load_model(CalibrationFile, loaded.resolve_path(channel.calibration.file))
        bending = calibration.bending_map()
        note = _extrapolation_note(channel, index, calibration, loaded)
    else:
        bending = channel.calibration.bending_map()
    _check_bends_forward(bending, channel, ("actuation", "channels", index, "calibration"), loaded)
    return ChannelTag(channel.name, channel.max_pressure_pa, channel.lag_s, bending.model, bending.parameters), note


def _extrapolation_note(channel: Channel, index: int, calibration: CalibrationFile,
                        loaded: LoadedDescription) -> str | None:
    """A located note when the channel is driven above its calibration's data (the file's
    ``pressure_range_pa``; docs/calibration.md: do not extrapolate), None otherwise. Not refused:
    a saturating map may hold well past its data, and only the user can know."""
    if calibration.pressure_range_pa is None or channel.max_pressure_pa <= calibration.pressure_range_pa[1]:
        return None
    top_kpa, max_kpa = calibration.pressure_range_pa[1] / 1e3, channel.max_pressure_pa / 1e3
    return str(loaded.document.error(("actuation", "channels", index, "max_pressure_pa"), (
        f"the map is extrapolated from {top_kpa:g} kPa to {max_kpa:g} kPa: calibration file "
        f"{channel.calibration.file!r} was fitted to data up to {top_kpa:g} kPa (its pressure_range_pa)")))


BACKWARD_TOLERANCE_RAD = 1e-3
"""How much a map may bend back as pressure rises (round-off of a fit's flat top) before it is refused."""


def _check_bends_forward(bending, channel: Channel, where: tuple, loaded: LoadedDescription) -> None:
    """Refuse a map that, between 0 Pa and the channel's maximum, bends the finger backwards
    (below 0 rad) or less as pressure rises: a PneuNet channel bends one way, more with more air,
    and such a map is a fit gone wrong (a polynomial past its data, a sign slip) that would
    otherwise run silently."""
    pressures_pa = np.linspace(0.0, channel.max_pressure_pa, 201)
    angles_rad = np.asarray(bending.tip_angle_rad(pressures_pa), dtype=float)
    fall_rad = np.maximum.accumulate(angles_rad) - angles_rad  # below the most it reached at less pressure
    if angles_rad.min() < -BACKWARD_TOLERANCE_RAD:
        k = int(np.argmin(angles_rad))
        problem = f"bends the finger backwards: {angles_rad[k]:.3g} rad at {pressures_pa[k]:.4g} Pa"
    elif fall_rad.max() > BACKWARD_TOLERANCE_RAD:
        k = int(np.argmax(fall_rad))
        problem = (f"bends the finger less as pressure rises: {angles_rad[k]:.4g} rad at {pressures_pa[k]:.4g} Pa, "
                   f"{fall_rad[k]:.3g} rad below its bend at a lower pressure")
    else:
        return
    raise loaded.document.error(where, f"the map {problem}, within 0..max_pressure_pa ({channel.max_pressure_pa:g} Pa) "
                                "of channel " f"{channel.name!r}: refit it over the whole range, or lower max_pressure_pa")


def _check_names_free(parts: ArmParts, loaded: LoadedDescription) -> None:
    """Refuse gripper link names that the arm already uses."""
    taken = set(parts.link_names)
    if PALM_LINK in taken:
        raise loaded.document.error(("arm",), f"the arm already has a link named {PALM_LINK!r}")
    for finger in loaded.fingers:
        clash = sorted(n for n in taken if n.startswith(f"{finger.name}_"))
        if clash:
            raise loaded.document.error(
                finger.field_path[:-1], f"finger name {finger.name!r} clashes with arm link {clash[0]!r}"
            )


def palm_link(palm: CylinderPalm | BoxPalm) -> ET.Element:
    """The palm link: frame on the face against the flange, body centred at z = -height / 2."""
    height = palm_height_m(palm)
    if isinstance(palm, CylinderPalm):
        geometry = ue.cylinder(palm.radius_m, height)
        inertia = ue.cylinder_inertia_kg_m2(palm.mass_kg, palm.radius_m, height)
    else:
        geometry = ue.box(palm.size_m)
        inertia = ue.box_inertia_kg_m2(palm.mass_kg, palm.size_m)
    return ue.link(PALM_LINK, palm.mass_kg, inertia, (0.0, 0.0, -height / 2), geometry=geometry,
                   material="softsim_palm")


def segment_weights(curvature_profile: tuple[float, ...] | None, segments: int) -> tuple[float, ...]:
    """The profile's weight on each of ``segments`` equal pieces of the finger (uniform when None).

    A profile is the curvature as a step function over as many equal pieces of the finger as it
    has weights, so a finger cut into other segments (an override, a sweep, a bench's --segments)
    takes the profile's mean over each of its own pieces: the curvature along the finger, not
    its discretisation, is what the profile describes.
    """
    if curvature_profile is None:
        return (1.0,) * segments
    if len(curvature_profile) == segments:
        return tuple(curvature_profile)
    pieces = len(curvature_profile)
    cumulative = np.concatenate([[0.0], np.cumsum(curvature_profile)]) / pieces
    at_edges = np.interp(np.linspace(0.0, 1.0, segments + 1), np.linspace(0.0, 1.0, pieces + 1), cumulative)
    return tuple(float(w) for w in np.diff(at_edges) * segments)


def finger_soft_joints(finger: PlacedFinger, curvature_profile: tuple[float, ...] | None) -> list[SoftJointTag]:
    """The soft-joint tags of one finger, segment by segment, DOFs in bend-lateral-twist-stretch order.

    Stiffness: :func:`~softsim.description.mechanics.segment_stiffness` unless given directly.
    Damping: c = (2 zeta / omega_1) k with omega_1 of the finger's first bending mode, using
    E I_z (or the given bending stiffness times ds), unless a coefficient is given directly.
    """
    spec = finger.spec
    n = spec.segments
    ds = spec.length_m / n
    material = spec.material
    given_stiffness = spec.stiffness.model_dump()
    given_damping = spec.damping.coefficient.model_dump()
    bending_rigidity = (
        given_stiffness["bend"] * ds if given_stiffness["bend"] is not None
        else material.youngs_modulus_pa * spec.width_m * spec.thickness_m**3 / 12
    )
    omega_1 = first_bending_omega_rad_s(
        bending_rigidity, material.density_kg_m3, spec.width_m, spec.thickness_m, spec.length_m
    )
    weights = segment_weights(curvature_profile, n)
    total = sum(weights)
    tags = []
    for i in range(n):
        for dof in (d for d in DOFS if d in spec.dofs):
            k = given_stiffness[dof]
            if k is None:
                k = segment_stiffness(dof, material.youngs_modulus_pa, material.poisson_ratio,
                                      spec.width_m, spec.thickness_m, ds)
            c = given_damping[dof]
            if c is None:
                c = proportional_damping(k, spec.damping.ratio, omega_1)
            tags.append(
                SoftJointTag(
                    joint_name=f"{finger.name}_s{i}_{dof}",
                    finger=finger.name,
                    segment=i,
                    dof=dof,
                    channel=finger.channel,
                    stiffness=k,
                    damping=c,
                    rest=0.0,
                    bend_share=weights[i] / total if dof == "bend" else 0.0,
                )
            )
    return tags


def finger_elements(finger: PlacedFinger, curvature_profile: tuple[float, ...] | None) -> list[ET.Element]:
    """URDF links and tagged joints of one finger (see the module docstring for the layout)."""
    spec = finger.spec
    name, n = finger.name, spec.segments
    ds = spec.length_m / n
    density = spec.material.density_kg_m3
    section = (spec.thickness_m, spec.width_m)
    if spec.joint_placement == "midpoint":
        root_piece, first_joint_x = ds / 2, ds / 2
        lengths = [ds] * (n - 1) + [ds / 2]
    else:
        root_piece, first_joint_x = 0.0, 0.0
        lengths = [ds] * n
    elements = [
        _body_link(f"{name}_root", root_piece, section, density),
        ue.joint(f"{name}_root_joint", "fixed", PALM_LINK, f"{name}_root", finger.root_xyz_m, finger.root_rpy_rad),
    ]
    tags = finger_soft_joints(finger, curvature_profile)
    dofs_per_joint = len(tags) // n
    parent = f"{name}_root"
    for i in range(n):
        x = first_joint_x if i == 0 else lengths[i - 1]
        segment_tags = tags[i * dofs_per_joint:(i + 1) * dofs_per_joint]
        for position, tag in enumerate(segment_tags):
            last = position == len(segment_tags) - 1
            child = f"{name}_seg{i}" if last else f"{tag.joint_name}_link"
            if tag.dof == "stretch":
                kind, lower, upper = "prismatic", -SOFT_STRETCH_LIMIT_FRACTION * spec.length_m, SOFT_STRETCH_LIMIT_FRACTION * spec.length_m
            else:
                kind, lower, upper = "revolute", -SOFT_REVOLUTE_LIMIT_RAD, SOFT_REVOLUTE_LIMIT_RAD
            element = ue.joint(tag.joint_name, kind, parent, child, (x if position == 0 else 0.0, 0.0, 0.0),
                               axis=_AXES[tag.dof], limit=(lower, upper, SOFT_JOINT_EFFORT, SOFT_JOINT_VELOCITY),
                               damping=0.0)
            element.append(soft_joint_element(tag))
            if not last:
                elements.append(ue.link(child))
            elements.append(element)
            parent = child
        elements.append(_body_link(f"{name}_seg{i}", lengths[i], section, density))
    elements.append(ue.link(f"{name}_tip"))
    elements.append(ue.joint(f"{name}_tip_joint", "fixed", f"{name}_seg{n - 1}", f"{name}_tip", (lengths[-1], 0.0, 0.0)))
    return elements


def _body_link(link_name: str, length_m: float, section_m: tuple[float, float], density_kg_m3: float) -> ET.Element:
    """A finger body: a box from the link frame to ``length_m`` along x; a bare frame if length 0."""
    if length_m <= 0:
        return ue.link(link_name)
    size = (length_m, *section_m)
    mass = density_kg_m3 * length_m * section_m[0] * section_m[1]
    return ue.link(link_name, mass, ue.box_inertia_kg_m2(mass, size), (length_m / 2, 0.0, 0.0),
                   geometry=ue.box(size), material="softsim_finger")


def compiled_from_urdf(urdf_text: str, location: Location, *, text_is_the_file: bool = False,
                       notes: tuple[str, ...] = ()) -> CompiledModel:
    """Read a tagged URDF into a CompiledModel, checking its structure (one tree of sound links,
    :func:`~softsim.description.urdf_source.check_structure`), its tags and the arm's joints,
    replacing inertias no body has (:func:`~softsim.description.urdf_source.repair_inertias`)
    and giving moving links without one a tiny inertial (``fill_missing_inertials``), each noted
    after ``notes``, and noting a robot with more links than a scene can load.

    Problems are reported at ``location``; at their line and column in it when the text is the
    file there (``text_is_the_file``).
    """
    source = parse_urdf(urdf_text, location, text_is_the_file=text_is_the_file)
    check_structure(source)
    changed = repair_inertias(source) + fill_missing_inertials(source)
    if changed:
        urdf_text = soft_tags.urdf_text(source.root)
    soft_joints, channels = soft_tags_of(source)
    robot = source.root
    soft_names = {t.joint_name for t in soft_joints}
    arm_joints = [j for j in robot.findall("joint")
                  if j.get("type") in MOVABLE_TYPES and j.get("name") not in soft_names]
    problem = joint_count_problem("the robot's arm", [j.get("name") for j in arm_joints])
    if problem:
        extra = len(arm_joints) - ARM_JOINT_COUNT
        raise source.error(robot, ROOT_FIELD, problem + (f": make {extra} of them fixed" if extra > 0 else ""))
    limits = tuple(joint_limits(j) for j in arm_joints)
    for joint, limit in zip(arm_joints, limits):
        problem = motor_limit_problem(joint.get("name"), limit)
        if problem:
            raise source.error(joint, f"joint[{joint.get('name')}].limit", problem)
    return CompiledModel(
        name=robot.get("name", ""),
        urdf_text=urdf_text,
        soft_joints=tuple(soft_joints),
        channels=tuple(channels),
        arm_joint_names=tuple(j.get("name") for j in arm_joints),
        arm_joint_limits=limits,
        link_count=len(robot.findall("link")),
        joint_count=len(robot.findall("joint")),
        notes=notes + changed + _link_limit_note(source, len(soft_joints)),
    )


def _link_limit_note(source: UrdfSource, soft_joint_count: int) -> tuple[str, ...]:
    """A note when the robot, once its fixed links are merged as a scene loads it, has more links
    than pybullet can report the state of: ``softsim run`` refuses it, so ``check`` says so."""
    problem = link_limit_problem(merged_link_count(source.root), soft_joint_count)
    return () if problem is None else (str(source.error(source.root, ROOT_FIELD, problem)),)


def write_urdf(compiled: CompiledModel, out_path: str | Path) -> Path:
    """Write the compiled URDF atomically (temporary file in the same folder, then rename)."""
    return write_atomically(out_path, compiled.urdf_text.encode("utf-8"))
