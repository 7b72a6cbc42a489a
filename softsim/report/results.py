"""A results folder as ``softsim run`` leaves it, read for the report.

Layout: ``trials.csv`` (one row per trial, column ``outcome`` in
success|dropped|missed|misplaced|diverged|error), ``summary.csv`` (not read: the report counts
from trials.csv, the rows summary.csv is made from), the resolved scenario (``scenario.yaml``), and
``logs/<trial>.mcap`` (one per logged trial). Bench results, when present, are CSVs of a bench
folder (``results/bench``), of which the report reads the ones it plots.
"""

from __future__ import annotations

import csv
import sys
from dataclasses import dataclass
from pathlib import Path

from softsim.errors import Location, SoftsimError
from softsim.source import load_document, read_text, validate
from softsim.task.batch import complete_lines
from softsim.task.scenario import Scenario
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
    trials = numbered_csv_rows(trials_csv, required=("object", "outcome"))
    if not trials:
        raise SoftsimError("no trial rows yet (a batch killed or still running before its first trial?)",
                           Location(trials_csv))
    for line, row in trials:
        if row["outcome"] not in OUTCOMES:
            raise SoftsimError(f"outcome {row['outcome']!r} is not one of {', '.join(OUTCOMES)}",
                               Location(trials_csv, line), field_path="outcome")
        _check_numbers(row, TRIAL_NUMBER_COLUMNS, Location(trials_csv, line))
    _refuse_repeated_trials(trials, trials_csv)
    scenario = path / SCENARIO_FILE
    return ResultsDir(path, [row for _, row in trials], scenario if scenario.is_file() else None,
                      tuple(sorted((path / "logs").glob("*.mcap"), key=_log_order)))


def _log_order(path: Path) -> tuple[int, str]:
    """Logs are ``<trial>.mcap``: in trial order (10 after 9), any other name after them."""
    return (int(path.stem), "") if path.stem.isdigit() else (sys.maxsize, path.name)


KEY_COLUMNS = ("point", "trial")
"""What tells one trial's row from another's: ``trial``, and ``point`` in a sweep's folder."""


def _refuse_repeated_trials(trials: list[tuple[int, dict[str, str]]], trials_csv: Path) -> None:
    """A second row of the same trial is a damaged folder (appended twice, two runs mixed):
    an error at its line, naming the first, even where the two rows are the same."""
    first_line: dict[tuple[float, ...], int] = {}
    for line, row in trials:
        key_columns = [column for column in KEY_COLUMNS if row.get(column)]
        if "trial" not in key_columns:  # a table without trial numbers cannot tell them apart
            continue
        key = tuple(float(row[column]) for column in key_columns)
        if key in first_line:
            trial = " ".join(f"{column} {row[column]}" for column in key_columns)
            raise SoftsimError(f"a second row of {trial} (the first is at line {first_line[key]}): "
                               "rows appended twice or from two runs; each trial has one row",
                               Location(trials_csv, line), field_path="trial")
        first_line[key] = line


def read_csv_rows(path: Path, required: tuple[str, ...] = ()) -> list[dict[str, str]]:
    """Rows of a CSV file as dicts; see :func:`numbered_csv_rows`."""
    return [row for _, row in numbered_csv_rows(path, required)]


def numbered_csv_rows(path: Path, required: tuple[str, ...] = ()) -> list[tuple[int, dict[str, str]]]:
    """Rows of a CSV file as (line number, dict); lines starting with ``#`` are notes; ``required``
    columns checked. A row with more or fewer cells than the header is an error at its line, but
    for a last line cut by a kill (no line end), which is left out as a resume leaves it out."""
    text = complete_lines(read_text(path))
    numbered = [(number, line) for number, line in enumerate(text.splitlines(), start=1) if not line.startswith("#")]
    reader = csv.DictReader(line for _, line in numbered)
    missing = [name for name in required if name not in (reader.fieldnames or ())]
    if missing:
        raise SoftsimError(f"missing column(s) {', '.join(missing)}", Location(path, 1))
    rows = []
    for row in reader:
        line = numbered[reader.line_num - 1][0]
        if None in row or None in row.values():
            raise SoftsimError(f"this row's cells do not match the header's {len(reader.fieldnames)} "
                               "columns: a cut or damaged row", Location(path, line))
        rows.append((line, row))
    return rows


TRIAL_NUMBER_COLUMNS = ("point", "trial", "seed", "grasp_time_s", "lift_height_m", "slip_m", "place_error_m",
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
    """The baseline to compare with: the given folder, else ``<results>/rigid`` if it holds trials."""
    if baseline is not None:
        return read_results(baseline)
    candidate = results.path / BASELINE_SUBFOLDER
    return read_results(candidate) if (candidate / "trials.csv").is_file() else None


@dataclass(frozen=True)
class BenchTables:
    """The bench tables a report reads: rows by file stem, and why each damaged one was not read."""

    rows: dict[str, list[dict[str, str]]]
    damaged: dict[str, SoftsimError]


def bench_tables(bench_dir: Path, stems: tuple[str, ...]) -> BenchTables:
    """The tables ``<stem>.csv`` under ``bench_dir`` that are there; any other CSV is not read,
    and a damaged one of these is set aside with its error (the bench is an optional part)."""
    tables = BenchTables({}, {})
    for stem in stems:
        csv_path = bench_dir / f"{stem}.csv"
        if not csv_path.is_file():
            continue
        try:
            tables.rows[stem] = read_csv_rows(csv_path)
        except SoftsimError as error:
            tables.damaged[stem] = error
    return tables


def read_scenario(results: ResultsDir) -> Scenario | None:
    """The folder's resolved scenario as written (its description not loaded), or None without one."""
    if results.scenario_path is None:
        return None
    return validate(Scenario, load_document(results.scenario_path))


RIGID_INTEGRATOR = "rigid"


def gripper_label(results: ResultsDir) -> str:
    """What the folder's trials ran, from its scenario's ``robot.integrator``: ``rigid`` (the
    rigid gripper) or ``soft (<integrator>)``; the folder's name where it has no scenario.yaml."""
    scenario = read_scenario(results)
    if scenario is None:
        return results.path.resolve().name
    integrator = scenario.robot.integrator
    return RIGID_INTEGRATOR if integrator == RIGID_INTEGRATOR else f"soft ({integrator})"
