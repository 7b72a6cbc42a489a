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

from softsim.cli.main import cli
from softsim.errors import SoftsimError
from softsim.report.sweep import read_sweep_results, requirement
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


@pytest.mark.parametrize("name", ["sweep_segments.yaml", "sweep_pressure.yaml", "sweep_contact.yaml"])
def test_shipped_sweeps_load_and_expand(name):
    sweep = load_sweep(ROOT / "scenarios" / name)
    assert len(sweep.points) >= 2
