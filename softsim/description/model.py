"""The unified robot description: a 6-DOF arm, a palm on its flange, soft fingers, air channels.

A description is a YAML file validated by :class:`Description` (SI units throughout, the unit in
each field's name). :func:`load_description` reads one, validates it, and checks what types alone
cannot: channel references, list lengths, files that must exist. Every problem is a
:class:`~softsim.errors.SoftsimError` at the offending field's ``file:line:col``.

Finger frames (the solver relies on them): a finger's root frame has x along the unbent finger,
pointing out of the palm face (the palm's -z), y toward the gripper axis (a positive bend curls
the finger toward +y) and z the bend axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Sequence
from typing import Annotated, Any, Literal, Union

import numpy as np
import pybullet_data
from pydantic import Discriminator, Field, Tag, field_validator, model_validator

from softsim.errors import MissingFile
from softsim.physics.bending_map import BendingMapFields
from softsim.source import SourceDocument, StrictModel, load_document, validate

PYBULLET_DATA_PREFIX = "pybullet_data:"
NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]*$"
Dof = Literal["bend", "lateral", "twist", "stretch"]
Vector3 = tuple[float, float, float]


def _tag_by(key: str, default: str):
    """A discriminator reading ``key`` from a mapping (or a model), ``default`` when absent."""

    def tag(value: Any) -> str:
        if isinstance(value, dict):
            return str(value.get(key, default))
        return str(getattr(value, key, default))

    return tag


# ---------------------------------------------------------------------------------------------
# Arm


class DhLink(StrictModel):
    """One row of a Denavit-Hartenberg table, with the joint's limits and the link's body."""

    a_m: float = Field(description="DH link length a (m).")
    alpha_rad: float = Field(description="DH link twist alpha (rad).")
    d_m: float = Field(description="DH link offset d (m).")
    theta_offset_rad: float = Field(0.0, description="Joint angle at zero joint position (rad).")
    lower_rad: float = Field(-math.pi, description="Lower joint limit (rad).")
    upper_rad: float = Field(math.pi, description="Upper joint limit (rad).")
    effort_nm: float = Field(150.0, gt=0, description="Joint torque limit (N m).")
    velocity_rad_s: float = Field(math.pi, gt=0, description="Joint speed limit (rad/s).")
    radius_m: float | None = Field(
        None, gt=0, description="Radius of this link's cylinder (m); default the arm's link_radius_m."
    )
    mass_kg: float | None = Field(
        None, gt=0, description="Mass of this link (kg); default from link_density_kg_m3 and its cylinder."
    )

    @model_validator(mode="after")
    def _limits_ordered(self) -> DhLink:
        if self.lower_rad >= self.upper_rad:
            raise ValueError("lower_rad must be < upper_rad")
        return self


class DhArm(StrictModel):
    """An arm given by its DH table; softsim builds cylinder links with consistent inertias."""

    kind: Literal["dh"] = Field(description="Arm given as a Denavit-Hartenberg table.")
    convention: Literal["standard", "modified"] = Field(
        "standard", description="DH convention: standard (distal) or modified (Craig, proximal)."
    )
    links: tuple[DhLink, ...] = Field(
        min_length=6, max_length=6, description="The six DH rows, base to flange."
    )
    link_radius_m: float = Field(0.04, gt=0, description="Default radius of each link's cylinder (m).")
    link_density_kg_m3: float = Field(
        1500.0,
        gt=0,
        description="Density giving each link's mass from its cylinder (kg/m^3); 1500 is a hollow "
        "aluminium tube smeared over a solid cylinder.",
    )
    base_mass_kg: float = Field(4.0, gt=0, description="Mass of the base link (kg).")


class JointOverride(StrictModel):
    """Replacements for one URDF arm joint's limits; unset fields keep the URDF's values."""

    lower_rad: float | None = Field(None, description="Lower joint limit (rad).")
    upper_rad: float | None = Field(None, description="Upper joint limit (rad).")
    effort_nm: float | None = Field(None, gt=0, description="Joint torque limit (N m).")
    velocity_rad_s: float | None = Field(None, gt=0, description="Joint speed limit (rad/s).")


class UrdfArm(StrictModel):
    """An arm from an existing URDF file, merged into the compiled URDF."""

    kind: Literal["urdf"] = Field(description="Arm taken from a URDF file.")
    path: str = Field(
        description="URDF file, relative to the description, absolute, or "
        "'pybullet_data:xarm/xarm6_robot.urdf' for a file in pybullet_data."
    )
    flange_link: str = Field(description="The arm link the palm is mounted on, e.g. link6.")
    base_link: str | None = Field(
        None, description="Keep only this link's subtree (default: the URDF's root link)."
    )
    joints: dict[str, JointOverride] = Field(
        default_factory=dict, description="Limit overrides by joint name."
    )
    packages: dict[str, str] = Field(
        default_factory=dict,
        description="Directories of ROS packages named in package:// mesh URIs, relative to the "
        "description; by default a folder of that name beside the URDF or above it.",
    )


Arm = Annotated[Union[DhArm, UrdfArm], Field(discriminator="kind")]


# ---------------------------------------------------------------------------------------------
# Gripper


class Mount(StrictModel):
    """Pose of the palm frame in the flange frame."""

    xyz_m: Vector3 = Field((0.0, 0.0, 0.0), description="Palm origin in the flange frame (m).")
    rpy_rad: Vector3 = Field(
        (math.pi, 0.0, 0.0),
        description="Palm orientation in the flange frame, roll-pitch-yaw (rad); the default "
        "turns the palm's -z (the fingers' direction) onto the flange's +z.",
    )


class CylinderPalm(StrictModel):
    """A disc-shaped palm; its frame is on the face against the flange, the body along -z."""

    shape: Literal["cylinder"] = Field("cylinder", description="Palm shape.")
    radius_m: float = Field(0.035, gt=0, description="Palm radius (m).")
    height_m: float = Field(0.02, gt=0, description="Palm thickness along its axis (m).")
    mass_kg: float = Field(0.1, gt=0, description="Palm mass (kg).")


class BoxPalm(StrictModel):
    """A box-shaped palm; its frame is on the face against the flange, the body along -z."""

    shape: Literal["box"] = Field(description="Palm shape.")
    size_m: tuple[
        Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)], Annotated[float, Field(gt=0)]
    ] = Field((0.07, 0.07, 0.02), description="Palm size along x, y, z (m).")
    mass_kg: float = Field(0.1, gt=0, description="Palm mass (kg).")


Palm = Annotated[
    Union[Annotated[CylinderPalm, Tag("cylinder")], Annotated[BoxPalm, Tag("box")]],
    Discriminator(_tag_by("shape", "cylinder")),
]


class Material(StrictModel):
    """Linear elastic finger material; the defaults are a soft silicone (Elastosil M4601-like)."""

    youngs_modulus_pa: float = Field(1.0e6, gt=0, description="Young's modulus E (Pa).")
    poisson_ratio: float = Field(0.49, gt=-1, lt=0.5, description="Poisson's ratio nu (1).")
    density_kg_m3: float = Field(1070.0, gt=0, description="Density rho (kg/m^3).")


class DofStiffness(StrictModel):
    """Per-segment joint stiffness given directly, overriding the one computed from the material."""

    bend: float | None = Field(None, gt=0, description="Bending stiffness (N m/rad).")
    lateral: float | None = Field(None, gt=0, description="Lateral bending stiffness (N m/rad).")
    twist: float | None = Field(None, gt=0, description="Torsional stiffness (N m/rad).")
    stretch: float | None = Field(None, gt=0, description="Axial stiffness (N/m).")


class DofDamping(StrictModel):
    """Per-segment joint damping coefficients given directly, overriding the damping ratio."""

    bend: float | None = Field(None, ge=0, description="Bending damping (N m s/rad).")
    lateral: float | None = Field(None, ge=0, description="Lateral bending damping (N m s/rad).")
    twist: float | None = Field(None, ge=0, description="Torsional damping (N m s/rad).")
    stretch: float | None = Field(None, ge=0, description="Axial damping (N s/m).")


class Damping(StrictModel):
    """Joint damping: stiffness-proportional from a ratio of the first bending mode, or given."""

    ratio: float = Field(
        0.1, ge=0, description="Damping ratio zeta of the finger's first bending mode (1)."
    )
    coefficient: DofDamping = Field(
        default_factory=DofDamping, description="Damping coefficients given directly, per DOF."
    )


class FingerTemplate(StrictModel):
    """One soft finger's shape, discretisation, material and channel."""

    length_m: float = Field(0.1, gt=0, description="Finger length L (m).")
    width_m: float = Field(0.018, gt=0, description="Width, along the bend axis (m).")
    thickness_m: float = Field(0.015, gt=0, description="Thickness, along the bending direction (m).")
    segments: int = Field(10, ge=1, le=100, description="Number of segments N (soft joints).")
    dofs: tuple[Dof, ...] = Field(
        ("bend",), min_length=1, description="Soft-joint DOFs: bend, lateral, twist, stretch."
    )
    joint_placement: Literal["midpoint", "ends"] = Field(
        "midpoint",
        description="Joints at segment midpoints (half-length end pieces, tip error ~1/(4N^2)) "
        "or at segment ends (tip error ~1.5/N).",
    )
    material: Material = Field(default_factory=Material, description="Finger material.")
    stiffness: DofStiffness = Field(
        default_factory=DofStiffness, description="Joint stiffness given directly, per DOF."
    )
    damping: Damping = Field(default_factory=Damping, description="Joint damping.")
    channel: str | None = Field(
        None, description="Air channel driving the finger (default: the only channel)."
    )

    @field_validator("dofs")
    @classmethod
    def _dofs_unique(cls, dofs: tuple[str, ...]) -> tuple[str, ...]:
        if len(set(dofs)) != len(dofs):
            raise ValueError("each DOF may appear only once")
        return dofs


class Finger(FingerTemplate):
    """A finger listed one by one, with its place on the palm."""

    name: str | None = Field(None, pattern=NAME_PATTERN, description="Finger name (default f<index>).")
    angle_rad: float | None = Field(
        None, description="Angle of the finger's root around the palm axis from the palm's +x "
        "(rad); default evenly spaced."
    )
    radius_m: float | None = Field(
        None, ge=0, description="Distance of the root from the palm axis (m); default 0.8 x the "
        "palm's inscribed radius."
    )


class FingerLayout(StrictModel):
    """``count`` identical fingers on a circle of the palm, built from one template."""

    count: int = Field(ge=1, le=12, description="Number of fingers.")
    radius_m: float | None = Field(
        None, ge=0, description="Distance of the roots from the palm axis (m); default 0.8 x the "
        "palm's inscribed radius."
    )
    angles_rad: tuple[float, ...] | None = Field(
        None, description="Root angle of each finger from the palm's +x (rad); default evenly spaced."
    )
    names: tuple[Annotated[str, Field(pattern=NAME_PATTERN)], ...] | None = Field(
        None, description="Finger names (default f0, f1, ...)."
    )
    channels: tuple[str, ...] | None = Field(
        None, description="Channel of each finger (default: the template's channel)."
    )
    template: FingerTemplate = Field(
        default_factory=FingerTemplate, description="Fields every finger shares."
    )


Fingers = Annotated[
    Union[
        Annotated[FingerLayout, Tag("layout")],
        Annotated[tuple[Finger, ...], Tag("list")],
    ],
    Discriminator(lambda value: "list" if isinstance(value, (list, tuple)) else "layout"),
]


class Gripper(StrictModel):
    """The soft gripper: a palm and its fingers."""

    palm: Palm = Field(default_factory=CylinderPalm, description="The palm.")
    fingers: Fingers = Field(description="A layout of identical fingers, or a list of fingers.")


# ---------------------------------------------------------------------------------------------
# Actuation


class InlineCalibration(BendingMapFields):
    """A pressure-to-bending map written in the description."""


class FileCalibration(StrictModel):
    """A pressure-to-bending map in a calibration file (as written by ``softsim calibrate``)."""

    file: str = Field(description="Calibration YAML file, relative to the description.")


Calibration = Annotated[
    Union[Annotated[InlineCalibration, Tag("inline")], Annotated[FileCalibration, Tag("file")]],
    Discriminator(
        lambda value: "file" if (isinstance(value, dict) and "file" in value)
        or isinstance(value, FileCalibration) else "inline"
    ),
]


class Channel(StrictModel):
    """One air channel: its pressure limit, lag and pressure-to-bending map."""

    name: str = Field(pattern=NAME_PATTERN, description="Channel name.")
    max_pressure_pa: float = Field(gt=0, description="Highest gauge pressure commanded (Pa).")
    lag_s: float = Field(0.0, ge=0, description="First-order pressure lag time constant (s); 0 = none.")
    calibration: Calibration = Field(description="Pressure-to-bending map, inline or from a file.")
    curvature_profile: tuple[Annotated[float, Field(ge=0)], ...] | None = Field(
        None,
        description="Relative curvature along the finger under pressure (1), normalised to sum 1: "
        "a step over as many equal pieces as weights (one per segment, usually; a finger cut into "
        "other segments takes the mean over each of its pieces); default uniform.",
    )

    @field_validator("curvature_profile")
    @classmethod
    def _profile_not_zero(cls, weights: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if weights is not None and sum(weights) <= 0:
            raise ValueError("weights must not all be zero")
        return weights


class Actuation(StrictModel):
    """The gripper's air channels."""

    channels: tuple[Channel, ...] = Field(min_length=1, description="Air channels.")


class Description(StrictModel):
    """A robot: arm, palm mount, soft gripper and its air channels."""

    name: str = Field(pattern=NAME_PATTERN, description="Robot name (the URDF robot name).")
    arm: Arm = Field(description="The 6-DOF arm: a DH table or a URDF file.")
    mount: Mount = Field(default_factory=Mount, description="Pose of the palm on the flange.")
    gripper: Gripper = Field(description="The soft gripper.")
    actuation: Actuation = Field(description="Air channels.")


# ---------------------------------------------------------------------------------------------
# Loading and cross-checks


@dataclass(frozen=True)
class PlacedFinger:
    """A finger with everything resolved: name, shape, channel, root pose in the palm frame."""

    name: str
    spec: FingerTemplate
    channel: str
    root_xyz_m: Vector3
    root_rpy_rad: Vector3
    field_path: tuple[str | int, ...]


@dataclass(frozen=True)
class LoadedDescription:
    """A validated description with the document it came from (for paths and error locations)."""

    description: Description
    document: SourceDocument
    fingers: tuple[PlacedFinger, ...]

    @property
    def directory(self) -> Path:
        """The folder relative paths in the description start from."""
        return self.document.path.parent

    def resolve_path(self, text: str) -> Path:
        """Absolute path of a file named in the description."""
        return resolve_path(text, self.directory)


def resolve_path(text: str, directory: Path) -> Path:
    """Resolve ``pybullet_data:REL``, absolute, or ``directory``-relative path text."""
    if text.startswith(PYBULLET_DATA_PREFIX):
        return Path(pybullet_data.getDataPath()) / text[len(PYBULLET_DATA_PREFIX):]
    path = Path(text).expanduser()
    return (path if path.is_absolute() else directory / path).resolve()


def existing_file(document: SourceDocument, where: Sequence[str | int], what: str, text: str) -> Path:
    """The file the field at ``where`` names (``what``, e.g. "description file"), resolved from
    the document's folder; a located error saying where it was looked for when it is missing or
    a folder (a relative path is taken from the naming file's folder, not the working folder)."""
    path = resolve_path(text, document.path.parent)
    if path.is_file():
        return path
    problem = "is a folder, not a file" if path.is_dir() else "does not exist"
    looked = "" if Path(text).expanduser().is_absolute() else (
        f" (looked for {path}: a relative path is taken from the folder of {document.path.name})")
    raise document.error(where, f"{what} {text!r} {problem}{looked}", kind=MissingFile)


def load_description(path: str | Path) -> LoadedDescription:
    """Read, validate and cross-check a YAML description file."""
    document = load_document(path)
    description = validate(Description, document)
    return check_description(description, document)


def check_description(description: Description, document: SourceDocument) -> LoadedDescription:
    """Cross-check what field types cannot: references, lengths, files; place the fingers."""
    _check_dofs_used(description.gripper, document)
    fingers = place_fingers(description, document)
    channels = description.actuation.channels
    names = [c.name for c in channels]
    for index, name in enumerate(names):
        if name in names[:index]:
            raise document.error(("actuation", "channels", index, "name"), f"duplicate channel {name!r}")
    for finger in fingers:
        if finger.channel not in names:
            raise document.error(
                finger.field_path,
                f"finger {finger.name!r} names channel {finger.channel!r}, which does not exist "
                f"(channels: {', '.join(names)})",
            )
    used = {finger.channel for finger in fingers}
    for index, channel in enumerate(channels):
        if channel.name not in used:
            raise document.error(
                ("actuation", "channels", index, "name"), f"no finger uses channel {channel.name!r}"
            )
        if isinstance(channel.calibration, FileCalibration):
            existing_file(document, ("actuation", "channels", index, "calibration", "file"),
                          "calibration file", channel.calibration.file)
    arm = description.arm
    if isinstance(arm, UrdfArm):
        existing_file(document, ("arm", "path"), "URDF file", arm.path)
        for package, folder in arm.packages.items():
            if not resolve_path(folder, document.path.parent).is_dir():
                raise document.error(("arm", "packages", package), f"folder {folder!r} does not exist")
    return LoadedDescription(description, document, fingers)


def _check_dofs_used(gripper: Gripper, document: SourceDocument) -> None:
    """Refuse a finger without a bend DOF (its channel's air drives the bend joints only, so it
    would never move) and a stiffness or damping given for a DOF the finger does not have
    (it was ignored without a word)."""
    if isinstance(gripper.fingers, FingerLayout):
        specs = [(gripper.fingers.template, ("gripper", "fingers", "template"))]
    else:
        specs = [(finger, ("gripper", "fingers", index)) for index, finger in enumerate(gripper.fingers)]
    for spec, where in specs:
        dofs = ", ".join(spec.dofs)
        if "bend" not in spec.dofs:
            raise document.error(where + ("dofs",), f"has no bend DOF (dofs: {dofs}): air drives only the bend "
                                 "joints, so the finger's channel would not move it; add bend")
        for field, given in ((("stiffness",), spec.stiffness), (("damping", "coefficient"), spec.damping.coefficient)):
            for dof, value in given.model_dump().items():
                if value is not None and dof not in spec.dofs:
                    raise document.error(where + field + (dof,), f"the finger has no {dof} DOF (dofs: {dofs}), so "
                                         f"this would do nothing: remove it or add {dof} to dofs")


def palm_inscribed_radius_m(palm: CylinderPalm | BoxPalm) -> float:
    """Radius of the largest circle on the palm face (m)."""
    if isinstance(palm, CylinderPalm):
        return palm.radius_m
    return min(palm.size_m[0], palm.size_m[1]) / 2


def palm_height_m(palm: CylinderPalm | BoxPalm) -> float:
    """Palm thickness along its z axis (m); the fingers' roots are on its -z face."""
    return palm.height_m if isinstance(palm, CylinderPalm) else palm.size_m[2]


def place_fingers(description: Description, document: SourceDocument) -> tuple[PlacedFinger, ...]:
    """Resolve names, channels and root poses of every finger, checking layout list lengths."""
    gripper = description.gripper
    palm = gripper.palm
    default_radius_m = 0.8 * palm_inscribed_radius_m(palm)
    only_channel = (
        description.actuation.channels[0].name if len(description.actuation.channels) == 1 else None
    )
    entries: list[tuple[str, FingerTemplate, str | None, float, float, tuple[str | int, ...],
                        tuple[str | int, ...]]] = []
    if isinstance(gripper.fingers, FingerLayout):
        layout = gripper.fingers
        base = ("gripper", "fingers")
        for field, values in (("angles_rad", layout.angles_rad), ("names", layout.names),
                              ("channels", layout.channels)):
            if values is not None and len(values) != layout.count:
                raise document.error(base + (field,), f"has {len(values)} entries but count is {layout.count}")
        for index in range(layout.count):
            angle = layout.angles_rad[index] if layout.angles_rad else 2 * math.pi * index / layout.count
            name = layout.names[index] if layout.names else f"f{index}"
            if layout.channels:
                channel, where = layout.channels[index], base + ("channels", index)
            else:
                channel, where = layout.template.channel, base + ("template", "channel")
            radius = layout.radius_m if layout.radius_m is not None else default_radius_m
            entries.append((name, layout.template, channel, angle, radius, where, base + ("radius_m",)))
    else:
        count = len(gripper.fingers)
        for index, finger in enumerate(gripper.fingers):
            angle = finger.angle_rad if finger.angle_rad is not None else 2 * math.pi * index / count
            radius = finger.radius_m if finger.radius_m is not None else default_radius_m
            name = finger.name or f"f{index}"
            template = FingerTemplate(**{k: getattr(finger, k) for k in FingerTemplate.model_fields})
            entries.append((name, template, finger.channel, angle, radius,
                            ("gripper", "fingers", index, "channel"), ("gripper", "fingers", index, "radius_m")))
    placed = []
    seen: set[str] = set()
    for index, (name, template, channel, angle, radius, where, radius_where) in enumerate(entries):
        _check_root_on_palm(palm, name, radius, angle, document, radius_where)
        for other, other_template, _, other_angle, other_radius, _, _ in entries[:index]:
            if _roots_overlap((template, angle, radius), (other_template, other_angle, other_radius)):
                raise document.error(radius_where, f"finger {name!r}'s root overlaps finger {other!r}'s on the palm "
                                                   "(their sections would be one body): space them further apart")
        if name in seen:
            raise document.error(where[:-1], f"duplicate finger name {name!r}")
        seen.add(name)
        if channel is None:
            if only_channel is None:
                raise document.error(where, f"finger {name!r} needs a channel (there are several)")
            channel = only_channel
        z = -palm_height_m(palm)
        placed.append(
            PlacedFinger(
                name=name,
                spec=template,
                channel=channel,
                root_xyz_m=(radius * math.cos(angle), radius * math.sin(angle), z),
                root_rpy_rad=finger_root_rpy_rad(angle),
                field_path=where,
            )
        )
    return tuple(placed)


def _check_root_on_palm(palm: CylinderPalm | BoxPalm, name: str, radius_m: float, angle_rad: float,
                        document: SourceDocument, where: tuple[str | int, ...]) -> None:
    """Refuse a finger root off the palm's face: the finger would hang from nothing (it was
    accepted, 0.5 m out from a 58 mm palm)."""
    x, y = radius_m * math.cos(angle_rad), radius_m * math.sin(angle_rad)
    slack = 1e-9
    if isinstance(palm, CylinderPalm):
        on_palm, outline = radius_m <= palm.radius_m + slack, f"the palm's radius {palm.radius_m:g} m"
    else:
        half_x, half_y = palm.size_m[0] / 2, palm.size_m[1] / 2
        on_palm = abs(x) <= half_x + slack and abs(y) <= half_y + slack
        outline = f"the palm's {palm.size_m[0]:g} x {palm.size_m[1]:g} m face"
    if not on_palm:
        raise document.error(where, f"finger {name!r}'s root, {radius_m:g} m from the palm axis, lies outside {outline}")


def _roots_overlap(first: tuple[FingerTemplate, float, float], second: tuple[FingerTemplate, float, float]) -> bool:
    """Whether two finger roots' sections (template, angle around the palm axis, radius) overlap
    on the palm face: each a thickness (radial) x width (tangential) rectangle, tested on the
    four axes their sides give (separating axes); touching is not overlapping."""
    rectangles = []
    for template, angle, radius in (first, second):
        radial, tangential = np.array([math.cos(angle), math.sin(angle)]), np.array([-math.sin(angle), math.cos(angle)])
        rectangles.append((radius * radial, ((radial, template.thickness_m / 2), (tangential, template.width_m / 2))))
    offset = rectangles[1][0] - rectangles[0][0]
    for axis in [side for _, sides in rectangles for side, _ in sides]:
        reach = sum(half * abs(float(side @ axis)) for _, sides in rectangles for side, half in sides)
        if abs(float(offset @ axis)) >= reach - 1e-12:
            return False
    return True


def finger_root_rpy_rad(angle_rad: float) -> Vector3:
    """Roll-pitch-yaw of a finger root at ``angle_rad`` around the palm axis.

    The root frame's x is the palm's -z, y points at the palm axis (-cos a, -sin a, 0) and
    z = x cross y = (-sin a, cos a, 0). That matrix is Rz(a + pi/2) Ry(pi/2).
    """
    return (0.0, math.pi / 2, _wrap_angle(angle_rad + math.pi / 2))


def _wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` wrapped into (-pi, pi]."""
    wrapped = math.remainder(angle_rad, 2 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped
