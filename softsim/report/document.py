"""``softsim report``: one results folder -> ``report.html`` (self-contained) and the PNGs it uses.

Sections, each present when its data are: for a sweep folder, success and cost per point
(``softsim.report.sweep``); success per object with 95 % Wilson intervals (soft,
and the rigid baseline where it was run), the outcome breakdown, the calibration curve with
its data, inner force over one trial (read back from its MCAP log), snapshots of the trial's
phases (the trial is re-run from the resolved scenario with its logged seed, rendered by
pybullet's TinyRenderer; an animated GIF on request) and the bench's speed/accuracy trade-off.
A missing part is said in the report, never an error, except a folder without ``trials.csv``.

The HTML embeds every image as a base64 data URI (it opens offline, alone); the PNGs are also
written beside it, and ``report.md`` (on request) links to them.
"""

from __future__ import annotations

import base64
import html
import io
from dataclasses import dataclass, field
from pathlib import Path

from matplotlib.figure import Figure

import softsim
from softsim.atomic_file import write_atomically
from softsim.description.compiler import is_yaml_description
from softsim.description.model import FileCalibration, load_description
from softsim.errors import MissingFile, SoftsimError
from softsim.log.mcap_read import TrialLog, read_trial_log
from softsim.physics.bending_map import CalibrationFile
from softsim.physics.calibration import read_calibration_csv
from softsim.report import figures
from softsim.report.results import ResultsDir, bench_tables, find_baseline, read_results
from softsim.report import sweep as sweep_report
from softsim.report.snapshots import SnapshotObserver, gif_bytes
from softsim.report.statistics import outcome_counts, success_table
from softsim.source import load_document, load_model, validate
from softsim.task.scenario import Scenario
from softsim.task.trial import OUTCOMES

DEFAULT_CALIBRATION = Path(__file__).resolve().parents[2] / "descriptions" / "calibration" / "pneunet_default.yaml"
GIF_FRAME_PERIOD_S = 0.1
FIGURE_DPI = 100
DEFAULT_TOP_PRESSURE_PA = 60000.0  # the calibration curve's range when the file states none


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

    ``trial`` picks the logged trial for the inner-force and snapshot sections (default: the
    first log); ``bench_dir`` defaults to ``<results_dir>/../bench``.
    """
    results = read_results(results_dir)
    sweep = sweep_report.read_sweep_results(results.path)
    baseline = find_baseline(results, baseline_dir)
    out = results.path
    images: dict[str, bytes] = {}  # file name -> content, written once every section is made
    sections = [_success_section(results, baseline, images), _outcome_section(results, images),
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
    log = _chosen_log(results, trial)
    sections.append(_inner_force_section(log, images))
    if snapshots:
        sections.append(_snapshot_section(results, log, gif, images))
    bench = Path(bench_dir) if bench_dir is not None else results.path.resolve().parent / "bench"
    sections.append(_tradeoff_section(bench, images))
    title = f"softsim report: {results.path.resolve().name}"
    page = _html(title, sections, images).encode("utf-8")
    text = _markdown(title, sections).encode("utf-8") if markdown else None
    # Only now is anything written: a report that fails on the way leaves the folder as it was.
    written = tuple(write_atomically(out / name, content) for name, content in images.items())
    html_path = write_atomically(out / "report.html", page)
    markdown_path = write_atomically(out / "report.md", text) if text is not None else None
    return ReportFiles(html_path, markdown_path, written)


# --- sections ----------------------------------------------------------------------------------

def _success_section(results: ResultsDir, baseline: ResultsDir | None, images: dict[str, bytes]) -> Section:
    tables = {"soft": success_table(results.trials)}
    if baseline is not None:
        tables["rigid"] = success_table(baseline.trials)
    section = Section("Success per object")
    section.text.append("Success rate over the trials of each object, with its 95 % Wilson score interval "
                        f"(counted from {_shown(results.path / 'trials.csv')}"
                        + (f"; rigid baseline from {_shown(baseline.path)}" if baseline else "; no rigid baseline run") + ").")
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
    if results.scenario_path is None:
        return []
    scenario = validate(Scenario, load_document(results.scenario_path))
    expected = scenario.trials_per_object * len(scenario.objects)
    if len(results.trials) >= expected:
        return []
    return [f"Only {len(results.trials)} of the batch's {expected} trials have rows (a batch killed or still "
            "running): the same softsim run with --resume completes it."]


def _outcome_section(results: ResultsDir, images: dict[str, bytes]) -> Section:
    counts = outcome_counts(results.trials)
    section = Section("Outcomes")
    section.text.append("How the trials ended: " + ", ".join(OUTCOMES) + " (definitions: softsim.task.trial).")
    section.table = (["object", *OUTCOMES], [[name, *(str(c[o]) for o in OUTCOMES)] for name, c in counts.items()])
    section.images.append(_save(figures.outcome_figure(counts), "report_outcomes.png", images,
                                "outcome breakdown"))
    return section


def _calibration_section(results: ResultsDir, images: dict[str, bytes]) -> Section:
    section = Section("Calibration: pressure to bending")
    try:
        calibration_path = _calibration_file(results)
    except MissingFile as missing:
        section.text.append(_missing_text(missing, "the description"))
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
    section.text.append(f"Map {bending_map.model}, parameters {', '.join(f'{v:.6g}' for v in bending_map.parameters)} "
                        f"(from {_shown(calibration_path)}); data: {_shown(data_path) if data_path else 'not found'}.")
    if calibration.residual_rms_rad is not None:
        points = calibration.n_points if calibration.n_points is not None else "?"
        section.text.append(f"Residual RMS {calibration.residual_rms_rad:.4g} rad over {points} points.")
    if calibration.provenance:
        section.text.append(f"Provenance: {calibration.provenance}")
    section.images.append(_save(figures.calibration_figure(pressure_pa, tip_angle_rad, bending_map, top_pa),
                                "report_calibration.png", images, "calibration curve"))
    return section


def _inner_force_section(log: TrialLog | None, images: dict[str, bytes]) -> Section:
    section = Section("Inner force over a trial")
    if log is None:
        section.text.append("No trial log (logs/*.mcap) in this folder.")
        return section
    if len(log.time_s) == 0 or not log.soft_joints:
        section.text.append(f"{log.path.name} holds no joint samples.")
        return section
    info = log.metadata.get("softsim", {})
    scale = log.colour_scale
    section.text.append(
        f"Trial {info.get('trial', '?')} ({info.get('object', '?')}, seed {info.get('seed', '?')}, outcome "
        f"{log.outcome or 'not recorded: the log was not closed'}), read back from logs/{log.path.name}: "
        "|elastic torque| of each segment's soft joint, the solver's -k (q - q_rest(P))"
        + (f", on the file's colour scale {scale.min_nm:.3g}-{scale.max_nm:.3g} N m ({scale.colormap})." if scale else "."))
    section.images.append(_save(figures.inner_force_figure(log), "report_inner_force.png", images,
                                "inner force over time"))
    return section


def _snapshot_section(results: ResultsDir, log: TrialLog | None, gif: bool,
                      images: dict[str, bytes]) -> Section:
    section = Section("Snapshots of a trial")
    if log is None or results.scenario_path is None:
        section.text.append("Needs a trial log and the resolved scenario (scenario.yaml) in this folder.")
        return section
    observer = SnapshotObserver(frame_period_s=GIF_FRAME_PERIOD_S if gif else None)
    try:
        result = _rerun(results.scenario_path, log, observer)
    except MissingFile as missing:
        section.text.append(_missing_text(missing, "the robot and the object to re-run the trial"))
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


def _tradeoff_section(bench_dir: Path, images: dict[str, bytes]) -> Section:
    section = Section("Speed and accuracy")
    tables = bench_tables(bench_dir)
    figure = figures.tradeoff_figure(tables) if tables else None
    if figure is None:
        section.text.append(f"No bench results with speed and error columns in {_shown(bench_dir)} (run softsim bench).")
        return section
    shown = [panel.table for panel in figures.TRADEOFF_PANELS if tables.get(panel.table)]
    section.text.append(f"From {_shown(bench_dir)}: " + ", ".join(f"{name}.csv" for name in shown) + ".")
    section.images.append(_save(figure, "report_tradeoff.png", images, "speed and accuracy trade-off"))
    return section


def _missing_text(missing: MissingFile, needed: str) -> str:
    """Why a section that needs a file scenario.yaml names is empty."""
    return (f"This section needs {needed}, which scenario.yaml names but which is not there ({missing}): "
            "a results folder names its files relative to itself, so move or copy it together with them.")


# --- inputs ------------------------------------------------------------------------------------

def _chosen_log(results: ResultsDir, trial: int | None) -> TrialLog | None:
    """The log of ``trial`` (by its metadata), or the first log; a trial asked for that has no
    log is an error naming the logged ones."""
    logged = []
    for path in results.logs:
        log = read_trial_log(path)
        number = log.metadata.get("softsim", {}).get("trial")
        if trial is None or number == str(trial):
            return log
        logged.append(number)
    if trial is not None:
        have = f"logged: {', '.join(sorted(logged, key=int))}" if logged else "no trial was logged"
        raise SoftsimError(f"no log of trial {trial} in {results.path / 'logs'} ({have}; "
                           "logging.mcap_trials sets how many are)", field_path="--trial")
    return None


def _calibration_file(results: ResultsDir) -> Path | None:
    """The calibration file of the first of the scenario's description's channels that names one,
    else the shipped default."""
    if results.scenario_path is not None:
        from softsim.task.scenario import load_scenario

        description = Path(load_scenario(results.scenario_path).robot.description)
        if not is_yaml_description(description):  # a .urdf(.xacro) carries its maps, no file
            return None
        loaded = load_description(description)  # as the run read it, not a second raw parse
        for channel in loaded.description.actuation.channels:
            if isinstance(channel.calibration, FileCalibration):
                return loaded.resolve_path(channel.calibration.file)
        return None
    return DEFAULT_CALIBRATION if DEFAULT_CALIBRATION.is_file() else None


def _calibration_data(calibration_path: Path, source_data: str | None) -> Path | None:
    """The calibration's data file: as written, or beside the calibration file."""
    if not source_data:
        return None
    for candidate in (Path(source_data), calibration_path.parent / source_data,
                      calibration_path.parent / Path(source_data).name):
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
    spec = TrialSpec(int(info.get("trial", 0)), scenario.object_labels.index(name), name, int(info.get("seed", 0)))
    result = run_trial(scenario, spec, observers=(observer,))
    return f"{result.outcome}: {result.reason}"


# --- output ------------------------------------------------------------------------------------

def _shown(path: Path) -> str:
    """A path as the report names it: from the folder the report was made in when it lies below
    it (``results/default/summary.csv``), else absolute; one form for every path in the text."""
    absolute = Path(path).resolve()
    try:
        return str(absolute.relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(absolute)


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

