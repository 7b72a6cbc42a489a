"""The speed, peer and regression benches run and produce well-formed output on tiny settings.

No wall-clock thresholds: the machine is shared. Only shapes, finiteness and ratios that do not
depend on the machine's load are checked.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from softsim.bench import peers, regression, speed
from softsim.bench.rig import finger_model
from softsim.cli.main import cli
from softsim.errors import SoftsimError
from softsim.task.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "scenarios" / "quick.yaml"
DESCRIPTION = ROOT / "descriptions" / "pneunet3.yaml"
TINY_PEERS = peers.PeerConfig(max_substeps=4, stability_run_s=0.05, speed_run_s=0.05, settle_max_s=5.0,
                              deformable_nodes=(4, 2, 2), deformable_run_s=0.01)


@pytest.fixture(scope="module")
def one_object():
    """The quick scenario with its first object only."""
    scenario = load_scenario(QUICK)
    return scenario.model_copy(update={"objects": scenario.objects[:1]})


def test_phase_clock_covers_every_phase_of_the_loop(one_object):
    result = speed.trial_speed(one_object, speed.first_trial(one_object))
    names = [x.phase for x in result.phases]
    assert names == ["wait", "approach", "pressurise", "lift", "transfer", "release", "retreat"]
    assert result.loop.sim_s == pytest.approx(result.result.sim_time_s)
    assert all(x.wall_s > 0 and x.sim_s > 0 for x in result.phases)
    assert result.loop.wall_s < result.result.wall_time_s  # the build is outside the phases


def test_timed_calls_count_every_step_and_restore_pybullet(one_object):
    import pybullet as p

    original = p.stepSimulation
    split = speed.split_trial_time(one_object, speed.first_trial(one_object))
    assert p.stepSimulation is original
    steps = round(split.result.sim_time_s / one_object.robot.dt_s)
    assert split.calls["stepSimulation"].calls == steps
    assert 0 < split.calls["stepSimulation"].wall_s < split.loop.wall_s


def test_step_rates_of_scene_and_gripper_are_positive(one_object):
    scene = speed.scene_step_rates(one_object, steps=20)
    gripper = speed.gripper_step_rates(DESCRIPTION, speed.SolverSettings(), steps=20)
    for rates in (scene, gripper):
        assert rates.bare_steps_per_s > 0 and rates.solver_steps_per_s > 0
        assert rates.solver_share < 1
    assert scene.loop_steps_per_s > 0
    assert math.isnan(gripper.loop_steps_per_s)


def test_scaling_variants_change_the_model(one_object, tmp_path):
    from softsim.world.scene import compile_robot

    assert len(compile_robot(speed.with_segments(one_object, 3).robot).soft_joints) == 3 * 3
    assert {t.finger for t in compile_robot(speed.with_fingers(one_object, 5, tmp_path).robot).soft_joints} \
        == {f"f{k}" for k in range(5)}
    assert speed.scene_cost(one_object, 2, 0.05, repeats=1) > 0


def test_loglog_slope_recovers_a_power_law():
    x = np.array([5, 10, 20, 50])
    assert speed.loglog_slope(x, 3.0 * x**1.1) == pytest.approx(1.1)
    assert math.isnan(speed.loglog_slope([5], [1.0]))


def test_segment_panel_shows_trial_and_stand_with_their_slopes_and_plain_ticks():
    from softsim.bench.speed_figures import speed_figure

    def row(section, case, x=None, cost=None, ratio=None):
        return {"section": section, "case": case, "x": x, "wall_s_per_sim_s": cost, "ratio": ratio,
                "real_time_factor": None, "steps_per_s": None}

    rows = [row("segments", str(n), n, 0.01 * n) for n in (2, 5, 10, 30, 40)]
    rows += [row("segments", "50", 50, math.nan)]   # a refused case: not drawn
    rows += [row("finger_segments", str(n), n, 0.001 * n**0.6) for n in (2, 5, 10, 30, 40, 50)]
    rows += [row("slope", "segments", ratio=1.0), row("slope", "finger_segments", ratio=0.6)]
    panel = speed_figure(rows).axes[2]
    panel.figure.canvas.draw()
    labels = [text.get_text() for text in panel.get_legend().get_texts()]
    assert labels == ["trial loop: slope 1.00", "one finger on the stand: slope 0.60"]
    assert [tick.get_text() for tick in panel.get_xticklabels()] == ["2", "5", "10", "30", "40", "50"]


def test_steady_worker_throughput_cancels_the_start_up():
    """Batches of 10 and 20 trials: one worker pays 2 s of start-up and 1 s per trial, two
    workers 2 s more start-up and half a second per trial (each trial itself taking 1.25 s in
    the larger batch: the cores slowing each other down)."""
    fastest = {(1, 2): (12.0, 10, 1.0), (1, 4): (22.0, 20, 1.0), (2, 2): (9.0, 10, 1.0), (2, 4): (14.0, 20, 1.25)}
    rows = {(r["section"], r["case"]): r for r in speed.worker_rows(fastest)}
    assert "a trial took 1.250 s (1.25x with 1 worker)" in rows["workers", "2"]["note"]
    assert rows["workers_steady", "2"]["ratio"] == pytest.approx(2.0)
    assert rows["workers", "2"]["ratio"] == pytest.approx((20 / 14) / (20 / 22))
    assert rows["workers_steady", "1"]["ratio"] == rows["workers", "1"]["ratio"] == 1.0


def test_speed_command_writes_csv_and_plot(one_object, tmp_path, monkeypatch):
    tiny = speed.SpeedBenchConfig(segments=(2, 5), fingers=(2,), objects=(0, 1), workers=(1,),
                                  worker_trials_per_object=1, worker_repeats=1, trial_repeats=1, step_count=10, scene_duration_s=0.05,
                                  stand_duration_s=0.05)
    rows = speed.speed_rows(one_object, tiny)
    sections = {r["section"] for r in rows}
    assert sections == {"trial", "split", "step", "segments", "finger_segments", "slope", "fingers", "objects",
                        "workers", "workers_steady"}
    assert len({tuple(r) for r in rows}) == 1  # every row has the same columns
    logged = [r for r in rows if r["section"] == "trial" and r["case"] == "loop"]
    assert [r["x"] for r in logged] == [0, 1]
    assert all(r["real_time_factor"] > 0 for r in logged)
    shares = [r["ratio"] for r in rows if r["section"] == "split"]
    assert sum(shares) == pytest.approx(1.0)
    assert next(r for r in rows if r["section"] == "workers")["ratio"] == 1.0

    received = []
    monkeypatch.setattr(speed, "speed_rows", lambda scenario, config: received.append(config) or rows)
    out = tmp_path / "bench"
    result = CliRunner().invoke(cli, ["bench", "speed", str(QUICK), "--segments", "2", "--fingers", "2",
                                      "--objects", "0", "--workers", "1", "--worker-trials", "1",
                                      "--steps", "10", "--out", str(out)])
    assert result.exit_code == 0, result.output
    with open(out / "speed.csv", newline="") as stream:
        written = list(csv.DictReader(stream))
    assert {r["section"] for r in written} == sections
    assert (out / "speed.png").stat().st_size > 0
    assert "real_time_factor" in result.output
    assert received[0].segments == (2,) and received[0].workers == (1,) and received[0].step_count == 10


def test_self_weight_reference_matches_the_small_deflection_beam():
    model = finger_model(DESCRIPTION)
    w = model.mass_per_length_kg_m * peers.GRAVITY_M_S2
    small = w * model.length_m**4 / (8 * model.bending_stiffness_nm2)
    tip = peers.self_weight_tip_m(model)
    assert tip[1] == pytest.approx(-small, rel=0.02)  # 7 % of L: nearly linear
    assert tip[0] < model.length_m


def test_smallest_stable_bisects():
    calls = []

    def stable(n):
        calls.append(n)
        return n >= 11

    assert peers.smallest_stable(stable, 64) == 11
    assert len(calls) <= 9
    assert peers.smallest_stable(lambda n: False, 8) is None
    assert peers.smallest_stable(lambda n: True, 8) == 1


def test_mujoco_chain_matches_the_urdf_chain():
    mujoco = pytest.importorskip("mujoco")  # the optional "peers" extra

    model = finger_model(DESCRIPTION)
    xml, tip = peers.mujoco_xml(model, 1 / 240)
    compiled = mujoco.MjModel.from_xml_string(xml)
    assert compiled.njnt == model.spec.segments
    assert compiled.body_mass.sum() == pytest.approx(1.0 + model.mass_per_length_kg_m * model.length_m + 1e-6,
                                                     rel=1e-9)
    assert mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_BODY, tip) >= 0


def test_box_tetrahedra_fill_the_box_positively():
    points, tets = peers.box_tetrahedra((0.1, 0.015, 0.018), (4, 2, 3))
    assert len(points) == 4 * 2 * 3 and len(tets) == 6 * 3 * 1 * 2
    a, b, c, d = (points[tets[:, k]] for k in range(4))
    volumes = np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) / 6
    assert np.all(volumes > 0)
    assert volumes.sum() == pytest.approx(0.1 * 0.015 * 0.018)


def test_peers_table_on_tiny_settings():
    pytest.importorskip("mujoco")
    rows = peers.run_peers(finger_model(DESCRIPTION), TINY_PEERS)
    assert [r.peer for r in rows] == ["softsim default", "euler (SoMo-style)", "MuJoCo", "softsim default",
                                      "pybullet deformable"]
    defaults = [r for r in rows if r.peer == "softsim default"]
    assert all(r.speed_vs_softsim == 1.0 and r.error_vs_softsim == 1.0 for r in defaults)
    assert defaults[0].tip_error_percent_L < 0.5  # midpoint joints: about 1/(4 N^2)
    euler = rows[1]
    assert not euler.stable  # explicit damping on the light tip needs far more than 4 substeps
    assert rows[2].stable and rows[2].tip_error_percent_L < 1.0  # the same chain, settled enough
    assert rows[4].stable and rows[4].real_time_factor > 0


def _rows(outcome="success"):
    return [{"trial": "0", "object": "dwarf", "seed": "5", "outcome": outcome, "lift_height_cm": "22",
             "place_error_cm": "3"},
            {"trial": "1", "object": "tap", "seed": "6", "outcome": "success", "lift_height_cm": "19",
             "place_error_cm": "1"}]


def test_regression_compare_reports_changes_readably(tmp_path):
    path = regression.write_baseline(tmp_path / "baseline" / "regression.csv", _rows())
    baseline = regression.read_baseline(path)
    assert regression.compare(baseline, _rows()) == []
    changes = regression.compare(baseline, _rows("dropped")[:1])
    lines = [c.line() for c in changes]
    assert lines == ["trial 0 (dwarf, seed 5): outcome success -> dropped",
                     "trial 1 (tap, seed 6): success in the baseline, absent now"]


@pytest.mark.parametrize("damage, line, message", [
    (lambda text: text[:text.rindex(",")], 3, "wrong number of cells"),  # a row cut mid-way
    (lambda text: text.replace(",22,", ",abc,"), 2, "lift_height_cm must be whole centimetres"),
    (lambda text: text.replace("success", "won", 1), 2, "unknown outcome 'won'"),
    (lambda text: text.replace("tap", "t\udcffp"), 3, "not UTF-8 text"),
])
def test_a_damaged_baseline_is_refused_at_its_line_before_any_trial(tmp_path, damage, line, message):
    path = regression.write_baseline(tmp_path / "regression.csv", _rows())
    path.write_bytes(damage(path.read_text()).encode("utf-8", "surrogateescape"))
    with pytest.raises(SoftsimError, match=message) as raised:
        regression.read_baseline(path)
    assert raised.value.location.line == line


def test_regression_rows_are_deterministic_and_the_command_compares(one_object, tmp_path, monkeypatch):
    first = regression.regression_rows(one_object, 1)
    assert first == regression.regression_rows(one_object, 1)
    assert tuple(first[0]) == regression.COLUMNS
    baseline = tmp_path / "regression.csv"
    monkeypatch.setattr(regression, "regression_rows", lambda scenario, trials, workers=1: first)
    runner = CliRunner()
    update = runner.invoke(cli, ["bench", "regression", str(QUICK), "--baseline", str(baseline), "--update"])
    assert update.exit_code == 0, update.output
    same = runner.invoke(cli, ["bench", "regression", str(QUICK), "--baseline", str(baseline)])
    assert same.exit_code == 0 and "match" in same.output
    monkeypatch.setattr(regression, "regression_rows",
                        lambda scenario, trials, workers=1: [{**first[0], "outcome": "missed"}])
    changed = runner.invoke(cli, ["bench", "regression", str(QUICK), "--baseline", str(baseline)])
    assert changed.exit_code == 1
    assert "outcome success -> missed" in changed.output
    missing = runner.invoke(cli, ["bench", "regression", str(QUICK), "--baseline", str(tmp_path / "none.csv")])
    assert missing.exit_code == 2 and "--update" in missing.output


@pytest.mark.parametrize("option, value, message", [("--fingers", "100", "must be <= 12"),
                                                    ("--objects", "1000", "at most 7 objects fit")])
def test_speed_bench_refuses_a_scene_it_cannot_build_before_timing_anything(tmp_path, option, value, message):
    result = CliRunner().invoke(cli, ["bench", "speed", option, value, "--out", str(tmp_path)])
    assert result.exit_code == 2, result.output
    assert f"{option}: " in result.output and message in result.output
    assert not any(tmp_path.iterdir())


def test_speed_bench_refuses_a_xacro_description_before_timing_anything(tmp_path):
    scenario = tmp_path / "xacro.yaml"
    text = (ROOT / "scenarios" / "quick.yaml").read_text()
    scenario.write_text(text.replace("../descriptions/pneunet3.yaml", str(ROOT / "descriptions" / "pneunet3.urdf.xacro")))
    result = CliRunner().invoke(cli, ["bench", "speed", str(scenario), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert "give a scenario whose description is YAML" in result.output
    assert not (tmp_path / "out").exists()
