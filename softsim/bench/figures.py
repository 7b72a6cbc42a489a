"""The benches' figures (matplotlib, no display needed)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from softsim.bench.measurements import Deflection, Vibration


TRUE_SCALE_MIN_RATIO = 0.1
"""A deflection figure is drawn to scale (equal axes) when the curve's deflection spans at least
this fraction of its length; a smaller one is stretched across so that it can be seen (a 0.07 mm
deflection of a 100 mm finger drawn to scale is a flat line in a plot one pixel high)."""


def deflection_figure(result: Deflection) -> Figure:
    """The finger's centreline at rest against the reference curve, in mm."""
    figure = Figure(figsize=(5.5, 4.5))
    axes = figure.subplots()
    reference = np.array(result.reference_shape_m) * 1e3
    shape = np.array(result.shape_m) * 1e3
    label = "elastica" if result.pressure_pa == 0 else "calibrated bend along the finger"  # an arc when uniform
    axes.plot(reference[:, 0], reference[:, 1], "k-", lw=1.5, label=label)
    axes.plot(shape[:, 0], shape[:, 1], "o-", ms=4, label=f"softsim ({result.integrator})")
    points = np.concatenate([reference, shape])
    true_scale = np.ptp(points[:, 1]) >= TRUE_SCALE_MIN_RATIO * np.ptp(points[:, 0])
    if true_scale:
        axes.set_aspect("equal")
    axes.set_xlabel("x along the unbent finger (mm)")
    axes.set_ylabel("y, deflection (mm)" if true_scale else "y, deflection (mm, stretched)")
    load = (f"alpha = {result.alpha:.3g}" if result.pressure_pa == 0
            else f"{result.pressure_pa / 1e3:.3g} kPa")
    axes.set_title(f"{load}: tip error {result.tip_error_m * 1e3:.3g} mm "
                   f"({100 * result.tip_error_m / result.length_m:.3g} % of L)")
    axes.legend(loc="best")
    return figure


def vibration_figure(results: Sequence[tuple[str, Vibration]]) -> Figure:
    """Tip deflection over time of free vibrations, with their frequencies."""
    figure = Figure(figsize=(7, 4))
    axes = figure.subplots()
    for label, result in results:
        axes.plot(result.time_s, result.tip_y_m * 1e3,
                  label=f"{label}: {result.frequency_hz:.3f} Hz")
    if results:
        axes.set_title(f"Euler-Bernoulli first mode: {results[0][1].euler_bernoulli_hz:.3f} Hz")
    axes.set_xlabel("time (s)")
    axes.set_ylabel("tip deflection (mm)")
    axes.legend()
    return figure


def stability_figure(rows: Sequence[dict]) -> Figure:
    """The stability grid as a coloured table: one column per integrator, one row per cell."""
    integrators = list(dict.fromkeys(r["integrator"] for r in rows))
    cells = list(dict.fromkeys(_cell_label(r) for r in rows))
    colours = {"stable": 2, "inaccurate": 1, "diverged": 0}
    grid = np.full((len(cells), len(integrators)), np.nan)
    for r in rows:
        grid[cells.index(_cell_label(r)), integrators.index(r["integrator"])] = colours.get(r["verdict"], np.nan)
    figure = Figure(figsize=(2.0 + 1.3 * len(integrators), 0.35 * len(cells) + 1.5))
    axes = figure.subplots()
    axes.imshow(grid, cmap="RdYlGn", vmin=0, vmax=2, aspect="auto")
    axes.set_xticks(range(len(integrators)), integrators)
    axes.set_yticks(range(len(cells)), cells, fontsize=7)
    axes.set_title("green stable, yellow inaccurate, red diverged, white not run")
    return figure


def _cell_label(row: dict) -> str:
    return (f"E={row['youngs_modulus_pa']:.0e} N={row['segments']} dt=1/{1 / row['dt_s']:.0f} "
            f"z={row['damping_ratio']:g} P={row['pressure_fraction']:g} rho={row['density_kg_m3']:g}")


def tradeoff_figure(rows: Sequence[dict]) -> Figure:
    """Wall time per simulated second against the worst error, the Pareto front joined."""
    figure = Figure(figsize=(7, 5))
    axes = figure.subplots()
    ok = [r for r in rows if r["status"] == "ok"]
    for integrator in dict.fromkeys(r["integrator"] for r in ok):
        mine = [r for r in ok if r["integrator"] == integrator]
        axes.scatter([r["wall_s_per_sim_s"] for r in mine], [r["worst_error_percent"] for r in mine],
                     label=integrator, s=30)
        for r in mine:
            axes.annotate(f"1/{1 / r['dt_s']:.0f}x{r['substeps']} N{r['segments']}",
                          (r["wall_s_per_sim_s"], r["worst_error_percent"]), fontsize=6)
    front = sorted((r for r in ok if r["pareto"]), key=lambda r: r["wall_s_per_sim_s"])
    axes.plot([r["wall_s_per_sim_s"] for r in front], [r["worst_error_percent"] for r in front],
              "k--", lw=1, label="Pareto front")
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_xlabel("wall time per simulated second (s), one finger")
    axes.set_ylabel("worst error (%): statics, frequency, damping, contact force")
    axes.legend()
    return figure
