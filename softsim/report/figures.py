"""The report's figures (matplotlib, Agg backend): each function returns a Figure for one section.

Units on axes are human-facing (kPa, degrees, per cent) and labelled; the data stay SI.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from matplotlib.transforms import Bbox  # noqa: E402

from softsim.log.colour_scale import ColourScale  # noqa: E402
from softsim.log.mcap_read import TrialLog  # noqa: E402
from softsim.physics.bending_map import BendingMap  # noqa: E402
from softsim.report.snapshots import Frame  # noqa: E402
from softsim.report.statistics import ObjectSuccess  # noqa: E402
from softsim.task.trial import OUTCOMES  # noqa: E402
from softsim.value_labels import step_label  # noqa: E402

OUTCOME_COLOURS = {"success": "#2ca02c", "dropped": "#ff7f0e", "missed": "#7f7f7f", "misplaced": "#bcbd22",
                   "diverged": "#d62728", "error": "#9467bd"}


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
        for xi, top, row in zip(x, high, rows):  # the counts over each interval: a 0 % bar shows none
            if row and row.trials:
                axes.text(xi, top + 1.0, f"{row.successes}/{row.trials}", ha="center", va="bottom", fontsize=7)
    _object_ticks(axes, objects)
    axes.set_ylim(0, 108)
    axes.set_ylabel("success rate (%), 95 % Wilson interval")
    figure.legend(loc="outside upper center", ncols=max(1, len(tables)))  # clear of every bar
    return figure


def _object_ticks(axes, objects: list[str]) -> None:
    """One tick per object, slanted where the names would run into each other (many objects or
    long names: nine user objects wrote box_invertedcyl_holes)."""
    crowded = sum(len(name) for name in objects) > 60 or len(objects) > 8
    axes.set_xticks(np.arange(len(objects)), objects, rotation=30 if crowded else 0, ha="right" if crowded else "center")


GRIPPER_HATCHES = ("", "//", "..", "xx")
"""How the bars of each gripper (the folder's, then its baseline's) are told apart in the outcome figure."""


def outcome_figure(counts: dict[str, dict[str, dict[str, int]]]) -> Figure:
    """Stacked bars: how each object's trials ended, a bar per gripper ({gripper: {object:
    {outcome: n}}}) side by side, the second hatched."""
    figure = Figure(figsize=(8, 3.5), layout="constrained")
    axes = figure.add_subplot()
    objects = list(dict.fromkeys(name for per_object in counts.values() for name in per_object))
    width = 0.8 / max(1, len(counts))
    drawn: list[str] = []
    for k, (gripper, per_object) in enumerate(counts.items()):
        x = np.arange(len(objects)) + (k - (len(counts) - 1) / 2) * width
        bottom = np.zeros(len(objects))
        for outcome in OUTCOMES:
            values = np.array([per_object.get(name, {}).get(outcome, 0) for name in objects], dtype=float)
            if values.any():
                axes.bar(x, values, width, bottom=bottom, color=OUTCOME_COLOURS[outcome],
                         hatch=GRIPPER_HATCHES[k % len(GRIPPER_HATCHES)], edgecolor="white" if k else None)
                bottom += values
                drawn.append(outcome)
    _object_ticks(axes, objects)
    axes.set_ylabel("trials")
    axes.yaxis.set_major_locator(MaxNLocator(integer=True))  # trials come whole
    handles = [Patch(color=OUTCOME_COLOURS[o], label=o) for o in OUTCOMES if o in drawn]
    if len(counts) > 1:  # which bar is whose
        handles += [Patch(facecolor="white", edgecolor="0.3", hatch=GRIPPER_HATCHES[k % len(GRIPPER_HATCHES)],
                          label=gripper) for k, gripper in enumerate(counts)]
    axes.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0))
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
    fingers = list(dict.fromkeys(j["finger"] for j in rotational))
    for finger in fingers:
        columns = [k for k, j in enumerate(rotational) if j["finger"] == finger]
        lines.plot(log.time_s, torque_nm[:, columns].max(axis=1), label=finger)
    event_times_s = [time_s for time_s, _ in log.events]
    for time_s in event_times_s:
        for axes in (heat, lines):
            axes.axvline(time_s, color="white" if axes is heat else "grey", lw=0.6, ls=":")
    span_s = [log.time_s[0], log.time_s[-1], *event_times_s]
    lines.set_xlim(min(span_s), max(span_s))
    # the phases name their lines above the heat map, clear of the data
    times_s, names = _phase_labels(log.events, max(span_s) - min(span_s))
    heat.secondary_xaxis("top").set_xticks(times_s, names, fontsize=7, rotation=90)
    lines.set_xlabel("simulated time (s)")
    lines.set_ylabel("peak per finger (N m)")
    lines.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncols=len(fingers), fontsize=8, frameon=False,
                 borderaxespad=0.1)  # in a row above the curves
    return figure


PHASE_LABEL_GAP = 0.02
"""Events closer than this fraction of the trial share one label (e.g. an outcome right after a phase start)."""


def _phase_labels(events: list[tuple[float, str]], span_s: float) -> tuple[list[float], list[str]]:
    """Tick times (s) and names of a log's events: the name before any ":", close ones joined."""
    times_s: list[float] = []
    names: list[str] = []
    for time_s, message in events:
        name = message.split(":")[0]
        if times_s and time_s - times_s[-1] < PHASE_LABEL_GAP * span_s:
            names[-1] += f", {name}"
        else:
            times_s.append(time_s)
            names.append(name)
    return times_s, names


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


@dataclass(frozen=True)
class TradeoffPanel:
    """How one bench table shows the trade: speed (real-time factor) across, accuracy up."""

    table: str  # the CSV's file stem under the bench folder
    title: str
    speed: Callable[[dict[str, str]], float]  # real-time factor: simulated s per wall s
    value: Callable[[dict[str, str]], float]
    value_label: str
    log_value: bool
    point: Callable[[dict[str, str]], str]


def _step(row: dict[str, str]) -> str:
    """A row's integrator, step and substeps, e.g. "scaled 1/240 s x2"."""
    dt = _number(row.get("dt_s", ""))
    step = step_label(dt) if dt > 0 else ""
    substeps = row.get("substeps", "1")
    return " ".join(part for part in (row.get("integrator", ""), step, "" if substeps == "1" else f"x{substeps}")
                    if part)


TRADEOFF_PANELS = (
    TradeoffPanel("tradeoff", "finger (softsim bench tradeoff): worst error against the references",
                  lambda r: 1.0 / _number(r["wall_s_per_sim_s"]), lambda r: abs(_number(r["worst_error_percent"])),
                  "worst |error| (%)", True, lambda r: f"{_step(r)}, {r['segments']} seg"),
    TradeoffPanel("tradeoff_task", "task (softsim bench tradeoff --task): success",
                  lambda r: _number(r["real_time_factor"]),
                  lambda r: 100.0 * _number(r["successes"]) / _number(r["trials"]), "success (%)", False,
                  lambda r: f"{_step(r)}, {r['solver_iterations']} it"
                            + ("" if r["friction_anchor"] == "True" else ", no anchor")),
    TradeoffPanel("peers", "peers (softsim bench peers): tip error on the same finger",
                  lambda r: _number(r["real_time_factor"]), lambda r: abs(_number(r["tip_error_percent_L"])),
                  "tip |error| (% of L)", True, lambda r: f"{r['peer']} ({r['load']})"),
)


Point = tuple[float, float, str, bool]
"""A trade-off point: real-time factor, value, its setting, on the Pareto front."""


@dataclass(frozen=True)
class PanelPoints:
    """A panel's points (slowest first) and, for each row of its table left out, its setting and why."""

    panel: TradeoffPanel
    points: list[Point]
    left_out: list[str]


def tradeoff_points(bench: dict[str, list[dict[str, str]]]) -> list[PanelPoints]:
    """The points of each panel of :data:`TRADEOFF_PANELS` whose table is in ``bench``; a row
    without a finite, positive speed and a finite value (a diverged setting, an old CSV without
    the columns) is left out, and said."""
    panels = []
    for panel in TRADEOFF_PANELS:
        if panel.table not in bench:
            continue
        points, left_out = [], []
        for row in bench[panel.table]:
            x, y = _from_row(panel.speed, row, math.nan), _from_row(panel.value, row, math.nan)
            setting = _from_row(panel.point, row, "a row")
            if math.isfinite(x) and x > 0 and math.isfinite(y):
                points.append((x, max(y, 1e-6) if panel.log_value else y, setting,  # a log axis holds no zero
                               row.get("pareto") == "True"))
            else:
                left_out.append(f"{setting} ({_why_not_plotted(row)})")
        panels.append(PanelPoints(panel, sorted(points), left_out))
    return panels


def _why_not_plotted(row: dict[str, str]) -> str:
    """The bench's own status of a row (e.g. "diverged: joint speed ..."), else what it lacks."""
    status = row.get("status", "")
    return status if status not in ("", "ok") else "no speed or value to plot"


def tradeoff_figure(bench: dict[str, list[dict[str, str]]]) -> Figure | None:
    """One panel per bench table of :data:`TRADEOFF_PANELS` found in ``bench`` with a point to
    plot (None when none has): accuracy against the real-time factor on a log axis, faster to
    the right. Points are numbered from the slowest; a key beside each panel names their
    settings, and rings the rows the bench marks ``pareto``."""
    panels = [(shown.panel, shown.points) for shown in tradeoff_points(bench) if shown.points]
    if not panels:
        return None
    figure = Figure(figsize=(10, 3.8 * len(panels)), layout="constrained")
    axes_of_panels = figure.subplots(len(panels), 1, squeeze=False)[:, 0]
    for axes, (panel, points) in zip(axes_of_panels, panels):
        _tradeoff_panel(axes, panel, points)
    FigureCanvasAgg(figure).draw()  # the layout settles where the points land before their numbers go
    for axes, (panel, points) in zip(axes_of_panels, panels):
        _number_points(axes, [(x, y) for x, y, _, _ in points], [on_front for _, _, _, on_front in points])
    return figure


PARETO_RING = dict(marker="o", markersize=10, markerfacecolor="none", markeredgecolor="tab:red", linestyle="none")


def _tradeoff_panel(axes, panel: TradeoffPanel, points: list[Point]) -> None:
    """A panel's points, rings, axes and key (its numbers are placed once the layout is done)."""
    for x, y, _, on_front in points:
        axes.plot(x, y, "o", color="tab:blue", markersize=4)
        if on_front:
            axes.plot(x, y, **PARETO_RING)
    axes.set_xscale("log")
    if panel.log_value:
        axes.set_yscale("log")
    axes.margins(0.08)  # room for the rings and numbers of the outermost points
    axes.set_title(panel.title, fontsize=9)
    axes.set_xlabel("real-time factor (simulated s per wall s; faster to the right)")
    axes.set_ylabel(panel.value_label)
    # the key: number and setting, ringed where the point is on the Pareto front
    handles = [Line2D([], [], **{**PARETO_RING, "markersize": 7}) if on_front else Line2D([], [], linestyle="none")
               for _, _, _, on_front in points]
    axes.legend(handles, [f"{k}  {text}" for k, (_, _, text, _) in enumerate(points, start=1)],
                title="ringed: on the Pareto front" if any(on_front for *_, on_front in points) else None,
                title_fontsize=7, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                frameon=False, handlelength=1.0, handletextpad=0.4, labelspacing=0.3, alignment="left")


NUMBER_FONT_SIZE = 7
NUMBER_OFFSETS_PT = tuple((radius * math.cos(math.radians(angle)), radius * math.sin(math.radians(angle)))
                          for radius in (10, 14, 19, 25, 33, 44)
                          for angle in (30, -30, 150, -150, 90, -90, 0, 180))
"""Where a point's number may sit (points from the point), nearest first; a short line joins them."""
CLEARANCE_PT = {False: 3.0, True: 5.5}
"""Half the side of the square that numbers keep out of around a point, plain or ringed."""
NUMBER_PADDING_PT = 2.0
"""Space kept around each number, so that neighbours read apart."""


def _number_points(axes, xy: list[tuple[float, float]], ringed: list[bool]) -> None:
    """Write 1, 2, ... beside the points ``xy`` (data units) of a laid-out panel, each number in
    the first place of NUMBER_OFFSETS_PT inside the axes and clear of every point (its ring, if
    ``ringed``) and of the numbers before it (the least crowded place when none is)."""
    renderer = axes.figure.canvas.get_renderer()
    px_per_pt = axes.figure.dpi / 72.0
    centres_px = axes.transData.transform(xy)
    taken = [Bbox.from_bounds(x - half, y - half, 2 * half, 2 * half)
             for (x, y), half in zip(centres_px, (CLEARANCE_PT[r] * px_per_pt for r in ringed))]
    area = axes.get_window_extent(renderer)
    for number, (point, centre) in enumerate(zip(xy, centres_px), start=1):
        probe = axes.text(0, 0, str(number), fontsize=NUMBER_FONT_SIZE)
        width, height = probe.get_window_extent(renderer).size + 2 * NUMBER_PADDING_PT * px_per_pt
        probe.remove()

        def box(offset_pt: tuple[float, float]) -> Bbox:
            return Bbox.from_bounds(centre[0] + offset_pt[0] * px_per_pt - width / 2,
                                    centre[1] + offset_pt[1] * px_per_pt - height / 2, width, height)

        def crowding(offset_pt: tuple[float, float]) -> tuple[bool, int]:
            place = box(offset_pt)
            inside = area.x0 <= place.x0 and place.x1 <= area.x1 and area.y0 <= place.y0 and place.y1 <= area.y1
            return not inside, place.count_overlaps(taken)

        offset = min(NUMBER_OFFSETS_PT, key=crowding)  # the first of equals: the nearest
        axes.annotate(str(number), point, xytext=offset, textcoords="offset points", ha="center", va="center",
                      fontsize=NUMBER_FONT_SIZE, arrowprops=dict(arrowstyle="-", color="0.3", lw=0.6, shrinkA=1,
                                                                 shrinkB=1.5))
        taken.append(box(offset))


def _from_row(extract: Callable[[dict[str, str]], Any], row: dict[str, str], missing: Any) -> Any:
    """A panel's number or label from a row; ``missing`` where the row lacks a column it names or
    holds no usable number (an old or partial CSV)."""
    try:
        return extract(row)
    except (KeyError, ZeroDivisionError):
        return missing


def _number(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan
