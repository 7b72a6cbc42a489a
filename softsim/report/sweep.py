"""The report's sweep section: success, creep and cost per point, and for a fidelity sweep what the scene requires.

A folder written by ``softsim sweep`` (it holds ``sweep.yaml``) gets this section first. Per
point it shows success of all objects together with the 95 % Wilson interval (``summary.csv``'s
``all`` rows), the median creep of the held object in the palm (``slip_m`` of ``trials.csv``)
and the cost, the median wall time of a trial. When the sweep varies one fidelity
knob (a field named in FIDELITY_FIELDS, e.g. the segments per finger), the finest setting is
its largest value, and the section names the smallest value whose success rate lies within the
finest's 95 % interval: the fidelity the scene requires, with its speed-up over the finest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402
from ruamel.yaml import YAML  # noqa: E402

from softsim.report.results import read_csv_rows  # noqa: E402
from softsim.source import read_text  # noqa: E402
from softsim.sweep import ALL_OBJECTS  # noqa: E402
from softsim.sweep.plots import plot_success, points_figure_width_in, wrapped_title  # noqa: E402
from softsim.task.batch import SWEEP_YAML  # noqa: E402
from softsim.value_labels import point_label, value_label  # noqa: E402

FIDELITY_FIELDS = ("segments",)
"""Last parts of field paths whose larger values are finer models."""
SECTION_TITLE = "Sweep: success and cost per point"
FAITHFUL_FIRST_MODE = 0.9
"""Below this first-mode ratio (modelled / true) the fingers' dynamics are visibly slowed."""


@dataclass(frozen=True)
class SweepRow:
    """One point: its values, success of all objects with the 95 % interval, and the cost."""

    point: int
    values: tuple[Any, ...]
    trials: int
    successes: int
    rate: float
    ci_low: float
    ci_high: float
    median_wall_time_s: float
    first_mode_ratio: float  # median over the point's trials; NaN for folders from before the column
    median_slip_m: float  # median over the point's trials that carried the object to the release; NaN if none did

    @property
    def value(self) -> Any:
        """The first parameter's value."""
        return self.values[0]


@dataclass(frozen=True)
class SweepResults:
    """A sweep folder's parameters and points."""

    name: str
    columns: tuple[str, ...]
    paths: tuple[str, ...]
    rows: tuple[SweepRow, ...]

    @property
    def fidelity(self) -> bool:
        """One numeric parameter that is a fidelity knob."""
        return (len(self.paths) == 1 and self.paths[0].rsplit(".", 1)[-1] in FIDELITY_FIELDS
                and all(isinstance(r.value, (int, float)) for r in self.rows))


def read_sweep_results(folder: str | Path) -> SweepResults | None:
    """The sweep in ``folder``, or None when it is not a sweep's output folder."""
    folder = Path(folder)
    if not (folder / SWEEP_YAML).is_file() or not (folder / "summary.csv").is_file():
        return None
    sweep = YAML(typ="safe", pure=True).load(read_text(folder / SWEEP_YAML))
    values = {p["point"]: tuple(p["values"]) for p in sweep["points"]}
    first_mode = _median_per_point(folder / "trials.csv", "first_mode_ratio")
    slip_m = _median_per_point(folder / "trials.csv", "slip_m")
    rows = []
    for row in read_csv_rows(folder / "summary.csv", required=("point", "object", "trials", "successes")):
        if row["object"] != ALL_OBJECTS:
            continue
        number = int(row["point"])
        rows.append(SweepRow(number, values[number], int(row["trials"]), int(row["successes"]),
                             _number(row["success_rate"]), _number(row["ci_low"]), _number(row["ci_high"]),
                             _number(row["median_wall_time_s"]), first_mode.get(number, math.nan),
                             slip_m.get(number, math.nan)))
    parameters = sweep["parameters"]
    return SweepResults(sweep["name"], tuple(p["column"] for p in parameters), tuple(p["path"] for p in parameters),
                        tuple(rows))


def _number(text: str) -> float:
    return float(text) if text else math.nan


def _median_per_point(trials_csv: Path, column: str) -> dict[int, float]:
    """The median of ``column`` over each point's trials (empty when the file or column is missing)."""
    if not trials_csv.is_file():
        return {}
    by_point: dict[int, list[float]] = {}
    for row in read_csv_rows(trials_csv, required=("point",)):
        if row.get(column):
            by_point.setdefault(int(row["point"]), []).append(float(row[column]))
    return {point: float(np.median(values)) for point, values in by_point.items()}


def requirement(rows: tuple[SweepRow, ...]) -> SweepRow | None:
    """The smallest value whose success rate lies within the 95 % interval of the largest (finest) value."""
    if not rows:
        return None
    finest = max(rows, key=lambda r: r.value)
    within = [r for r in rows if finest.ci_low <= r.rate <= finest.ci_high]
    return min(within, key=lambda r: r.value)


def section_text(results: SweepResults) -> list[str]:
    """The section's paragraphs."""
    text = [f"Sweep {results.name!r} over {', '.join(results.columns)}: success of all objects together per "
            "point with its 95 % Wilson interval (summary.csv, object 'all'), the median creep of the held "
            "object in the palm over the trials that carried it (slip_m in trials.csv), and the cost, the "
            "median wall time of one trial. Every point runs the same trial draws (same seeds), so points "
            "differ only by their parameter values."]
    if results.fidelity:
        finest = max(results.rows, key=lambda r: r.value)
        needed = requirement(results.rows)
        speed_up = finest.median_wall_time_s / needed.median_wall_time_s
        column = results.columns[0]
        text.append(f"What the scene requires: {column} = {value_label(column, needed.value)}, the smallest value "
                    f"whose success rate ({100 * needed.rate:.0f} %) stays within the 95 % interval of the finest, "
                    f"{value_label(column, finest.value)} ({100 * finest.ci_low:.0f}-{100 * finest.ci_high:.0f} %), at "
                    f"{needed.median_wall_time_s:.2f} s per trial against {finest.median_wall_time_s:.2f} s "
                    f"({speed_up:.1f}x faster). With few trials per point the intervals are wide: "
                    "this is an upper bound on the fidelity needed, not a proof that less would do.")
        if finest.first_mode_ratio < FAITHFUL_FIRST_MODE:
            coarsest = min(results.rows, key=lambda r: r.value)
            text.append(f"Caution: the finest point is no reference for the fingers' dynamics. Its fingers bend at "
                        f"{finest.first_mode_ratio:.2f}x their chain's own first frequency ({coarsest.first_mode_ratio:.2f}x "
                        f"at {coarsest.value}; first_mode_ratio in trials.csv): the scaled integrator inflates "
                        "the segments' inertia to stay stable at its step, the more the finer the chain, so a finer "
                        "finger is closer in statics but closes and settles more slowly. Where timing decides the "
                        "outcome, sweep with robot.integrator: rk4 (true inertia in free motion) or more substeps.")
    return text


def section_table(results: SweepResults) -> tuple[list[str], list[list[str]]]:
    """Header and rows: point, parameter values, successes / trials, rate (95 % CI), median slip (mm),
    wall time per trial, first mode."""
    header = ["point", *results.columns, "successes / trials", "rate (95 % CI)", "median slip in the palm (mm)",
              "median wall time per trial (s)", "first mode (x true)"]
    rows = [[str(r.point), *(value_label(c, v) for c, v in zip(results.columns, r.values)),
             f"{r.successes} / {r.trials}", f"{100 * r.rate:.0f} % ({100 * r.ci_low:.0f}-{100 * r.ci_high:.0f} %)",
             _cell(1e3 * r.median_slip_m), f"{r.median_wall_time_s:.2f}", _cell(r.first_mode_ratio)]
            for r in results.rows]
    return header, rows


def _cell(value: float) -> str:
    """A median to two decimals; "-" where the trials hold none."""
    return f"{value:.2f}" if math.isfinite(value) else "-"



def section_figure(results: SweepResults) -> Figure:
    """Success rate with 95 % intervals (left axis) and wall time per trial (right axis) per point;
    below it the median slip in the palm (mm), when the trials measured one."""
    rows = results.rows
    one = len(results.columns) == 1
    # several parameters: one line each under the tick, with the point number of the table
    labels = [point_label(results.columns, r.values) if one
              else f"point {r.point}\n" + point_label(results.columns, r.values, "\n") for r in rows]
    slip_mm = [1e3 * r.median_slip_m for r in rows]
    with_slip = any(math.isfinite(s) for s in slip_mm)
    width_in = points_figure_width_in(labels, least_in=8.0, per_point_in=0.8)
    figure = Figure(figsize=(width_in, 6.5 if with_slip else 4.0), layout="constrained")
    panels = figure.subplots(2 if with_slip else 1, 1, sharex=True, squeeze=False,
                             height_ratios=(3, 2) if with_slip else None)[:, 0]
    x = list(range(len(rows)))
    success = panels[0]
    plot_success(success, x, [r.rate for r in rows], [r.ci_low for r in rows], [r.ci_high for r in rows])
    cost = success.twinx()
    cost.plot(x, [r.median_wall_time_s for r in rows], "s--", color="#d62728")
    cost.set_ylabel("median wall time\nper trial (s)", color="#d62728")
    cost.set_ylim(bottom=0)
    if with_slip:
        panels[1].plot(x, slip_mm, "D", color="#2ca02c")
        panels[1].set_ylabel("median slip in\nthe palm (mm)", color="#2ca02c")
        panels[1].set_ylim(bottom=0)
        panels[1].grid(alpha=0.3)
    panels[-1].set_xticks(x, labels, fontsize=9 if one else 8)
    panels[-1].set_xlabel(results.columns[0] if one else ", ".join(results.columns))
    title = f"{results.name}: success{', slip' if with_slip else ''} and cost per point"
    success.set_title(wrapped_title(title, width_in))
    return figure
