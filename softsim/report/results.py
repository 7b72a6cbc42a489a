"""A results folder as ``softsim run`` leaves it, read for the report.

Layout: ``trials.csv`` (one row per trial, column ``outcome`` in
success|dropped|missed|misplaced|diverged|error), ``summary.csv`` (not read: the report counts
from trials.csv, the rows summary.csv is made from), the resolved scenario (``scenario.yaml``), and ``logs/*.mcap`` (one per logged trial). Bench results, when present,
are ``results/bench/*.csv``.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from softsim.errors import Location, SoftsimError
from softsim.source import read_text
from softsim.task.batch import complete_lines
from softsim.task.trial import OUTCOMES

SCENARIO_FILE = "scenario.yaml"
BASELINE_SUBFOLDER = "rigid"


@dataclass(frozen=True)
class ResultsDir:
    """The parts of a results folder the report uses."""

    path: Path
    trials: list[dict[str, str]]
    scenario_path: Path | None
    logs: tuple[Path, ...]


def read_results(path: str | Path) -> ResultsDir:
    """Read ``trials.csv`` (required) and find the scenario and logs of a results folder."""
    path = Path(path)
    trials_csv = path / "trials.csv"
    if not trials_csv.is_file():
        raise SoftsimError("no trials.csv here: not a softsim results folder", Location(path))
    trials = read_csv_rows(trials_csv, required=("object", "outcome"))
    if not trials:
        raise SoftsimError("no trial rows yet (a batch killed or still running before its first trial?)",
                           Location(trials_csv))
    for line, row in enumerate(trials, start=2):
        if row["outcome"] not in OUTCOMES:
            raise SoftsimError(f"outcome {row['outcome']!r} is not one of {', '.join(OUTCOMES)}",
                               Location(trials_csv, line), field_path="outcome")
        _check_numbers(row, TRIAL_NUMBER_COLUMNS, Location(trials_csv, line))
    scenario = path / SCENARIO_FILE
    return ResultsDir(path, trials, scenario if scenario.is_file() else None,
                      tuple(sorted((path / "logs").glob("*.mcap"))))


def read_csv_rows(path: Path, required: tuple[str, ...] = ()) -> list[dict[str, str]]:
    """Rows of a CSV file as dicts; lines starting with ``#`` are notes; ``required`` columns
    checked. A row with more or fewer cells than the header is an error at its line, but for a
    last line cut by a kill (no line end), which is left out as a resume leaves it out."""
    text = complete_lines(read_text(path))
    numbered = [(number, line) for number, line in enumerate(text.splitlines(), start=1) if not line.startswith("#")]
    reader = csv.DictReader(line for _, line in numbered)
    missing = [name for name in required if name not in (reader.fieldnames or ())]
    if missing:
        raise SoftsimError(f"missing column(s) {', '.join(missing)}", Location(path, 1))
    rows = []
    for row in reader:
        if None in row or None in row.values():
            line = numbered[reader.line_num - 1][0]
            raise SoftsimError(f"this row's cells do not match the header's {len(reader.fieldnames)} "
                               "columns: a cut or damaged row", Location(path, line))
        rows.append(row)
    return rows


TRIAL_NUMBER_COLUMNS = ("trial", "seed", "grasp_time_s", "lift_height_m", "slip_m", "place_error_m",
                        "peak_contact_force_n", "sim_time_s", "wall_time_s")
"""Columns of trials.csv the report reads as numbers (empty or nan where they do not apply)."""


def _check_numbers(row: dict[str, str], columns: tuple[str, ...], where: Location) -> None:
    for column in columns:
        text = row.get(column, "")
        try:
            float(text or "nan")
        except ValueError:
            raise SoftsimError(f"{text!r} is not a number", where, field_path=column) from None


def find_baseline(results: ResultsDir, baseline: str | Path | None) -> ResultsDir | None:
    """The rigid-gripper baseline: the given folder, else ``<results>/rigid`` if it holds trials."""
    if baseline is not None:
        return read_results(baseline)
    candidate = results.path / BASELINE_SUBFOLDER
    return read_results(candidate) if (candidate / "trials.csv").is_file() else None


def bench_tables(bench_dir: Path) -> dict[str, list[dict[str, str]]]:
    """Every bench CSV under ``bench_dir`` by file stem; empty when there are none."""
    if not bench_dir.is_dir():
        return {}
    return {csv_path.stem: read_csv_rows(csv_path) for csv_path in sorted(bench_dir.glob("*.csv"))}
