"""``softsim bench ...``: measure the solver against analytic answers and its cost."""

from __future__ import annotations

import json
import math
from pathlib import Path

import click

from softsim.atomic_file import check_output_folder
from softsim.bench.speed import SpeedBenchConfig
from softsim.bench.stability import MAX_RK4_SUBSTEPS
from softsim.errors import SoftsimError
from softsim.physics.solver import INTEGRATORS, SolverSettings

DEFAULT_OUT = Path("results/bench")
SPEED_DEFAULTS = SpeedBenchConfig()


def _listed(values) -> str:
    return " ".join(str(v) for v in values)


def finger_options(command):
    """The options every finger bench shares: which finger, how it is modelled and integrated."""
    options = [
        click.argument("description", type=click.Path(dir_okay=False, path_type=Path)),
        click.option("--finger", default=0, show_default=True, help="Finger index in the description."),
        click.option("--integrator", type=click.Choice(INTEGRATORS), default="scaled",
                     show_default=True, help="Soft-joint integrator."),
        click.option("--dt", "dt_s", type=float, default=1 / 240, show_default=True,
                     help="Time step (s)."),
        click.option("--substeps", type=int, default=1, show_default=True,
                     help="pybullet steps per step (explicit schemes); least RK4 substeps (rk4)."),
        click.option("--segments", type=int, default=None,
                     help="Override the finger's segment count."),
        out_option("the CSV and PNG"),
        click.option("--json", "as_json", is_flag=True,
                     help="Print exactly one JSON object on stdout (the table goes to stderr)."),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def out_option(what: str):
    """The --out option of a bench, checked before any work (a file where the folder would be)."""
    return click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=DEFAULT_OUT,
                        show_default=True, help=f"Folder for {what}.",
                        callback=lambda ctx, param, value: check_output_folder(value))


def _model(description: Path, finger: int, segments: int | None, **overrides):
    from softsim.bench.rig import FingerOverrides, finger_model

    if segments is not None and segments < 1:
        raise SoftsimError("must be >= 1", field_path="--segments")
    return finger_model(description, finger, FingerOverrides(segments=segments, **overrides))


DEFLECTION_MAX_S = 40.0
"""How long a deflection waits for the finger to come to rest (simulated s)."""
MAX_BENCH_STEPS = 5_000_000
"""Most pybullet steps one finger bench may take (about 5 min at the finger's 17k steps/s): a
tiny --dt or a huge --duration is a typo more often than a plan, and it ran without an end in sight."""


def _settings(integrator: str, dt_s: float, substeps: int, duration_s: float) -> SolverSettings:
    """The solver settings of a finger bench running up to ``duration_s`` of simulated time,
    each bad value named as its option."""
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise SoftsimError("must be a time step > 0 s", field_path="--dt")
    if substeps < 1:  # SolverSettings would say "substeps", not the option
        raise SoftsimError("must be >= 1", field_path="--substeps")
    steps = duration_s / dt_s * substeps
    if steps > MAX_BENCH_STEPS:
        raise SoftsimError(f"{duration_s:g} s at {dt_s:g} s x {substeps} substeps is {steps:.3g} pybullet steps; "
                           f"a bench takes at most {MAX_BENCH_STEPS:.0e}: a larger --dt, fewer --substeps or a "
                           "shorter run", field_path="--dt")
    return SolverSettings(integrator=integrator, dt_s=dt_s, substeps=substeps)


def _emit(record: dict, table: str, as_json: bool) -> None:
    if as_json:
        click.echo(table, err=True)
        click.echo(json.dumps(_json_safe(record), allow_nan=False))
    else:
        click.echo(table)


def _json_safe(value):
    """``value`` with every NaN or infinity as null: JSON has no such numbers (Python's json
    writes NaN, which strict parsers refuse)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


@click.group()
def bench() -> None:
    """Measure softsim: accuracy against analytic references, stability, speed.

    Each bench writes a CSV and a PNG under --out (default results/bench/) and prints a table.
    """


@bench.command()
@finger_options
@click.option("--tip-force", "tip_force_n", type=float, default=None,
              help="Tip force (N) perpendicular to the unbent finger, in its bending plane.")
@click.option("--pressure", "pressure_pa", type=float, default=None,
              help="Bend the free finger by this channel pressure (Pa) instead.")
def deflection(description, finger, integrator, dt_s, substeps, segments, out_dir, as_json,
               tip_force_n, pressure_pa):
    """Static deflection of one finger under a tip load (or a pressure), gravity off.

    Compared with the elastica (tip load, solved by shooting) or, for a pressure, the finger
    bent through the calibrated tip angle as the channel's curvature profile spreads it (a
    circular arc when uniform). DESCRIPTION is a YAML description: the stand is built from its
    finger templates, so a .urdf or .urdf.xacro is refused; give its YAML twin
    (descriptions/pneunet3.yaml for descriptions/pneunet3.urdf.xacro). A finger still moving
    after the time limit is reported where it was then, with a warning on stderr. Example:

        softsim bench deflection descriptions/pneunet3.yaml --tip-force 0.506 --json
    """
    from softsim.bench.figures import deflection_figure
    from softsim.bench.measurements import deflection as measure
    from softsim.bench.outputs import format_table, save_figure, write_csv

    if (tip_force_n is None) == (pressure_pa is None):
        raise SoftsimError("give exactly one of --tip-force and --pressure", field_path="--tip-force")
    if pressure_pa is not None and not (math.isfinite(pressure_pa) and pressure_pa >= 0):
        raise SoftsimError("must be a pressure >= 0 Pa", field_path="--pressure")
    if tip_force_n is not None and not math.isfinite(tip_force_n):
        raise SoftsimError("must be a finite force in N", field_path="--tip-force")
    model = _model(description, finger, segments)
    result = measure(model, _settings(integrator, dt_s, substeps, DEFLECTION_MAX_S), tip_force_n=tip_force_n or 0.0,
                     pressure_pa=pressure_pa or 0.0, max_time_s=DEFLECTION_MAX_S)
    record = result.as_dict()
    summary = {k: v for k, v in record.items() if not k.endswith("shape_m")}
    summary.update(tip_x_m=result.tip_position_m[0], tip_y_m=result.tip_position_m[1],
                   tip_error_percent_L=100 * result.tip_error_m / result.length_m)
    for key in ("tip_position_m", "reference_tip_m"):
        summary.pop(key)
    write_csv(out_dir / "deflection.csv", [summary])
    save_figure(deflection_figure(result), out_dir / "deflection.png")
    _emit(record, format_table([summary], ["integrator", "dt_s", "segments", "alpha",
                                           "pressure_pa", "tip_x_m", "tip_y_m",
                                           "tip_error_percent_L", "settle_time_s", "wall_s"]),
          as_json)
    if result.settle_time_s is None:
        click.echo(f"warning: the finger did not come to rest within the {result.max_time_s:g} s "
                   "time limit; the tip shown is where it was then, not its rest position",
                   err=True)


@bench.command()
@finger_options
@click.option("--duration", "duration_s", type=float, default=2.0, show_default=True,
              help="Simulated time of the free vibration (s).")
@click.option("--damping-ratio", type=float, default=0.0, show_default=True,
              help="Override the finger's damping ratio (0: undamped, as Euler-Bernoulli).")
def frequency(description, finger, integrator, dt_s, substeps, segments, out_dir, as_json,
              duration_s, damping_ratio):
    """First bending frequency of a finger from a small free vibration, vs Euler-Bernoulli.

    With --damping-ratio above 0 the error is against the damped Euler-Bernoulli frequency,
    f_EB sqrt(1 - zeta^2), the one a damped finger rings at.

    Example: softsim bench frequency descriptions/pneunet3.yaml --integrator rk4
    """
    from softsim.bench.figures import vibration_figure
    from softsim.bench.measurements import free_vibration
    from softsim.bench.outputs import format_table, save_figure, write_csv

    if not (math.isfinite(duration_s) and duration_s > 0):
        raise SoftsimError("must be > 0 s", field_path="--duration")
    if not (math.isfinite(damping_ratio) and damping_ratio >= 0):
        raise SoftsimError("must be >= 0", field_path="--damping-ratio")
    model = _model(description, finger, segments, damping_ratio=damping_ratio)
    result = free_vibration(model, _settings(integrator, dt_s, substeps, duration_s), duration_s)
    if not math.isfinite(result.frequency_hz):
        two_cycles_s = 2 / result.predicted_hz
        if damping_ratio >= 1:
            why, option = f"at damping ratio {damping_ratio:g} the finger does not oscillate", "--damping-ratio"
        elif duration_s < two_cycles_s:
            why, option = (f"the first mode (about {result.predicted_hz:.3g} Hz as modelled) needs over "
                           f"{two_cycles_s:.2g} s for two cycles"), "--duration"
        else:
            why, option = "its vibration died out or never started (try a smaller --damping-ratio)", "--damping-ratio"
        raise SoftsimError(f"the tip did not cross its mean twice in {duration_s:g} s: {why}", field_path=option)
    row = {
        "integrator": integrator, "dt_s": dt_s, "substeps": substeps,
        "segments": model.spec.segments, "frequency_hz": result.frequency_hz,
        "euler_bernoulli_hz": result.euler_bernoulli_hz, "predicted_hz": result.predicted_hz,
        # a damped finger rings at the damped frequency f sqrt(1 - zeta^2): compared with that
        "error_percent": 100 * (result.frequency_hz / (result.euler_bernoulli_hz * math.sqrt(1 - damping_ratio**2)) - 1),
        "damping_ratio": result.damping_ratio, "wall_s": result.wall_s,
    }
    write_csv(out_dir / "frequency.csv", [row])
    save_figure(vibration_figure([(integrator, result)]), out_dir / "frequency.png")
    _emit(row, format_table([row], list(row)), as_json)


@bench.command()
@click.argument("description", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--integrator", "integrators", type=click.Choice(INTEGRATORS), multiple=True,
              help="Integrators to run (repeat; default all).")
@click.option("--duration", "duration_s", type=float, default=3.0, show_default=True,
              help="Simulated time per cell (s).")
@click.option("--max-rk4-substeps", type=click.IntRange(min=1), default=MAX_RK4_SUBSTEPS,
              show_default=True,
              help="rk4 cells needing more substeps per step at the start are reported 'not run'; "
                   "past it later, diverged.")
@click.option("--rk4-tolerance", "rk4_tolerance_rad", type=float,
              default=SolverSettings.rk4_tolerance_rad, show_default=True,
              help="rk4's local error per step (rad) held by step doubling; 'inf' keeps its "
                   "substeps at the count the modes need.")
@out_option("the CSV and PNG")
def stability(description, integrators, duration_s, max_rk4_substeps, rk4_tolerance_rad, out_dir):
    """Every integrator at the extremes: E 1e4..1e8 Pa, 2..50 segments, dt 1/60..1/4000 s,
    damping ratio 0..1, zero to full pressure, very light and very heavy segments.

    The grid is the realistic finger (E 1 MPa, 10 segments, 1/240 s, damping ratio 0.1, density
    1070 kg/m^3) with one factor at a time at its extremes, plus the stiffest-lightest corner:
    only the finger's geometry and calibration come from DESCRIPTION. Each cell is stable,
    inaccurate, diverged (with the guard's reason) or, for rk4 past its substep budget, not run
    (with the substeps it needs). Example:

        softsim bench stability descriptions/pneunet3.yaml --integrator scaled
    """
    from softsim.bench.figures import stability_figure
    from softsim.bench.outputs import format_table, save_figure, write_csv
    from softsim.bench.rig import finger_model
    from softsim.bench.stability import run_grid

    if not (math.isfinite(duration_s) and duration_s > 0):
        raise SoftsimError("must be > 0 s", field_path="--duration")
    if not rk4_tolerance_rad > 0:
        raise SoftsimError("must be > 0 rad (or inf)", field_path="--rk4-tolerance")
    finger_model(description)  # bad input fails here, before any cell runs
    rows = [r.as_dict() for r in run_grid(description, integrators or INTEGRATORS, duration_s,
                                          max_rk4_substeps, rk4_tolerance_rad)]
    write_csv(out_dir / "stability.csv", rows)
    save_figure(stability_figure(rows), out_dir / "stability.png")
    click.echo(format_table(rows, ["integrator", "youngs_modulus_pa", "segments", "dt_s",
                                   "damping_ratio", "pressure_fraction", "density_kg_m3",
                                   "explicit_spectral_radius", "verdict", "substeps", "reason"]))


@bench.command()
@click.argument("description", type=click.Path(dir_okay=False, path_type=Path), required=False)
@out_option("the CSV and PNG")
@click.option("--task", "task_scenario", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also run this scenario with each integrator, step and contact-iteration setting (outcomes, slip, place error, real-time factor).")
@click.option("--task-trials", type=int, default=1, show_default=True,
              help="Trials per object for --task.")
@click.option("--finger/--no-finger", default=True, show_default=True,
              help="Run the finger-level trade-off of DESCRIPTION's finger (tradeoff.csv; about a minute); "
                   "--no-finger runs only --task, which simulates the scenario's own description and needs no "
                   "DESCRIPTION.")
def tradeoff(description, out_dir, task_scenario, task_trials, finger):
    """Error against the references (tip-load statics, frequency, damping, contact force and
    penetration on a cylinder) and wall time per simulated second for each integrator x dt x
    substeps x segments; the Pareto front plotted. With --task, the settings that matter on a
    pick-and-place scenario too (integrator, step, contact iterations, friction anchors), where
    friction decides (tradeoff_task.csv, and tradeoff_task.png: the report's task panel).

    \b
    Examples:
      softsim bench tradeoff descriptions/pneunet3.yaml
      softsim bench tradeoff --task scenarios/quick.yaml --task-trials 3 --no-finger
    """
    from softsim.bench.figures import tradeoff_figure
    from softsim.bench.outputs import format_table, save_figure, write_csv
    from softsim.bench.rig import finger_model
    from softsim.bench.tradeoff import run_tradeoff, task_tradeoff
    from softsim.report import figures as report_figures
    from softsim.report.results import read_csv_rows
    from softsim.task.scenario import load_scenario

    if task_trials < 1:
        raise SoftsimError("must be >= 1", field_path="--task-trials")
    if not finger and task_scenario is None:
        raise SoftsimError("--no-finger leaves nothing to run: give --task SCENARIO.yaml", field_path="--no-finger")
    if finger and description is None:
        raise SoftsimError("the finger trade-off needs a DESCRIPTION (or run only --task SCENARIO.yaml with "
                           "--no-finger)", field_path="DESCRIPTION")
    if description is not None:
        finger_model(description)
    # loaded before the finger trade-off, so a bad scenario fails now, not after it
    task = load_scenario(task_scenario) if task_scenario is not None else None
    if finger:
        rows = [r.as_dict() for r in run_tradeoff(description)]
        write_csv(out_dir / "tradeoff.csv", rows)
        save_figure(tradeoff_figure(rows), out_dir / "tradeoff.png")
        click.echo(format_table(rows, list(rows[0])))
    if task is not None:
        task_rows = [r.as_dict() for r in task_tradeoff(task, task_trials)]
        task_csv = write_csv(out_dir / "tradeoff_task.csv", task_rows)
        # the report's task panel, drawn from the CSV as the report reads it
        save_figure(report_figures.tradeoff_figure({"tradeoff_task": read_csv_rows(task_csv)}),
                    out_dir / "tradeoff_task.png")
        click.echo(format_table(task_rows, list(task_rows[0])))


DEFAULT_SCENARIO = Path("scenarios/conveyor_pick_place.yaml")
QUICK_SCENARIO = Path("scenarios/quick.yaml")
DEFAULT_BASELINE = Path("results/baseline/regression.csv")


@bench.command()
@click.argument("scenario_path", metavar="[SCENARIO.yaml]", default=DEFAULT_SCENARIO,
                type=click.Path(dir_okay=False, path_type=Path))
@click.option("--segments", "segments", type=int, multiple=True,
              help=f"Segment counts of the scaling (repeat; default {_listed(SPEED_DEFAULTS.segments)}).")
@click.option("--fingers", "fingers", type=int, multiple=True,
              help=f"Finger counts of the scaling (repeat; default {_listed(SPEED_DEFAULTS.fingers)}).")
@click.option("--objects", "objects", type=int, multiple=True,
              help=f"Objects on the belt of the scaling (repeat; default {_listed(SPEED_DEFAULTS.objects)}).")
@click.option("--workers", "workers", type=int, multiple=True,
              help=f"Worker processes of the throughput scaling (repeat; default {_listed(SPEED_DEFAULTS.workers)}).")
@click.option("--worker-trials", type=int, default=SPEED_DEFAULTS.worker_trials_per_object, show_default=True,
              help="Trials per object of the smaller throughput batch; the larger has twice as many, "
                   "and the difference gives the rate with start-up cancelled (each runs twice, interleaved).")
@click.option("--steps", "step_count", type=int, default=SPEED_DEFAULTS.step_count, show_default=True,
              help="Steps of each bare / solver step-rate timing.")
@out_option("speed.csv and speed.png")
def speed(scenario_path, segments, fingers, objects, workers, worker_trials, step_count, out_dir):
    """Real-time factor of one trial per phase (logging off and on), the solver's share of the
    step against bare stepSimulation, and cost against segments, fingers, objects and workers.

    Everything runs in one process, one case after the other; compare ratios, not absolute
    numbers, on a shared machine. Example: softsim bench speed --workers 1 --workers 2
    """
    from softsim.bench.outputs import format_table, save_figure, write_csv
    from softsim.bench.speed import speed_rows
    from softsim.bench.speed_figures import speed_figure
    from softsim.task.scenario import load_scenario

    defaults = SPEED_DEFAULTS
    for name, values in (("--segments", segments), ("--fingers", fingers), ("--workers", workers)):
        if any(v < 1 for v in values):
            raise SoftsimError("must be >= 1", field_path=name)
    if any(v < 0 for v in objects):
        raise SoftsimError("must be >= 0", field_path="--objects")
    if worker_trials < 1 or step_count < 1:
        raise SoftsimError("must be >= 1", field_path="--worker-trials" if worker_trials < 1 else "--steps")
    config = SpeedBenchConfig(
        segments=segments or defaults.segments, fingers=fingers or defaults.fingers,
        objects=objects or defaults.objects, workers=workers or defaults.workers,
        worker_trials_per_object=worker_trials, step_count=step_count)
    rows = speed_rows(load_scenario(scenario_path), config)
    write_csv(out_dir / "speed.csv", rows)
    save_figure(speed_figure(rows), out_dir / "speed.png")
    click.echo(format_table(rows, ["section", "case", "x", "real_time_factor", "wall_s_per_sim_s",
                                   "steps_per_s", "ratio", "note"]))


@bench.command()
@click.argument("description", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--finger", default=0, show_default=True, help="Finger index in the description.")
@click.option("--alpha", type=float, default=1.0, show_default=True,
              help="Tip load P L^2 / EI of the tip-load peers.")
@click.option("--deformable-nodes", type=(int, int, int), default=(41, 5, 5), show_default=True,
              help="FEM nodes of pybullet's deformable box: along the length, thickness, width.")
@out_option("peers.csv and peers.png")
def peers(description, finger, alpha, deformable_nodes, out_dir):
    """softsim's default against peers on the same finger: euler (SoMo-style explicit springs)
    at its largest stable step, MuJoCo with the same chain, pybullet's deformable FEM body.

    Tip error (% of L) against the elastica (tip load) or the self-weight elastica (the
    deformable body, which takes no tip force), and the real-time factor of each, as ratios to
    softsim's default. Example: softsim bench peers descriptions/pneunet3.yaml
    """
    from softsim.bench.outputs import format_table, save_figure, write_csv
    from softsim.bench.peers import PeerConfig, run_peers
    from softsim.bench.speed_figures import peers_figure

    if not (math.isfinite(alpha) and alpha > 0):
        raise SoftsimError("must be a load > 0", field_path="--alpha")
    if min(deformable_nodes) < 2:
        raise SoftsimError("need at least 2 nodes along each side", field_path="--deformable-nodes")
    rows = [r.as_dict() for r in run_peers(_model(description, finger, None),
                                            PeerConfig(alpha=alpha, deformable_nodes=deformable_nodes))]
    write_csv(out_dir / "peers.csv", rows)
    save_figure(peers_figure(rows), out_dir / "peers.png")
    click.echo(format_table(rows, ["peer", "load", "dt_s", "tip_error_percent_L", "real_time_factor",
                                   "speed_vs_softsim", "error_vs_softsim", "setting", "note"]))


@bench.command()
@click.argument("scenario_path", metavar="[SCENARIO.yaml]", default=QUICK_SCENARIO,
                type=click.Path(dir_okay=False, path_type=Path))
@click.option("--trials", "trials_per_object", type=int, default=3, show_default=True,
              help="Trials per object (each with its own seed from the scenario seed).")
@click.option("--workers", type=int, default=2, show_default=True, help="Worker processes.")
@click.option("--baseline", "baseline_path", type=click.Path(dir_okay=False, path_type=Path),
              default=DEFAULT_BASELINE, show_default=True, help="Baseline CSV to compare with.")
@click.option("--update", is_flag=True, help="Write this run as the new baseline instead of comparing.")
def regression(scenario_path, trials_per_object, workers, baseline_path, update):
    """Run a small fixed trial set and compare its outcomes with the committed baseline.

    Compared per trial (trial, object, seed): outcome, lift height and place error rounded to
    whole cm. Any change exits with status 1 and lists the changes. Regenerate the baseline on
    purpose with --update. Example (CI): softsim bench regression
    """
    from softsim.bench.regression import compare, read_baseline, regression_rows, write_baseline
    from softsim.task.scenario import load_scenario

    if trials_per_object < 1:
        raise SoftsimError("must be >= 1", field_path="--trials")
    scenario = load_scenario(scenario_path)
    baseline = None if update else read_baseline(baseline_path)
    rows = regression_rows(scenario, trials_per_object, workers)
    if update:
        write_baseline(baseline_path, rows)
        click.echo(f"wrote {baseline_path} ({len(rows)} trial{'' if len(rows) == 1 else 's'})")
        return
    changes = compare(baseline, rows)
    if not changes:
        click.echo(f"{len(rows)} trials match {baseline_path}")
        return
    click.echo(f"{len(changes)} change(s) against {baseline_path}:", err=True)
    for change in changes:
        click.echo(f"  {change.line()}", err=True)
    click.echo("if the change is intended: softsim bench regression --update, and commit the baseline",
               err=True)
    click.get_current_context().exit(1)
