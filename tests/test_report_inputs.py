"""softsim report on folders a real user leaves: earlier reports, bad logs, baselines of either
kind, repeated rows, bench folders with other tables, short logs; and how the text names things."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import pybullet as p
import pytest
from click.testing import CliRunner

from softsim.cli.main import cli
from softsim.errors import SoftsimError
from softsim.log.mcap_log import McapTrialLogger
from softsim.report import document
from softsim.report.document import REPORT_FILES, build_report
from softsim.report.results import read_results
from test_log_mcap import build_scene, drive
from test_report import write_trials

ROOT = Path(__file__).resolve().parents[1]
DIVERGED_ROW = ("euler,0.004166666666666667,1,10,nan,nan,nan,nan,nan,nan,nan,"
                "diverged: joint speed 1.21e+05 past the bound 1000,False\n")
TRADEOFF_CSV = ("integrator,dt_s,substeps,segments,statics_error_percent_L,frequency_error_percent,"
                "damping_ratio_error,contact_force_error_percent,penetration_m,worst_error_percent,"
                "wall_s_per_sim_s,status,pareto\n"
                "scaled,0.004166666666666667,1,10,0.08,-62.8,0.0002,0.1,1e-05,62.8,0.014,ok,True\n"
                "rk4,0.004166666666666667,1,10,0.08,-0.2,0.0002,0.1,1e-05,0.2,1.2,ok,True\n" + DIVERGED_ROW)


class LoggedAs(McapTrialLogger):
    """A trial logger that records the trial number it is given (the test scene's driver says 0)."""

    def __init__(self, path: Path, trial: int, sample_period_s: float):
        super().__init__(path, sample_period_s=sample_period_s)
        self.trial = trial

    def on_start(self, info, scene):
        super().on_start(dataclasses.replace(info, trial=self.trial), scene)


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> dict[str, bytes]:
    """A good log of trial 3 (a few samples) and a diverged trial 4 that logged one sample."""
    folder = tmp_path_factory.mktemp("logs")
    scene = build_scene(folder)
    try:
        good = LoggedAs(folder / "3.mcap", 3, sample_period_s=1.0 / 30.0)
        drive(scene, good, steps=60)
        short = LoggedAs(folder / "4.mcap", 4, sample_period_s=0.0)
        drive(scene, short, steps=60, fail_at_step=0)  # diverged at once: the sample of its start alone
    finally:
        p.disconnect(scene.client)
    return {name: (folder / f"{name}.mcap").read_bytes() for name in ("3", "4")}


def logged_folder(tmp_path: Path, logs: dict[str, bytes], **contents: bytes) -> Path:
    """A results folder with ``logs/<name>.mcap`` holding ``contents``."""
    results = write_trials(tmp_path / "r", {"dwarf": ["success"] * 5})
    (results / "logs").mkdir()
    for name, data in contents.items():
        (results / "logs" / f"{name}.mcap").write_bytes(data)
    return results


def flipped(data: bytes) -> bytes:
    """``data`` with 4 kB in its middle inverted, as a bad disk or copy leaves it."""
    middle = len(data) // 2
    return data[:middle] + bytes(b ^ 0xFF for b in data[middle:middle + 4096]) + data[middle + 4096:]


def report_text(results: Path, **options) -> str:
    options = {"bench_dir": results / "no-bench", "snapshots": False, "markdown": True, **options}
    return build_report(results, **options).markdown.read_text()


# --- 1. a report leaves exactly its own files --------------------------------------------------

def test_a_report_removes_the_report_files_of_an_earlier_run_it_does_not_write(tmp_path):
    results = write_trials(tmp_path / "r", {"dwarf": ["success"]})
    for name in (*REPORT_FILES, "report_notes.png", "notes.md"):  # an earlier run with --markdown --gif ...
        (results / name).write_bytes(b"old")
    files = build_report(results, bench_dir=tmp_path / "none", snapshots=False)  # no --markdown, no log
    written = {files.html.name, *(path.name for path in files.images)}
    assert written == {"report.html", "report_success.png", "report_outcomes.png", "report_calibration.png"}
    assert {name for name in REPORT_FILES if (results / name).exists()} == written
    assert (results / "report_notes.png").read_bytes() == b"old" and (results / "notes.md").exists()


# --- 2. a log the report cannot read is stated, not fatal --------------------------------------

def test_trial_n_looks_only_at_its_own_log(tmp_path, logs):
    results = logged_folder(tmp_path, logs, **{"0": b"", "3": logs["3"]})
    text = report_text(results, trial=3)
    assert "Trial 3 (dwarf" in text and "read back from logs/3.mcap" in text
    assert "0.mcap" not in text


def test_without_trial_the_first_readable_log_is_shown_and_the_unreadable_ones_named(tmp_path, logs):
    results = logged_folder(tmp_path, logs, **{"0": b"", "1": flipped(logs["3"]), "3": logs["3"]})
    result = CliRunner().invoke(cli, ["report", str(results), "--no-snapshots", "--markdown",
                                      "--bench", str(tmp_path / "none")])
    assert result.exit_code == 0, result.output
    text = (results / "report.md").read_text()
    assert "Unreadable, left out: logs/0.mcap: not an MCAP file" in text and "; logs/1.mcap: " in text
    assert "read back from logs/3.mcap" in text and (results / "report_inner_force.png").is_file()


def test_a_trial_whose_log_is_damaged_is_stated_in_both_sections(tmp_path, logs):
    results = logged_folder(tmp_path, logs, **{"1": flipped(logs["3"]), "3": logs["3"]})
    (results / "scenario.yaml").write_text((ROOT / "scenarios" / "quick.yaml").read_text().replace(
        "../descriptions/pneunet3.yaml", str(ROOT / "descriptions" / "pneunet3.yaml")))
    result = CliRunner().invoke(cli, ["report", str(results), "--trial", "1", "--markdown",
                                      "--bench", str(tmp_path / "none")])
    assert result.exit_code == 0 and "Traceback" not in result.output, result.output
    inner, snapshots = (results / "report.md").read_text().split("## Snapshots")
    assert "logs/1.mcap: " in inner and "No readable trial log." in inner
    assert "logs/1.mcap: " in snapshots and "Needs a readable trial log" in snapshots
    assert not (results / "report_inner_force.png").exists()


def test_a_log_with_bytes_flipped_mid_file_is_stated(tmp_path, logs):
    """Flipped bytes gave a traceback through protobuf's DecodeError; the reader now finds them
    (CRCs) and the report names the log and what is wrong."""
    results = logged_folder(tmp_path, logs, **{"3": logs["3"]})
    log = results / "logs" / "3.mcap"
    data = bytearray(log.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 64] = bytes(b ^ 0xFF for b in data[middle:middle + 64])
    log.write_bytes(bytes(data))
    text = report_text(results)
    assert "logs/3.mcap: " in text and "Traceback" not in text


# --- 3. each success column is named by what its folder ran ------------------------------------

def scenario_folder(folder: Path, outcomes: dict[str, list[str]], integrator: str | None) -> Path:
    """A results folder whose scenario.yaml is quick.yaml with ``robot.integrator`` (none: no file)."""
    write_trials(folder, outcomes)
    if integrator is not None:
        rigid = "\n  overrides: {segments: 1, joint_placement: ends}" if integrator == "rigid" else ""
        text = (ROOT / "scenarios" / "quick.yaml").read_text().replace(
            "  description: ../descriptions/pneunet3.yaml",
            f"  description: {ROOT / 'descriptions' / 'pneunet3.yaml'}\n  integrator: {integrator}{rigid}")
        (folder / "scenario.yaml").write_text(text)
    return folder


@pytest.mark.parametrize("dir_integrator, baseline_integrator, columns", [
    ("rigid", "scaled", ["rigid", "soft (scaled)"]),             # the rigid folder reported, a soft baseline
    ("scaled", "rk4", ["soft (scaled)", "soft (rk4)"]),          # --baseline at another soft run
    ("scaled", "scaled", ["soft (scaled)", "soft (scaled) baseline"]),
    (None, None, ["run", "other"]),                               # no scenario.yaml: the folders' names
])
def test_success_columns_are_named_by_each_folders_integrator(tmp_path, dir_integrator, baseline_integrator, columns):
    results = scenario_folder(tmp_path / "run", {"dwarf": ["success"]}, dir_integrator)
    baseline = scenario_folder(tmp_path / "other", {"dwarf": ["missed"]}, baseline_integrator)
    text = report_text(results, baseline_dir=baseline)
    header = next(line for line in text.splitlines() if line.startswith("| object |"))
    assert header == "| object | " + " | ".join(f"{c} successes / trials | {c} rate (95 % CI)" for c in columns) + " |"


# --- 4. a trial with two rows is a damaged folder ----------------------------------------------

@pytest.mark.parametrize("extra", ["1,dwarf,1,dropped,test\n", "0,dwarf,0,success,test\n"])  # other or same cells
def test_a_second_row_of_a_trial_is_refused_at_its_line(tmp_path, extra):
    results = write_trials(tmp_path / "r", {"dwarf": ["success", "dropped"]})
    with open(results / "trials.csv", "a") as table:
        table.write(extra)
    result = CliRunner().invoke(cli, ["report", str(results), "--no-snapshots", "--bench", str(tmp_path / "none")])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert "trials.csv:4:1: trial: a second row of trial " in result.output and "first is at line" in result.output
    assert not (results / "report.html").exists()


def test_a_sweeps_trials_are_told_apart_by_point_and_trial(tmp_path):
    (tmp_path / "trials.csv").write_text("point,trial,object,seed,outcome\n0,0,dwarf,1,success\n1,0,dwarf,1,missed\n")
    assert len(read_results(tmp_path).trials) == 2
    with open(tmp_path / "trials.csv", "a") as table:
        table.write("1,0,dwarf,1,missed\n")
    with pytest.raises(SoftsimError, match=r"trials.csv:4:1: trial: a second row of point 1 trial 0 .*line 3"):
        read_results(tmp_path)


# --- 5. the bench folder: only the tables the report plots, a damaged one stated --------------

def test_the_report_reads_only_its_bench_tables_and_states_a_damaged_one(tmp_path):
    results = write_trials(tmp_path / "run", {"dwarf": ["success"]})
    bench = tmp_path / "bench"
    bench.mkdir()
    (bench / "notes.csv").write_text("x,y\n1,2,3\n")                   # not the report's: not read
    (bench / "tradeoff.csv").write_text(TRADEOFF_CSV)
    (bench / "peers.csv").write_text("peer,real_time_factor\nMuJoCo,500,7\n")  # the report's, damaged
    text = report_text(results, bench_dir=bench)
    assert "From ../bench: tradeoff.csv." in text
    assert "Not read, damaged: ../bench/peers.csv:2:1: this row's cells do not match" in text
    assert "notes.csv" not in text and (results / "report_tradeoff.png").is_file()


# --- 6. nothing left out silently --------------------------------------------------------------

def test_the_baselines_outcomes_are_shown_beside_the_folders(tmp_path):
    results = write_trials(tmp_path / "soft", {"dwarf": ["success", "success"]})
    write_trials(results / "rigid", {"dwarf": ["missed", "missed"]})
    text = report_text(results)
    assert "| dwarf | soft | 2 | 0 | 0 | 0 | 0 | 0 |" in text and "| dwarf | rigid | 0 | 0 | 2 | 0 | 0 | 0 |" in text


def test_outcome_figure_draws_a_hatched_bar_per_baseline():
    from softsim.report.figures import outcome_figure

    figure = outcome_figure({"soft (scaled)": {"dwarf": {"success": 2}}, "rigid": {"dwarf": {"missed": 2}}})
    axes = figure.get_axes()[0]
    assert [bar.get_hatch() or "" for bar in axes.patches] == ["", "//"]
    assert [t.get_text() for t in axes.get_legend().get_texts()] == ["success", "missed", "soft (scaled)", "rigid"]


def test_rows_the_tradeoff_panel_cannot_plot_are_counted_and_named(tmp_path):
    results = write_trials(tmp_path / "run", {"dwarf": ["success"]})
    (tmp_path / "bench").mkdir()
    (tmp_path / "bench" / "tradeoff.csv").write_text(TRADEOFF_CSV + DIVERGED_ROW.replace(",1,10,", ",12,10,"))
    text = report_text(results, bench_dir=tmp_path / "bench")
    assert ("tradeoff.csv: 2 rows not plotted: euler 1/240 s, 10 seg (diverged: joint speed 1.21e+05 past the "
            "bound 1000); euler 1/240 s x12, 10 seg (diverged: joint speed 1.21e+05 past the bound 1000).") in text


# --- 7. paths from the report's folder, the map's parameters named -----------------------------

def test_paths_are_named_from_the_reports_folder_and_map_parameters_by_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    results = write_trials(tmp_path / "a" / "r", {"dwarf": ["success"]})
    write_trials(results / "rigid", {"dwarf": ["dropped"]})
    text = report_text(results, bench_dir=tmp_path / "a" / "bench")
    assert "counted: r from trials.csv, baseline rigid from rigid/trials.csv." in text
    assert "columns in ../bench (run softsim bench)" in text
    assert ("Map saturating, theta = theta_max (1 - exp(-P / p_0)) (theta in rad, P in Pa): "
            "theta_max = 3.53861 rad, p_0 = 38858.3 Pa") in text


def test_a_polynomial_maps_coefficients_are_named_with_their_units():
    from softsim.physics.bending_map import BendingMap

    text = document._map_text(BendingMap("poly2", (1e-5, 2e-10)))
    assert text.endswith("c_1 = 1e-05 rad/Pa, c_2 = 2e-10 rad/Pa^2")


# --- 8. a log too short to plot ----------------------------------------------------------------

def test_a_log_of_one_sample_is_stated_and_not_plotted(tmp_path, logs):
    results = logged_folder(tmp_path, logs, **{"4": logs["4"]})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib warned of identical xlims on the empty plot
        text = report_text(results)
    assert ("Trial 4 (dwarf, seed 7, outcome diverged): logs/4.mcap holds 1 joint sample, too few to plot "
            "over time.") in text
    assert "inner force over time" not in text and not (results / "report_inner_force.png").exists()


def test_paths_beside_the_report_are_relative_and_far_ones_absolute(tmp_path):
    folder = tmp_path / "runs" / "default"
    assert document._shown(folder / "trials.csv", folder) == "trials.csv"
    assert document._shown(tmp_path / "runs" / "bench", folder) == "../bench"
    assert document._shown(tmp_path / "descriptions" / "d.yaml", folder) == str(tmp_path / "descriptions" / "d.yaml")


def test_calibration_data_is_looked_for_beside_the_calibration_before_the_working_folder(tmp_path, monkeypatch):
    """A report run from another checkout read that checkout's data CSV for this calibration."""
    here, elsewhere = tmp_path / "cal", tmp_path / "cwd"
    for folder in (here / "data", elsewhere / "data"):
        folder.mkdir(parents=True)
        (folder / "points.csv").write_text("pressure_pa,tip_angle_rad\n")
    monkeypatch.chdir(elsewhere)
    assert document._calibration_data(here / "fit.yaml", "data/points.csv") == here / "data" / "points.csv"
    assert document._calibration_data(here / "fit.yaml", "gone/points.csv") is None
