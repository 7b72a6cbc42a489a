"""A sweep's plots: success rate per point with 95 % Wilson intervals, and a heat map for two parameters.

Success is all objects together (the ``all`` rows of summary.csv); rates are shown in per cent.
"""

from __future__ import annotations

import io
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from softsim.atomic_file import write_atomically  # noqa: E402
from softsim.value_labels import point_label, tick_width_in, value_label  # noqa: E402

SUCCESS_PNG = "success_rate.png"
HEATMAP_PNG = "heatmap.png"
FIGURE_DPI = 100
TITLE_CHARACTERS_PER_IN = 9
"""Characters of the title per inch of figure width; a longer title wraps."""


def success_figure(sweep, points) -> Figure:
    """Success rate of every point (all objects), with its 95 % Wilson interval."""
    one = len(sweep.columns) == 1
    labels = [point_label(sweep.columns, p.values, "\n") for p in points]  # several parameters: a line each
    width_in = points_figure_width_in(labels, least_in=5.0, per_point_in=0.7)
    figure = Figure(figsize=(width_in, 4), layout="constrained")
    axes = figure.add_subplot()
    x = np.arange(len(points))
    plot_success(axes, x, [p.pooled.success_rate for p in points], [p.pooled.ci_low for p in points],
                 [p.pooled.ci_high for p in points])
    axes.set_xticks(x, labels, fontsize=None if one else 8)
    axes.set_xlabel(sweep.columns[0] if one else ", ".join(sweep.columns))
    axes.set_title(wrapped_title(f"{sweep.name}: success per point ({points[0].pooled.trials} trials per point)",
                                 width_in), fontsize=11)
    axes.grid(alpha=0.3)
    return figure


SUCCESS_COLOUR = "#1f77b4"


def plot_success(axes, x, rate, low, high) -> None:
    """Success rates (fractions) at ``x`` with their 95 % Wilson intervals, in per cent on a
    0-100 axis; the sweep's figure and the report's sweep section draw them alike."""
    rate, low, high = (100 * np.asarray(v, dtype=float) for v in (rate, low, high))
    axes.errorbar(x, rate, yerr=np.maximum(0.0, [rate - low, high - rate]),  # Wilson bounds round past the rate at 0 and 1
                  fmt="o", capsize=4, color=SUCCESS_COLOUR)
    axes.set_ylim(-5, 105)
    axes.set_ylabel("success rate (%),\n95 % Wilson interval", color=SUCCESS_COLOUR)


def points_figure_width_in(labels: list[str], least_in: float, per_point_in: float) -> float:
    """Width (in) of a figure with a tick per point: room for the widest label, at least ``least_in``."""
    return max(least_in, len(labels) * max(per_point_in, tick_width_in(labels)) + 2.0)


def wrapped_title(title: str, width_in: float) -> str:
    """``title`` wrapped to the figure's width (:data:`TITLE_CHARACTERS_PER_IN`)."""
    return "\n".join(textwrap.wrap(title, int(TITLE_CHARACTERS_PER_IN * width_in)))


def heatmap_figure(sweep, points) -> Figure:
    """Success rate over a grid of two parameters (rows: the first, columns: the second)."""
    first, second = sweep.parameters
    grid = np.full((len(first.values), len(second.values)), np.nan)
    for point in points:
        grid[first.values.index(point.values[0]), second.values.index(point.values[1])] = 100 * point.pooled.success_rate
    figure = Figure(figsize=(max(5.0, 0.9 * len(second.values) + 3), max(3.5, 0.6 * len(first.values) + 2)),
                    layout="constrained")
    axes = figure.add_subplot()
    image = axes.imshow(grid, vmin=0, vmax=100, cmap="viridis", aspect="auto", origin="lower")
    axes.set_xticks(range(len(second.values)), [value_label(second.column, v) for v in second.values])
    axes.set_yticks(range(len(first.values)), [value_label(first.column, v) for v in first.values])
    axes.set_xlabel(second.column)
    axes.set_ylabel(first.column)
    for (i, j), value in np.ndenumerate(grid):
        axes.text(j, i, "-" if np.isnan(value) else f"{value:.0f}", ha="center", va="center",
                  color="white" if not np.isnan(value) and value < 60 else "black")
    figure.colorbar(image, ax=axes, label="success rate (%)")
    axes.set_title(f"{sweep.name}: success rate (%)")
    return figure


def write_plots(sweep, points, out_dir: Path) -> tuple[Path, ...]:
    """Write success_rate.png, and heatmap.png for a two-parameter grid; return their paths."""
    figures = {SUCCESS_PNG: success_figure(sweep, points)}
    if len(sweep.parameters) == 2 and sweep.combine == "grid":
        figures[HEATMAP_PNG] = heatmap_figure(sweep, points)
    written = []
    for name, figure in figures.items():
        buffer = io.BytesIO()
        figure.savefig(buffer, format="png", dpi=FIGURE_DPI)
        written.append(write_atomically(out_dir / name, buffer.getvalue()))
    return tuple(written)
