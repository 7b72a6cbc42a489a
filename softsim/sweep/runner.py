"""Run a sweep: every trial of every point on an executor, into one folder of tables and plots.

Results go to an output folder:

- ``sweep.yaml``: the resolved sweep (base scenario with every default, parameters, points);
  ``--resume`` refuses rows beside a differing or missing sweep.yaml, rows this sweep would not
  have produced, and a ``softsim run`` folder (:func:`softsim.task.batch.prepare_output`);
- ``trials.csv``: one row per trial of every point: ``point``, one column per parameter, the
  columns of ``softsim run``'s trials.csv, then ``attempts`` (how many times the trial was
  started) and ``retry_reason`` (why it was restarted, empty when it was not). Appended and
  flushed as each trial finishes; at the end rewritten sorted by point and trial (atomically);
- ``summary.csv``: per point one row for all objects together (``object`` = ``all``) and one
  per object, with the columns of ``softsim run``'s summary.csv after the parameter columns;
- ``success_rate.png``: success rate per point with 95 % Wilson intervals; ``heatmap.png`` when
  the sweep is a grid of two parameters.

Every point uses the sweep's seed, so trial k of every point draws the same randomisation
(object, offsets, mass, friction, belt speed, pressure noise): points differ only by their
parameter values. A trial is a pure function of its point's task and its spec, so the tables
are the same (wall-clock and attempt columns aside) for any executor, worker count or machine,
and after any resume. A trial whose worker died is started again, up to ``max_attempts`` times;
if it never completes, its row says ``error`` with the reason.
"""

from __future__ import annotations

import io
import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ruamel.yaml import YAML

from softsim.atomic_file import make_output_folder, write_atomically
from softsim.errors import Location, SoftsimError
from softsim.sweep import ALL_OBJECTS
from softsim.sweep.plots import write_plots
from softsim.sweep.points import run_point_trial
from softsim.sweep.spec import Sweep
from softsim.task.batch import (
    SUMMARY_CSV,
    SWEEP_YAML,
    TRIALS_CSV,
    ObjectSummary,
    ResultFiles,
    appending_rows,
    csv_text,
    expand_trials,
    prepare_output,
    read_complete_rows,
    summarise,
    summary_columns,
    summary_row,
    trial_cells,
    trial_row,
)
from softsim.task.fingerprint import fingerprint_line
from softsim.task.scenario import ObjectConfig, dump_scenario
from softsim.task.trial import TrialResult, TrialSpec
from softsim.task.workers import MAX_ATTEMPTS, map_with_retries


@dataclass(frozen=True)
class PointSummary:
    """One point: its parameter values, all objects together, and each object."""

    point: int
    values: tuple[Any, ...]
    pooled: ObjectSummary
    objects: tuple[ObjectSummary, ...]


@dataclass(frozen=True)
class SweepSummary(ResultFiles):
    """What a sweep produced."""

    out_dir: Path
    points: tuple[PointSummary, ...]
    trials_run: int
    trials_resumed: int
    trials_retried: int
    plots: tuple[Path, ...]


def trial_columns(sweep: Sweep) -> tuple[str, ...]:
    """Columns of the sweep's trials.csv."""
    return ("point", *sweep.columns, *TrialResult.columns(), "attempts", "retry_reason")


def value_text(value: Any) -> str:
    """A parameter value as a table cell: text as is, anything else as JSON (3, 0.5, true, ["bend"])."""
    return value if isinstance(value, str) else json.dumps(value)


def run_sweep(sweep: Sweep, out_dir: str | Path, executor, resume: bool = False, progress: bool = True,
              max_attempts: int = MAX_ATTEMPTS) -> SweepSummary:
    """Run every trial of the sweep (the missing ones with ``resume``) on ``executor``; write the tables.

    ``executor`` is a :mod:`softsim.sweep.executors` executor, already entered.
    """
    out_dir = Path(out_dir)
    make_output_folder(out_dir)
    keys = [(task.point, spec) for task in sweep.tasks for spec in expand_trials(task.scenario)]
    done = _prepare_output(sweep, out_dir, resume, keys)
    todo = [(p, s) for p, s in keys if (p, s.trial) not in done]
    retried = _run(sweep, todo, out_dir / TRIALS_CSV, executor, progress, len(keys), len(done), max_attempts)
    rows = _read_rows(out_dir / TRIALS_CSV, trial_columns(sweep))
    missing = sorted({(p, s.trial) for p, s in keys} - set(rows))
    if missing:
        raise SoftsimError(f"trials (point, trial) {missing[:5]} have no row after the sweep", Location(out_dir / TRIALS_CSV))
    ordered = [rows[(p, s.trial)] for p, s in keys]
    write_atomically(out_dir / TRIALS_CSV, csv_text(trial_columns(sweep), ordered).encode())
    points = tuple(_point_summary(sweep, task, [r for r in ordered if int(r["point"]) == task.point])
                   for task in sweep.tasks)
    write_atomically(out_dir / SUMMARY_CSV, csv_text(_summary_table_columns(sweep), _summary_rows(sweep, points)).encode())
    plots = write_plots(sweep, points, out_dir)
    return SweepSummary(out_dir, points, len(todo), len(done), retried, plots)


def dump_sweep(sweep: Sweep) -> str:
    """The resolved sweep as YAML text: parameters, points and the base scenario."""
    yaml = YAML(typ="safe", pure=True)
    yaml.default_flow_style = None
    yaml.sort_base_mapping_type_on_output = False
    stream = io.StringIO()
    base = YAML(typ="safe", pure=True).load(dump_scenario(sweep.base))
    yaml.dump({
        "name": sweep.name,
        "combine": sweep.combine,
        "parameters": [{"path": p.path, "column": p.column, "values": list(p.values)} for p in sweep.parameters],
        "points": [{"point": p.point, "values": list(p.values)} for p in sweep.points],
        "scenario": base,
    }, stream)
    return stream.getvalue()


def _prepare_output(sweep: Sweep, out_dir: Path, resume: bool, keys: list[tuple[int, TrialSpec]]) -> dict:
    """Write sweep.yaml and a clean trials.csv; return the rows kept from an earlier run."""
    values = {point.point: _value_cells(sweep, point.values) for point in sweep.points}
    expected = {(p, s.trial): {**values[p], **trial_cells(s)} for p, s in keys}
    return prepare_output(out_dir, SWEEP_YAML, sweep_record(sweep), trial_columns(sweep), ("point", "trial"),
                          expected, resume)


def sweep_record(sweep: Sweep) -> str:
    """The text of the folder's sweep.yaml: the fingerprint of the points' files and code, then the sweep."""
    return fingerprint_line(task.scenario for task in sweep.tasks) + dump_sweep(sweep)


def _value_cells(sweep: Sweep, values: tuple[Any, ...]) -> dict[str, str]:
    """A point's parameter cells, by column."""
    return dict(zip(sweep.columns, map(value_text, values)))


def _read_rows(path: Path, columns: tuple[str, ...]) -> dict[tuple[int, int], dict]:
    """Complete rows of a sweep's trials.csv by (point, trial); a torn last line is dropped."""
    return read_complete_rows(path, columns, ("point", "trial"))


def _run(sweep: Sweep, todo: list[tuple[int, TrialSpec]], trials_path: Path, executor, progress: bool, total: int,
         done: int, max_attempts: int) -> int:
    """Run the trials, appending each row as it finishes; restart those whose worker died.

    Returns how many trials were restarted at least once.
    """
    tasks = {task.point: task for task in sweep.tasks}
    values = {point.point: point.values for point in sweep.points}
    retried = 0
    with appending_rows(trials_path, trial_columns(sweep), sweep.name, progress, total, done) as append:
        jobs = [(tasks[point], spec) for point, spec in todo]
        for outcome in map_with_retries(executor, run_point_trial, jobs, max_attempts):
            point, spec = todo[outcome.index]
            result = trial_row(outcome, spec)
            retried += bool(outcome.retry_reason)
            append({"point": str(point), **_value_cells(sweep, values[point]), **result,
                    "attempts": str(outcome.attempts), "retry_reason": outcome.retry_reason},
                   f"point {point} {result['object']}: {result['outcome']}")
    return retried


def _point_summary(sweep: Sweep, task, rows: list[dict]) -> PointSummary:
    """Per-object and pooled summaries of one point's rows."""
    values = next(p.values for p in sweep.points if p.point == task.point)
    everything = task.scenario.model_copy(update={"objects": (ObjectConfig(object=ALL_OBJECTS, label=ALL_OBJECTS),)})
    pooled = summarise(everything, [{**row, "object": ALL_OBJECTS} for row in rows])[0]
    return PointSummary(task.point, values, pooled, tuple(summarise(task.scenario, rows)))


def _summary_table_columns(sweep: Sweep) -> tuple[str, ...]:
    return ("point", *sweep.columns, *summary_columns())


def _summary_rows(sweep: Sweep, points: Iterable[PointSummary]) -> list[dict[str, str]]:
    rows = []
    for point in points:
        head = {"point": str(point.point), **_value_cells(sweep, point.values)}
        rows += [{**head, **summary_row(summary)} for summary in (point.pooled, *point.objects)]
    return rows

