"""``softsim report``: one results folder -> ``report.html`` (self-contained) and the PNGs it uses.

Sections, each present when its data are: for a sweep folder, success and cost per point
(``softsim.report.sweep``); success per object with 95 % Wilson intervals (the folder's and a
baseline's, each named by its robot.integrator), the outcome breakdown, the calibration curve
with its data, inner force over one trial (read back from its MCAP log), snapshots of the trial's
phases (the trial is re-run from the resolved scenario with its logged seed, rendered by
pybullet's TinyRenderer; an animated GIF on request) and the bench's speed/accuracy trade-off.
A missing or unusable optional part (a log, a bench table) is said in its section, never an
error; a folder that is not a results folder or is damaged is (``softsim.report.results``).

The HTML embeds every image as a base64 data URI (it opens offline, alone); the PNGs are also
written beside it, and ``report.md`` (on request) links to them. Files of an earlier report that
this one does not write are removed (:data:`REPORT_FILES`), so the folder holds one report.
"""

from __future__ import annotations

import base64
import html
import io
import os
from dataclasses import dataclass, field
from pathlib import Path

from matplotlib.figure import Figure

import softsim
from softsim.atomic_file import write_atomically
from softsim.description.compiler import is_yaml_description
from softsim.description.model import FileCalibration, load_description
from softsim.errors import Location, MissingFile, SoftsimError
from softsim.log.mcap_read import TrialLog, read_trial_log
from softsim.physics.bending_map import BendingMap, CalibrationFile
from softsim.physics.calibration import read_calibration_csv
from softsim.report import figures
from softsim.report.results import ResultsDir, bench_tables, find_baseline, gripper_label, read_results, read_scenario
from softsim.report import sweep as sweep_report
from softsim.report.snapshots import SnapshotObserver, gif_bytes
from softsim.report.statistics import outcome_counts, success_table
from softsim.source import load_model
from softsim.task.trial import OUTCOMES

DEFAULT_CALIBRATION = Path(__file__).resolve().parents[2] / "descriptions" / "calibration" / "pneunet_default.yaml"
GIF_FRAME_PERIOD_S = 0.1
FIGURE_DPI = 100
DEFAULT_TOP_PRESSURE_PA = 60000.0  # the calibration curve's range when the file states none
REPORT_FILES = ("report.html", "report.md", "report_sweep.png", "report_success.png", "report_outcomes.png",
                "report_calibration.png", "report_inner_force.png", "report_snapshots.png", "report_trial.gif",
                "report_tradeoff.png")
"""Every file a report writes with some options; a report removes those it does not write this time."""
UNREADABLE_LOG_ERRORS = (SoftsimError, KeyError, ValueError)
"""What reading a damaged log raises: SoftsimError from softsim.log.mcap_read (which checks a
closed log's CRCs and names every damage it finds), and KeyError or ValueError from the log's
metadata records parsed here (the colour scale), which no CRC covers in a log that was not
closed. Such a log is named in its section, not fatal."""


@dataclass
class Section:
    """One part of the report: a title, text, an optional table and images (file names)."""

    title: str
    text: list[str] = field(default_factory=list)
    table: tuple[list[str], list[list[str]]] | None = None
    images: list[tuple[str, str]] = field(default_factory=list)  # (file name, alt text)


@dataclass(frozen=True)
class ReportFiles:
    """What ``build_report`` wrote."""

    html: Path
    markdown: Path | None
    images: tuple[Path, ...]


def build_report(results_dir: str | Path, baseline_dir: str | Path | None = None, markdown: bool = False,
                 gif: bool = False, trial: int | None = None, bench_dir: str | Path | None = None,
                 snapshots: bool = True) -> ReportFiles:
    """Write the report of ``results_dir``; see the module docstring.

    ``trial`` picks the logged trial for the inner-force and snapshot sections (only its log is
    read; default: the first readable log); ``bench_dir`` defaults to ``<results_dir>/../bench``.
    """
    results = read_results(results_dir)
    sweep = sweep_report.read_sweep_results(results.path)
    runs = _runs(results, find_baseline(results, baseline_dir))
    out = results.path
    images: dict[str, bytes] = {}  # file name -> content, written once every section is made
    sections = [_success_section(runs, out, images), _outcome_section(runs, images),
                _calibration_section(results, images)]
    if sweep is not None:
        for pooled in sections[:2]:
            pooled.text.append("These counts pool every point of the sweep; the section above gives each point's.")
    else:
        sections[0].text += _unfinished_note(results)
    if sweep is not None:
        section = Section(sweep_report.SECTION_TITLE, sweep_report.section_text(sweep), sweep_report.section_table(sweep))
        section.images.append(_save(sweep_report.section_figure(sweep), "report_sweep.png", images,
                                    "success and cost per point"))
        sections.insert(0, section)
    chosen = _chosen_log(results, trial)
    sections.append(_inner_force_section(chosen, images))
    if snapshots:
        sections.append(_snapshot_section(results, chosen, gif, images))
    bench = Path(bench_dir) if bench_dir is not None else results.path.resolve().parent / "bench"
    sections.append(_tradeoff_section(bench, out, images))
    title = f"softsim report: {results.path.resolve().name}"
    page = _html(title, sections, images).encode("utf-8")
    text = _markdown(title, sections).encode("utf-8") if markdown else None
    # Only now is anything written: a report that fails on the way leaves the folder as it was.
    written = tuple(write_atomically(out / name, content) for name, content in images.items())
    html_path = write_atomically(out / "report.html", page)
    markdown_path = write_atomically(out / "report.md", text) if text is not None else None
    _remove_stale(out, {path.name for path in (*written, html_path, markdown_path) if path is not None})
    return ReportFiles(html_path, markdown_path, written)


def _remove_stale(folder: Path, written: set[str]) -> None:
    """Remove the report files of an earlier run that this one did not write (a GIF, report.md,
    a section's PNG), so that no page links or sits beside pictures of other options."""
    for name in REPORT_FILES:
        if name not in written:
            (folder / name).unlink(missing_ok=True)


# --- sections ----------------------------------------------------------------------------------

def _runs(results: ResultsDir, baseline: ResultsDir | None) -> dict[str, ResultsDir]:
    """The folder's run and its baseline's by gripper label (``gripper_label``); the baseline's
    label marked as such when both read alike (two soft runs of one integrator)."""
    runs = {gripper_label(results): results}
    if baseline is not None:
        label = gripper_label(baseline)
        runs[f"{label} baseline" if label in runs else label] = baseline
    return runs


def _success_section(runs: dict[str, ResultsDir], folder: Path, images: dict[str, bytes]) -> Section:
    tables = {label: success_table(run.trials) for label, run in runs.items()}
    sources = [f"{label} from {_shown(run.path / 'trials.csv', folder)}" for label, run in runs.items()]
    section = Section("Success per object")
    section.text.append("Success rate over the trials of each object, with its 95 % Wilson score interval, counted: "
                        + ", baseline ".join(sources) + ("." if len(runs) > 1 else "; no baseline run."))
    header = ["object"]
    for gripper in tables:
        header += [f"{gripper} successes / trials", f"{gripper} rate (95 % CI)"]
    rows = []
    for name in dict.fromkeys(row.object for table in tables.values() for row in table):
        cells = [name]
        for table in tables.values():
            row = next((r for r in table if r.object == name), None)
            if row is None or row.trials == 0:
                cells += ["-", "-"]
            else:
                low, high = row.interval
                cells += [f"{row.successes} / {row.trials}", f"{100 * row.rate:.0f} % ({100 * low:.0f}-{100 * high:.0f} %)"]
        rows.append(cells)
    section.table = (header, rows)
    section.images.append(_save(figures.success_figure(tables), "report_success.png", images,
                                "success rate per object"))
    return section


def _unfinished_note(results: ResultsDir) -> list[str]:
    """A line saying how many of the batch's trials have rows, when some have none yet (a batch
    killed or still running); nothing when all do or the folder has no scenario.yaml."""
    scenario = read_scenario(results)
    if scenario is None:
        return []
    expected = scenario.trials_per_object * len(scenario.objects)
    if len(results.trials) >= expected:
        return []
    return [f"Only {len(results.trials)} of the batch's {expected} trials have rows (a batch killed or still "
            "running): the same softsim run with --resume completes it."]


def _outcome_section(runs: dict[str, ResultsDir], images: dict[str, bytes]) -> Section:
    counts = {label: outcome_counts(run.trials) for label, run in runs.items()}
    section = Section("Outcomes")
    section.text.append("How the trials ended: " + ", ".join(OUTCOMES) + " (definitions: softsim.task.trial)"
                        + (f"; a row and a bar per gripper ({', '.join(counts)}, the second hatched)."
                           if len(counts) > 1 else "."))
    if len(counts) == 1:
        (per_object,) = counts.values()
        section.table = (["object", *OUTCOMES], [[name, *(str(c[o]) for o in OUTCOMES)] for name, c in per_object.items()])
    else:
        objects = dict.fromkeys(name for per_object in counts.values() for name in per_object)
        section.table = (["object", "gripper", *OUTCOMES],
                         [[name, label, *(str(per_object[name][o]) for o in OUTCOMES)]
                          for name in objects for label, per_object in counts.items() if name in per_object])
    section.images.append(_save(figures.outcome_figure(counts), "report_outcomes.png", images,
                                "outcome breakdown"))
    return section


def _calibration_section(results: ResultsDir, images: dict[str, bytes]) -> Section:
    section = Section("Calibration: pressure to bending")
    try:
        calibration_path = _calibration_file(results)
    except MissingFile as missing:
        section.text.append(_missing_text(missing, "the description", results.path))
        return section
    if calibration_path is None:
        section.text.append("No calibration file named by the description (its channels carry their maps "
                            "inline, or it is a .urdf or .urdf.xacro).")
        return section
    calibration = load_model(CalibrationFile, calibration_path)
    bending_map = calibration.bending_map()
    data_path = _calibration_data(calibration_path, calibration.source_data)
    pressure_pa = tip_angle_rad = None
    if data_path is not None:
        pressure_pa, tip_angle_rad = read_calibration_csv(data_path)
    top_pa = calibration.pressure_range_pa[1] if calibration.pressure_range_pa else DEFAULT_TOP_PRESSURE_PA
    section.text.append(f"Map {_map_text(bending_map)} (from {_shown(calibration_path, results.path)}); "
                        f"data: {_shown(data_path, results.path) if data_path else 'not found'}.")
    if calibration.residual_rms_rad is not None:
        points = calibration.n_points if calibration.n_points is not None else "?"
        section.text.append(f"Residual RMS {calibration.residual_rms_rad:.4g} rad over {points} points.")
    if calibration.provenance:
        section.text.append(f"Provenance: {calibration.provenance}")
    section.images.append(_save(figures.calibration_figure(pressure_pa, tip_angle_rad, bending_map, top_pa),
                                "report_calibration.png", images, "calibration curve"))
    return section


def _map_text(bending_map: BendingMap) -> str:
    """A map's model, formula and parameters by name and unit, as docs/calibration.md gives them."""
    if bending_map.model == "saturating":
        formula, names = "theta = theta_max (1 - exp(-P / p_0))", [("theta_max", "rad"), ("p_0", "Pa")]
    else:
        formula = "theta = sum_k c_k P^k"
        names = [(f"c_{k}", "rad/Pa" if k == 1 else f"rad/Pa^{k}") for k in range(1, len(bending_map.parameters) + 1)]
    values = ", ".join(f"{name} = {value:.6g} {unit}" for (name, unit), value in zip(names, bending_map.parameters))
    return f"{bending_map.model}, {formula} (theta in rad, P in Pa): {values}"


def _inner_force_section(chosen: ChosenLog, images: dict[str, bytes]) -> Section:
    section = Section("Inner force over a trial")
    section.text += _unreadable_text(chosen)
    log = chosen.log
    if log is None:
        section.text.append("No readable trial log." if chosen.unreadable else "No trial log (logs/*.mcap) in this folder.")
        return section
    samples = len(log.time_s)
    if not log.soft_joints:
        section.text.append(f"{_trial_text(log)}: logs/{log.path.name} names no soft joints, so nothing to plot.")
        return section
    if samples < 2:  # a curve over time needs two (a trial that diverged at once logs its start alone)
        section.text.append(f"{_trial_text(log)}: logs/{log.path.name} holds {samples} joint "
                            f"sample{'' if samples == 1 else 's'}, too few to plot over time.")
        return section
    scale = log.colour_scale
    section.text.append(
        f"{_trial_text(log)}, read back from logs/{log.path.name}: "
        "|elastic torque| of each segment's soft joint, the solver's -k (q - q_rest(P))"
        + (f", on the file's colour scale {scale.min_nm:.3g}-{scale.max_nm:.3g} N m ({scale.colormap})." if scale else "."))
    section.images.append(_save(figures.inner_force_figure(log), "report_inner_force.png", images,
                                "inner force over time"))
    return section


def _trial_text(log: TrialLog) -> str:
    """Which trial a log is of and how it ended."""
    info = log.metadata.get("softsim", {})
    return (f"Trial {info.get('trial', '?')} ({info.get('object', '?')}, seed {info.get('seed', '?')}, outcome "
            f"{log.outcome or 'not recorded: the log was not closed'})")


def _unreadable_text(chosen: ChosenLog) -> list[str]:
    """The logs passed over, each with why."""
    if not chosen.unreadable:
        return []
    return ["Unreadable, left out: " + "; ".join(chosen.unreadable) + "."]


def _snapshot_section(results: ResultsDir, chosen: ChosenLog, gif: bool,
                      images: dict[str, bytes]) -> Section:
    section = Section("Snapshots of a trial")
    log = chosen.log
    if log is None or results.scenario_path is None:
        section.text += _unreadable_text(chosen)
        section.text.append("Needs a readable trial log and the resolved scenario (scenario.yaml) in this folder.")
        return section
    observer = SnapshotObserver(frame_period_s=GIF_FRAME_PERIOD_S if gif else None)
    try:
        result = _rerun(results.scenario_path, log, observer)
    except MissingFile as missing:
        section.text.append(_missing_text(missing, "the robot and the object to re-run the trial", results.path))
        return section
    except SoftsimError as refused:  # a folder this softsim would not run now (a check added since)
        section.text.append(f"The trial cannot be re-run: {_error_text(refused, results.path)}")
        return section
    if not observer.event_frames:
        section.text.append(f"The re-run rendered no frames ({result}).")
        return section
    section.text.append(f"The trial re-run from scenario.yaml with its logged seed ({result}), one frame at "
                        "each phase start and at the outcome, rendered by pybullet's TinyRenderer.")
    section.images.append(_save(figures.snapshot_strip(observer.event_frames), "report_snapshots.png",
                                images, "phase snapshots"))
    if gif and observer.animation_frames:
        images["report_trial.gif"] = gif_bytes(observer.animation_frames, GIF_FRAME_PERIOD_S)
        section.images.append(("report_trial.gif", "animation of the trial"))
        section.text.append(f"Animation: {len(observer.animation_frames)} frames, one per "
                            f"{GIF_FRAME_PERIOD_S} s of simulated time, played in real time.")
    return section


def _tradeoff_section(bench_dir: Path, folder: Path, images: dict[str, bytes]) -> Section:
    section = Section("Speed and accuracy")
    tables = bench_tables(bench_dir, tuple(panel.table for panel in figures.TRADEOFF_PANELS))
    panels = figures.tradeoff_points(tables.rows)
    figure = figures.tradeoff_figure(tables.rows)
    shown = _shown(bench_dir, folder)
    if figure is None:
        section.text.append(f"No bench results with speed and error columns in {shown} (run softsim bench).")
    else:
        plotted = [f"{panel.panel.table}.csv" for panel in panels if panel.points]
        section.text.append(f"From {shown}: {', '.join(plotted)}.")
        section.images.append(_save(figure, "report_tradeoff.png", images, "speed and accuracy trade-off"))
    section.text += [f"Not read, damaged: {_error_text(error, folder)}" for error in tables.damaged.values()]
    section.text += [f"{panel.panel.table}.csv: {len(panel.left_out)} row{'' if len(panel.left_out) == 1 else 's'} "
                     f"not plotted: {'; '.join(panel.left_out)}." for panel in panels if panel.left_out]
    return section


def _missing_text(missing: MissingFile, needed: str, folder: Path) -> str:
    """Why a section that needs a file scenario.yaml names is empty."""
    return (f"This section needs {needed}, which scenario.yaml names but which is not there "
            f"({_error_text(missing, folder)}): "
            "a results folder names its files relative to itself, so move or copy it together with them.")


# --- inputs ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ChosenLog:
    """The log the inner-force and snapshot sections show, and the logs passed over as unreadable."""

    log: TrialLog | None
    unreadable: tuple[str, ...] = ()  # "logs/0.mcap: why", in the order tried


def _chosen_log(results: ResultsDir, trial: int | None) -> ChosenLog:
    """The first readable log (in trial order), or the log of ``trial`` alone (``<trial>.mcap``:
    no other log is read); a trial asked for that has no log is an error naming the logged ones."""
    unreadable = []
    for path in results.logs if trial is None else (_log_of_trial(results, trial),):
        try:
            return ChosenLog(_read_log(path), tuple(unreadable))
        except UNREADABLE_LOG_ERRORS as error:
            why = error.message if isinstance(error, SoftsimError) else f"damaged data, {type(error).__name__}: {error}"
            unreadable.append(f"logs/{path.name}: {why}")
    return ChosenLog(None, tuple(unreadable))


def _log_of_trial(results: ResultsDir, trial: int) -> Path:
    path = next((log for log in results.logs if log.name == f"{trial}.mcap"), None)
    if path is None:
        have = f"logged: {', '.join(log.stem for log in results.logs)}" if results.logs else "no trial was logged"
        raise SoftsimError(f"no log of trial {trial} in {results.path / 'logs'} ({have}; "
                           "logging.mcap_trials sets how many are)", field_path="--trial")
    return path


def _read_log(path: Path) -> TrialLog:
    """A trial log with the metadata its sections read parsed now: a damaged record makes the
    log unreadable here rather than failing the report in a figure."""
    log = read_trial_log(path)
    _ = log.colour_scale, log.efforts_of([joint["name"] for joint in log.soft_joints]), _logged_numbers(log)
    return log


def _logged_numbers(log: TrialLog) -> tuple[int, int]:
    """The trial number and seed a log's ``softsim`` record holds (0 where it has none)."""
    info = log.metadata.get("softsim", {})
    return int(info.get("trial", 0)), int(info.get("seed", 0))


def _calibration_file(results: ResultsDir) -> Path | None:
    """The calibration file of the first of the scenario's description's channels that names one,
    else the shipped default."""
    if results.scenario_path is not None:
        from softsim.task.scenario import read_scenario_as_written

        description = Path(read_scenario_as_written(results.scenario_path).robot.description)
        if not is_yaml_description(description):  # a .urdf(.xacro) carries its maps, no file
            return None
        loaded = load_description(description)  # as the run read it, not a second raw parse
        for channel in loaded.description.actuation.channels:
            if isinstance(channel.calibration, FileCalibration):
                return loaded.resolve_path(channel.calibration.file)
        return None
    return DEFAULT_CALIBRATION if DEFAULT_CALIBRATION.is_file() else None


def _calibration_data(calibration_path: Path, source_data: str | None) -> Path | None:
    """The calibration's data file (``source_data``, the path ``softsim calibrate`` was given):
    taken from the calibration file's folder, or the file of that name beside it, before the
    path as given from where the report runs (first, that read another checkout's data)."""
    if not source_data:
        return None
    for candidate in (calibration_path.parent / source_data, calibration_path.parent / Path(source_data).name,
                      Path(source_data)):
        if candidate.is_file():
            return candidate
    return None


def _rerun(scenario_path: Path, log: TrialLog, observer: SnapshotObserver) -> str:
    """Re-run the logged trial with ``observer``; returns its outcome and reason."""
    from softsim.task.scenario import load_scenario
    from softsim.task.trial import TrialSpec, run_trial

    scenario = load_scenario(scenario_path)
    info = log.metadata.get("softsim", {})
    name = info.get("object", "")
    if name not in scenario.object_labels:
        return f"object {name!r} of the log is not in the scenario"
    trial, seed = _logged_numbers(log)
    spec = TrialSpec(trial, scenario.object_labels.index(name), name, seed)
    result = run_trial(scenario, spec, observers=(observer,))
    return f"{result.outcome}: {result.reason}"


# --- output ------------------------------------------------------------------------------------

def _shown(path: Path, folder: Path) -> str:
    """A path as the report names it: relative to the report's own folder where it is in it or
    beside it (``trials.csv``, ``../bench``), as its links are, so the text reads the same
    wherever it is opened from; absolute where it is further away (a description in the
    checkout, read as ``../../work/...`` it said nothing)."""
    absolute = Path(path).resolve()
    try:
        relative = os.path.relpath(absolute, Path(folder).resolve())
    except ValueError:  # on another drive (Windows) there is no relative path
        return str(absolute)
    return str(absolute) if relative.startswith(os.path.join(os.pardir, os.pardir)) else relative


def _error_text(error: SoftsimError, folder: Path) -> str:
    """An input error as the CLI prints it, its file named relative to the report's folder."""
    where = error.location
    shown = Location(_shown(where.file, folder) if where.file is not None else None, where.line, where.col)
    return str(SoftsimError(error.message, shown, error.field_path))


def _save(figure: Figure, name: str, images: dict[str, bytes], alt: str) -> tuple[str, str]:
    """Render ``figure`` as PNG into ``images`` under ``name``; the section's (name, alt text)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=FIGURE_DPI)
    images[name] = buffer.getvalue()
    return name, alt


_STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}
th{background:#eee}td:first-child,th:first-child{text-align:left}img{max-width:100%;display:block;margin:1em 0}
.note{color:#555;font-size:90%}"""


def _html(title: str, sections: list[Section], images: dict[str, bytes]) -> str:
    """The report as one HTML page with its images inline (data URIs)."""
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">', f"<title>{html.escape(title)}</title>",
             f"<style>{_STYLE}</style></head><body>", f"<h1>{html.escape(title)}</h1>",
             f'<p class="note">softsim {html.escape(softsim.__version__)}</p>']
    for section in sections:
        parts.append(f"<h2>{html.escape(section.title)}</h2>")
        parts += [f"<p>{html.escape(text)}</p>" for text in section.text]
        if section.table:
            header, rows = section.table
            parts.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>")
            parts += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows]
            parts.append("</table>")
        for name, alt in section.images:
            mime = "image/gif" if name.endswith(".gif") else "image/png"
            data = base64.b64encode(images[name]).decode("ascii")
            parts.append(f'<img src="data:{mime};base64,{data}" alt="{html.escape(alt)}">')
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def _markdown(title: str, sections: list[Section]) -> str:
    """The report as Markdown, linking to the images beside it."""
    lines = [f"# {title}", ""]
    for section in sections:
        lines += [f"## {section.title}", ""]
        for text in section.text:
            lines += [text, ""]
        if section.table:
            header, rows = section.table
            lines.append("| " + " | ".join(header) + " |")
            lines.append("|" + "|".join(" --- " for _ in header) + "|")
            lines += ["| " + " | ".join(row) + " |" for row in rows]
            lines.append("")
        for name, alt in section.images:
            lines += [f"![{alt}]({name})", ""]
    return "\n".join(lines)

