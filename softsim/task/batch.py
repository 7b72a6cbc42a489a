"""A batch of trials: expand the scenario into trial specs, run them, write the CSV tables.

Results go to an output folder:

- ``scenario.yaml``: the resolved scenario (trial count and seed as run); loading it reproduces
  the batch;
- ``trials.csv``: one row per trial (columns: ``TrialResult.columns()``), appended and flushed
  as each trial finishes, so a killed batch keeps every finished row; at the end the file is
  rewritten sorted by trial (atomically: temporary file, then rename);
- ``summary.csv``: one row per object: trials, successes, success rate with its 95 % Wilson
  interval, counts of each failure outcome, median grasp, simulated and wall times.

Each trial's seed comes from the scenario seed and the trial index alone
(``numpy.random.SeedSequence([seed, trial])``), and a trial is a pure function of the resolved
scenario and its spec, so the tables are identical (wall-clock column aside) for any number of
workers and after any ``resume``. ``resume=True`` reads the rows already in ``trials.csv``
(a torn last line from a kill is dropped), keeps them, and runs only the missing trials. It
keeps only rows this scenario would have produced: beside the same ``scenario.yaml`` (rows
without one are refused: nothing says where they came from), each with its trial's object and
seed; a sweep's folder is refused. :func:`prepare_output` does this for ``softsim sweep`` too.
"""

from __future__ import annotations

import csv
import io
import math
import multiprocessing
import statistics
import sys
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from softsim.atomic_file import make_output_folder, write_atomically
from softsim.errors import Location, SoftsimError
from softsim.source import read_text
from softsim.task.fingerprint import PREFIX as FINGERPRINT_PREFIX
from softsim.task.fingerprint import fingerprint_line
from softsim.task.observer import TrialInfo
from softsim.task.planner import ArmPlan, plan_for
from softsim.task.scenario import Scenario, check_scenario, dump_scenario, with_overrides
from softsim.task.trial import OUTCOMES, TrialResult, TrialSpec, run_trial, trial_info
from softsim.task.workers import JobOutcome, LocalExecutor, WorkerDied, map_with_retries

TRIALS_CSV = "trials.csv"
SUMMARY_CSV = "summary.csv"
SCENARIO_YAML = "scenario.yaml"
SWEEP_YAML = "sweep.yaml"
"""The sweep file a sweep's output folder holds (``softsim.sweep.runner``): its points and their values."""
RECORDS = {SCENARIO_YAML: "a run's", SWEEP_YAML: "a sweep's"}
"""The record file each kind of output folder holds (its resolved input), and how messages name that kind."""
WILSON_Z = 1.959963984540054  # two-sided 95 %

ObserverFactory = Callable[[TrialInfo], list]


def expand_trials(scenario: Scenario, trials: int | None = None, seed: int | None = None) -> list[TrialSpec]:
    """Every trial of the batch: ``trials`` per object (default: the scenario's), in order.

    Objects arrive in the scenario's order: with ``schedule.order: round_robin`` trial k picks
    object k mod n, with ``blocks`` object k // trials.
    """
    scenario = with_overrides(scenario, trials, seed)
    per_object = scenario.trials_per_object
    labels = scenario.object_labels
    specs = []
    for k in range(per_object * len(labels)):
        index = k % len(labels) if scenario.schedule.order == "round_robin" else k // per_object
        state = np.random.SeedSequence([scenario.seed, k]).generate_state(1)[0]
        specs.append(TrialSpec(trial=k, object_index=index, object_name=labels[index], seed=int(state)))
    return specs


@dataclass(frozen=True)
class ObjectSummary:
    """One row of summary.csv."""

    object: str
    trials: int
    successes: int
    success_rate: float
    ci_low: float
    ci_high: float
    dropped: int
    missed: int
    misplaced: int
    diverged: int
    error: int
    median_grasp_time_s: float
    median_sim_time_s: float
    median_wall_time_s: float


class ResultFiles:
    """Where a batch's or a sweep's tables are, in its ``out_dir``."""

    @property
    def trials_csv(self) -> Path:
        return self.out_dir / TRIALS_CSV

    @property
    def summary_csv(self) -> Path:
        return self.out_dir / SUMMARY_CSV


@dataclass(frozen=True)
class BatchSummary(ResultFiles):
    """What a batch produced: the per-object table, the trials' rows (as in trials.csv, in trial
    order) and where the files are."""

    out_dir: Path
    objects: tuple[ObjectSummary, ...]
    trial_rows: tuple[dict[str, str], ...]
    trials_run: int
    trials_resumed: int
    trials_retried: int = 0
    """Trials started again because their worker process died."""


def wilson_interval(successes: int, trials: int, z: float = WILSON_Z) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (two-sided, ``z`` standard errors)."""
    if trials == 0:
        return math.nan, math.nan
    rate = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (rate + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(rate * (1 - rate) / trials + z * z / (4 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def run_batch(scenario: Scenario, out_dir: str | Path, workers: int = 1, resume: bool = False,
              observer_factory: ObserverFactory | None = None, progress: bool = True,
              trials: int | None = None, seed: int | None = None, logs: bool = True) -> BatchSummary:
    """Run every trial of the scenario (or the missing ones with ``resume``) and write the tables.

    ``observer_factory(info)`` is called in the worker process for each trial and returns its
    observers (it must be picklable: a top-level function or a functools.partial of one);
    without one, the trials ``scenario.logging`` asks for are logged to ``out_dir/logs`` unless
    ``logs`` is False (``softsim run --no-log``). ``progress`` shows a progress bar on stderr.
    With ``workers`` above 1, call it from under ``if __name__ == "__main__":`` in a script: the
    workers are spawned processes that import the script again.
    """
    if _in_a_worker():
        raise SoftsimError("run_batch was called while a worker process imported the script: put the "
                           "script's batch under if __name__ == \"__main__\": (workers import the script again)",
                           field_path="workers")
    if workers < 1:
        raise SoftsimError(f"must be >= 1 (got {workers})", field_path="--workers")
    scenario = with_overrides(scenario, trials, seed)
    check_scenario(scenario)  # cheap for a loaded scenario (its robot and plans are remembered)
    if observer_factory is None and logs:
        from softsim.log.mcap_log import scenario_loggers  # foxglove's schemas only where a batch logs

        observer_factory = scenario_loggers(scenario, Path(out_dir) / "logs")
    specs = expand_trials(scenario)
    out_dir = Path(out_dir)
    make_output_folder(out_dir)
    done = _prepare_output(scenario, out_dir, resume, specs)
    todo = [s for s in specs if s.trial not in done]
    retried = _run(scenario, todo, out_dir / TRIALS_CSV, workers, observer_factory, progress, len(specs), len(done))
    rows = _read_rows(out_dir / TRIALS_CSV)
    missing = sorted({s.trial for s in specs} - set(rows))
    if missing:
        raise SoftsimError(f"trials {missing[:5]} have no row after the batch", Location(out_dir / TRIALS_CSV))
    ordered = [rows[s.trial] for s in specs]
    write_atomically(out_dir / TRIALS_CSV, csv_text(TrialResult.columns(), ordered).encode())
    objects = summarise(scenario, ordered)
    write_atomically(out_dir / SUMMARY_CSV, csv_text(summary_columns(), [summary_row(o) for o in objects]).encode())
    return BatchSummary(out_dir, tuple(objects), tuple(ordered), len(todo), len(done), retried)


def _in_a_worker() -> bool:
    """Whether this is a spawned process still importing the script that started it: spawn runs
    an unguarded script's batch again there, which would start workers of its own
    (``_inheriting`` is the flag multiprocessing itself checks for that). A batch a user's own
    pool runs in a child process, once started, is not refused."""
    return getattr(multiprocessing.current_process(), "_inheriting", False)


def _prepare_output(scenario: Scenario, out_dir: Path, resume: bool, specs: list[TrialSpec]) -> dict[int, dict]:
    """Write scenario.yaml and a clean trials.csv; return the rows kept from an earlier run."""
    return prepare_output(out_dir, SCENARIO_YAML, scenario_record(scenario, out_dir), TrialResult.columns(),
                          ("trial",), {s.trial: trial_cells(s) for s in specs}, resume)


def scenario_record(scenario: Scenario, out_dir: Path) -> str:
    """The text of the folder's scenario.yaml: the fingerprint of the files and code behind the
    scenario, then the scenario with its files named relative to the folder."""
    return fingerprint_line([scenario]) + dump_scenario(scenario, relative_to=out_dir.resolve())


def trial_cells(spec: TrialSpec) -> dict[str, str]:
    """The cells of a trial's row its spec alone decides: a kept row must have them."""
    return {"object": spec.object_name, "seed": str(spec.seed)}


def prepare_output(out_dir: Path, record: str, record_text: str, columns: tuple[str, ...],
                   key_columns: tuple[str, ...], expected: dict, resume: bool) -> dict:
    """Write the folder's record (``record_text``, the resolved input, to the file ``record``) and a
    clean trials.csv holding the rows kept from an earlier run; return those rows by key.

    ``expected`` maps every trial's key to the cells its row must have (:func:`trial_cells`). Rows
    are kept only with ``resume``, only beside the same record, and only if each is a row this
    input would have produced; anything else is refused before a file is touched.
    """
    _refuse_other_kind(out_dir, record)
    record_path = out_dir / record
    trials_path = out_dir / TRIALS_CSV
    rows = read_complete_rows(trials_path, columns, key_columns)
    if rows and not resume:
        raise SoftsimError("this folder already holds results; use --resume to complete them or another --out",
                           Location(trials_path), "--out")
    if rows and not record_path.is_file():
        raise SoftsimError(f"{record} is missing, so nothing says which input the rows of trials.csv came from: "
                           "resume only a folder as it was written, or use another --out",
                           Location(record_path), "--resume")
    if rows:
        _check_same_record(read_text(record_path), record_text, record_path)
    done = {key: row for key, row in rows.items() if key in expected}
    for key, row in done.items():
        _check_kept_row(key, row, expected[key], key_columns, trials_path)
    write_atomically(record_path, record_text.encode())
    write_atomically(trials_path, csv_text(columns, [done[k] for k in sorted(done)]).encode())
    return done


def _check_same_record(kept: str, record_text: str, record_path: Path) -> None:
    """Raise unless the folder's record is this input's: the same scenario text (trial count and
    seed included) and the same fingerprint of the files and code behind it (its first line)."""
    if kept == record_text:
        return
    kept_first, _, kept_rest = kept.partition("\n")
    first, _, rest = record_text.partition("\n")
    if kept_rest == rest and kept_first.startswith(FINGERPRINT_PREFIX) and first.startswith(FINGERPRINT_PREFIX):
        raise SoftsimError("the rows were made from other inputs behind the same paths: the description, its "
                           "calibration, an object's files or softsim itself changed since; run again into "
                           "another --out", Location(record_path), "--resume")
    raise SoftsimError(f"this folder holds a different {record_path.stem} (or trial count or seed); "
                       "resume with the same ones", Location(record_path), "--resume")


def _refuse_other_kind(out_dir: Path, record: str) -> None:
    """Raise if the folder holds another kind's results (a run's when a sweep writes, or the reverse)."""
    for other, kind in RECORDS.items():
        if other != record and (out_dir / other).is_file():
            raise SoftsimError(f"this folder holds {kind} results, not {RECORDS[record]}: use another --out",
                               Location(out_dir / other), "--out")


def _check_kept_row(key, row: dict[str, str], cells: dict[str, str], key_columns: tuple[str, ...],
                    trials_path: Path) -> None:
    """Raise unless a kept row has the cells its trial's spec gives."""
    wrong = {column: value for column, value in cells.items() if row[column] != value}
    if wrong:
        keys = key if isinstance(key, tuple) else (key,)
        trial = " ".join(f"{column} {value}" for column, value in zip(key_columns, keys))
        got = ", ".join(f"{column} {row[column]!r}" for column in wrong)
        want = ", ".join(f"{column} {value!r}" for column, value in wrong.items())
        raise SoftsimError(f"the row of {trial} has {got} where this input's has {want}: the rows come from "
                           "another input; use another --out", Location(trials_path), "--resume")


def _read_rows(path: Path) -> dict[int, dict]:
    """Complete rows of a trials.csv by trial index."""
    return read_complete_rows(path, TrialResult.columns(), ("trial",))


def complete_lines(text: str) -> str:
    """A table's text without a last line cut by a kill mid-write (one with no line end)."""
    return text if not text or text.endswith("\n") else text[: text.rfind("\n") + 1]


def read_complete_rows(path: Path, columns: tuple[str, ...], key_columns: tuple[str, ...]) -> dict:
    """Complete rows of a results CSV keyed by ``key_columns`` (ints; a single key is not a tuple).

    A torn last line (a kill mid-write) and rows with a missing field, no known outcome or a key
    that is not a whole number are dropped: those trials are simply run again on resume.
    """
    rows: dict = {}
    if not path.is_file():
        return rows
    reader = csv.DictReader(io.StringIO(complete_lines(read_text(path))))
    if reader.fieldnames is not None and tuple(reader.fieldnames) != columns:
        missing = [c for c in columns if c not in reader.fieldnames]
        extra = [c for c in reader.fieldnames if c not in columns]
        differences = "; ".join(part for part in (f"missing {', '.join(missing)}" if missing else "",
                                                  f"unknown {', '.join(extra)}" if extra else "") if part)
        raise SoftsimError(
            f"the table's columns are not this softsim's ({differences or 'in another order'}): written by "
            "another version? Resume it with that version, or run it again into a new --out",
            Location(path), "--resume")
    for row in reader:
        if None in row.values() or row.get("outcome") not in OUTCOMES or not all(row[k].isdigit() for k in key_columns):
            continue
        key = tuple(int(row[k]) for k in key_columns)
        rows[key[0] if len(key) == 1 else key] = {c: row[c] for c in columns}
    return rows


def _run(scenario, todo, trials_path: Path, workers: int, factory, progress: bool, total: int, done: int) -> int:
    """Run the trials, appending each row to trials.csv as it finishes; returns how many were
    started again after their worker died."""
    retried = 0
    with appending_rows(trials_path, TrialResult.columns(), scenario.name, progress, total, done) as append:
        if workers == 1 or len(todo) <= 1:
            for spec in todo:
                row = run_one(scenario, spec, factory)
                append(row, f"{row['object']}: {row['outcome']}")
        else:
            # planned here once (at load, usually), not again in every worker: IK is slow
            plans = [plan_for(scenario, i) for i in range(len(scenario.objects))]
            jobs = [(scenario, spec, factory, plans[spec.object_index]) for spec in todo]
            with LocalExecutor(min(workers, len(todo))) as executor:
                for outcome in map_with_retries(executor, run_one, jobs):
                    row = trial_row(outcome, todo[outcome.index])
                    retried += bool(outcome.retry_reason)
                    append(row, f"{row['object']}: {row['outcome']}")
    return retried


@contextmanager
def appending_rows(path: Path, columns: tuple[str, ...], name: str, progress: bool, total: int, done: int):
    """Yield ``append(row, note)``, which appends one row to the results CSV at ``path`` and
    flushes it (a killed batch keeps every finished row), and moves the progress bar on stderr
    (``done`` of ``total`` already there) with ``note`` beside it."""
    from tqdm import tqdm

    bar = tqdm(total=total, initial=done, unit="trial", file=sys.stderr, disable=not progress, desc=name,
               dynamic_ncols=True)
    try:
        with open(path, "a", encoding="utf-8", newline="") as stream:
            writer = csv.DictWriter(stream, fieldnames=columns, lineterminator="\n")

            def append(row: dict, note: str) -> None:
                writer.writerow(row)
                stream.flush()
                bar.set_postfix_str(note, refresh=False)
                bar.update(1)

            yield append
    finally:
        bar.close()


def run_one(scenario, spec: TrialSpec, factory: ObserverFactory | None, plan: ArmPlan | None = None) -> dict:
    """Run one trial with the factory's observers (and the object's plan, if made) and return its CSV row."""
    observers = factory(trial_info(scenario, spec)) if factory is not None else []
    return run_trial(scenario, spec, observers, plan).row()


def trial_row(outcome: JobOutcome, spec: TrialSpec) -> dict[str, str]:
    """The CSV row of a trial run by ``map_with_retries``: its own, or, when its worker died on
    every attempt, an ``error`` row saying so, with no measurements."""
    if not isinstance(outcome.result, WorkerDied):
        return outcome.result
    measured = {name: math.nan for name in TrialResult.columns()}
    measured.update(trial=spec.trial, object=spec.object_name, seed=spec.seed, outcome="error",
                    reason=f"{outcome.result.reason} on each of {outcome.attempts} attempts")
    return TrialResult(**measured).row()


def summarise(scenario: Scenario, rows: list[dict]) -> list[ObjectSummary]:
    """The per-object table from trials.csv rows, objects in the scenario's order."""
    result = []
    for label in scenario.object_labels:
        mine = [r for r in rows if r["object"] == label]
        count = {o: sum(r["outcome"] == o for r in mine) for o in OUTCOMES}
        n = len(mine)
        low, high = wilson_interval(count["success"], n)

        def median(column: str) -> float:
            values = [float(r[column]) for r in mine if r[column] not in ("", "nan")]
            return statistics.median(values) if values else math.nan

        result.append(ObjectSummary(
            object=label, trials=n, successes=count["success"],
            success_rate=count["success"] / n if n else math.nan, ci_low=low, ci_high=high,
            dropped=count["dropped"], missed=count["missed"], misplaced=count["misplaced"],
            diverged=count["diverged"], error=count["error"],
            median_grasp_time_s=median("grasp_time_s"), median_sim_time_s=median("sim_time_s"),
            median_wall_time_s=median("wall_time_s"),
        ))
    return result


def summary_columns() -> tuple[str, ...]:
    """Columns of summary.csv."""
    return tuple(ObjectSummary.__dataclass_fields__)


def summary_row(summary: ObjectSummary) -> dict[str, str]:
    """A summary.csv row, floats to 4 significant digits."""
    row = {}
    for name in summary_columns():
        value = getattr(summary, name)
        row[name] = ("" if math.isnan(value) else f"{value:.4g}") if isinstance(value, float) else str(value)
    return row


def csv_text(columns, rows) -> str:
    """CSV text with a header line."""
    stream = io.StringIO()
    writer = csv.DictWriter(stream, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return stream.getvalue()
