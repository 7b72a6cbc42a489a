"""How settings read in figures and tables: a time step as "1/240 s", other numbers to a few digits.

A sweep's values come from YAML (a step written 0.004166666666666667 is 1/240 s); the same
labels serve the sweep's plots, the report's sweep section and the bench trade-off's points.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

SIGNIFICANT_DIGITS = 4
STEP_FIELD_SUFFIX = "dt_s"
"""Fields whose name ends so hold a time step (s), shown as a fraction of a second."""
TICK_CHARACTER_IN = 0.075
"""Width (inches) of a tick label's character at 8-9 pt."""
WHOLE_STEPS_TOLERANCE = 0.05
"""Steps per second off a whole number under which a step is shown as 1/N s: a step written to a
few digits (0.004166 s, 240.04 per s) still reads 1/240 s; 0.003 s (333.3 per s) does not."""


def step_label(dt_s: float) -> str:
    """A time step: "1/240 s" when it is a whole fraction of a second, else "0.003 s"."""
    per_s = 1.0 / dt_s
    if abs(per_s - round(per_s)) <= WHOLE_STEPS_TOLERANCE:
        return f"1/{round(per_s)} s"
    return f"{number_label(dt_s)} s"


def number_label(value: float) -> str:
    """A float to SIGNIFICANT_DIGITS: written out between 1e-4 and 1e6 (45000, 0.00625), else 1.5e+07."""
    if value == 0 or 1e-4 <= abs(value) < 1e6:
        return np.format_float_positional(value, precision=SIGNIFICANT_DIGITS, unique=True, fractional=False,
                                          trim="-")
    return f"{value:.{SIGNIFICANT_DIGITS}g}"


def value_label(column: str, value: Any) -> str:
    """A parameter's value for an axis or a table cell; ``column`` (a name or field path) says
    whether it is a time step."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(value_label(column, v) for v in value) + "]"
    if not isinstance(value, float):  # whole numbers, flags and text read as written
        return str(value)
    if column.rsplit(".", 1)[-1].endswith(STEP_FIELD_SUFFIX) and value > 0:
        return step_label(value)
    return number_label(value)


def point_label(columns: Sequence[str], values: Sequence[Any], separator: str = ", ") -> str:
    """A point's values: the value alone for one parameter, else ``name=value`` for each, the name
    the shortest tail of the field path that tells the columns apart (``mass_kg`` alone, but
    ``objects[0].mass_kg`` beside ``objects[1].mass_kg``), joined by ``separator`` (a newline
    stacks them under a tick)."""
    if len(columns) == 1:
        return value_label(columns[0], values[0])
    names = _distinct_tails(columns)
    return separator.join(f"{name}={value_label(c, v)}" for name, c, v in zip(names, columns, values))


def _distinct_tails(columns: Sequence[str]) -> list[str]:
    """For each column, its last dotted parts, as few as keep every name distinct."""
    parts = [column.split(".") for column in columns]
    for keep in range(1, max(len(p) for p in parts) + 1):
        tails = [".".join(p[-keep:]) for p in parts]
        if len(set(tails)) == len(tails):
            return tails
    return list(columns)


def tick_width_in(labels: Sequence[str]) -> float:
    """About how wide (inches) the longest line of these tick labels is: a figure widens to fit it."""
    return TICK_CHARACTER_IN * max(len(line) for label in labels for line in label.splitlines())
