"""Batches: trial seeds, the Wilson interval, identical tables for 1 or 2 workers, kill and resume."""

from __future__ import annotations

import csv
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
from softsim.task.batch import expand_trials, run_batch, wilson_interval
from softsim.task.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
QUICK = ROOT / "scenarios" / "quick.yaml"


@pytest.fixture(scope="module")
def quick():
    return load_scenario(QUICK)


def _table(path: Path, drop=("wall_time_s", "median_wall_time_s")) -> list[list[str]]:
    """A CSV's cells without the wall-clock columns."""
    if path.suffix != ".csv":
        return [[line] for line in path.read_text().splitlines()]
    lines = list(csv.reader(io.StringIO(path.read_text())))
    keep = [i for i, name in enumerate(lines[0]) if name not in drop]
    return [[cells[i] for i in keep] for cells in lines]


def test_trial_seeds_come_from_scenario_seed_and_index(quick):
    specs = expand_trials(quick, trials=4)
    assert [s.trial for s in specs] == list(range(20))
    assert [s.object_name for s in specs[:5]] == list(quick.object_labels)
    assert len({s.seed for s in specs}) == 20
    assert expand_trials(quick, trials=4) == specs
    assert expand_trials(quick, trials=2) == specs[:10]  # a trial's seed does not depend on the count
    assert expand_trials(quick, trials=4, seed=8)[0].seed != specs[0].seed


def test_wilson_interval():
    low, high = wilson_interval(9, 10)
    assert low == pytest.approx(0.5958, abs=1e-4) and high == pytest.approx(0.9821, abs=1e-4)
    assert wilson_interval(20, 20)[0] == pytest.approx(0.8389, abs=1e-4)
    assert wilson_interval(0, 5)[0] == 0.0


@pytest.fixture(scope="module")
def reference(quick, tmp_path_factory):
    """An uninterrupted one-worker batch of 10 trials."""
    out = tmp_path_factory.mktemp("reference")
    run_batch(quick, out, workers=1, trials=2, progress=False)
    return out


def test_two_workers_write_the_same_tables(quick, reference, tmp_path):
    run_batch(quick, tmp_path, workers=2, trials=2, progress=False)
    for name in ("trials.csv", "summary.csv", "scenario.yaml"):
        assert _table(tmp_path / name) == _table(reference / name), name
    assert len((tmp_path / "trials.csv").read_text().splitlines()) == 11


def test_scenario_copy_names_its_files_relative_to_the_results_and_loads_as_run(quick, reference):
    from softsim.task.scenario import dump_scenario, with_overrides

    copy = load_scenario(reference / "scenario.yaml")
    description = Path(os.path.relpath(ROOT / "descriptions" / "pneunet3.yaml", reference))
    assert f"description: {description.as_posix()}\n" in (reference / "scenario.yaml").read_text()
    assert dump_scenario(copy) == dump_scenario(with_overrides(quick, trials_per_object=2))


def test_killed_batch_resumes_to_the_same_table(quick, reference, tmp_path):
    command = [sys.executable, "-c", "from softsim.cli.main import main; main()", "run", str(QUICK),
               "--trials", "2", "--workers", "2", "--out", str(tmp_path), "--no-log", "--no-progress"]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    trials = tmp_path / "trials.csv"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and process.poll() is None:
        if trials.is_file() and len(trials.read_text().splitlines()) >= 4:  # header + 3 rows
            break
        time.sleep(0.1)
    assert process.poll() is None, "the batch finished before it could be killed"
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    rows_before = len(trials.read_text().splitlines()) - 1
    assert 3 <= rows_before < 10
    with pytest.raises(SoftsimError, match="--resume"):
        run_batch(quick, tmp_path, workers=2, trials=2, progress=False)
    summary = run_batch(quick, tmp_path, workers=2, trials=2, resume=True, progress=False)
    assert summary.trials_resumed == rows_before and summary.trials_run == 10 - rows_before
    assert _table(trials) == _table(reference / "trials.csv")
    assert _table(tmp_path / "summary.csv") == _table(reference / "summary.csv")


def test_a_worker_killed_mid_trial_costs_only_a_rerun(quick, reference, tmp_path):
    """SIGKILL one worker process (as the out-of-memory killer would) while the batch runs: the
    trial it held is run again in a new worker and the table comes out as if nothing happened.
    (A multiprocessing.Pool would have waited for that trial forever.)"""
    import multiprocessing
    import threading

    finished = []
    batch = threading.Thread(target=lambda: finished.append(
        run_batch(quick, tmp_path, workers=2, trials=2, progress=False)))
    batch.start()
    trials = tmp_path / "trials.csv"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and batch.is_alive():
        if trials.is_file() and len(trials.read_text().splitlines()) >= 3:  # header + 2 rows
            break
        time.sleep(0.05)
    workers = multiprocessing.active_children()
    assert batch.is_alive() and workers, "the batch finished before a worker could be killed"
    os.kill(workers[0].pid, signal.SIGKILL)
    batch.join(timeout=240)
    assert not batch.is_alive() and finished, "the batch did not finish after losing a worker"
    assert _table(trials) == _table(reference / "trials.csv")
    assert _table(tmp_path / "summary.csv") == _table(reference / "summary.csv")


def test_resume_refuses_another_scenario(quick, reference):
    with pytest.raises(SoftsimError, match="different scenario"):
        run_batch(quick, reference, workers=1, trials=3, resume=True, progress=False)


def test_resume_refuses_a_table_of_another_version_and_names_the_columns(quick, reference, tmp_path):
    import shutil

    for name in ("scenario.yaml", "trials.csv"):
        shutil.copy(reference / name, tmp_path / name)
    rows = list(csv.DictReader(io.StringIO((tmp_path / "trials.csv").read_text())))
    old_columns = [c for c in rows[0] if c != "first_mode_ratio"]
    stream = io.StringIO()
    writer = csv.DictWriter(stream, old_columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows[:2])
    (tmp_path / "trials.csv").write_text(stream.getvalue())
    with pytest.raises(SoftsimError, match="missing first_mode_ratio"):
        run_batch(quick, tmp_path, workers=1, trials=2, resume=True, progress=False)


def test_reference_batch_succeeds(reference):
    """The quick scenario (the default task, 2 trials per object) succeeds on every object."""
    rows = list(csv.DictReader(io.StringIO((reference / "summary.csv").read_text())))
    assert {r["object"]: r["successes"] for r in rows} == {r["object"]: "2" for r in rows}


EXAMPLES = ROOT / "results" / "examples"


def _rates(summary_csv: Path) -> dict[str, float]:
    return {r["object"]: float(r["success_rate"]) for r in csv.DictReader(io.StringIO(summary_csv.read_text()))}


def test_committed_default_result_meets_the_bar():
    """The committed full run (softsim run scenarios/conveyor_pick_place.yaml --workers 2,
    100 trials) has every object at >= 90 % with the soft gripper; the rigid baseline is beside it."""
    soft = _rates(EXAMPLES / "conveyor_pick_place" / "summary.csv")
    rigid = _rates(EXAMPLES / "rigid_baseline" / "summary.csv")
    assert set(soft) == set(rigid) == {"dwarf", "tap", "rabbit", "stapler", "lion"}
    assert all(rate >= 0.9 for rate in soft.values()), soft
    assert all(r["trials"] == "20" for r in csv.DictReader(io.StringIO(
        (EXAMPLES / "conveyor_pick_place" / "summary.csv").read_text())))


def test_default_scenario_full_batch(tmp_path):
    """The must-show itself, run: 20 randomised trials per object, every object >= 90 %, and
    the table equals the committed one (about 70 s on 2 idle cores)."""
    scenario = load_scenario(ROOT / "scenarios" / "conveyor_pick_place.yaml")
    summary = run_batch(scenario, tmp_path, workers=2, progress=False)
    assert all(o.success_rate >= 0.9 for o in summary.objects), summary.objects
    assert _table(tmp_path / "trials.csv") == _table(EXAMPLES / "conveyor_pick_place" / "trials.csv")


def _results_folder(folder: Path, scenario, trials: int, row_object: str | None = None) -> Path:
    """A folder as ``softsim run --trials N`` leaves it after one finished trial (its row made
    up, nothing simulated); ``row_object`` puts another object in the row."""
    from softsim.task.batch import csv_text, scenario_record
    from softsim.task.scenario import with_overrides
    from softsim.task.trial import TrialResult

    spec = expand_trials(scenario, trials=trials)[0]
    row = {name: "" for name in TrialResult.columns()}
    row.update(trial="0", object=row_object or spec.object_name, seed=str(spec.seed), outcome="success")
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scenario.yaml").write_text(scenario_record(with_overrides(scenario, trials), folder))
    (folder / "trials.csv").write_text(csv_text(TrialResult.columns(), [row]))
    return folder


def _files(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(folder.iterdir())}


def test_resume_refuses_rows_without_their_scenario(quick, tmp_path):
    """Rows with no scenario.yaml beside them could be any scenario's: refused, nothing written."""
    out = _results_folder(tmp_path / "out", quick, trials=1)
    (out / "scenario.yaml").unlink()
    before = _files(out)
    result = CliRunner().invoke(cli, ["run", str(QUICK), "--trials", "1", "--out", str(out), "--resume",
                                      "--no-log", "--no-progress"])
    assert result.exit_code == 2, result.output
    assert result.output.strip().splitlines()[-1] == (
        f"error: {out / 'scenario.yaml'}: --resume: scenario.yaml is missing, so nothing says which input the rows "
        "of trials.csv came from: resume only a folder as it was written, or use another --out")
    assert _files(out) == before


def test_resume_refuses_a_row_another_scenario_would_have_produced(quick, tmp_path):
    out = _results_folder(tmp_path / "out", quick, trials=1, row_object="lion")
    before = _files(out)
    with pytest.raises(SoftsimError) as raised:
        run_batch(quick, out, workers=1, trials=1, resume=True, progress=False)
    assert str(raised.value) == (f"{out / 'trials.csv'}: --resume: the row of trial 0 has object 'lion' where this "
                                 "input's has object 'dwarf': the rows come from another input; use another --out")
    assert _files(out) == before


def test_run_refuses_a_sweep_folder_plainly(quick, tmp_path):
    (tmp_path / "sweep.yaml").write_text("name: any\n")
    (tmp_path / "trials.csv").write_text("point,trial\n0,0\n")
    for resume in (True, False):
        with pytest.raises(SoftsimError) as raised:
            run_batch(quick, tmp_path, workers=1, trials=1, resume=resume, progress=False)
        assert str(raised.value) == (f"{tmp_path / 'sweep.yaml'}: --out: this folder holds a sweep's results, "
                                     "not a run's: use another --out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.yaml", "trials.csv"]


def test_resume_refuses_rows_made_from_a_description_edited_since(quick, tmp_path):
    """The record names the description by path; its contents (and softsim's code) are in the
    record's fingerprint line, so rows of the old contents are not mixed with new ones (in this
    process too: the compiled robot is remembered only while its files are unchanged)."""
    (tmp_path / "calibration").symlink_to(ROOT / "descriptions" / "calibration")
    description = tmp_path / "gripper.yaml"
    description.write_text((ROOT / "descriptions" / "pneunet3.yaml").read_text())
    robot = quick.robot.model_copy(update={"description": str(description)})
    scenario = quick.model_copy(update={"robot": robot, "objects": quick.objects[:1]})
    out = tmp_path / "out"
    run_batch(scenario, out, workers=1, trials=1, progress=False)
    assert (out / "scenario.yaml").read_text().startswith("# inputs sha256 ")
    run_batch(scenario, out, workers=1, trials=1, resume=True, progress=False)  # the same inputs: kept
    description.write_text(description.read_text().replace("segments: 10", "segments: 4"))
    before = _files(out)
    with pytest.raises(SoftsimError, match="made from other inputs behind the same paths"):
        run_batch(scenario, out, workers=1, trials=1, resume=True, progress=False)
    assert _files(out) == before


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_an_interrupted_two_worker_batch_stops_its_workers_and_says_how_to_resume(tmp_path, how):
    """Ctrl-C reaches the whole process group, SIGTERM (a scheduler, timeout) only the parent:
    either way the workers stop with it, nobody prints a traceback, and the exit code is 130."""
    command = [sys.executable, "-c", "from softsim.cli.main import main; main()", "run", str(QUICK),
               "--trials", "2", "--workers", "2", "--out", str(tmp_path / "out"), "--no-log", "--no-progress"]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    trials = tmp_path / "out" / "trials.csv"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not (trials.is_file() and len(trials.read_text().splitlines()) >= 2):
        time.sleep(0.1)
    workers = _children(process.pid)
    assert workers, "no worker processes to stop"
    if how == "ctrl-c":
        os.killpg(process.pid, signal.SIGINT)
    else:
        os.kill(process.pid, signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "--resume completes the batch" in stderr
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(Path(f"/proc/{pid}").exists() for pid in workers):
        time.sleep(0.2)
    left = [Path(f"/proc/{pid}/cmdline").read_bytes() for pid in workers if Path(f"/proc/{pid}").exists()]
    assert not left, f"left running: {left}"


def _children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (Linux /proc)."""
    children = []
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            fields = dict(line.split(":\t", 1) for line in status.read_text().splitlines() if ":\t" in line)
        except OSError:
            continue
        if fields.get("PPid", "").strip() == str(pid):
            children.append(int(status.parent.name))
    return children


@pytest.mark.parametrize("change, field, message", [
    (lambda s: {"task": s.task.model_copy(update={"pressure_pa": 90000.0})}, "task.pressure_pa", "above the maximum"),
    (lambda s: {"robot": s.robot.model_copy(update={"overrides": s.robot.overrides.model_copy(update={"segments": 0})})},
     "robot.overrides.segments", "must be >= 1"),
    (lambda s: {"robot": s.robot.model_copy(update={"dt_s": 0.5})}, "robot.dt_s", "must be <= 0.02"),
])
def test_a_scenario_changed_in_python_gets_the_checks_a_file_gets(quick, tmp_path, change, field, message):
    """model_copy validates nothing: the batch checks the scenario before its first trial, and
    writes nothing for one a file would refuse (a pressure above the channel's was clamped)."""
    changed = quick.model_copy(update=change(quick))
    with pytest.raises(SoftsimError, match=message) as raised:
        run_batch(changed, tmp_path / "out", trials=1, progress=False)
    assert raised.value.field_path == field
    assert not (tmp_path / "out").exists()


def test_a_batch_from_python_logs_the_trials_its_scenario_asks_for(quick, tmp_path):
    from softsim.task.scenario import LoggingConfig

    logged = quick.model_copy(update={"objects": quick.objects[:1], "logging": LoggingConfig(mcap_trials=1)})
    run_batch(logged, tmp_path / "on", trials=2, progress=False)
    assert sorted(p.name for p in (tmp_path / "on" / "logs").iterdir()) == ["0.mcap"]
    run_batch(logged, tmp_path / "off", trials=2, progress=False, logs=False)
    assert not (tmp_path / "off" / "logs").exists()


def test_a_batch_called_again_inside_a_worker_says_to_guard_the_script(tmp_path):
    """A script without the __main__ guard runs its batch again in every spawned worker."""
    script = tmp_path / "unguarded.py"
    script.write_text(
        "from softsim.task.batch import run_batch\nfrom softsim.task.scenario import load_scenario\n"
        f"run_batch(load_scenario({str(QUICK)!r}), {str(tmp_path / 'out')!r}, workers=2, trials=1, progress=False)\n")
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600)
    assert "put the script's batch under if __name__" in result.stderr


def _batch_in_a_child(out: str) -> None:
    from softsim.task.scenario import load_scenario

    scenario = load_scenario(QUICK)
    run_batch(scenario.model_copy(update={"objects": scenario.objects[:1]}), out, trials=1, progress=False)


def test_a_batch_a_user_s_own_pool_runs_in_a_child_process_is_not_refused(tmp_path):
    import multiprocessing

    child = multiprocessing.get_context("spawn").Process(target=_batch_in_a_child, args=(str(tmp_path / "out"),))
    child.start()
    child.join(timeout=300)
    assert child.exitcode == 0 and (tmp_path / "out" / "trials.csv").is_file()
