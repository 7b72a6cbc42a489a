"""The scenario format: one YAML file says everything a batch of pick-and-place trials needs.

A scenario names the robot description (and the fidelity knobs that override it), the world
(floor, conveyor, box), the objects and their arrival schedule, the task (heights, place pose,
pressure profile, timing), the randomisation ranges, the number of trials and the seed, and what
to log. It is read with :func:`softsim.source.load_model`'s machinery, so every mistake is
reported as ``file:line:col: field.path: message``; :func:`load_scenario` then checks what field
types cannot (the description and object files exist, the objects are known, the grasp pressures
are within the channels' maxima, the box and the waypoints are within the arm's reach) before any
trial runs, and returns the *resolved* scenario: paths absolute, defaults filled.
:func:`dump_scenario` writes it back as YAML, which ``softsim run`` copies next to its results,
its paths relative to that folder; loading that copy gives the same scenario.

All quantities are SI (m, kg, s, Pa, rad). Format reference: ``docs/scenarios.md``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from softsim.description.model import existing_file, resolve_path
from softsim.errors import SoftsimError
from softsim.physics.solver import INTEGRATORS, SolverSettings
from softsim.source import SourceDocument, StrictModel, dump_model, load_document, validate
from softsim.world.contact import PadContact
from softsim.world.objects import PYBULLET_DATA_PREFIX, load_library

Vector2 = tuple[float, float]
Vector3 = tuple[float, float, float]


class DescriptionOverrides(StrictModel):
    """Changes to the description before it is compiled (None keeps the description's value)."""

    segments: int | None = Field(None, ge=1, le=100, description="Segments per finger.")
    dofs: tuple[Literal["bend", "lateral", "twist", "stretch"], ...] | None = Field(
        None, min_length=1, description="Soft-joint DOFs per segment."
    )
    joint_placement: Literal["midpoint", "ends"] | None = Field(
        None, description="Where each segment's soft joint sits (docs/description.md)."
    )
    finger_radius_m: float | None = Field(
        None, gt=0, description="Distance of the finger roots from the palm axis (m)."
    )
    palm_radius_m: float | None = Field(None, gt=0, description="Radius of a cylinder palm (m).")


OVERRIDDEN_FIELDS = {
    "segments": (("gripper", "fingers", "template", "segments"), ("gripper", "fingers", int, "segments")),
    "dofs": (("gripper", "fingers", "template", "dofs"), ("gripper", "fingers", int, "dofs")),
    "joint_placement": (("gripper", "fingers", "template", "joint_placement"),
                        ("gripper", "fingers", int, "joint_placement")),
    "finger_radius_m": (("gripper", "fingers", "radius_m"), ("gripper", "fingers", int, "radius_m")),
    "palm_radius_m": (("gripper", "palm", "radius_m"),),
}
"""The description fields each of :class:`DescriptionOverrides` replaces, as
``softsim.world.scene.compile_robot`` applies them (``int``: any finger of a list)."""


class RobotConfig(StrictModel):
    """The robot and how it is simulated."""

    description: str = Field(description="Description file (YAML, .urdf.xacro or .urdf), relative to the scenario file.")
    overrides: DescriptionOverrides = Field(default_factory=DescriptionOverrides)
    integrator: str = Field("scaled", description=(
        f"Soft-joint integrator: {', '.join(INTEGRATORS)}. scaled: fastest, fingers' dynamics slowed; "
        "rk4: true dynamics in free motion, about 5x slower; implicit: grasps slip (its contact starves "
        "pybullet's friction); euler: diverges at practical steps; rigid: the rigid-gripper baseline "
        "(docs/solver.md)."))
    dt_s: float = Field(1.0 / 240.0, gt=0, le=0.02, description="Physics step (s).")
    substeps: int = Field(
        1, ge=1, le=64, description="pybullet steps per step (explicit schemes); rk4: its least substeps."
    )
    rk4_tolerance_rad: float = Field(
        SolverSettings.rk4_tolerance_rad, gt=0, allow_inf_nan=True,  # .inf is a setting here (NaN fails gt)
        description="rk4: local error per step (rad) its step doubling holds; .inf keeps substeps fixed.",
    )
    solver_iterations: int = Field(
        10, ge=1, le=500, description="pybullet's contact solver iterations per step (its default is 50)."
    )
    finger_friction: float = Field(
        1.0, ge=0, description="Lateral friction of the finger and palm surfaces (silicone)."
    )
    friction_anchor: bool = Field(
        True, description="Anchor the fingers' and palm's sticking contacts, so a held object does not creep (pybullet's friction anchors)."
    )
    base_xyz_m: Vector3 = Field((0.0, 0.0, 0.0), description="Arm base position in the world (m).")
    max_joint_speed_fraction: float = Field(
        0.5, gt=0, le=1, description="Planned joint speeds stay below this share of the URDF limit."
    )
    max_joint_accel_rad_s2: float = Field(6.0, gt=0, description="Planned joint acceleration limit.")

    def pad_contact(self) -> PadContact:
        """How the fingers and palm touch things."""
        return PadContact(self.finger_friction, self.friction_anchor)

    def solver_settings(self) -> SolverSettings:
        """The soft-joint solver's settings this robot is simulated with."""
        return SolverSettings(self.integrator, self.dt_s, self.substeps, rk4_tolerance_rad=self.rk4_tolerance_rad)

    @field_validator("integrator")
    @classmethod
    def _known_integrator(cls, value: str) -> str:
        if value not in INTEGRATORS:
            raise ValueError(f"must be one of {', '.join(INTEGRATORS)} (got {value!r})")
        return value


class ConveyorConfig(StrictModel):
    """A horizontal conveyor belt (see ``softsim.world.conveyor``)."""

    length_m: float = Field(1.0, gt=0)
    width_m: float = Field(0.2, gt=0)
    height_m: float = Field(0.1, gt=0.01, description="Belt surface height above the floor (m).")
    belt_speed_m_s: float = Field(0.1, description="Belt speed (m/s), > 0: the objects arrive by it.")
    centre_xy_m: Vector2 = (0.0, 0.45)
    direction_xy: Vector2 = (1.0, 0.0)
    belt_friction: float = Field(1.0, ge=0, description="Rubber belt surface.")

    @field_validator("belt_speed_m_s")
    @classmethod
    def _moving(cls, value: float) -> float:
        if not value > 0:
            raise ValueError(f"belt speed must be > 0 m/s: the objects arrive on the belt (got {value})")
        return value

    @field_validator("direction_xy")
    @classmethod
    def _unit(cls, value: Vector2) -> Vector2:
        if not math.isclose(math.hypot(*value), 1.0, rel_tol=1e-6):
            raise ValueError(f"must be a unit vector (got {list(value)})")
        return value


class BoxConfig(StrictModel):
    """An open box; ``position_m`` is the centre of its inner floor surface."""

    position_m: Vector3 = (0.4, 0.0, 0.005)
    inner_size_m: tuple[float, float, float] = (0.2, 0.2, 0.08)
    wall_thickness_m: float = Field(0.005, gt=0)
    yaw_rad: float = 0.0
    friction: float = Field(0.6, ge=0, description="Cardboard.")

    @field_validator("inner_size_m")
    @classmethod
    def _positive(cls, value):
        if not all(x > 0 for x in value):
            raise ValueError(f"must be three positive lengths (got {list(value)})")
        return value


class WorldConfig(StrictModel):
    """What is around the robot."""

    floor: bool = Field(True, description="A static plane at z = 0.")
    gravity_m_s2: float = Field(9.81, gt=0)
    conveyor: ConveyorConfig = Field(default_factory=ConveyorConfig)
    box: BoxConfig = Field(default_factory=BoxConfig)


class ObjectConfig(StrictModel):
    """One object to pick: a shipped name, a URDF, ``pybullet_data:<file>.urdf`` or a mesh."""

    object: str = Field(description="dwarf, tap, rabbit, stapler, lion, or a .urdf/.obj/.stl path.")
    label: str | None = Field(None, description="Name in the results (default: the object's own).")
    mass_kg: float | None = Field(None, gt=0, description="Override (required for a mesh).")
    friction: float | None = Field(None, ge=0, description="Lateral friction override.")
    mesh_scale: float = Field(1.0, gt=0)
    rest_rpy_rad: Vector3 = (0.0, 0.0, 0.0)
    yaw_rad: float = Field(0.0, description="Nominal yaw on the belt (rad), known to the planner.")
    grasp_height_m: float | None = Field(
        None, gt=0, description="Height above the belt the grasp aims at (default: the object's)."
    )
    grasp_offset_m: Vector2 = Field(
        (0.0, 0.0), description="Grasp centre from the footprint centre, object frame x, y (m)."
    )
    grasp_yaw_rad: float = Field(
        0.0, description="Palm yaw relative to the object's yaw (rad): where the fingers sit around it."
    )
    pressure_pa: float | None = Field(None, ge=0, description="Grasp pressure (default: task's).")


class ScheduleConfig(StrictModel):
    """Where objects start on the belt and where the robot picks them (distances along the belt)."""

    start_distance_m: float = Field(0.45, ge=0, description="Object put on the belt here (m).")
    station_distance_m: float = Field(0.5, ge=0, description="Pick station (m).")
    order: Literal["round_robin", "blocks"] = Field(
        "round_robin", description="Trial k picks object k mod n (round_robin) or k // trials."
    )

    @model_validator(mode="after")
    def _station_downstream(self):
        if self.station_distance_m < self.start_distance_m:
            raise ValueError("station_distance_m must not be upstream of start_distance_m")
        return self


class TaskConfig(StrictModel):
    """The pick-and-place task the robot knows from initialisation (no visual servoing)."""

    approach_clearance_m: float = Field(0.04, gt=0, description="Fingertips above the object top before descending.")
    tip_below_grasp_m: float = Field(0.02, ge=0, description="Fingertips this far below the grasp height.")
    min_tip_height_m: float = Field(0.006, ge=0, description="Fingertips never lower than this above the belt.")
    lift_clearance_m: float = Field(0.1, gt=0, description="Lift the palm this far straight up.")
    transfer_height_m: float = Field(0.35, gt=0, description="Fingertip height during transfer (m, world).")
    place_xy_m: Vector2 | None = Field(None, description="Release point (default: the box centre).")
    release_tip_height_m: float = Field(0.04, gt=0, description="Fingertips above the box rim at release.")
    retreat_height_m: float = Field(0.1, gt=0, description="Rise this far after release.")
    pressure_pa: float = Field(45000.0, ge=0, description="Grasp pressure of every channel (Pa).")
    pressure_ramp_s: float = Field(0.4, ge=0, description="Ramp of the commanded pressure (s).")
    grasp_settle_s: float = Field(0.6, ge=0, description="Hold after the ramp before lifting (s).")
    release_s: float = Field(0.8, gt=0, description="Time with pressure 0 before retreating (s).")
    end_settle_s: float = Field(0.8, gt=0, description="Settling after the retreat (s).")
    min_segment_s: float = Field(0.4, gt=0, description="Shortest arm motion (s).")
    lift_clear_m: float = Field(0.02, gt=0, description="Lowest point above the belt that counts as lifted.")
    place_tolerance_m: float = Field(0.004, ge=0, description="Contact margin allowed at the box's inner volume.")


class RandomisationConfig(StrictModel):
    """Uniform ranges drawn per trial (half-widths; fractions are relative)."""

    lateral_m: float = Field(0.005, ge=0, description="Object offset across the belt (m).")
    along_m: float = Field(0.0, ge=0, description="Object offset along the belt at the start (m).")
    yaw_rad: float = Field(0.1, ge=0, description="Object yaw about its nominal yaw (rad).")
    mass_fraction: float = Field(0.1, ge=0, lt=1)
    friction_fraction: float = Field(0.1, ge=0, lt=1)
    belt_speed_fraction: float = Field(0.1, ge=0, lt=1)
    pressure_fraction: float = Field(0.05, ge=0, lt=1, description="Per-channel pressure noise.")


class LoggingConfig(StrictModel):
    """What to log (MCAP per trial, see softsim.log)."""

    mcap_trials: int | Literal["all"] = Field(3, description="Log the first N trials, or 'all'.")
    sample_rate_hz: float = Field(30.0, gt=0, description=(
        "Samples per simulated second, rounded to whole physics steps (at most one per step); "
        "each log's metadata states the period it got."))

    @field_validator("mcap_trials")
    @classmethod
    def _non_negative(cls, value):
        if isinstance(value, int) and value < 0:
            raise ValueError("must be >= 0 or 'all'")
        return value


class Scenario(StrictModel):
    """A batch of conveyor pick-and-place trials."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    seed: int = Field(0, ge=0)
    trials_per_object: int = Field(20, description="Trials of each object (> 0).")
    robot: RobotConfig
    world: WorldConfig = Field(default_factory=WorldConfig)
    objects: tuple[ObjectConfig, ...] = Field(min_length=1)
    schedule: ScheduleConfig = Field(default_factory=ScheduleConfig)
    task: TaskConfig = Field(default_factory=TaskConfig)
    randomisation: RandomisationConfig = Field(default_factory=RandomisationConfig)
    logging: LoggingConfig = Field(default_factory=LoggingConfig)

    @field_validator("trials_per_object")
    @classmethod
    def _positive_trials(cls, value: int) -> int:
        if value < 1:
            raise ValueError(f"must be at least 1 trial (got {value})")
        return value

    @property
    def object_labels(self) -> tuple[str, ...]:
        """Name of each object entry in the results."""
        return tuple(o.label or object_label(o.object) for o in self.objects)


def object_label(name_or_path: str) -> str:
    """Short result name of an object: the shipped name or the file's stem."""
    text = name_or_path[len(PYBULLET_DATA_PREFIX):] if name_or_path.startswith(PYBULLET_DATA_PREFIX) else name_or_path
    return Path(text).stem if "/" in text or "." in text else text


def load_scenario(path: str | Path) -> Scenario:
    """Read, validate, cross-check and resolve a scenario file; every problem is located.

    The reach checks (box and waypoints within the arm's reach, IK residual) load the robot in a
    private pybullet client, so this takes a fraction of a second.
    """
    document = load_document(path)
    scenario = _resolve(validate(Scenario, document), document)
    check_with_robot(scenario, document)
    return scenario


def read_scenario_as_written(path: str | Path) -> Scenario:
    """A scenario file's fields validated and its paths resolved, without the checks against
    the robot: what a results folder's ``scenario.yaml`` ran, even where this softsim would now
    refuse it (the report reads its description from there)."""
    document = load_document(path)
    return _resolve(validate(Scenario, document), document)


PYTHON_SCENARIO = Path("<scenario built in Python>")
"""Where errors about a scenario made or changed in Python (not read from a file) are located."""


def check_fields(scenario: Scenario) -> SourceDocument:
    """Validate a scenario made or changed in Python (``model_copy`` validates nothing: a
    segments override of 0 reached the compiler as a division by zero) and return it as a
    document to locate further errors in; its errors name the field, with no file."""
    document = SourceDocument(PYTHON_SCENARIO, scenario.model_dump(), value_marks={(): (None, None)})
    validate(Scenario, document)
    return document


def check_scenario(scenario: Scenario) -> None:
    """Every check ``load_scenario`` makes, for a scenario made or changed in Python: its fields,
    then the checks that need the robot (pressures within the channels, reach). A batch runs it
    before its first trial, so a model_copy'd scenario cannot run trials a file would refuse."""
    check_with_robot(scenario, check_fields(scenario))


def check_with_robot(scenario: Scenario, document: SourceDocument) -> None:
    """The checks that need the compiled robot: grasp pressures within the channels' limits, then
    reach. A sweep runs them on every point."""
    from softsim.task.planner import check_reach  # the planner needs the resolved scenario
    from softsim.world.scene import compile_robot  # cached: the reach checks use the same model

    try:
        compiled = compile_robot(scenario.robot)
    except SoftsimError as error:  # an override the description cannot take: locate it in the scenario
        if error.location.file is not None or not error.field_path.startswith("robot."):
            raise
        raise document.error(tuple(error.field_path.split(".")), error.message) from None
    if not compiled.channels:
        raise document.error(("robot", "description"), "the description has no air channel (no softsim:channel "
                             "tag): nothing would close the gripper")
    _check_link_count(scenario, compiled, document)
    _check_rigid_jaws(scenario, compiled, document)
    _check_pressures(scenario, compiled.channels, document)
    check_reach(scenario, document)


def _check_link_count(scenario: Scenario, compiled, document: SourceDocument) -> None:
    """Raise, at the override or else the description, if the robot has more links than pybullet
    reports the state of once its fixed links are merged (one link per movable joint)."""
    from softsim.description.fixed_frames import link_limit_problem

    problem = link_limit_problem(compiled.arm_joint_count + compiled.soft_joint_count, compiled.soft_joint_count)
    if problem:
        where = ("robot", "overrides", "segments") if scenario.robot.overrides.segments is not None else ("robot", "description")
        raise document.error(where, problem)


def _check_rigid_jaws(scenario: Scenario, compiled, document: SourceDocument) -> None:
    """The rigid baseline is a rigid gripper of the same geometry: each finger one rigid jaw on
    one servoed joint. Refuse it with more segments: a chain of servoed joints is not rigid in
    pybullet's iterative contact solve; it folds into a zigzag on contact and holds nothing."""
    if scenario.robot.integrator == "rigid" and any(tag.segment > 0 for tag in compiled.soft_joints):
        raise document.error(("robot", "integrator"), "the rigid baseline needs one segment per finger, one rigid "
                             "jaw on one servo: set robot.overrides {segments: 1, joint_placement: ends} (a "
                             "chain of servoed segments folds into a zigzag on contact and holds nothing)")


def _check_pressures(scenario: Scenario, channels, document: SourceDocument) -> None:
    """Raise at the first grasp pressure that, with its per-channel noise at the top of its range
    (``randomisation.pressure_fraction``), passes a channel's maximum: every channel gets the
    grasp pressure, and the channel would clamp it without a word."""
    lowest = min(channels, key=lambda channel: channel.max_pressure_pa)
    pressures = [(("objects", i, "pressure_pa"), o.pressure_pa) for i, o in enumerate(scenario.objects)
                 if o.pressure_pa is not None]
    if len(pressures) < len(scenario.objects):  # some object grasps at the task's pressure
        pressures.insert(0, (("task", "pressure_pa"), scenario.task.pressure_pa))
    noise = 1.0 + scenario.randomisation.pressure_fraction
    for where, pressure_pa in pressures:
        if pressure_pa * noise > lowest.max_pressure_pa:
            noisy = f" ({pressure_pa * noise:g} Pa with its noise)" if noise > 1.0 else ""
            raise document.error(where, f"{pressure_pa:g} Pa{noisy} is above the maximum of the description's "
                                 f"channel {lowest.name!r} (max_pressure_pa {lowest.max_pressure_pa:g} Pa), which "
                                 "would clamp it")


def _resolve(scenario: Scenario, document: SourceDocument) -> Scenario:
    """Absolute file paths, known objects, labels unique; raise located errors otherwise."""
    directory = document.path.parent
    description = existing_file(document, ("robot", "description"), "description file", scenario.robot.description)
    library = load_library()
    objects = []
    for index, entry in enumerate(scenario.objects):
        where = ("objects", index, "object")
        text = entry.object
        if text not in library:
            suffix = Path(text).suffix.lower()
            if suffix not in (".urdf", ".obj", ".stl"):
                raise document.error(where, f"unknown object {text!r}: expected one of "
                                     f"{', '.join(sorted(library))}, a .urdf, .obj or .stl file, "
                                     f"or {PYBULLET_DATA_PREFIX}<file>.urdf")
            if not text.startswith(PYBULLET_DATA_PREFIX):
                text = str(existing_file(document, where, "object file", text))
            elif not resolve_path(text, directory).is_file():
                raise document.error(where, f"pybullet_data has no file {text[len(PYBULLET_DATA_PREFIX):]!r}")
            if suffix in (".obj", ".stl") and entry.mass_kg is None:
                raise document.error(("objects", index), "a mesh object needs mass_kg")
        label = entry.label or object_label(entry.object)
        objects.append(entry.model_copy(update={"object": text, "label": label}))
    labels = [o.label for o in objects]
    for index, label in enumerate(labels):
        if label in labels[:index]:
            raise document.error(("objects", index), f"two objects are named {label!r}; give one a label")
    robot = scenario.robot.model_copy(update={"description": str(description)})
    return scenario.model_copy(update={"robot": robot, "objects": tuple(objects)})


def dump_scenario(scenario: Scenario, relative_to: Path | None = None) -> str:
    """The resolved scenario as YAML text (plain data, every default written out).

    With ``relative_to`` (the folder the text is written into) the description and object files
    are named relative to it, so that results committed or copied beside the files they name
    load from any checkout, not only from the path they were run at."""
    if relative_to is None:
        return dump_model(scenario)
    def portable(path_text: str) -> str:
        return os.path.relpath(path_text, relative_to) if Path(path_text).is_absolute() else path_text
    robot = scenario.robot.model_copy(update={"description": portable(scenario.robot.description)})
    objects = tuple(entry.model_copy(update={"object": portable(entry.object)}) for entry in scenario.objects)
    return dump_model(scenario.model_copy(update={"robot": robot, "objects": objects}))


def with_overrides(scenario: Scenario, trials_per_object: int | None = None, seed: int | None = None) -> Scenario:
    """The scenario with a different trial count or seed (command-line overrides), checked."""
    update = {}
    if trials_per_object is not None:
        if trials_per_object < 1:
            raise SoftsimError(f"must be at least 1 trial (got {trials_per_object})", field_path="--trials")
        update["trials_per_object"] = trials_per_object
    if seed is not None:
        if seed < 0:
            raise SoftsimError(f"must be >= 0 (got {seed})", field_path="--seed")
        update["seed"] = seed
    return scenario.model_copy(update=update)
