"""The study's measure: theta swept about the ideal centre, the error |rho - R| on its ray."""

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from frtv_dart import metrics
from tests.conftest import REFERENCE


@pytest.fixture(scope="module")
def paper():
    return pd.read_csv(REFERENCE / "paper_tables.csv")


def test_source_tables_are_reproduced_from_x_y_and_r_alone(paper):
    rows = paper[paper["theta_deg"] > 0]
    # Both published columns, every row, from the position and the radius only.
    assert_allclose(metrics.table_tan_theta(rows), rows["tan_theta"], atol=5e-5)
    assert_allclose(metrics.table_error_mm(paper), paper["error_mm"], atol=1e-4)
    # The nominal theta is the polar angle about (R, 0) (the source took the step at which
    # it was passed, up to 0.08 deg beyond), not the heading, which lags it by far more.
    polar = np.degrees(metrics.swept_angle_rad(rows["x_mm"], rows["y_mm"], rows["radius_mm"]))
    assert_allclose(polar, rows["theta_deg"], atol=0.08)


def test_a_circle_of_radius_k_r_gives_the_closed_form_error():
    radius = 30.0
    for k in (1.2, 1.6):
        phi = np.linspace(0.0, np.radians(60.0), 20001)
        x, y = k * radius * (1 - np.cos(phi)), k * radius * np.sin(phi)
        theta = metrics.swept_angle_deg_series(x, y, radius)
        heading = np.degrees(phi)
        table = metrics.samples_table(theta, x, y, heading, radius, "right",
                                      metrics.sample_angles_deg(40.0, 5.0))
        expected = metrics.circle_error(k, 1000 * radius, np.radians(table["theta_deg"]))
        assert_allclose(table["radial_error_mm"], expected, atol=1e-3)
        assert (table["radial_error_mm"].iloc[1:] > 0).all()  # outside: the vehicle drifts out
        assert_allclose(table["tan_theta"], np.tan(np.radians(table["theta_deg"])), atol=1e-9)


def test_circle_error_vanishes_on_the_ideal_circle_and_grows_with_theta():
    theta = np.radians(np.arange(0, 91, 5.0))
    assert_allclose(metrics.circle_error(1.0, 30.0, theta), 0.0, atol=1e-12)
    e = metrics.circle_error(1.5, 30.0, theta)
    assert e[0] == pytest.approx(0.0, abs=1e-12) and np.all(np.diff(e) > 0)


def test_the_sample_lies_exactly_on_its_ray_between_coarse_steps():
    # Two points either side of the 20 deg ray: the crossing is on the ray by construction.
    radius = 40.0
    x = np.array([0.0, 5.0, 9.0])
    y = np.array([0.0, 12.0, 20.0])
    theta = metrics.swept_angle_deg_series(x, y, radius)
    hit = metrics.ray_crossings(theta, x, y, radius, "right", np.array([20.0]))[0]
    assert np.degrees(metrics.swept_angle_rad(hit[0], hit[1], radius)) == pytest.approx(20.0)


def test_a_sample_between_headings_either_side_of_the_wrap_is_blended_across_it():
    """179 deg then -179 deg is a 2 deg turn through 180, not a 358 deg one through 0."""
    from frtv_dart.simulate import _Sampler
    sampler = _Sampler(np.array([20.0]), 40.0, "right")
    for theta, heading in ((19.0, 179.0), (21.0, -179.0)):
        t = np.radians(theta)
        sampler.step(theta, 40.0 * (1 - np.cos(t)), 40.0 * np.sin(t), heading)
    [heading] = sampler.table()["heading_deg"]
    assert abs(abs(heading) - 180.0) < 1e-6


def test_no_step_at_all_gives_an_empty_table():
    from frtv_dart.simulate import _Sampler
    assert _Sampler(np.array([5.0, 10.0]), 30.0, "right").table().empty


def test_left_turns_mirror_x_and_give_the_same_errors():
    radius = 30.0
    phi = np.linspace(0.0, np.radians(50.0), 5001)
    x, y = 1.3 * radius * (1 - np.cos(phi)), 1.3 * radius * np.sin(phi)
    targets = metrics.sample_angles_deg(40.0, 5.0)
    right = metrics.samples_table(metrics.swept_angle_deg_series(x, y, radius, "right"), x, y,
                                  np.degrees(phi), radius, "right", targets)
    left = metrics.samples_table(metrics.swept_angle_deg_series(-x, y, radius, "left"), -x, y,
                                 -np.degrees(phi), radius, "left", targets)
    assert_allclose(left["x_mm"], -right["x_mm"])
    assert_allclose(left[["error_mm", "radial_error_mm", "tan_theta"]],
                    right[["error_mm", "radial_error_mm", "tan_theta"]])


def test_swept_angle_unwraps_past_half_a_turn():
    radius = 10.0
    phi = np.linspace(0, np.radians(300), 3000)
    x, y = radius * (1 - np.cos(phi)), radius * np.sin(phi)
    theta = metrics.swept_angle_deg_series(x, y, radius)
    assert_allclose(theta, np.degrees(phi), atol=1e-9)


def test_sample_angles_are_bounded_by_their_maximum():
    assert_allclose(metrics.sample_angles_deg(40.0, 5.0), np.arange(0, 41, 5))
    assert_allclose(metrics.sample_angles_deg(12.0, 5.0), [0, 5, 10])
