"""The compensation fits (Eqs. 7, 9, 12-14), the coefficients file and the compensated law."""

import json

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from frtv_dart import compensation as comp
from frtv_dart.params import ConfigError, RunParams, VehicleParams
from frtv_dart.steering import BasicSteering, CompensatedSteering
from pipeline import coefficients_io
from pipeline.stages import fit as fit_stage
from tests.conftest import REFERENCE, run_pipeline

PAPER = REFERENCE / "paper_tables.csv"


def test_fit_of_the_source_tables_reproduces_its_eq12():
    samples, _ = fit_stage.basic_samples(PAPER)
    fit = comp.fit_method(samples, "source")
    theta = np.arange(5.0, 41.0, 5.0)
    published = 0.0000561 * theta ** 2 + 0.000006 * theta
    ratio = fit.a(theta) / published
    assert np.all(np.abs(ratio[1:] - 1) < 0.03), ratio      # 10-40 deg: within 3 %
    assert abs(ratio[0] - 1) < 0.05, ratio                   # 5 deg, a tiny number: within 5 %
    # b: the source's tables give about 24 mm at 5 deg to 212 mm at 40 deg.
    assert 15 < fit.b(5.0) < 35 and 170 < fit.b(40.0) < 230
    assert fit.a.r2 > 0.999


def test_simulated_radius_of_a_circle_is_its_radius():
    theta = np.arange(5.0, 91.0, 5.0)
    for radius_mm in (30000.0, 47000.0):
        px, py = radius_mm * (1 - np.cos(np.radians(theta))), radius_mm * np.sin(np.radians(theta))
        assert_allclose(comp.simulated_radius_mm(px, py, theta), radius_mm)
        assert_allclose(comp.simulated_radius_mm(-px, py, theta), radius_mm)  # left turn


def test_eq7_fit_recovers_a_known_linear_law_and_eq9_inverts_it():
    theta = np.repeat(np.arange(5.0, 41.0, 5.0), 4)
    radius_mm = np.tile([30000.0, 40000.0, 50000.0, 60000.0], 8)
    a_true, b_true = 1e-4 * theta + 2e-6 * theta ** 2, 3.0 * theta
    samples = pd.DataFrame({"theta_deg": theta, "radius_mm": radius_mm,
                            "error_mm": a_true * radius_mm + b_true, "x_mm": 0.0, "y_mm": 0.0})
    fit = comp.fit_method(samples, "source")
    assert_allclose(fit.a(np.arange(5.0, 41.0, 5.0)), 1e-4 * np.arange(5, 41, 5) + 2e-6 * np.arange(5, 41, 5) ** 2,
                    rtol=1e-9)
    assert_allclose(fit.b.coefficients, [0.0, 3.0], atol=1e-6)
    # Eq. 9: commanding R_C, the vehicle drives R_C + eps(R_C) = R_target.
    rc_m = fit.commanded_radius_m(40.0, 20.0, use_alpha=False)
    driven_mm = 1000 * rc_m * (1 + fit.a.scalar(20.0)) + fit.b.scalar(20.0)
    assert_allclose(driven_mm, 40000.0)


def test_alpha_is_the_mean_ratio_of_simulated_to_target_radius():
    theta = np.repeat([10.0, 20.0, 30.0, 40.0], 2)
    radius_mm = np.tile([30000.0, 60000.0], 4)
    ratio = 1.02 + 0.0001 * theta
    sim_r = ratio * radius_mm
    t = np.radians(theta)
    samples = pd.DataFrame({"theta_deg": theta, "radius_mm": radius_mm,
                            "x_mm": sim_r * (1 - np.cos(t)), "y_mm": sim_r * np.sin(t)})
    alpha = comp.fit_alpha(samples)
    assert_allclose(alpha([10.0, 40.0]), [1.021, 1.024])
    assert alpha.r2 > 0.999999


def test_coefficients_round_trip_and_refuse_foreign_files(tmp_path):
    samples, _ = fit_stage.basic_samples(PAPER)
    coefficients = comp.Coefficients(vehicle="frtv", speed_m_s=0.7,
                                     methods={m: comp.fit_method(samples, m) for m in comp.METHODS})
    path = tmp_path / "coefficients.json"
    coefficients_io.write_coefficients(path, coefficients)
    back, sha = coefficients_io.read_coefficients(path)
    for m in comp.METHODS:
        assert back.methods[m].a.coefficients == coefficients.methods[m].a.coefficients
        assert back.methods[m].b.form == comp.METHOD_FORMS[m]
    assert len(sha) == 16
    doc = json.loads(path.read_text())
    doc["methods"]["source"]["a"]["form"] = "theta2_theta_1"
    doc["methods"]["source"]["a"]["coefficients"] += [0.0]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="steering.coefficients"):
        coefficients_io.read_coefficients(bad)
    with pytest.raises(ConfigError, match="no such file"):
        coefficients_io.read_coefficients(tmp_path / "missing.json")
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(ConfigError, match="steering.coefficients"):
        coefficients_io.read_coefficients(tmp_path / "junk.json")

    vehicle, run = VehicleParams(), RunParams()
    with pytest.raises(ConfigError, match="vehicle"):
        coefficients_io.method_for_run(back, "radius", False, VehicleParams(name="other"), run, "p")
    with pytest.raises(ConfigError, match="run.speed_m_s"):
        coefficients_io.method_for_run(back, "radius", False, vehicle, RunParams(speed_m_s=0.5), "p")
    with pytest.raises(ConfigError, match="steering.use_alpha"):
        coefficients_io.method_for_run(back, "radius", True, vehicle, run, "p")


def test_compensated_law_with_zero_corrections_is_the_basic_law():
    zero = comp.CurveFit(form="theta2_theta", coefficients=[0.0, 0.0])
    one = comp.CurveFit(form="theta2_theta_1", coefficients=[0.0, 0.0, 1.0])
    fit = comp.MethodFit(method="source", a=zero, b=zero, alpha=one, per_theta=pd.DataFrame())
    vehicle = VehicleParams()
    for direction in ("right", "left"):
        run = RunParams(radius_m=35.0, direction=direction)
        law = CompensatedSteering(vehicle, run, fit, use_alpha=True)
        basic = BasicSteering(vehicle, run)
        for t, theta in ((0.1, 0.0), (3.0, 12.0), (40.0, 39.0)):
            assert_allclose(law.sprocket_speeds_rad_s(t, theta), basic.sprocket_speeds_rad_s(t, theta))


def test_compensated_law_tightens_the_commanded_turn_as_theta_grows():
    samples, _ = fit_stage.basic_samples(PAPER)
    fit = comp.fit_method(samples, "source")
    law = CompensatedSteering(VehicleParams(), RunParams(radius_m=30.0), fit, use_alpha=False)
    radii = [law.commanded_radius_m(theta) for theta in (0.0, 10.0, 20.0, 40.0, 60.0)]
    assert radii[0] == pytest.approx(30.0)
    assert radii[0] > radii[1] > radii[2] > radii[3]
    assert radii[4] == radii[3]  # beyond the fitted range the curves hold their last value


def test_fit_stage_cli_from_the_source_table_writes_coefficients(tmp_path):
    out = tmp_path / "fit"
    proc = run_pipeline("stage=fit", f"fit.source={PAPER}", f"hydra.run.dir={out}", timeout=120)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "coefficients.json").read_text())
    assert set(doc["methods"]) == {"source", "radius"}
    assert doc["methods"]["source"]["alpha"] is None
    assert doc["sources"]["ab"]["kind"] == "table"
    assert "a(θ)" in (out / "coefficients.md").read_text()
    table = pd.read_csv(out / "coefficients.csv")
    assert set(table["theta_deg"]) == set(np.arange(5.0, 41.0, 5.0))


@pytest.mark.parametrize("overrides,needle", [
    (["stage=fit"], "error: fit.source"),
    (["stage=fit", "fit.source=/nonexistent/sweep"], "error: fit.source"),
    (["stage=simulate", "steering=compensated"], "error: steering.coefficients"),
    (["stage=simulate", "steering=compensated", "steering.coefficients=/nonexistent.json"],
     "error: steering.coefficients"),
])
def test_bad_fit_and_compensated_settings_are_refused_before_anything_runs(tmp_path, overrides, needle):
    out = tmp_path / "job"
    proc = run_pipeline(*overrides, f"hydra.run.dir={out}", timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith(needle), proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()
