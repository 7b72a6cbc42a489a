"""Figures of the speed and peer benches (matplotlib, no display needed)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter, NullLocator


def speed_figure(rows: Sequence[dict]) -> Figure:
    """Four panels from speed.csv rows: real-time factor per phase (logging off / on), steps/s
    bare against with the solver, cost against segments (log-log), and the other scalings
    against their first case."""
    figure = Figure(figsize=(12, 8.5))
    (phases, steps), (segments, others) = figure.subplots(2, 2)

    trial = [r for r in rows if r["section"] == "trial" and r["case"] != "with_build"]
    names = list(dict.fromkeys(r["case"] for r in trial))
    width = 0.4
    for offset, logged, label in ((-width / 2, 0, "logging off"), (width / 2, 1, "logging on")):
        values = [next((r["real_time_factor"] for r in trial if r["case"] == n and r["x"] == logged), np.nan)
                  for n in names]
        phases.bar(np.arange(len(names)) + offset, values, width, label=label)
    phases.set_xticks(range(len(names)), names, rotation=30, fontsize=8)
    phases.set_ylabel("real-time factor (sim s / wall s)")
    phases.set_title("one default trial, per phase")
    phases.legend()

    step = [r for r in rows if r["section"] == "step"]
    steps.barh([r["case"] for r in step], [r["steps_per_s"] for r in step])
    steps.set_xlabel("steps per wall second")
    steps.set_title("bare stepSimulation against the solver and the loop")

    _segment_panel(segments, rows)

    for section, marker in (("fingers", "o-"), ("objects", "s-"), ("workers", "^-"), ("workers_steady", "v--")):
        mine = [r for r in rows if r["section"] == section]
        if mine:
            others.plot([r["x"] for r in mine], [r["ratio"] for r in mine], marker, label=section)
    others.set_xlabel("fingers / objects on the belt / worker processes")
    others.set_ylabel("cost ratio to the first case (workers: throughput ratio)")
    others.set_title("scaling")
    if others.lines:
        others.legend()
    figure.tight_layout()
    return figure


def _segment_panel(axes, rows: Sequence[dict]) -> None:
    """Cost against segments per finger, log-log, for the whole trial and for one finger on its
    stand, each labelled with its slope; ticks at the measured counts, written as plain numbers
    (matplotlib's log ticks wrote 3x10^0 and 4x10^0 over each other)."""
    counts = set()
    for section, label in (("segments", "trial loop"), ("finger_segments", "one finger on the stand")):
        mine = [r for r in rows if r["section"] == section and np.isfinite(r["wall_s_per_sim_s"])]
        if not mine:
            continue
        slope = next((r["ratio"] for r in rows if r["section"] == "slope" and r["case"] == section), np.nan)
        axes.loglog([r["x"] for r in mine], [r["wall_s_per_sim_s"] for r in mine], "o-",
                    label=f"{label}: slope {slope:.2f}")
        counts.update(r["x"] for r in mine)
    axes.xaxis.set_major_locator(FixedLocator(sorted(counts)))
    axes.xaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axes.xaxis.set_minor_locator(NullLocator())
    axes.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axes.yaxis.set_minor_formatter(NullFormatter())
    axes.set_xlabel("segments per finger")
    axes.set_ylabel("wall s per simulated s")
    axes.set_title("cost against segments (log-log)")
    axes.legend()


def peers_figure(rows: Sequence[dict]) -> Figure:
    """Tip error against real-time factor of each peer, on log axes, one marker per load."""
    figure = Figure(figsize=(7, 5))
    axes = figure.subplots()
    for load, marker in (("tip", "o"), ("self-weight", "s")):
        for r in rows:
            if r["load"].startswith(load) and r["stable"]:
                axes.scatter(r["real_time_factor"], r["tip_error_percent_L"], marker=marker, s=40)
                axes.annotate(f"{r['peer']} ({r['load']})", (r["real_time_factor"], r["tip_error_percent_L"]),
                              fontsize=7, xytext=(4, 4), textcoords="offset points")
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_xlabel("real-time factor (sim s / wall s), finger alone")
    axes.set_ylabel("tip error (% of finger length)")
    axes.set_title("peers on the same finger (right and low is better)")
    return figure
