"""Calibration fit against analytic truth, the CSV reader, and the ``softsim calibrate`` command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from softsim.cli.main import cli
from softsim.errors import SoftsimError
from softsim.physics.bending_map import MODELS, evaluate, load_calibration_file
from softsim.physics.calibration import (
    fit,
    fit_all,
    fit_best,
    read_calibration_csv,
    write_calibration_file,
)

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "descriptions" / "calibration"
PRESSURES_PA = np.linspace(0.0, 60e3, 25)
SATURATING_TRUTH = (3.6, 40e3)


def saturating(pressure_pa, theta_max_rad=SATURATING_TRUTH[0], p0_pa=SATURATING_TRUTH[1]):
    """The saturating curve of bending_map, for generating test data."""
    return theta_max_rad * -np.expm1(-np.asarray(pressure_pa) / p0_pa)


def write_csv(folder: Path, text: str, name: str = "data.csv") -> Path:
    """Write a CSV fixture and return its path."""
    path = folder / name
    path.write_text(text)
    return path


# --- fits against analytic truth ------------------------------------------------------------


@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
def test_exact_polynomial_data_recovers_coefficients(degree):
    # Coefficients giving comparable contributions at 60 kPa, so each one matters.
    coefficients = np.array([2.0, -1.0, 0.8, -0.5, 0.3][:degree]) / 60e3 ** np.arange(
        1, degree + 1
    )
    angles = evaluate(f"poly{degree}", coefficients, PRESSURES_PA)
    result = fit(PRESSURES_PA, angles, f"poly{degree}")
    np.testing.assert_allclose(result.parameters, coefficients, rtol=1e-9)
    assert result.residual_max_rad < 1e-12


def test_exact_saturating_data_recovers_parameters():
    result = fit(PRESSURES_PA, saturating(PRESSURES_PA), "saturating")
    np.testing.assert_allclose(result.parameters, SATURATING_TRUTH, rtol=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_noisy_saturating_data_recovers_parameters_within_three_sigma(seed):
    rng = np.random.default_rng(seed)
    angles = saturating(PRESSURES_PA) + rng.normal(0.0, 0.02, PRESSURES_PA.size)
    result = fit(PRESSURES_PA, angles, "saturating")
    deviation = np.abs(np.array(result.parameters) - SATURATING_TRUTH)
    assert np.all(deviation < 3 * np.array(result.parameter_std))
    assert result.residual_rms_rad == pytest.approx(0.02, rel=0.4)
    for (low, high), truth in zip(result.confidence_interval(0.999), SATURATING_TRUTH):
        assert low < truth < high


@pytest.mark.parametrize(
    "model, generate",
    [
        ("saturating", saturating),
        ("poly1", lambda p: 2.5 * p / 60e3),
        ("poly2", lambda p: 1.0 * p / 60e3 + 1.8 * (p / 60e3) ** 2),
        ("poly3", lambda p: 1.0 * p / 60e3 + 3.0 * (p / 60e3) ** 2 - 1.5 * (p / 60e3) ** 3),
    ],
)
@pytest.mark.parametrize("criterion, min_rate", [("aic", 0.5), ("bic", 0.85)])
def test_best_model_selection_picks_the_generating_model(model, generate, criterion, min_rate):
    # Selection is statistical: with nested models AIC overfits with a fixed probability however
    # small the noise (about 16 % per extra parameter), BIC far less often. So count over seeds.
    pressures = np.linspace(0.0, 60e3, 41)
    picks = [
        fit_best(
            pressures,
            generate(pressures) + np.random.default_rng(seed).normal(0.0, 0.003, pressures.size),
            criterion,
        ).model
        for seed in range(40)
    ]
    assert max(set(picks), key=picks.count) == model
    assert picks.count(model) / len(picks) >= min_rate


def test_standard_errors_match_monte_carlo():
    rng = np.random.default_rng(2024)
    noise_rad = 0.02
    fits = [
        fit(PRESSURES_PA, saturating(PRESSURES_PA) + rng.normal(0, noise_rad, 25), "saturating")
        for _ in range(400)
    ]
    monte_carlo_std = np.std([f.parameters for f in fits], axis=0, ddof=1)
    reported_std = np.mean([f.parameter_std for f in fits], axis=0)
    np.testing.assert_allclose(reported_std, monte_carlo_std, rtol=0.3)

    poly_fits = [
        fit(PRESSURES_PA, saturating(PRESSURES_PA) + rng.normal(0, noise_rad, 25), "poly3")
        for _ in range(400)
    ]
    np.testing.assert_allclose(
        np.mean([f.parameter_std for f in poly_fits], axis=0),
        np.std([f.parameters for f in poly_fits], axis=0, ddof=1),
        rtol=0.3,
    )


def test_information_criteria_follow_their_definitions():
    rng = np.random.default_rng(3)
    angles = saturating(PRESSURES_PA) + rng.normal(0, 0.02, 25)
    result = fit(PRESSURES_PA, angles, "poly2")
    rss = result.n_points * result.residual_rms_rad**2
    n = result.n_points
    assert result.aic == pytest.approx(n * np.log(rss / n) + 4)
    assert result.bic == pytest.approx(n * np.log(rss / n) + 2 * np.log(n))


def test_fit_all_only_offers_models_the_data_supports():
    # three points at non-zero pressure (the row at 0 does not count): up to two parameters
    pressures = np.array([0.0, 20e3, 40e3, 60e3])
    angles = saturating(pressures)
    assert sorted(fit_all(pressures, angles)) == ["poly1", "poly2", "saturating"]


@pytest.mark.parametrize("model", MODELS)
def test_rows_at_zero_pressure_change_nothing_but_the_pressure_range(model):
    # Every model is 0 at P = 0 whatever its parameters, so such rows carry no information:
    # the fit, its uncertainty, degrees of freedom and criteria are those of the other rows.
    pressures = np.linspace(5e3, 60e3, 12)
    angles = saturating(pressures) + np.random.default_rng(7).normal(0.0, 0.02, pressures.size)
    plain = fit(pressures, angles, model)
    padded = fit(np.append([0.0, 0.0, 0.0], pressures), np.append([0.0, 0.0, 0.0], angles), model)
    assert padded.n_points == plain.n_points == 12
    assert padded.degrees_of_freedom == plain.degrees_of_freedom == 12 - len(plain.parameters)
    np.testing.assert_allclose(padded.parameters, plain.parameters, rtol=1e-9)
    np.testing.assert_allclose(padded.parameter_std, plain.parameter_std, rtol=1e-9)
    np.testing.assert_allclose(padded.confidence_interval(), plain.confidence_interval(), rtol=1e-9)
    assert (padded.aic, padded.bic) == pytest.approx((plain.aic, plain.bic), rel=1e-9)
    assert padded.residual_rms_rad == pytest.approx(plain.residual_rms_rad, rel=1e-9)
    assert (padded.pressure_range_pa, plain.pressure_range_pa) == ((0.0, 60e3), (5e3, 60e3))


@pytest.mark.parametrize(
    "pressures, angles, model, message",
    [
        ([1e3], [0.1], "poly1", "at least 2 data points"),
        ([1e3, 2e3, 3e3], [0.1, 0.2, 0.3], "poly3", "needs at least 4 data points"),
        # two points at non-zero pressure fix poly2 exactly: nothing left to say how well
        ([0.0, 0.0, 0.0, 20e3, 40e3], [0.0, 0.0, 0.0, 1.0, 1.7], "poly2",
         r"at least 3 data points at non-zero pressure .*got 2 \(3 rows at zero pressure left out"),
        ([0.0, 0.0, 0.0], [0.0, 0.1, 0.0], "poly1", "at non-zero pressure .*got 0"),
        ([1e3, 1e3, 1e3], [0.1, 0.11, 0.09], "poly2", "distinct non-zero pressures"),
        ([1e3, -2e3, 3e3], [0.1, 0.2, 0.3], "poly1", "pressure must be >= 0"),
        ([1e3, np.nan, 3e3], [0.1, 0.2, 0.3], "poly1", "finite"),
        ([1e3, 2e3, 3e3], [0.1, 0.2, 0.3], "poly9", "unknown model"),
    ],
)
def test_fit_rejects_bad_requests(pressures, angles, model, message):
    with pytest.raises(SoftsimError, match=message):
        fit(pressures, angles, model)


# --- CSV reader -----------------------------------------------------------------------------


def test_csv_converts_kpa_and_degrees_and_skips_comments(tmp_path):
    path = write_csv(
        tmp_path, "# bench sweep\nnote,pressure_kpa,tip_angle_deg\n\na,10,90\nb, 20.5 ,180\n"
    )
    pressure_pa, tip_angle_rad = read_calibration_csv(path)
    np.testing.assert_allclose(pressure_pa, [10e3, 20.5e3])
    np.testing.assert_allclose(tip_angle_rad, [np.pi / 2, np.pi])


def test_csv_from_excel_with_byte_order_mark_and_quoted_cells(tmp_path):
    path = tmp_path / "bom.csv"
    path.write_bytes(b'\xef\xbb\xbf"pressure_kpa","tip_angle_deg"\r\n"10","20"\r\n20,35\r\n')
    pressure_pa, tip_angle_rad = read_calibration_csv(path)
    np.testing.assert_allclose(pressure_pa, [10e3, 20e3])
    np.testing.assert_allclose(tip_angle_rad, np.radians([20, 35]))
    output = tmp_path / "o.yaml"
    path.write_bytes(b"\xef\xbb\xbfpressure_kpa,tip_angle_deg\n10,20\n20,35\n30,45\n40,50\n")
    result = run_calibrate(str(path), "-o", str(output))
    assert result.exit_code == 0, result.stderr
    assert load_calibration_file(output).model in MODELS


def test_csv_that_is_not_utf8_is_located(tmp_path):
    path = tmp_path / "data.csv"
    path.write_bytes(b"pressure_kpa,tip_angle_deg\n10,20\n20,\xb035\n")
    result = run_calibrate(str(path), "-o", str(tmp_path / "o.yaml"))
    assert result.exit_code == 2 and isinstance(result.exception, SystemExit)
    assert f"error: {path}:3:4: document: not UTF-8 text (byte 0xb0" in result.stderr


@pytest.mark.parametrize(
    "content, expected",
    [
        (b"model: poly1\nparamters: [1.0e-5]\n", "cal.yaml:2:1: paramters: unknown field 'paramters'"),
        (b"model: poly2\nparameters: [1.0e-5, abc]\n", "cal.yaml:2:22: parameters[1]: must be a number (got text 'abc')"),
        (b"model: poly2\nparameters: [1.0e-5]\n", "cal.yaml:2:13: parameters: model poly2 takes 2 parameters, got 1"),
        (b"model: spline\nparameters: [1.0e-5]\n", "cal.yaml:1:8: model: unknown bending model 'spline'"),
        (b"model: poly1\nparameters: [true]\n", "cal.yaml:2:14: parameters[0]: must be a number (got a boolean true)"),
        (b"model: poly1\n# \xe9talonnage\nparameters: [1.0e-5]\n", "cal.yaml:2:3: document: not UTF-8 text (byte 0xe9"),
    ],
)
def test_calibration_file_errors_are_located(tmp_path, content, expected):
    path = tmp_path / "cal.yaml"
    path.write_bytes(content)
    with pytest.raises(SoftsimError) as caught:
        load_calibration_file(path)
    assert str(caught.value).startswith(str(tmp_path / expected))


def test_write_calibration_file_is_loadable(tmp_path):
    result = fit(PRESSURES_PA, saturating(PRESSURES_PA), "saturating")
    path = tmp_path / "cal.yaml"
    write_calibration_file(result, path, "a test", "nowhere.csv")
    loaded = load_calibration_file(path)
    assert loaded.model == "saturating"
    assert loaded.parameters == result.parameters
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


# --- the command ----------------------------------------------------------------------------


def run_calibrate(*args: str):
    """Invoke ``softsim calibrate`` in-process."""
    return CliRunner().invoke(cli, ["calibrate", *args])


def test_command_writes_calibration_plot_and_table(tmp_path):
    data = write_csv(
        tmp_path,
        "pressure_pa,tip_angle_rad\n"
        + "".join(f"{p},{a}\n" for p, a in zip(PRESSURES_PA, saturating(PRESSURES_PA))),
    )
    output, plot = tmp_path / "cal.yaml", tmp_path / "fit.png"
    result = run_calibrate(str(data), "--model", "best", "-o", str(output), "--plot", str(plot))
    assert result.exit_code == 0, result.output
    assert "saturating" in result.stdout and "<- chosen" in result.stdout
    assert load_calibration_file(output).model == "saturating"
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from ruamel.yaml import YAML

    document = YAML(typ="safe").load(output.read_text())
    for key in (
        "model",
        "parameters",
        "parameter_std",
        "residual_rms_rad",
        "residual_max_rad",
        "n_points",
        "aic",
        "bic",
        "pressure_range_pa",
        "source_data",
        "provenance",
    ):
        assert key in document
    assert document["n_points"] == 24  # the row at 0 Pa is not fitted: every model is 0 there
    assert document["pressure_range_pa"] == [0.0, 60e3]


def test_command_honours_explicit_model(tmp_path):
    data = write_csv(tmp_path, "pressure_pa,tip_angle_rad\n0,0\n1000,0.1\n2000,0.21\n3000,0.3\n")
    output = tmp_path / "cal.yaml"
    result = run_calibrate(str(data), "--model", "poly2", "-o", str(output))
    assert result.exit_code == 0, result.output
    assert load_calibration_file(output).model == "poly2"


GOOD_ROWS = "0,0\n10000,0.5\n20000,1.0\n30000,1.4\n"
# five points at non-zero pressure, which poly5 passes through exactly
INTERPOLATED = "# made-up\npressure_kpa,tip_angle_deg\n0,0\n10,47.5\n20,78.4\n30,100.1\n40,114.0\n50,123.3\n"


def test_best_leaves_out_a_model_that_only_interpolates_the_points(tmp_path):
    data = write_csv(tmp_path, INTERPOLATED)
    output = tmp_path / "cal.yaml"
    result = run_calibrate(str(data), "--model", "best", "-o", str(output))
    assert result.exit_code == 0, result.output
    assert "poly5" not in result.stdout and "5 points at non-zero pressure" in result.stdout
    from ruamel.yaml import YAML

    document = YAML(typ="safe").load(output.read_text())
    assert document["n_points"] == 5
    assert all(std > 0 for std in document["parameter_std"])
    assert all(low < high for low, high in document["parameter_ci95"])


@pytest.mark.parametrize(
    "text, model, expected",
    [
        ("", "best", "data.csv:1:1: empty CSV"),
        ("# only a comment\n\n", "best", "data.csv:1:1: empty CSV"),
        ("pressure_pa,tip_angle_rad\n", "best", "data.csv:1:1: no data rows"),
        ("pressure,tip_angle_rad\n" + GOOD_ROWS, "best", "data.csv:1:1: missing column"),
        ("pressure_pa,angle\n" + GOOD_ROWS, "best", "data.csv:1:1: missing column"),
        (
            "pressure_pa,pressure_kpa,tip_angle_rad\n1,1,1\n2,2,2\n",
            "best",
            "data.csv:1:1: ambiguous columns",
        ),
        (
            "pressure_pa,tip_angle_rad\n" + GOOD_ROWS + "abc,0.1\n",
            "best",
            "data.csv:6:1: pressure_pa: not a number 'abc'",
        ),
        (
            "tip_angle_rad,pressure_pa\n0,0\n0.5,10000\n1.0,20000\n0.1,abc\n",
            "best",
            "data.csv:5:5: pressure_pa: not a number 'abc'",
        ),
        (
            "pressure_pa,tip_angle_rad\n" + GOOD_ROWS + "40000,nan\n",
            "best",
            "data.csv:6:7: tip_angle_rad: not a finite number 'nan'",
        ),
        (
            "pressure_pa,tip_angle_rad\n" + GOOD_ROWS + "40000\n",
            "best",
            "data.csv:6:6: row has 1 cell, the header has 2",
        ),
        (
            "pressure_pa,tip_angle_rad\n" + GOOD_ROWS + "40000,1.5,7\n",
            "best",
            "data.csv:6:11: row has 3 cells, the header has 2",
        ),
        (
            "pressure_pa,tip_angle_rad\n" + GOOD_ROWS + '"40000","x"\n',
            "best",
            "data.csv:6:10: tip_angle_rad: not a number 'x'",
        ),
        (
            "pressure_pa,tip_angle_rad\n0,0\n-5000,0.2\n10000,0.5\n",
            "best",
            "data.csv:3:1: pressure_pa: pressure must be >= 0, got '-5000'",
        ),
        ("pressure_pa,tip_angle_rad\n10000,0.5\n", "best", "data.csv: need at least 2 data points"),
        (
            "pressure_pa,tip_angle_rad\n" + GOOD_ROWS,
            "poly5",
            "data.csv: model: poly5 has 5 parameters: it needs at least 6 data points",
        ),
        (
            INTERPOLATED,
            "poly5",
            "data.csv: model: poly5 has 5 parameters: it needs at least 6 data points at non-zero "
            "pressure (one more than parameters, to estimate uncertainty), got 5 (1 row at zero "
            "pressure left out",
        ),
    ],
)
def test_command_reports_bad_input_with_location_and_writes_nothing(
    tmp_path, text, model, expected
):
    data = write_csv(tmp_path, text)
    output, plot = tmp_path / "cal.yaml", tmp_path / "fit.png"
    result = run_calibrate(str(data), "--model", model, "-o", str(output), "--plot", str(plot))
    assert result.exit_code == 2
    assert isinstance(result.exception, SystemExit)  # no traceback
    assert f"error: {tmp_path / expected}" in result.stderr
    assert result.stdout == ""
    assert not output.exists() and not plot.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.csv"]


def test_command_leaves_existing_output_untouched_on_error(tmp_path):
    data = write_csv(tmp_path, "pressure_pa,tip_angle_rad\n0,0\n1,abc\n")
    output = tmp_path / "cal.yaml"
    output.write_text("model: poly1\nparameters: [1.0e-5]\n")
    result = run_calibrate(str(data), "-o", str(output))
    assert result.exit_code == 2
    assert output.read_text() == "model: poly1\nparameters: [1.0e-5]\n"


def test_command_rejects_missing_data_file_and_an_output_folder_that_is_a_file(tmp_path):
    result = run_calibrate(str(tmp_path / "nope.csv"), "-o", str(tmp_path / "cal.yaml"))
    assert result.exit_code == 2
    assert "nope.csv: file does not exist" in result.stderr
    data = write_csv(tmp_path, "pressure_pa,tip_angle_rad\n" + GOOD_ROWS)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    result = run_calibrate(str(data), "-o", str(blocker / "cal.yaml"))
    assert result.exit_code == 2
    assert f"cannot make the output folder: {blocker} is a file" in result.stderr


def test_command_makes_a_missing_output_folder(tmp_path):
    data = write_csv(tmp_path, "pressure_pa,tip_angle_rad\n" + GOOD_ROWS)
    output = tmp_path / "new" / "folder" / "cal.yaml"
    result = run_calibrate(str(data), "-o", str(output))
    assert result.exit_code == 0, result.stderr
    assert "model:" in output.read_text()


# --- shipped example ------------------------------------------------------------------------


def test_shipped_example_data_regenerates_byte_for_byte(tmp_path):
    script = EXAMPLE / "make_example_data.py"
    copy = tmp_path / "make_example_data.py"
    copy.write_text(script.read_text())
    subprocess.run([sys.executable, str(copy)], check=True)
    regenerated = (tmp_path / "pneunet_data.csv").read_bytes()
    assert regenerated == (EXAMPLE / "pneunet_data.csv").read_bytes()


def test_shipped_calibration_is_the_fit_of_the_shipped_data():
    shipped = load_calibration_file(EXAMPLE / "pneunet_default.yaml")
    pressure_pa, tip_angle_rad = read_calibration_csv(EXAMPLE / "pneunet_data.csv")
    best = fit_best(pressure_pa, tip_angle_rad, "aic")
    assert shipped.model == best.model
    np.testing.assert_allclose(shipped.parameters, best.parameters, rtol=1e-9)
    # A PneuNet finger: about 150-170 deg at 60 kPa.
    assert 2.6 < shipped.tip_angle_rad(60e3) < 3.0


def test_every_model_name_is_fittable():
    angles = saturating(PRESSURES_PA)
    assert set(fit_all(PRESSURES_PA, angles)) == set(MODELS)
