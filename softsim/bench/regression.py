"""CI regression trials: a small fixed trial set whose outcomes are compared with a baseline.

The set is every object of a scenario (by default ``scenarios/quick.yaml``) times a few trials
each, seeds from the scenario seed as in any batch. Each trial is reduced to what must not
change silently: trial, object, seed, outcome, and two deterministic metrics rounded to a
centimetre (lift height and place error), so a last-digit change of a float does not count
but a grasp that now lifts differently does. The baseline is a CSV of those rows, committed
and written by the same code (``softsim bench regression --update``).
"""

from __future__ import annotations

import csv
import io
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

from softsim.atomic_file import write_atomically
from softsim.errors import Location, SoftsimError
from softsim.source import read_text
from softsim.task.batch import csv_text, run_batch
from softsim.task.trial import OUTCOMES

COLUMNS = ("trial", "object", "seed", "outcome", "lift_height_cm", "place_error_cm")
KEY = ("trial", "object", "seed")
ROUNDED_M = {"lift_height_cm": "lift_height_m", "place_error_cm": "place_error_m"}
"""Compared metric (rounded to whole centimetres) -> the trials.csv column it comes from (m)."""


def regression_rows(scenario, trials_per_object: int, workers: int = 1) -> list[dict[str, str]]:
    """Run the set (logging off) and return its rows, as text, in trial order."""
    with tempfile.TemporaryDirectory(prefix="softsim-regression-") as folder:
        summary = run_batch(scenario, folder, workers=workers, progress=False, trials=trials_per_object)
        rows = list(csv.DictReader(io.StringIO(summary.trials_csv.read_text(encoding="utf-8"))))
    return [_reduced(row) for row in rows]


def _reduced(row: dict[str, str]) -> dict[str, str]:
    reduced = {c: row[c] for c in ("trial", "object", "seed", "outcome")}
    for column, source in ROUNDED_M.items():
        value = float(row[source]) if row[source] not in ("", "nan") else math.nan
        reduced[column] = "" if math.isnan(value) else str(round(100.0 * value))
    return reduced


def write_baseline(path: Path, rows: list[dict[str, str]]) -> Path:
    """Write the rows as the baseline CSV (atomically; makes the folder)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return write_atomically(Path(path), csv_text(COLUMNS, rows).encode())


def read_baseline(path: Path) -> list[dict[str, str]]:
    """The baseline's rows, checked before any trial runs: a missing file, text that is not
    UTF-8, other columns, or a row that this code could not have written (a cut row, a cell
    that is not a whole number, an unknown outcome) is a SoftsimError at its line."""
    path = Path(path)
    if not path.is_file():
        raise SoftsimError("no baseline here; write one with `softsim bench regression --update`",
                           Location(path), "--baseline")
    text = read_text(path)
    reader = csv.DictReader(io.StringIO(text))
    if tuple(reader.fieldnames or ()) != COLUMNS:
        raise SoftsimError(f"expected columns {', '.join(COLUMNS)}, found {reader.fieldnames}",
                           Location(path), "--baseline")
    rows = list(reader)
    for line, row in enumerate(rows, start=2):
        problem = _baseline_row_problem(row)
        if problem:
            raise SoftsimError(f"{problem}; regenerate it with `softsim bench regression --update`",
                               Location(path, line), "--baseline")
    return rows


def _baseline_row_problem(row: dict[str, str | None]) -> str | None:
    """What is wrong with a baseline row, or None."""
    if None in row.values() or None in row:
        return "row has the wrong number of cells"
    if not (row["trial"].isdigit() and row["seed"].isdigit()):
        return "trial and seed must be whole numbers"
    if row["outcome"] not in OUTCOMES:
        return f"unknown outcome {row['outcome']!r}"
    bad = [c for c in ROUNDED_M if row[c] and not row[c].lstrip("-").isdigit()]
    return f"{bad[0]} must be whole centimetres or empty" if bad else None


@dataclass(frozen=True)
class Change:
    """One difference between the baseline and this run."""

    key: tuple[str, str, str]  # trial, object, seed
    column: str  # "row" when the trial is missing on one side
    baseline: str
    now: str

    def line(self) -> str:
        trial, obj, seed = self.key
        where = f"trial {trial} ({obj}, seed {seed})"
        if self.column == "row":
            return f"{where}: {self.baseline or 'absent'} in the baseline, {self.now or 'absent'} now"
        return f"{where}: {self.column} {self.baseline or '-'} -> {self.now or '-'}"


def compare(baseline: list[dict[str, str]], rows: list[dict[str, str]]) -> list[Change]:
    """Every difference, in trial order: changed columns, trials missing on either side."""
    before = {tuple(r[k] for k in KEY): r for r in baseline}
    now = {tuple(r[k] for k in KEY): r for r in rows}
    changes = []
    for key in sorted(set(before) | set(now), key=lambda k: (int(k[0]), k[1], k[2])):
        if key not in now:
            changes.append(Change(key, "row", before[key]["outcome"], ""))
        elif key not in before:
            changes.append(Change(key, "row", "", now[key]["outcome"]))
        else:
            changes += [Change(key, c, before[key][c], now[key][c]) for c in COLUMNS
                        if c not in KEY and before[key][c] != now[key][c]]
    return changes
