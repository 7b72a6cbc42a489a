"""Sweep input checks: parameters that clash or have no effect, too many points, pressures above
the channels' maxima, and output folders a sweep may not resume. Nothing here runs a trial."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from softsim.cli.main import cli
from softsim.errors import SoftsimError
from softsim.sweep.executors import LocalExecutor
from softsim.sweep.runner import run_sweep, sweep_record, trial_columns, value_text
from softsim.sweep.spec import load_sweep
from softsim.task.batch import csv_text, expand_trials

ROOT = Path(__file__).resolve().parent.parent


def _scenario(overrides: str = "{}") -> str:
    return f"""name: one
seed: 7
trials_per_object: 1
robot:
  description: {ROOT / 'descriptions' / 'pneunet3.yaml'}
  overrides: {overrides}
objects:
  - {{object: dwarf}}
logging: {{mcap_trials: 0}}
"""


def _sweep_file(tmp_path: Path, parameters: str, overrides: str = "{}") -> Path:
    (tmp_path / "one.yaml").write_text(_scenario(overrides))
    path = tmp_path / "sweep.yaml"
    path.write_text("name: s\nscenario: one.yaml\nparameters:\n" + parameters)
    return path


def _refused(path: Path) -> str:
    with pytest.raises(SoftsimError) as raised:
        load_sweep(path)
    return str(raised.value)


def test_the_same_path_twice_is_refused_at_the_second(tmp_path):
    path = _sweep_file(tmp_path, "  - {path: task.pressure_pa, values: [40000]}\n"
                                 "  - {path: task.pressure_pa, values: [50000]}\n")
    assert _refused(path) == (f"{path}:5:12: parameters[1].path: 'task.pressure_pa' overlaps parameters[0] "
                              "('task.pressure_pa'): both set the same field, the last value would win")


def test_a_field_inside_a_swept_field_is_refused(tmp_path):
    path = _sweep_file(tmp_path, "  - {path: world.box.position_m, values: [[0.4, 0.0, 0.005]]}\n"
                                 "  - {path: 'world.box.position_m[0]', values: [0.41]}\n")
    assert "parameters[1].path: 'world.box.position_m[0]' overlaps parameters[0]" in _refused(path)


@pytest.mark.parametrize("column", ["success_rate", "ci_low", "trials", "outcome"])
def test_a_column_named_like_one_of_the_sweep_s_tables_is_refused(tmp_path, column):
    """summary.csv's own success_rate overwrote the swept value in its column."""
    path = _sweep_file(tmp_path, f"  - {{path: task.pressure_pa, column: {column}, values: [30000]}}\n")
    assert f"column {column!r} is a column of the sweep's tables already" in _refused(path)


def test_a_value_given_twice_is_refused_at_the_second(tmp_path):
    path = _sweep_file(tmp_path, "  - {path: task.pressure_pa, values: [30000, 40000, 30000]}\n")
    assert _refused(path).startswith(f"{path}:4:")
    assert "parameters[0].values[2]: 30000 is given twice" in _refused(path)


def test_one_column_name_twice_is_refused(tmp_path):
    path = _sweep_file(tmp_path, "  - {path: task.pressure_pa, column: x, values: [40000]}\n"
                                 "  - {path: 'objects[0].friction', column: x, values: [0.5]}\n")
    assert _refused(path).startswith(f"{path}:5:43: parameters[1].column: parameters[0] has the column 'x' too")


@pytest.mark.parametrize("override, swept, values", [
    ("{segments: 10}", "description.gripper.fingers.template.segments", "[3, 5]"),
    ("{dofs: [bend]}", "description.gripper.fingers.template.dofs", "[[bend], [bend, twist]]"),
    ("{finger_radius_m: 0.05}", "description.gripper.fingers.radius_m", "[0.04, 0.045]"),
    ("{palm_radius_m: 0.06}", "description.gripper.palm.radius_m", "[0.055, 0.06]"),
    ("{segments: 10}", "description.gripper.fingers.template", "[{segments: 3}]"),  # around the overridden field
])
def test_a_description_field_the_scenario_overrides_is_refused(tmp_path, override, swept, values):
    name = override[1:].split(":")[0]
    path = _sweep_file(tmp_path, f"  - path: {swept}\n    values: {values}\n", overrides=override)
    assert _refused(path).startswith(f"{path}:4:11: parameters[0].path: the scenario's robot.overrides.{name} (")
    assert f"replaces {swept!r}, so sweeping it changes nothing" in _refused(path)


def test_a_swept_override_shadows_the_description_field_at_its_points(tmp_path):
    path = _sweep_file(tmp_path, "  - {path: robot.overrides.segments, values: [10]}\n"
                                 "  - {path: description.gripper.fingers.template.segments, values: [3]}\n")
    assert "parameters[1].path: the scenario's robot.overrides.segments (10) replaces" in _refused(path)


@pytest.mark.parametrize("range_text, points", [
    ("{start: 15000, stop: 55000, step: 1}", 40001),
    ("{start: 15000, stop: 1.0e9, step: 1}", 999985001),
    ("{start: 0, stop: 1, num: 1000000000000}", 1000000000000),
])
def test_too_many_points_are_refused_at_once(tmp_path, range_text, points):
    path = _sweep_file(tmp_path, f"  - path: task.pressure_pa\n    range: {range_text}\n")
    started = time.monotonic()
    message = _refused(path)
    assert time.monotonic() - started < 5.0  # counted, not expanded nor checked
    assert message == (f"{path}:5:12: parameters[0].range: the sweep would have {points} points; at most 10000 "
                       "are allowed: take a coarser step or fewer values")


def test_a_grid_of_too_many_points_names_its_shape(tmp_path):
    path = _sweep_file(tmp_path, "  - {path: task.pressure_pa, range: {start: 1, stop: 200, step: 1}}\n"
                                 "  - {path: 'objects[0].friction', range: {start: 0.1, stop: 1, num: 60}}\n")
    assert f"{path}:4:37: parameters[0].range: the sweep would have 12000 points (200 x 60)" in _refused(path)


def test_a_step_too_small_for_the_span_is_refused(tmp_path):
    path = _sweep_file(tmp_path, "  - {path: task.pressure_pa, range: {start: -1.0e308, stop: 1.0e308, step: 1}}\n")
    assert "parameters[0].range: stepping 1 from -1e+308 to 1e+308 gives too many values" in _refused(path)


def test_a_point_pressure_above_the_channels_maximum_is_refused_at_its_value(tmp_path):
    path = _sweep_file(tmp_path, "  - {path: task.pressure_pa, values: [40000, 70000]}\n")
    assert _refused(path) == (f"{path}:4:46: task.pressure_pa: 70000 Pa (73500 Pa with its noise) is above the "
                              "maximum of the description's channel 'ch0' (max_pressure_pa 60000 Pa), which would clamp it")


@pytest.fixture
def sweep(tmp_path):
    return load_sweep(_sweep_file(tmp_path, "  - {path: task.pressure_pa, values: [45000]}\n"))


def _resume(sweep, out: Path) -> str:
    """The error of ``run_sweep(..., resume=True)``; the folder is left as it was."""
    before = {p.name: p.read_text() for p in out.iterdir()}
    with LocalExecutor(1) as executor, pytest.raises(SoftsimError) as raised:
        run_sweep(sweep, out, executor, resume=True, progress=False)
    assert {p.name: p.read_text() for p in out.iterdir()} == before
    return str(raised.value)


def _sweep_folder(sweep, out: Path, row_object: str = "dwarf") -> Path:
    """A folder as the sweep leaves it after one finished trial (its row made up)."""
    spec = expand_trials(sweep.tasks[0].scenario)[0]
    row = {name: "" for name in trial_columns(sweep)}
    row.update(point="0", trial="0", object=row_object, seed=str(spec.seed), outcome="success", attempts="1")
    row.update(zip(sweep.columns, map(value_text, sweep.points[0].values)))
    out.mkdir()
    (out / "sweep.yaml").write_text(sweep_record(sweep))
    (out / "trials.csv").write_text(csv_text(trial_columns(sweep), [row]))
    return out


def test_resume_refuses_rows_without_their_sweep_file(sweep, tmp_path):
    out = _sweep_folder(sweep, tmp_path / "out")
    (out / "sweep.yaml").unlink()
    assert _resume(sweep, out) == (f"{out / 'sweep.yaml'}: --resume: sweep.yaml is missing, so nothing says which "
                                   "input the rows of trials.csv came from: resume only a folder as it was written, "
                                   "or use another --out")


def test_resume_refuses_a_row_this_sweep_would_not_have_produced(sweep, tmp_path):
    out = _sweep_folder(sweep, tmp_path / "out", row_object="tap")
    assert "the row of point 0 trial 0 has object 'tap' where this input's has object 'dwarf'" in _resume(sweep, out)


def test_sweep_refuses_a_run_folder_plainly(sweep, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "scenario.yaml").write_text("name: any\n")
    (out / "trials.csv").write_text("trial,object\n0,dwarf\n")
    assert _resume(sweep, out) == (f"{out / 'scenario.yaml'}: --out: this folder holds a run's results, not a "
                                   "sweep's: use another --out")


def test_cli_sweep_into_a_run_folder_exits_2(tmp_path):
    path = _sweep_file(tmp_path, "  - {path: task.pressure_pa, values: [45000]}\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "scenario.yaml").write_text("name: any\n")
    result = CliRunner().invoke(cli, ["sweep", str(path), "--out", str(out), "--resume", "--workers", "1",
                                      "--no-progress"])
    assert result.exit_code == 2, result.output
    assert result.output.strip().splitlines()[-1] == (
        f"error: {out / 'scenario.yaml'}: --out: this folder holds a run's results, not a sweep's: use another --out")
    assert sorted(p.name for p in out.iterdir()) == ["scenario.yaml"]


def test_a_sweep_over_a_xacro_description_is_refused_plainly(tmp_path):
    path = _sweep_file(tmp_path, "  - {path: task.pressure_pa, values: [40000]}\n")
    scenario = tmp_path / "one.yaml"
    scenario.write_text(scenario.read_text().replace("pneunet3.yaml", "pneunet3.urdf.xacro"))
    message = _refused(path)
    assert message.startswith(f"{path}:2:") and "scenario: a sweep needs a YAML description" in message
    assert "pneunet3.urdf.xacro" in message


def test_a_scenario_check_broken_by_a_description_value_is_located_at_that_value(tmp_path):
    """The task's 45 kPa passes a channel maximum the sweep lowers to 30 kPa: the error is at the
    swept value (line 4), where it was at the file's first character."""
    path = _sweep_file(tmp_path, "  - {path: 'description.actuation.channels[0].max_pressure_pa', values: [30000]}\n")
    message = _refused(path)
    assert message.startswith(f"{path}:4:") and "above the maximum" in message
