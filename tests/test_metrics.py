"""The study's error definition and the sampling of rotated angles."""

import numpy as np
import pandas as pd
from numpy.testing import assert_allclose

from frtv_dart import metrics
from tests.conftest import REFERENCE


def test_metric_reproduces_the_published_error_column():
    table = pd.read_csv(REFERENCE / "paper_tables.csv")
    recomputed = metrics.table_error_mm(table)
    assert np.abs(recomputed - table["error_mm"].to_numpy()).max() < 0.1


def test_ideal_path_has_zero_error_and_mirrors_for_left_turns():
    theta = np.radians(np.arange(0, 41, 5))
    for direction in ("right", "left"):
        x, y = metrics.ideal_point_m(theta, 30.0, direction)
        assert_allclose(metrics.position_error(x, y, theta, 30.0, direction), 0.0, atol=1e-12)
    xr, _ = metrics.ideal_point_m(theta, 30.0, "right")
    xl, _ = metrics.ideal_point_m(theta, 30.0, "left")
    assert_allclose(xl, -xr)


def test_circle_of_larger_radius_has_error_growing_with_theta():
    theta = np.radians(np.arange(5, 41, 5))
    x, y = metrics.ideal_point_m(theta, 33.0)
    error = metrics.position_error(x, y, theta, 30.0)
    assert_allclose(error, 3.0 * 2 * np.sin(theta / 2))
    assert np.all(np.diff(error) > 0)


def test_crossings_interpolate_between_steps_not_take_the_next_step():
    theta = np.array([0.0, 4.0, 6.0, 9.0, 11.0])
    values = np.column_stack([10 * theta, theta ** 2])
    out = metrics.crossings(theta, values, np.array([0.0, 5.0, 10.0, 20.0]))
    assert_allclose(out[0], [0.0, 0.0])
    assert_allclose(out[1], [50.0, 16 + 0.5 * 20])
    assert_allclose(out[2], [100.0, 81 + 0.5 * 40])
    assert np.isnan(out[3]).all()


def test_samples_table_layout_and_angles():
    theta_step = np.linspace(0, 42, 1000)
    x, y = metrics.ideal_point_m(np.radians(theta_step), 31.0)
    table = metrics.samples_table(theta_step, x, y, 30.0, "right",
                                  metrics.sample_angles_deg(40.0, 5.0))
    assert list(table.columns) == metrics.SAMPLE_COLUMNS
    assert_allclose(table["theta_deg"], np.arange(0, 41, 5))
    assert_allclose(table["tan_theta"], np.tan(np.radians(table["theta_deg"])))
    assert_allclose(table["error_pct"], 100 * table["error_mm"] / 30000.0)
    # Linear interpolation of a circle sampled at 1000 points is exact to well under 1 mm.
    assert_allclose(table["error_mm"], 1000 * 2 * np.sin(np.radians(table["theta_deg"]) / 2),
                    atol=0.5)
