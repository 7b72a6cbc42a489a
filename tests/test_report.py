"""softsim report: statistics, sections from minimal folders, figures that read cleanly (labels apart, inside
the picture, clear of the data), and the default scenario's report in headless Chromium."""

from __future__ import annotations

import base64
import math
import dataclasses
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from click.testing import CliRunner
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text

from softsim.cli.main import cli
from softsim.errors import SoftsimError
from softsim.report.document import REPORT_FILES, build_report
from softsim.report.statistics import success_table
from softsim.task.batch import wilson_interval

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
TRIALS_HEADER = "trial,object,seed,outcome,reason\n"


def write_trials(folder: Path, outcomes: dict[str, list[str]]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    lines = [TRIALS_HEADER]
    trial = 0
    for name, results in outcomes.items():
        for outcome in results:
            lines.append(f"{trial},{name},{trial},{outcome},test\n")
            trial += 1
    (folder / "trials.csv").write_text("".join(lines))
    return folder


def test_wilson_interval_known_values():
    low, high = wilson_interval(10, 20)
    assert low == pytest.approx(0.2993, abs=1e-4) and high == pytest.approx(0.7007, abs=1e-4)
    assert wilson_interval(0, 20) == (0.0, pytest.approx(0.1611, abs=1e-4))
    assert wilson_interval(20, 20)[0] == pytest.approx(0.8389, abs=1e-4)
    assert all(math.isnan(bound) for bound in wilson_interval(0, 0))  # no trials, no interval


def test_success_table_counts_per_object_and_all():
    rows = [{"object": "a", "outcome": "success"}, {"object": "a", "outcome": "dropped"},
            {"object": "b", "outcome": "success"}]
    table = {row.object: row for row in success_table(rows)}
    assert (table["a"].successes, table["a"].trials) == (1, 2)
    assert (table["all"].successes, table["all"].trials) == (2, 3)


def test_report_of_a_minimal_folder_with_baseline_and_bench(tmp_path):
    results = write_trials(tmp_path / "soft", {"dwarf": ["success", "success", "dropped"],
                                               "tap": ["missed", "diverged", "success"]})
    write_trials(results / "rigid", {"dwarf": ["dropped", "success", "dropped"], "tap": ["missed"] * 3})
    bench = tmp_path / "bench"
    bench.mkdir()
    (bench / "tradeoff.csv").write_text(
        "integrator,dt_s,substeps,segments,worst_error_percent,wall_s_per_sim_s,pareto\n"
        "scaled,0.004166,1,10,48.0,0.01,True\nrk4,0.004166,1,10,0.2,1.2,True\n")
    (bench / "peers.csv").write_text("peer,real_time_factor\nMuJoCo,500\n")  # an old CSV: no error column
    (bench / "unrelated.csv").write_text("a,b\n1,2\n")
    files = build_report(results, markdown=True, bench_dir=bench)
    names = {path.name for path in files.images}
    assert {"report_success.png", "report_outcomes.png", "report_calibration.png", "report_tradeoff.png"} <= names
    page = files.html.read_text()
    assert "rigid rate (95 % CI)" in page and "67 % (21-94 %)" in page
    assert "No trial log" in page
    markdown = files.markdown.read_text()
    assert "![success rate per object](report_success.png)" in markdown
    assert all((results / name).is_file() for name in re.findall(r"\]\(([^)]+)\)", markdown))


def test_report_without_bench_results_says_so(tmp_path):
    results = write_trials(tmp_path / "r", {"dwarf": ["success"]})
    files = build_report(results, bench_dir=tmp_path / "absent")
    assert "No bench results" in files.html.read_text()


def test_report_of_a_folder_without_trials_is_a_clear_error(tmp_path):
    with pytest.raises(SoftsimError, match="trials.csv"):
        build_report(tmp_path)
    result = CliRunner().invoke(cli, ["report", str(tmp_path)])
    assert result.exit_code == 2 and "trials.csv" in result.output


def test_bad_outcome_is_located(tmp_path):
    results = write_trials(tmp_path / "r", {"dwarf": ["exploded"]})
    with pytest.raises(SoftsimError) as error:
        build_report(results)
    assert "trials.csv:2" in str(error.value)


@pytest.mark.parametrize("damage, where, message", [
    (lambda f: (f / "trials.csv").write_text(TRIALS_HEADER), "trials.csv", "no trial rows yet"),
    (lambda f: (f / "trials.csv").write_bytes(b"\x00\xff\xfegarbage\n"), "trials.csv", "not UTF-8 text"),
    (lambda f: (f / "trials.csv").write_text(TRIALS_HEADER + "0,dwarf,0,success\n1,dwarf,1,success,x\n"),
     "trials.csv:2", "cells do not match the header"),
    (lambda f: (f / "trials.csv").write_text("trial,object,seed,outcome,slip_m\n0,dwarf,0,success,abc\n"),
     "trials.csv:2", "slip_m: 'abc' is not a number"),
    (lambda f: (f / "scenario.yaml").write_text("name: [\n"), "scenario.yaml:2", "malformed YAML"),
])
def test_a_damaged_results_folder_is_refused_at_its_line_and_nothing_is_written(tmp_path, damage, where, message):
    """The report's images are written only once every section is made: a failure on the way
    (here the calibration section's scenario.yaml, after the success and outcome figures) leaves
    the folder as it was."""
    results = write_trials(tmp_path / "r", {"dwarf": ["success", "dropped"]})
    damage(results)
    before = sorted(p.name for p in results.iterdir())
    result = CliRunner().invoke(cli, ["report", str(results), "--no-snapshots", "--bench", str(tmp_path / "none")])
    assert result.exit_code == 2, result.output
    assert where in result.output and message in result.output and "Traceback" not in result.output
    assert sorted(p.name for p in results.iterdir()) == before


def test_the_success_table_is_counted_from_trials_csv_whatever_summary_csv_says(tmp_path):
    results = write_trials(tmp_path / "r", {"dwarf": ["success", "dropped"]})
    (results / "summary.csv").write_text("object,trials,successes\ndwarf,1,1\n")   # edited by hand
    text = build_report(results, bench_dir=tmp_path / "bench", snapshots=False).html.read_text()
    assert "1 / 2" in text and "1 / 1" not in text


def test_a_folder_moved_away_from_the_files_its_scenario_names_still_reports(tmp_path):
    """scenario.yaml names the description relative to the folder; moved alone, the folder
    keeps its tables, and the calibration section says what it lacks instead of failing."""
    import shutil

    moved = tmp_path / "elsewhere" / "run"
    shutil.copytree(ROOT / "results" / "examples" / "conveyor_pick_place", moved)
    result = CliRunner().invoke(cli, ["report", str(moved), "--no-snapshots", "--markdown",
                                      "--bench", str(tmp_path / "none")])
    assert result.exit_code == 0, result.output
    text = (moved / "report.md").read_text()
    assert "20 / 20" in text
    assert "This section needs the description, which scenario.yaml names but which is not there" in text


def test_an_unfinished_batch_says_how_many_trials_have_rows(tmp_path):
    import shutil

    folder = tmp_path / "examples"
    shutil.copytree(ROOT / "results" / "examples" / "conveyor_pick_place", folder)
    lines = (folder / "trials.csv").read_text().splitlines(keepends=True)
    (folder / "trials.csv").write_text("".join(lines[:8]))   # killed after 7 of 100 trials
    build_report(folder, bench_dir=tmp_path / "none", snapshots=False, markdown=True)
    assert "Only 7 of the batch's 100 trials have rows" in (folder / "report.md").read_text()


def test_report_of_a_run_whose_description_is_xacro_says_it_names_no_calibration_file(tmp_path):
    results = write_trials(tmp_path / "r", {"dwarf": ["success"]})
    scenario = (ROOT / "scenarios" / "quick.yaml").read_text()
    xacro = ROOT / "descriptions" / "pneunet3.urdf.xacro"
    (results / "scenario.yaml").write_text(scenario.replace("../descriptions/pneunet3.yaml", str(xacro)))
    files = build_report(results, bench_dir=tmp_path / "absent", snapshots=False)
    assert "it is a .urdf or .urdf.xacro" in files.html.read_text()


def test_a_trial_asked_for_that_has_no_log_is_an_error_naming_the_logged_ones(tmp_path):
    results = write_trials(tmp_path / "r", {"dwarf": ["success"]})
    result = CliRunner().invoke(cli, ["report", str(results), "--trial", "9", "--no-snapshots"])
    assert result.exit_code == 2
    assert "--trial: no log of trial 9" in result.output and "no trial was logged" in result.output


@pytest.fixture(scope="module")
def default_report(tmp_path_factory):
    """One trial per object of the default scenario, logged, and its report with a GIF."""
    out = tmp_path_factory.mktemp("default")
    run = CliRunner().invoke(cli, ["run", str(ROOT / "scenarios" / "conveyor_pick_place.yaml"), "--trials", "1",
                                   "--out", str(out), "--no-progress"])
    assert run.exit_code == 0, run.output
    result = CliRunner().invoke(cli, ["report", str(out), "--markdown", "--gif"])
    assert result.exit_code == 0, result.output
    return out


def test_default_report_has_every_section(default_report):
    page = (default_report / "report.html").read_text()
    for title in ("Success per object", "Outcomes", "Calibration", "Inner force over a trial", "Snapshots",
                  "Speed and accuracy"):
        assert f"<h2>{title}" in page
    for name in ("report_inner_force.png", "report_snapshots.png", "report_trial.gif"):
        assert (default_report / name).stat().st_size > 1000
    assert {path.name for path in default_report.glob("report*")} <= set(REPORT_FILES)  # what a rerun cleans up
    assert "read back from logs/0.mcap" in page
    sources = re.findall(r'<img src="([^"]+)"', page)
    assert len(sources) >= 6 and all(s.startswith(("data:image/png;base64,", "data:image/gif;base64,"))
                                     for s in sources)
    for source in sources:  # every embedded image decodes to a PNG or GIF
        data = base64.b64decode(source.split(",", 1)[1])
        assert data[:8] == b"\x89PNG\r\n\x1a\n" or data[:6] in (b"GIF89a", b"GIF87a")
    assert "http://" not in page and "https://" not in page  # nothing from the network


def chromium(args: list[str], profile: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", *args],
        capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
def test_default_report_renders_in_headless_chromium(default_report, tmp_path):
    # A copy of the page with a probe that counts images which failed to decode, once all loaded.
    probe = tmp_path / "probe.html"
    probe.write_text((default_report / "report.html").read_text().replace(
        "</body>", "<script>window.addEventListener('load',()=>{const bad=[...document.images].filter("
                   "i=>!i.complete||i.naturalWidth===0).length;document.body.setAttribute('data-broken-images',"
                   "String(bad));document.body.setAttribute('data-images',String(document.images.length));});"
                   "</script></body>"))
    dom = chromium(["--virtual-time-budget=5000", "--dump-dom", probe.as_uri()], tmp_path / "profile1")
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert 'data-broken-images="0"' in dom.stdout, dom.stdout[-500:]
    assert int(re.search(r'data-images="(\d+)"', dom.stdout).group(1)) >= 6
    screenshot = tmp_path / "report.png"
    shot = chromium([f"--screenshot={screenshot}", "--window-size=1280,2000",
                     (default_report / "report.html").as_uri()], tmp_path / "profile2")
    assert shot.returncode == 0 and screenshot.stat().st_size > 50_000
    console = [line for line in (dom.stderr + shot.stderr).splitlines()
               if "CONSOLE" in line or "Failed to load resource" in line or "net::ERR" in line]
    assert not console, console


def test_tradeoff_figure_has_a_panel_per_bench_table_that_can_show_the_trade():
    from softsim.report.figures import tradeoff_figure

    finger = [{"integrator": "scaled", "dt_s": "0.004166", "substeps": "2", "segments": "10",
               "worst_error_percent": "37.0", "wall_s_per_sim_s": "0.018", "pareto": "True"}]
    task = [{"integrator": "rk4", "dt_s": "0.004166", "substeps": "1", "solver_iterations": "10",
             "friction_anchor": "True", "trials": "15", "successes": "15", "real_time_factor": "1.5"}]
    figure = tradeoff_figure({"tradeoff": finger, "tradeoff_task": task, "peers": [{"peer": "MuJoCo"}]})
    axes = figure.get_axes()
    assert [a.get_title().split(" (")[0] for a in axes] == ["finger", "task"]  # peers lacks its columns
    assert axes[0].get_xscale() == "log" and axes[0].texts[0].get_text() == "1"
    assert axes[0].get_legend().get_texts()[0].get_text() == "1  scaled 1/240 s x2, 10 seg"
    assert axes[1].lines[0].get_ydata()[0] == 100.0
    assert tradeoff_figure({"unrelated": [{"a": "1"}]}) is None


def _inside(box, area) -> bool:
    return area.x0 <= box.x0 and box.x1 <= area.x1 and area.y0 <= box.y0 and box.y1 <= area.y1


def test_tradeoff_numbers_stay_apart_clear_of_the_points_and_inside_their_panels():
    from softsim.report.figures import TRADEOFF_PANELS, tradeoff_figure
    from softsim.report.results import bench_tables

    shown = tuple(panel.table for panel in TRADEOFF_PANELS)
    figure = tradeoff_figure(bench_tables(ROOT / "results" / "bench", shown).rows)  # the shipped tables, clusters and all
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    for axes in figure.get_axes():
        labels = axes.texts
        assert [t.get_text() for t in labels] == [str(k) for k in range(1, len(labels) + 1)]
        boxes = [Text.get_window_extent(t, renderer) for t in labels]  # the number alone, not its leader line
        points_px = axes.transData.transform([line.get_xydata()[0] for line in axes.lines])
        area = axes.get_window_extent(renderer)
        for k, box in enumerate(boxes):
            assert _inside(box, area), (axes.get_title(), labels[k].get_text())
            assert not any(box.overlaps(other) for other in boxes[k + 1:]), (axes.get_title(), labels[k].get_text())
            assert not any(box.contains(x, y) for x, y in points_px), (axes.get_title(), labels[k].get_text())
        key = axes.get_legend()
        assert len(key.get_texts()) == len(labels) and _inside(key.get_window_extent(renderer), figure.bbox)


def test_outcome_axis_counts_whole_trials():
    from softsim.report.figures import outcome_figure

    for trials in (1, 20):
        figure = outcome_figure({"soft": {"dwarf": {"success": trials}, "tap": {"success": trials - 1, "dropped": 1}}})
        FigureCanvasAgg(figure).draw()
        ticks = figure.get_axes()[0].get_yticks()
        assert len(ticks) >= 2 and all(float(t).is_integer() for t in ticks), ticks


def test_close_events_share_a_phase_label():
    from softsim.report.figures import _phase_labels

    events = [(0.0, "wait"), (2.0, "lift"), (2.05, "outcome: diverged: joint speed"), (5.0, "release")]
    assert _phase_labels(events, 8.0) == ([0.0, 2.0, 5.0], ["wait", "lift, outcome", "release"])


def test_inner_force_legend_and_phases_are_clear_of_the_data(default_report):
    from softsim.log.mcap_read import read_trial_log
    from softsim.report.figures import inner_force_figure

    figure = inner_force_figure(read_trial_log(default_report / "logs" / "0.mcap"))
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    renderer = canvas.get_renderer()
    heat, lines = figure.get_axes()[:2]
    (phases,) = heat.child_axes
    labels = [t for t in phases.get_xticklabels() if t.get_text()]
    assert [t.get_text() for t in labels][:2] == ["wait", "approach"] and labels[-1].get_text() == "outcome"
    boxes = [t.get_window_extent(renderer) for t in labels]
    top = heat.get_window_extent(renderer).y1
    for k, box in enumerate(boxes):
        assert box.y0 >= top and not any(box.overlaps(other) for other in boxes[k + 1:]), labels[k].get_text()
    assert lines.get_legend().get_window_extent(renderer).y0 >= lines.get_window_extent(renderer).y1


def test_snapshot_camera_keeps_the_arm_gripper_and_object_in_view():
    """Every link of the robot and the object, sampled through a trial, lands inside the picture."""
    from softsim.report.snapshots import SnapshotObserver
    from softsim.task.batch import expand_trials
    from softsim.task.scenario import load_scenario
    from softsim.task.trial import run_trial

    class InView(SnapshotObserver):
        """The camera of the snapshots, with each sample measured instead of rendered."""

        def on_start(self, info, scene):
            super().on_start(info, scene)
            self.picture_from_world = np.array(self._projection).reshape(4, 4).T @ np.array(self._view).reshape(4, 4).T
            self.farthest = 0.0  # largest |normalised device coordinate| seen: 1 is the picture's edge

        def on_sample(self, time_s, scene):
            links = range(-1, p.getNumJoints(scene.robot, physicsClientId=scene.client))
            boxes = [p.getAABB(scene.robot, link, physicsClientId=scene.client) for link in links]
            boxes += [p.getAABB(body, physicsClientId=scene.client) for body in scene.object_ids.values()]
            corners = np.array([corner for box in boxes for corner in box])
            clip = self.picture_from_world @ np.c_[corners, np.ones(len(corners))].T
            self.farthest = max(self.farthest, float(np.abs(clip[:2] / clip[3]).max()))

        def on_event(self, time_s, name, detail):
            pass

    scenario = load_scenario(ROOT / "scenarios" / "quick.yaml")
    observer = InView(frame_period_s=0.1)
    result = run_trial(scenario, expand_trials(scenario)[0], observers=(observer,))
    assert result.outcome == "success", result.reason
    assert 0.3 < observer.farthest < 1.0


def test_bench_task_tradeoff_writes_the_reports_task_panel(tmp_path, monkeypatch):
    from softsim.bench import tradeoff

    row = tradeoff.TaskRow("scaled", 1 / 240, 1, 10, True, 5, 4, "missed 1, success 4", 5e-4, 0.02, 7.5)
    monkeypatch.setattr(tradeoff, "task_tradeoff",  # the panel, not the eleven batches behind it
                        lambda scenario, trials: [row, dataclasses.replace(row, friction_anchor=False)])
    result = CliRunner().invoke(cli, ["bench", "tradeoff", "--task", str(ROOT / "scenarios" / "quick.yaml"),
                                      "--no-finger", "--out", str(tmp_path)])  # no DESCRIPTION: the task's own
    assert result.exit_code == 0, result.output
    assert (tmp_path / "tradeoff_task.csv").is_file()
    assert (tmp_path / "tradeoff_task.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
