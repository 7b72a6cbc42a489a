"""The finger benches from the command line: machine-readable output, files, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from softsim.cli.main import cli

ROOT = Path(__file__).resolve().parents[1]
DESCRIPTION = str(ROOT / "descriptions" / "pneunet3.yaml")


def test_deflection_json_is_exactly_one_object_on_stdout(tmp_path):
    """Run as a user would: stdout must parse as JSON even though pybullet prints from C."""
    completed = subprocess.run(
        [sys.executable, "-m", "softsim.cli.main", "bench", "deflection", DESCRIPTION,
         "--tip-force", "0.5", "--json", "--out", str(tmp_path)],
        capture_output=True, text=True, check=True, cwd=ROOT,
    )
    record = json.loads(completed.stdout)
    for key in ("tip_position_m", "tip_angle_rad", "length_m", "EI_Nm2", "alpha",
                "settle_time_s", "wall_s"):
        assert key in record
    assert record["alpha"] == pytest.approx(0.5 * 0.1**2 / record["EI_Nm2"])
    assert len(record["tip_position_m"]) == 3
    assert (tmp_path / "deflection.csv").is_file() and (tmp_path / "deflection.png").is_file()


def test_pressure_deflection_prints_a_table(tmp_path):
    result = CliRunner().invoke(cli, ["bench", "deflection", DESCRIPTION, "--pressure", "20000",
                                      "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "tip_error_percent_L" in result.output


@pytest.mark.parametrize(
    "arguments, field",
    [
        (["deflection", DESCRIPTION, "--pressure", "-5"], "--pressure"),
        (["deflection", DESCRIPTION, "--tip-force", "1", "--dt", "0"], "--dt"),
        (["deflection", DESCRIPTION, "--tip-force", "1", "--segments", "0"], "--segments"),
        (["deflection", DESCRIPTION, "--tip-force", "1", "--segments", "1000"], "--segments: must be <= 100"),
        (["deflection", DESCRIPTION, "--tip-force", "1", "--substeps", "0"], "substeps"),
        (["deflection", DESCRIPTION, "--tip-force", "1", "--finger", "7"], "--finger: finger 7 does not exist"),
        (["deflection", DESCRIPTION, "--pressure", "1e9"], "--pressure: 1e+09 Pa is above"),
        (["deflection", DESCRIPTION, "--tip-force", "0.01", "--dt", "1e-6"], "--dt: 40 s at 1e-06 s"),
        (["frequency", DESCRIPTION, "--duration", "1e9"], "is 2.4e+11 pybullet steps"),
        (["deflection", DESCRIPTION], "--tip-force"),
        (["deflection", DESCRIPTION, "--tip-force", "nan"], "--tip-force"),
        (["frequency", DESCRIPTION, "--duration", "-1"], "--duration"),
        (["frequency", DESCRIPTION, "--damping-ratio", "-0.1"], "--damping-ratio"),
        (["stability", DESCRIPTION, "--duration", "0"], "--duration"),
        (["tradeoff", DESCRIPTION, "--no-finger"], "--no-finger"),
        (["tradeoff", "--task", str(ROOT / "scenarios" / "quick.yaml")], "DESCRIPTION: the finger trade-off needs"),
        (["tradeoff", DESCRIPTION, "--task", str(ROOT / "README.md")], "document"),
        (["deflection", str(ROOT / "descriptions" / "pneunet3.urdf.xacro"), "--tip-force", "1"],
         "build their stand from a YAML description"),
    ],
)
def test_bad_bench_input_is_a_clear_error(tmp_path, arguments, field):
    result = CliRunner().invoke(cli, ["bench", *arguments[:1], *arguments[1:],
                                      "--out", str(tmp_path)])
    assert result.exit_code == 2, result.output
    assert field in result.output
    assert "Traceback" not in result.output and len(result.output.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir()), "nothing is written on bad input"


def test_a_finger_without_a_bend_dof_is_refused_by_the_finger_benches(tmp_path):
    (tmp_path / "calibration").symlink_to(ROOT / "descriptions" / "calibration")
    twist = tmp_path / "twist.yaml"
    twist.write_text((ROOT / "descriptions" / "pneunet3.yaml").read_text().replace("dofs: [bend]", "dofs: [twist]"))
    for bench in (["deflection", "--tip-force", "0.1"], ["frequency"]):
        result = CliRunner().invoke(cli, ["bench", bench[0], str(twist), *bench[1:], "--out", str(tmp_path / "out")])
        assert result.exit_code == 2 and "has no bend DOF (dofs: twist)" in result.stderr, result.output


def test_an_out_folder_that_cannot_be_made_is_refused_before_the_bench_runs(tmp_path):
    (tmp_path / "afile").write_text("")
    result = CliRunner().invoke(cli, ["bench", "deflection", DESCRIPTION, "--tip-force", "1",
                                      "--out", str(tmp_path / "afile" / "sub")])
    assert result.exit_code == 2 and "afile is a file" in result.stderr


@pytest.mark.parametrize("bench", ["deflection", "frequency"])
def test_a_bench_that_diverges_says_how_when_and_where_without_a_traceback(tmp_path, bench):
    """euler at 1/240 s (the explicit baseline) blows up within steps: the guard's reason is
    the one line on stderr, stdout stays empty for --json, nothing is written."""
    load = ["--tip-force", "0.5"] if bench == "deflection" else []
    completed = subprocess.run(
        [sys.executable, "-m", "softsim.cli.main", "bench", bench, DESCRIPTION, *load,
         "--integrator", "euler", "--json", "--out", str(tmp_path / "out")],
        capture_output=True, text=True, cwd=ROOT)
    assert completed.returncode == 2
    assert completed.stdout == ""
    lines = completed.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: the simulation diverged: joint speed"), lines
    assert "joint f0_s" in lines[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("arguments, message", [
    (["frequency", DESCRIPTION, "--duration", "0.05"], "--duration: the tip did not cross its mean twice"),
    (["frequency", DESCRIPTION, "--damping-ratio", "5"], "--damping-ratio: the tip did not cross its mean twice"),
    (["deflection", DESCRIPTION, "--pressure", "1e9"], "above the channel's maximum of 60000 Pa"),
])
def test_a_bench_that_cannot_measure_what_was_asked_says_why(tmp_path, arguments, message):
    result = CliRunner().invoke(cli, ["bench", *arguments, "--json", "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert not (tmp_path / "out").exists()


def undamped_description(folder: Path) -> str:
    """pneunet3 with undamped fingers (which never come to rest) and its map inline."""
    text = (ROOT / "descriptions" / "pneunet3.yaml").read_text()
    text = text.replace("ratio: 0.1", "ratio: 0.0").replace(
        "{file: calibration/pneunet_default.yaml}", "{model: poly1, parameters: [5.0e-5]}")
    path = folder / "undamped.yaml"
    path.write_text(text)
    return str(path)


def test_deflection_that_never_settles_warns_and_still_reports(tmp_path):
    completed = subprocess.run(
        [sys.executable, "-m", "softsim.cli.main", "bench", "deflection",
         undamped_description(tmp_path), "--tip-force", "0.5", "--json",
         "--out", str(tmp_path / "out")],
        capture_output=True, text=True, cwd=ROOT)
    assert completed.returncode == 0, completed.stderr
    record = json.loads(completed.stdout)
    assert record["settle_time_s"] is None and record["max_time_s"] == 40.0
    warnings = [line for line in completed.stderr.splitlines() if "warning" in line]
    assert warnings == ["warning: the finger did not come to rest within the 40 s time limit; the "
                        "tip shown is where it was then, not its rest position"]


def test_deflection_that_settles_gives_no_warning(tmp_path):
    result = CliRunner().invoke(cli, ["bench", "deflection", DESCRIPTION, "--tip-force", "0.5",
                                      "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "warning" not in result.stderr


@pytest.mark.parametrize("bench", [["deflection", "--tip-force", "1"], ["frequency"]])
def test_finger_benches_name_substeps_as_their_option(tmp_path, bench):
    result = CliRunner().invoke(cli, ["bench", bench[0], DESCRIPTION, *bench[1:], "--substeps", "0",
                                      "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert result.stderr.strip() == "error: <command line>: --substeps: must be >= 1"


def test_finger_benches_name_the_yaml_twin_of_a_xacro_description(tmp_path):
    xacro = str(Path(DESCRIPTION).with_name("pneunet3.urdf.xacro"))
    result = CliRunner().invoke(cli, ["bench", "frequency", xacro, "--out", str(tmp_path)])
    assert result.exit_code == 2 and "(descriptions/pneunet3.yaml is there)" in result.stderr.replace(
        str(Path(DESCRIPTION).parent.parent) + "/", "")


def test_deflection_help_says_it_needs_the_yaml_description():
    result = CliRunner().invoke(cli, ["bench", "deflection", "--help"])
    assert result.exit_code == 0
    text = " ".join(result.output.split())
    assert "a .urdf or .urdf.xacro is refused; give its YAML twin" in text
    assert "descriptions/pneunet3.yaml for descriptions/pneunet3.urdf.xacro" in text


def test_json_output_has_no_nan():
    from softsim.cli.bench import _json_safe

    record = {"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -float("inf")}, "e": "x", "f": 2}
    assert json.loads(json.dumps(_json_safe(record), allow_nan=False)) == {
        "a": None, "b": [1.0, None], "c": {"d": None}, "e": "x", "f": 2}


def test_missing_description_is_a_clear_error(tmp_path):
    result = CliRunner().invoke(cli, ["bench", "deflection", str(tmp_path / "none.yaml"),
                                      "--tip-force", "1", "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "none.yaml" in result.output and "Traceback" not in result.output


def test_unknown_integrator_is_refused(tmp_path):
    result = CliRunner().invoke(cli, ["bench", "frequency", DESCRIPTION, "--integrator", "verlet"])
    assert result.exit_code == 2
    assert "verlet" in result.output


def test_bench_csv_writes_numpy_floats_as_plain_numbers(tmp_path):
    import numpy as np

    from softsim.bench.outputs import write_csv

    path = write_csv(tmp_path / "x.csv", [{"error_percent": np.float64(-2.5), "n": np.int64(3)}])
    assert path.read_text() == "error_percent,n\n-2.5,3\n"


def test_task_tradeoff_row_says_outcomes_accuracy_and_cost():
    """One setting of the task trade-off on the quick scenario: the row names the setting, counts
    the outcomes, and gives the successes' median slip and place error and the real-time factor."""
    from softsim.bench.tradeoff import TaskSetting, task_tradeoff
    from softsim.task.scenario import load_scenario

    setting = TaskSetting("scaled", 1 / 200, 1, 5, friction_anchor=False)
    (row,) = task_tradeoff(load_scenario(ROOT / "scenarios" / "quick.yaml"), 1, settings=[setting])
    assert (row.integrator, row.dt_s, row.substeps, row.solver_iterations, row.friction_anchor, row.trials) == (
        "scaled", 1 / 200, 1, 5, False, 5)
    assert f"success {row.successes}" in row.outcomes and row.successes >= 1
    assert 0 <= row.median_slip_m < 0.05 and 0 <= row.median_place_error_m < 0.2
    assert row.real_time_factor > 0


@pytest.mark.parametrize("tip_m, to_scale", [(0.03, True), (6e-5, False)])
def test_a_deflection_figure_is_to_scale_unless_the_deflection_would_be_a_flat_line(tip_m, to_scale):
    from softsim.bench.figures import deflection_figure
    from softsim.bench.measurements import Deflection

    shape = tuple((x, tip_m * (x / 0.1) ** 2) for x in np.linspace(0.0, 0.1, 11))
    result = Deflection(tip_position_m=(0.1, tip_m, 0.0), tip_angle_rad=0.0, length_m=0.1, EI_Nm2=5e-3, alpha=0.1,
                        tip_force_n=0.05, pressure_pa=0.0, reference_tip_m=(0.1, tip_m), reference_tip_angle_rad=0.0,
                        tip_error_m=1e-9, shape_m=shape, reference_shape_m=shape, settle_time_s=1.0, max_time_s=10.0,
                        wall_s=0.1, integrator="scaled", dt_s=1 / 240, substeps=1, segments=10)
    axes = deflection_figure(result).axes[0]
    low, high = axes.get_ylim()
    assert (axes.get_aspect() == 1.0) == to_scale
    assert high - low < 2 * tip_m * 1e3  # the curve fills the height either way (mm)
    assert "1e-06 mm" in axes.get_title()  # a tiny error is not rounded to 0.000
