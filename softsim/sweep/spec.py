"""The sweep format: a base scenario, the fields to vary and their values, expanded to points.

A sweep file names a base scenario (relative to the sweep file) and a list of parameters, each a
field path with its values::

    name: segments
    scenario: quick.yaml
    trials_per_object: 2                 # optional: overrides the scenario's
    combine: grid                        # grid (cartesian product, default) or zip
    parameters:
      - path: description.gripper.fingers.template.segments
        values: [3, 5, 10, 20]
      - path: task.pressure_pa
        range: {start: 30000, stop: 60000, step: 10000}   # or {start, stop, num}

A path starting with ``description.`` names a field of the robot description the scenario
references; any other path names a field of the scenario itself. List items are written
``objects[0].mass_kg``. :func:`load_sweep` checks everything before any trial runs: the file's
fields, that the points are at most ``MAX_POINTS`` (counted before any is made), that every
path exists and no two parameters set the same field, every range is non-empty, that no
description field swept is replaced by the scenario's ``robot.overrides``, and that every point
gives a valid scenario and description that pass ``softsim run``'s checks (grasp pressures
within the channels' maxima, waypoints within reach). Each problem is reported at the sweep
file's ``file:line:col`` of the value that causes it.
"""

from __future__ import annotations

import copy
import itertools
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, JsonValue, model_validator

from softsim.description.compiler import is_yaml_description
from softsim.description.model import Description, check_description, existing_file, load_description, resolve_path
from softsim.source import (
    FieldPath, SourceDocument, StrictModel, dump_model, format_field_path, load_document, validate,
)
from softsim.sweep.points import Point, PointTask, description_file
from softsim.task.scenario import OVERRIDDEN_FIELDS, DescriptionOverrides, Scenario, check_with_robot, load_scenario
from softsim.task.batch import summary_columns
from softsim.task.trial import TrialResult

DESCRIPTION_PREFIX = "description"
_PATH_PATTERN = re.compile(r"^[A-Za-z_]\w*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)*$")
_PART_PATTERN = re.compile(r"[A-Za-z_]\w*|\[\d+\]")
RESERVED_COLUMNS = ("point", "attempts", "retry_reason", *TrialResult.columns(), *summary_columns())
"""Columns a sweep's trials.csv or summary.csv already has: a parameter named like one would
overwrite it (a parameter column success_rate showed the rate, not the pressure swept)."""
RANGE_EPSILON = 1e-9
"""Relative slack for ``stop`` to count as reached by ``start + k step``."""
MAX_POINTS = 10_000
"""Most points a sweep may have. Each is checked (reach: tens of milliseconds) before any trial
runs, and each then runs its trials (a second or more each), so more points is a mistyped range
rather than a plan: refused from the counts alone, before any value is made or checked."""


class RangeSpec(StrictModel):
    """Evenly spaced values from ``start`` to ``stop`` (inclusive): by ``step`` or ``num`` values."""

    start: float | int
    stop: float | int
    step: float | int | None = Field(None, description="Spacing; the last value is the last <= stop.")
    num: int | None = Field(None, ge=1, description="Number of values, start and stop included.")

    @model_validator(mode="after")
    def _one_spacing(self):
        if (self.step is None) == (self.num is None):
            raise ValueError("give exactly one of step or num")
        if self.step is not None:
            if self.step == 0:
                raise ValueError("step must not be 0")
            steps = (self.stop - self.start) / self.step
            if steps < 0:
                raise ValueError(f"empty range: stepping {self.step} from {self.start} never reaches {self.stop}")
            if not math.isfinite(steps):  # the span overflows a float: no count to give
                raise ValueError(f"stepping {self.step} from {self.start} to {self.stop} gives too many values")
        if self.num == 1 and self.start != self.stop:
            raise ValueError("num 1 needs start == stop")
        return self

    def count(self) -> int:
        """How many values the range has (without making them)."""
        if self.num is not None:
            return self.num
        return math.floor((self.stop - self.start) / self.step * (1 + RANGE_EPSILON) + RANGE_EPSILON) + 1

    def values(self) -> tuple[float | int, ...]:
        """The range's values (ints when start, stop and step are whole numbers)."""
        if self.step is not None:
            values = [self.start + k * self.step for k in range(self.count())]
        else:
            span = self.stop - self.start
            values = [self.start + span * k / (self.num - 1) if self.num > 1 else self.start
                      for k in range(self.num)]
        if all(isinstance(v, int) for v in (self.start, self.stop, self.step or 0)) and all(
                float(v).is_integer() for v in values):
            return tuple(int(v) for v in values)
        return tuple(float(f"{v:.12g}") for v in values)


class ParameterSpec(StrictModel):
    """One field to vary: its path and its values (a list or a range)."""

    path: str = Field(description="Field path: description.<field...> or a scenario field, e.g. task.pressure_pa.")
    column: str | None = Field(None, pattern=r"^[A-Za-z0-9_.\[\]-]+$",
                               description="Column name in the tables (default: the path).")
    values: tuple[JsonValue, ...] | None = Field(None, min_length=1, description="The values, in order.")
    range: RangeSpec | None = None

    @model_validator(mode="after")
    def _one_source(self):
        if (self.values is None) == (self.range is None):
            raise ValueError("give exactly one of values or range")
        return self

    @property
    def source(self) -> str:
        """The field that gives the values: ``values`` or ``range``."""
        return "values" if self.values is not None else "range"

    def count(self) -> int:
        """How many values the parameter has (without making a range's)."""
        return len(self.values) if self.values is not None else self.range.count()


class SweepFile(StrictModel):
    """A sweep as written in its YAML file."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    scenario: str = Field(description="Base scenario file, relative to the sweep file.")
    trials_per_object: int | None = Field(None, ge=1, description="Trials per object at each point (default: the scenario's).")
    seed: int | None = Field(None, ge=0, description="Batch seed of every point (default: the scenario's).")
    combine: Literal["grid", "zip"] = Field("grid", description="grid: cartesian product; zip: values side by side.")
    parameters: tuple[ParameterSpec, ...] = Field(min_length=1)


@dataclass(frozen=True)
class Parameter:
    """A resolved parameter: where it points and its values."""

    path: str
    column: str
    target: Literal["scenario", "description"]
    field_path: FieldPath  # inside its target
    values: tuple[Any, ...]


@dataclass(frozen=True)
class Sweep:
    """A checked sweep: the base scenario, its parameters and every point as a runnable task."""

    name: str
    path: Path
    base: Scenario
    combine: str
    parameters: tuple[Parameter, ...]
    points: tuple[Point, ...]
    tasks: tuple[PointTask, ...]

    @property
    def columns(self) -> tuple[str, ...]:
        """Parameter column names, in order."""
        return tuple(p.column for p in self.parameters)


def parse_field_path(text: str) -> FieldPath | None:
    """``a.b[2].c`` -> ``("a", "b", 2, "c")``; None when the text is not a field path."""
    if not _PATH_PATTERN.match(text):
        return None
    return tuple(int(part[1:-1]) if part.startswith("[") else part for part in _PART_PATTERN.findall(text))


def load_sweep(path: str | Path) -> Sweep:
    """Read, validate and expand a sweep file; check every point before any trial runs."""
    document = load_document(path)
    spec = validate(SweepFile, document)
    combos = _combinations(spec, document)
    base = load_scenario(existing_file(document, ("scenario",), "scenario file", spec.scenario))
    update = {k: v for k, v in (("trials_per_object", spec.trials_per_object), ("seed", spec.seed)) if v is not None}
    base = base.model_copy(update=update)
    base_data = base.model_dump(mode="json")
    if not is_yaml_description(base.robot.description):  # each point's description is an edited YAML copy
        raise document.error(("scenario",), f"a sweep needs a YAML description in its scenario (each point's "
                             f"description is written as an edited YAML copy); {spec.scenario!r} names "
                             f"{Path(base.robot.description).name}")
    loaded = load_description(base.robot.description)
    description_data = _absolute_paths(loaded.description.model_dump(mode="json"), loaded.directory)
    parameters = tuple(_parameter(index, entry, document, base_data, description_data)
                       for index, entry in enumerate(spec.parameters))
    _check_distinct(parameters, spec, document)
    points, tasks = [], []
    for number, combo in enumerate(combos):
        point = Point(number, tuple(parameters[i].values[k] for i, k in enumerate(combo)))
        marks = {p.field_path: _value_mark(document, i, k) for i, (p, k) in enumerate(zip(parameters, combo))}
        tasks.append(_point_task(point, parameters, marks, document, base_data, description_data, loaded))
        points.append(point)
    return Sweep(spec.name, document.path, base, spec.combine, parameters, tuple(points), tuple(tasks))


def _absolute_paths(data: dict, directory: Path) -> dict:
    """The description's file references made absolute, so a copy of it may live anywhere."""
    data = copy.deepcopy(data)

    def absolute(text: str) -> str:
        return text if text.startswith("pybullet_data:") else str(resolve_path(text, directory))

    arm = data["arm"]
    if arm.get("kind") == "urdf":
        arm["path"] = absolute(arm["path"])
        arm["packages"] = {name: absolute(folder) for name, folder in arm["packages"].items()}
    for channel in data["actuation"]["channels"]:
        if "file" in channel["calibration"]:
            channel["calibration"]["file"] = absolute(channel["calibration"]["file"])
    return data


def _parameter(index: int, entry: ParameterSpec, document: SourceDocument, base_data: dict,
               description_data: dict) -> Parameter:
    """Resolve one parameter: parse and check its path, expand its values."""
    where = ("parameters", index, "path")
    parts = parse_field_path(entry.path)
    if parts is None:
        raise document.error(where, f"{entry.path!r} is not a field path (write e.g. task.pressure_pa or objects[0].mass_kg)")
    if parts[0] == DESCRIPTION_PREFIX:
        target, field_path, data = "description", parts[1:], description_data
    else:
        target, field_path, data = "scenario", parts, base_data
    if not field_path:
        raise document.error(where, "name a field of the description, e.g. description.gripper.fingers.template.segments")
    if target == "scenario" and field_path[:2] == ("robot", "description"):
        raise document.error(where, "the description file cannot be swept; sweep its fields as description.<field>")
    _check_exists(field_path, data, entry.path, document, where, target)
    column = entry.column or entry.path
    if column in RESERVED_COLUMNS:
        raise document.error(("parameters", index), f"column {column!r} is a column of the sweep's tables already; "
                             "give the parameter another column name")
    values = entry.values if entry.values is not None else entry.range.values()
    _check_distinct_values(values, document, index)
    return Parameter(entry.path, column, target, field_path, tuple(values))


def _check_distinct_values(values, document: SourceDocument, index: int) -> None:
    """Refuse a value given twice: its points would run the same trials twice and share one
    label (1, 1.0 and true are the same value to Python)."""
    seen = []
    for position, value in enumerate(values):
        if value in seen:
            raise document.error(("parameters", index, "values", position),
                                 f"{value!r} is given twice; each value makes its own point")
        seen.append(value)


def _check_exists(field_path: FieldPath, data: Any, text: str, document: SourceDocument, where,
                  target: str) -> None:
    """Raise at ``where`` unless every part of the path exists in the base data."""
    current = data
    for depth, part in enumerate(field_path):
        parent = format_field_path(field_path[:depth]) or f"the {target}"
        if isinstance(part, int):
            if not isinstance(current, list) or part >= len(current):
                size = len(current) if isinstance(current, list) else 0
                raise document.error(where, f"unknown field {text!r}: {parent} has no item {part} ({size} items)")
        elif not isinstance(current, dict) or part not in current:
            known = ", ".join(sorted(current)) if isinstance(current, dict) else "none: it is a value"
            raise document.error(where, f"unknown field {text!r}: {parent} has no field {part!r} (its fields: {known})")
        current = current[part]


def _combinations(spec: SweepFile, document: SourceDocument) -> list[tuple[int, ...]]:
    """Value indices of every point: the cartesian product (last parameter fastest) or a zip.

    Counted first, from the parameters' value counts: past ``MAX_POINTS`` it is an error at the
    parameter with the most values.
    """
    entries = spec.parameters
    counts = [entry.count() for entry in entries]
    if spec.combine == "zip":
        for index, count in enumerate(counts):
            if count != counts[0]:
                raise document.error(("parameters", index), f"combine: zip needs equal numbers of values "
                                     f"({entries[0].path} has {counts[0]}, {entries[index].path} has {count})")
    total = counts[0] if spec.combine == "zip" else math.prod(counts)
    if total > MAX_POINTS:
        largest = counts.index(max(counts))
        grid = f" ({' x '.join(map(str, counts))})" if spec.combine == "grid" and len(counts) > 1 else ""
        raise document.error(("parameters", largest, entries[largest].source),
                             f"the sweep would have {total} points{grid}; at most {MAX_POINTS} are allowed: "
                             "take a coarser step or fewer values")
    if spec.combine == "zip":
        return [(k,) * len(counts) for k in range(total)]
    return list(itertools.product(*(range(c) for c in counts)))


def _check_distinct(parameters: tuple[Parameter, ...], spec: SweepFile, document: SourceDocument) -> None:
    """Raise at a parameter that sets a field an earlier one sets (or one inside it, or around
    it), or whose column an earlier one has: the last value would win, or the tables would have
    two columns of one name."""
    for index, parameter in enumerate(parameters):
        for earlier_index, earlier in enumerate(parameters[:index]):
            if parameter.target == earlier.target and _overlaps(parameter.field_path, earlier.field_path):
                raise document.error(("parameters", index, "path"), f"{parameter.path!r} overlaps parameters"
                                     f"[{earlier_index}] ({earlier.path!r}): both set the same field, the last value "
                                     "would win")
            if parameter.column == earlier.column:
                where = "column" if spec.parameters[index].column is not None else "path"
                raise document.error(("parameters", index, where), f"parameters[{earlier_index}] has the column "
                                     f"{parameter.column!r} too; give one of them another column name")


def _overlaps(path: FieldPath, other: FieldPath) -> bool:
    """Whether one field path is the other or inside it (an ``int`` in ``other`` stands for any index)."""
    return all(part == pattern or (pattern is int and isinstance(part, int)) for part, pattern in zip(path, other))


def _check_not_overridden(parameters: tuple[Parameter, ...], overrides: DescriptionOverrides,
                          document: SourceDocument) -> None:
    """Raise at a description parameter the scenario's ``robot.overrides`` replace: sweeping it
    would change nothing (the overrides are applied after the description)."""
    for index, parameter in enumerate(parameters):
        if parameter.target != "description":
            continue
        for name, fields in OVERRIDDEN_FIELDS.items():
            value = getattr(overrides, name)
            if value is not None and any(_overlaps(parameter.field_path, field) for field in fields):
                raise document.error(("parameters", index, "path"), f"the scenario's robot.overrides.{name} "
                                     f"({value!r}) replaces {parameter.path!r}, so sweeping it changes nothing: "
                                     f"sweep robot.overrides.{name} instead, or drop the override")


def _value_mark(document: SourceDocument, parameter: int, value: int) -> tuple[int, int]:
    """Line and column of a parameter's value in the sweep file (of its range for a range)."""
    location = document.locate(("parameters", parameter, "values", value))
    if ("parameters", parameter, "values", value) not in document.value_marks:
        location = document.locate(("parameters", parameter, "range"))
    return location.line, location.col


def _point_task(point: Point, parameters: tuple[Parameter, ...], marks: dict, document: SourceDocument,
                base_data: dict, description_data: dict, loaded) -> PointTask:
    """The point's scenario (and description, when one of its fields changes), checked."""
    scenario_data = copy.deepcopy(base_data)
    changed_description = copy.deepcopy(description_data)
    touches_description = False
    for parameter, value in zip(parameters, point.values):
        if parameter.target == "description":
            _set(changed_description, parameter.field_path, value)
            touches_description = True
        else:
            _set(scenario_data, parameter.field_path, value)
    description_yaml = None
    if touches_description:
        marks_here = {p.field_path: marks[p.field_path] for p in parameters if p.target == "description"}
        synthetic = _synthetic_document(document, changed_description, marks_here)
        description = validate(Description, synthetic)
        check_description(description, synthetic)
        description_yaml = dump_model(description)
        scenario_data["robot"]["description"] = str(description_file(description_yaml))
    marks_here = {p.field_path: marks[p.field_path] for p in parameters if p.target == "scenario"}
    # a check the scenario fails because of a description value is located at that value
    first_swept = marks[parameters[0].field_path] if parameters else document.value_marks[()]
    synthetic = _synthetic_document(document, scenario_data, marks_here, first_swept)
    scenario = validate(Scenario, synthetic)
    _check_not_overridden(parameters, scenario.robot.overrides, document)
    check_with_robot(scenario, synthetic)
    return PointTask(point.point, scenario, description_yaml)


def _synthetic_document(document: SourceDocument, data: dict, marks: dict,
                        first_swept: tuple[int, int] | None = None) -> SourceDocument:
    """The point's data as a document of the sweep file: every error lands on the swept value.

    Fields a parameter sets are located at its value; anything else (a cross-check the new
    value breaks) at the first swept value of the point (``first_swept``, which may be a
    description parameter's when none of this document's fields is swept).
    """
    root = next(iter(marks.values()), first_swept or document.value_marks[()])
    return SourceDocument(document.path, data, value_marks={(): root, **marks})


def _set(data: Any, field_path: FieldPath, value: Any) -> None:
    """Set the value at ``field_path`` inside nested plain data (in place)."""
    for part in field_path[:-1]:
        data = data[part]
    data[field_path[-1]] = copy.deepcopy(value)
