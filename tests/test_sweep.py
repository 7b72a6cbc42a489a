"""Sweeps: located input errors, identical tables on local and Ray, kill and resume, worker deaths, report.

Every run uses one small sweep: one object (the dwarf of the quick scenario), segments 3 and 4,
2 trials per point (4 trials, about 3 s each).
"""

from __future__ import annotations

import csv
import importlib.util
import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner
from matplotlib.backends.backend_agg import FigureCanvasAgg

from softsim.cli.main import cli
from softsim.errors import SoftsimError
from softsim.report.sweep import read_sweep_results, requirement, section_figure, section_table
from softsim.value_labels import point_label, value_label
from softsim.sweep.executors import LocalExecutor, RayExecutor
from softsim.sweep.points import WORKER_EXIT_ENV
from softsim.sweep.runner import run_sweep
from softsim.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parent.parent
RAY_MISSING = "ray is not installed (pip install -e '.[ray]')"
HAVE_RAY = importlib.util.find_spec("ray") is not None

SCENARIO = f"""name: one
seed: 7
trials_per_object: 1
robot:
  description: {ROOT / 'descriptions' / 'pneunet3.yaml'}
  overrides: {{finger_radius_m: 0.048, palm_radius_m: 0.058}}
objects:
  - {{object: dwarf}}
logging: {{mcap_trials: 0}}
"""
SWEEP = """name: tiny
scenario: one.yaml
trials_per_object: 2
parameters:
  - path: description.gripper.fingers.template.segments
    values: [3, 4]
"""
WALL_CLOCK = ("wall_time_s", "median_wall_time_s")
RUN_HISTORY = ("attempts", "retry_reason")


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sweep")
    (folder / "one.yaml").write_text(SCENARIO)
    (folder / "tiny.yaml").write_text(SWEEP)
    return folder / "tiny.yaml"


@pytest.fixture(scope="module")
def sweep(sweep_file):
    return load_sweep(sweep_file)


@pytest.fixture(scope="module")
def reference(sweep, tmp_path_factory) -> Path:
    """The sweep run uninterrupted on the local executor, 2 workers."""
    out = tmp_path_factory.mktemp("reference")
    with LocalExecutor(2) as executor:
        run_sweep(sweep, out, executor, progress=False)
    return out


def _table(path: Path, drop=WALL_CLOCK) -> list[list[str]]:
    """A CSV's cells without the given columns."""
    lines = list(csv.reader(io.StringIO(path.read_text())))
    keep = [i for i, name in enumerate(lines[0]) if name not in drop]
    return [[cells[i] for i in keep] for cells in lines]


def _same_tables(folder: Path, reference: Path, drop=WALL_CLOCK) -> None:
    for name in ("trials.csv", "summary.csv"):
        assert _table(folder / name, drop) == _table(reference / name, drop), name


def _write(tmp_path: Path, text: str) -> Path:
    (tmp_path / "one.yaml").write_text(SCENARIO)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("parameters, where, message", [
    ("  - path: task.pressure_kpa\n    values: [1]\n", "6:11: parameters[0].path", "unknown field 'task.pressure_kpa'"),
    ("  - path: task.pressure_pa\n    values: []\n", "7:13: parameters[0].values", "at least 1 item"),
    ("  - path: task.pressure_pa\n    range: {start: 5, stop: 1, step: 1}\n", "7:12: parameters[0].range",
     "empty range"),
    ("  - path: task.pressure_pa\n    range: {start: 1, stop: 5}\n", "7:12: parameters[0].range", "exactly one of step or num"),
    ("  - path: description.gripper.fingers.template.segments\n    values: [3, 0]\n",
     "7:17: gripper.fingers.template.segments", "must be >= 1"),
    ("  - path: world.box.position_m\n    values: [[3.0, 0.0, 0.005]]\n", "7:14: world.box.position_m",
     "outside the arm's reach"),
])
def test_bad_sweeps_are_located_before_any_trial(tmp_path, parameters, where, message):
    path = _write(tmp_path, "name: bad\nscenario: one.yaml\ntrials_per_object: 1\nparameters:\n" + "  \n" + parameters)
    with pytest.raises(SoftsimError) as caught:
        load_sweep(path)
    assert str(caught.value).startswith(f"{path}:{where}: "), str(caught.value)
    assert message in str(caught.value)


def test_cli_bad_sweep_exits_2(tmp_path):
    path = _write(tmp_path, "name: bad\nscenario: one.yaml\nparameters:\n  - {path: nope, values: [1]}\n")
    result = CliRunner().invoke(cli, ["sweep", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert f"{path}:4:12: parameters[0].path: unknown field 'nope'" in result.output
    assert not (tmp_path / "out").exists()


def test_ranges_and_grid_expand(tmp_path):
    path = _write(tmp_path, "name: grid\nscenario: one.yaml\nparameters:\n"
                  "  - {path: task.pressure_pa, range: {start: 40000, stop: 50000, step: 5000}}\n"
                  "  - path: objects[0].friction\n    range: {start: 0.5, stop: 0.7, num: 3}\n")
    grid = load_sweep(path)
    assert [p.values for p in grid.parameters] == [(40000, 45000, 50000), (0.5, 0.6, 0.7)]
    assert [p.values for p in grid.points][:4] == [(40000, 0.5), (40000, 0.6), (40000, 0.7), (45000, 0.5)]
    assert grid.tasks[3].scenario.task.pressure_pa == 45000 and grid.tasks[3].scenario.objects[0].friction == 0.5
    assert len(grid.points) == 9


def test_reference_tables(reference):
    rows = list(csv.DictReader(io.StringIO((reference / "trials.csv").read_text())))
    assert [(r["point"], r["description.gripper.fingers.template.segments"], r["trial"]) for r in rows] == [
        ("0", "3", "0"), ("0", "3", "1"), ("1", "4", "0"), ("1", "4", "1")]
    assert rows[0]["seed"] == rows[2]["seed"]  # every point draws the same trials
    assert {r["attempts"] for r in rows} == {"1"}
    summary = list(csv.DictReader(io.StringIO((reference / "summary.csv").read_text())))
    assert [(r["point"], r["object"]) for r in summary] == [("0", "all"), ("0", "dwarf"), ("1", "all"), ("1", "dwarf")]
    assert (reference / "success_rate.png").stat().st_size > 0


@pytest.mark.skipif(not HAVE_RAY, reason=RAY_MISSING)
def test_ray_gives_the_same_tables(sweep, reference, tmp_path):
    with RayExecutor(workers=2) as executor:
        run_sweep(sweep, tmp_path, executor, progress=False)
    _same_tables(tmp_path, reference)


def _sweep_process(sweep_file: Path, out: Path, executor: str, *extra: str, env=None) -> subprocess.Popen:
    command = [sys.executable, "-c", "from softsim.cli.main import main; main()", "sweep", str(sweep_file),
               "--out", str(out), "--executor", executor, "--workers", "2", "--no-progress", *extra]
    return subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env=env)


@pytest.mark.parametrize("executor", ["local", pytest.param("ray", marks=pytest.mark.skipif(not HAVE_RAY, reason=RAY_MISSING))])
def test_killed_sweep_resumes_without_loss_or_repetition(sweep_file, reference, tmp_path, executor):
    process = _sweep_process(sweep_file, tmp_path, executor)
    trials = tmp_path / "trials.csv"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and process.poll() is None:
        if trials.is_file() and len(trials.read_text().splitlines()) >= 2:  # header + 1 row
            break
        time.sleep(0.1)
    assert process.poll() is None, "the sweep ended before it could be killed"
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    kept = len(trials.read_text().splitlines()) - 1
    assert 1 <= kept < 4
    resumed = _sweep_process(sweep_file, tmp_path, executor, "--resume")
    assert resumed.wait(timeout=240) == 0, resumed.stderr.read().decode()
    _same_tables(tmp_path, reference)


@pytest.mark.parametrize("executor", ["local", pytest.param("ray", marks=pytest.mark.skipif(not HAVE_RAY, reason=RAY_MISSING))])
def test_dead_worker_is_retried_and_recorded(sweep_file, reference, tmp_path, executor):
    marker = tmp_path / "exited"
    env = {**os.environ, WORKER_EXIT_ENV: f"1:0:{marker}"}
    process = _sweep_process(sweep_file, tmp_path / "out", executor, env=env)
    assert process.wait(timeout=240) == 0, process.stderr.read().decode()
    assert marker.is_file()  # the worker did exit
    rows = list(csv.DictReader(io.StringIO((tmp_path / "out" / "trials.csv").read_text())))
    retried = next(r for r in rows if (r["point"], r["trial"]) == ("1", "0"))
    assert retried["attempts"] == "2" and "died" in retried["retry_reason"]
    assert retried["outcome"] != "error"
    _same_tables(tmp_path / "out", reference, WALL_CLOCK + RUN_HISTORY)


def test_report_shows_what_the_scene_requires(reference):
    results = read_sweep_results(reference)
    assert results is not None
    rows = results.rows
    assert [r.value for r in rows] == [3, 4]
    assert requirement(rows) is not None and requirement(rows).value == 3
    result = CliRunner().invoke(cli, ["report", str(reference), "--markdown", "--no-snapshots"])
    assert result.exit_code == 0, result.output
    text = (reference / "report.md").read_text()
    assert "## Sweep" in text and "What the scene requires: description.gripper.fingers.template.segments = 3" in text
    # scaled inertia slows a finer chain more: the report says the finest point is no dynamic reference
    assert 0.0 < rows[1].first_mode_ratio < rows[0].first_mode_ratio < 0.9
    assert "Caution: the finest point is no reference for the fingers' dynamics" in text
    assert "median slip in the palm (mm)" in text
    assert all(0.0 <= r.median_slip_m < 0.05 for r in rows if r.successes)  # a held dwarf creeps millimetres


def test_value_labels_read_as_settings():
    assert value_label("dt_s", 0.004166666666666667) == "1/240 s"
    assert value_label("robot.dt_s", 0.00625) == "1/160 s"
    assert value_label("dt_s", 0.003) == "0.003 s"  # no whole fraction of a second
    assert value_label("task.pressure_pa", 45000.0) == "45000" and value_label("friction", 0.1 + 0.2) == "0.3"
    assert value_label("objects[0].mass_kg", 0.004166666666666667) == "0.004167"
    assert value_label("x", 1.5e7) == "1.5e+07" and value_label("segments", 20) == "20"
    assert value_label("world.box.position_m", [0.1, 0.2, 0.005]) == "[0.1, 0.2, 0.005]"
    assert point_label(("robot.dt_s", "robot.friction_anchor"), (1 / 240, True), "\n") == \
        "dt_s=1/240 s\nfriction_anchor=True"
    # names as short as tells them apart: two masses keep their object's index
    assert point_label(("objects[0].mass_kg", "objects[1].mass_kg"), (0.1, 0.2)) == \
        "objects[0].mass_kg=0.1, objects[1].mass_kg=0.2"


def _write_sweep_folder(folder: Path) -> Path:
    """A two-parameter sweep's output as softsim sweep writes it, without running it."""
    (folder / "sweep.yaml").write_text(
        "name: contact\nparameters:\n- {path: robot.dt_s, column: dt_s}\n"
        "- {path: robot.friction_anchor, column: friction_anchor}\npoints:\n"
        "- {point: 0, values: [0.004166666666666667, true]}\n- {point: 1, values: [0.004166666666666667, false]}\n"
        "- {point: 2, values: [0.00625, true]}\n- {point: 3, values: [0.00625, false]}\n")
    (folder / "summary.csv").write_text(
        "point,object,trials,successes,success_rate,ci_low,ci_high,median_wall_time_s\n"
        "0,all,2,2,1.0,0.34,1.0,0.63\n1,all,2,2,1.0,0.34,1.0,0.61\n"
        "2,all,2,2,1.0,0.34,1.0,0.41\n3,all,2,1,0.5,0.09,0.91,0.45\n")
    (folder / "trials.csv").write_text(  # point 3's second trial measured no slip (it dropped its object)
        "point,trial,slip_m,first_mode_ratio\n0,0,0.001,0.37\n0,1,0.002,0.37\n1,0,0.007,0.37\n1,1,0.009,0.37\n"
        "2,0,0.003,0.26\n2,1,0.003,0.26\n3,0,0.008,0.26\n3,1,,0.26\n")
    return folder


def test_sweep_section_shows_steps_as_fractions_and_the_median_slip(tmp_path):
    results = read_sweep_results(_write_sweep_folder(tmp_path))
    header, rows = section_table(results)
    slip = header.index("median slip in the palm (mm)")
    assert [row[1] for row in rows] == ["1/240 s", "1/240 s", "1/160 s", "1/160 s"]
    assert [row[slip] for row in rows] == ["1.50", "8.00", "3.00", "8.00"]  # a trial without a slip_m is left out
    figure = section_figure(results)
    success, slip_axes = figure.get_axes()[:2]  # then the wall time's twin axis
    assert slip_axes.get_ylabel().startswith("median slip")
    assert list(slip_axes.lines[0].get_ydata()) == pytest.approx([1.5, 8.0, 3.0, 8.0])
    ticks = [t.get_text() for t in slip_axes.get_xticklabels()]
    assert ticks[0] == "point 0\ndt_s=1/240 s\nfriction_anchor=True"
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    renderer = canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in slip_axes.get_xticklabels()]
    assert not any(a.overlaps(b) for k, a in enumerate(boxes) for b in boxes[k + 1:])  # long labels stay apart
    title = success.title.get_window_extent(renderer)
    assert all(figure.bbox.x0 <= b.x0 and b.x1 <= figure.bbox.x1 for b in [*boxes, title])  # nothing cut off


@pytest.mark.parametrize("name", ["sweep_segments.yaml", "sweep_pressure.yaml", "sweep_contact.yaml"])
def test_shipped_sweeps_load_and_expand(name):
    sweep = load_sweep(ROOT / "scenarios" / name)
    assert len(sweep.points) >= 2
