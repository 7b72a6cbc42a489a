"""The report's figures (matplotlib, Agg backend): each function returns a Figure for one section.

Units on axes are human-facing (kPa, degrees, per cent) and labelled; the data stay SI.
"""

from __future__ import annotations

import math
import textwrap

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from softsim.log.colour_scale import ColourScale  # noqa: E402
from softsim.log.mcap_read import TrialLog  # noqa: E402
from softsim.physics.bending_map import BendingMap  # noqa: E402
from softsim.report.snapshots import Frame  # noqa: E402
from softsim.report.statistics import OUTCOMES, ObjectSuccess  # noqa: E402

OUTCOME_COLOURS = {"success": "#2ca02c", "dropped": "#ff7f0e", "missed": "#7f7f7f", "misplaced": "#bcbd22",
                   "diverged": "#d62728", "error": "#9467bd"}
SPEED_COLUMNS = ("real_time_factor", "steps_per_s", "wall_s")
ERROR_SUFFIX = "error_percent"


def success_figure(tables: dict[str, list[ObjectSuccess]]) -> Figure:
    """Success rate per object, one bar group per gripper (e.g. soft, rigid), with 95 % Wilson intervals."""
    figure = Figure(figsize=(8, 4), layout="constrained")
    axes = figure.add_subplot()
    objects = list(dict.fromkeys(row.object for table in tables.values() for row in table))
    width = 0.8 / max(1, len(tables))
    for k, (gripper, table) in enumerate(tables.items()):
        by_object = {row.object: row for row in table}
        x = np.arange(len(objects)) + (k - (len(tables) - 1) / 2) * width
        rows = [by_object.get(name) for name in objects]
        rate = np.array([100 * r.rate if r and r.trials else np.nan for r in rows])
        low = np.array([100 * r.interval[0] if r else np.nan for r in rows])
        high = np.array([100 * r.interval[1] if r else np.nan for r in rows])
        axes.bar(x, rate, width, label=gripper)
        yerr = np.maximum(0.0, [rate - low, high - rate])
        axes.errorbar(x, rate, yerr=yerr, fmt="none", ecolor="black", capsize=3)
    axes.set_xticks(np.arange(len(objects)), objects)
    axes.set_ylim(0, 105)
    axes.set_ylabel("success rate (%), 95 % Wilson interval")
    axes.legend(loc="lower right")
    return figure


def outcome_figure(counts: dict[str, dict[str, int]]) -> Figure:
    """Stacked bars: how each object's trials ended."""
    figure = Figure(figsize=(8, 3.5), layout="constrained")
    axes = figure.add_subplot()
    objects = list(counts)
    bottom = np.zeros(len(objects))
    for outcome in OUTCOMES:
        values = np.array([counts[name].get(outcome, 0) for name in objects], dtype=float)
        if values.any():
            axes.bar(objects, values, bottom=bottom, label=outcome, color=OUTCOME_COLOURS[outcome])
            bottom += values
    axes.set_ylabel("trials")
    axes.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return figure


def calibration_figure(pressure_pa: np.ndarray | None, tip_angle_rad: np.ndarray | None,
                       bending_map: BendingMap, max_pressure_pa: float) -> Figure:
    """The pressure-to-bending map over its data points (kPa, degrees)."""
    figure = Figure(figsize=(6, 4), layout="constrained")
    axes = figure.add_subplot()
    top_pa = max(max_pressure_pa, float(np.max(pressure_pa)) if pressure_pa is not None else 0.0)
    curve_pa = np.linspace(0.0, top_pa, 200)
    axes.plot(curve_pa / 1e3, np.degrees(bending_map.tip_angle_rad(curve_pa)), label=f"fit: {bending_map.model}")
    if pressure_pa is not None:
        axes.plot(pressure_pa / 1e3, np.degrees(tip_angle_rad), "o", ms=4, label="data")
    axes.set_xlabel("channel pressure (kPa)")
    axes.set_ylabel("free tip bending angle (deg)")
    axes.legend()
    return figure


def inner_force_figure(log: TrialLog) -> Figure:
    """Inner force of every finger segment over a trial: a heat map on the log's colour scale, and each finger's peak."""
    soft = log.soft_joints
    rotational = [j for j in soft if j["dof"] in ("bend", "lateral", "twist")]
    torque_nm = np.abs(log.efforts_of([j["name"] for j in rotational]))
    scale = log.colour_scale or ColourScale(0.0, max(float(torque_nm.max(initial=0.0)), 1e-9))
    figure = Figure(figsize=(9, 5.5), layout="constrained")
    heat, lines = figure.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    image = heat.imshow(torque_nm.T, aspect="auto", origin="lower", cmap=scale.colormap, vmin=scale.min_nm,
                        vmax=scale.max_nm, interpolation="nearest",
                        extent=(log.time_s[0], log.time_s[-1], -0.5, len(rotational) - 0.5))
    heat.set_yticks(range(len(rotational)), [f"{j['finger']} s{j['segment']} {j['dof']}" for j in rotational],
                    fontsize=6)
    figure.colorbar(image, ax=heat, label=f"|elastic torque| (N m), {scale.colormap}")
    for finger in dict.fromkeys(j["finger"] for j in rotational):
        columns = [k for k, j in enumerate(rotational) if j["finger"] == finger]
        lines.plot(log.time_s, torque_nm[:, columns].max(axis=1), label=finger)
    for time_s, message in log.events:
        for axes in (heat, lines):
            axes.axvline(time_s, color="white" if axes is heat else "grey", lw=0.6, ls=":")
        lines.annotate(message.split(":")[0], (time_s, 1.0), xycoords=("data", "axes fraction"), fontsize=7,
                       rotation=90, va="top", ha="right")
    lines.set_xlabel("simulated time (s)")
    lines.set_ylabel("peak per finger (N m)")
    lines.legend(loc="upper left", fontsize=8)
    return figure


def snapshot_strip(frames: list[Frame]) -> Figure:
    """The event frames side by side (up to four a row), labelled with phase and time."""
    columns = min(4, len(frames))
    rows = math.ceil(len(frames) / columns)
    height, width = frames[0].rgb.shape[:2]
    figure = Figure(figsize=(3.2 * columns, 3.2 * rows * height / width + 0.3 * rows), layout="constrained")
    for k, axes in enumerate(figure.subplots(rows, columns, squeeze=False).flat):
        axes.set_axis_off()
        if k < len(frames):
            axes.imshow(frames[k].rgb)
            # an outcome label holds its reason: wrapped, not cut mid-word
            label = "\n".join(textwrap.wrap(frames[k].label, 40, max_lines=2, placeholder=" ..."))
            axes.set_title(f"{label}\n{frames[k].time_s:.2f} s", fontsize=8)
    return figure


def tradeoff_figure(bench: dict[str, list[dict[str, str]]]) -> Figure | None:
    """Error against speed for every bench table that has both (None when none has).

    Speed is the first of ``SPEED_COLUMNS`` a table has; error every column ending in
    ``error_percent`` (absolute value, log scale). Points are labelled by integrator and step.
    """
    series = []
    for name, rows in bench.items():
        if not rows:
            continue
        speed = next((c for c in SPEED_COLUMNS if c in rows[0]), None)
        errors = [c for c in rows[0] if c.endswith(ERROR_SUFFIX)]
        for error in errors if speed else []:
            points = [(_number(r[speed]), abs(_number(r[error])), _point_label(r)) for r in rows]
            points = [pt for pt in points if math.isfinite(pt[0]) and math.isfinite(pt[1])]
            if points:
                series.append((f"{name}: {error}", speed, points))
    if not series:
        return None
    figure = Figure(figsize=(7, 4.5), layout="constrained")
    axes = figure.add_subplot()
    for label, speed, points in series:
        x, y, names = zip(*points)
        axes.plot(x, np.maximum(y, 1e-6), "o", label=label)
        for xi, yi, text in zip(x, y, names):
            axes.annotate(text, (xi, max(yi, 1e-6)), fontsize=6, xytext=(3, 3), textcoords="offset points")
    axes.set_xlabel(" / ".join(dict.fromkeys(s for _, s, _ in series)) + " (faster to the right; wall_s: left)")
    axes.set_ylabel("|error| (%)")
    axes.set_yscale("log")
    axes.legend(fontsize=7)
    return figure


def _number(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _point_label(row: dict[str, str]) -> str:
    parts = [row.get("integrator", "")]
    if row.get("dt_s"):
        dt = _number(row["dt_s"])
        parts.append(f"1/{round(1 / dt)} s" if dt > 0 else row["dt_s"])
    return " ".join(part for part in parts if part)
