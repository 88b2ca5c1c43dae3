"""Properties the simulated turns must have: invariance, symmetry, convergence, the study's effect."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from frtv_dart.params import GroundParams, RunParams, SimParams, VehicleParams
from frtv_dart.record import STATUS_COMPLETED
from frtv_dart.simulate import simulate
from frtv_dart.steering import BasicSteering, StraightSteering

VEHICLE = VehicleParams()
GROUND = GroundParams()


def turn(sim=SimParams(), law=BasicSteering, **run):
    params = RunParams(**run)
    return simulate(VEHICLE, GROUND, sim, params, law(VEHICLE, params))


@pytest.fixture(scope="module")
def right_turn():
    return turn(radius_m=30.0, speed_m_s=0.7)


def test_straight_drive_keeps_its_heading_over_20_m():
    run = turn(law=StraightSteering, initial_heading_deg=30.0, ramp_s=0.5,
               time_limit_s=0.5 + 20.0 / 0.7)
    traj = run.trajectory
    assert traj["y_m"].iloc[-1] > 20.0
    assert traj["heading_deg"].abs().max() < 0.01
    assert abs(traj["x_m"].iloc[-1]) < 0.01


def test_turn_reaches_the_maximum_heading_and_samples_every_step(right_turn):
    assert right_turn.status == STATUS_COMPLETED
    assert_allclose(right_turn.samples["theta_deg"], np.arange(0, 41, 5))
    assert right_turn.trajectory["theta_deg"].iloc[-1] >= 40.0


def test_same_turn_from_another_initial_heading_gives_the_same_samples(right_turn):
    for heading in (45.0, 137.0):
        other = turn(radius_m=30.0, speed_m_s=0.7, initial_heading_deg=heading)
        base = right_turn.samples["error_mm"].to_numpy()[1:]
        assert np.all(np.abs(other.samples["error_mm"].to_numpy()[1:] / base - 1) < 0.005)
        assert_allclose(other.samples[["x_mm", "y_mm"]], right_turn.samples[["x_mm", "y_mm"]],
                        atol=1.0)


def test_left_turn_mirrors_the_right_one(right_turn):
    left = turn(radius_m=30.0, speed_m_s=0.7, direction="left")
    assert_allclose(left.samples["x_mm"], -right_turn.samples["x_mm"], atol=1.0)
    assert_allclose(left.samples["y_mm"], right_turn.samples["y_mm"], atol=1.0)
    base = right_turn.samples["error_mm"].to_numpy()[1:]
    assert np.all(np.abs(left.samples["error_mm"].to_numpy()[1:] / base - 1) < 0.005)
    assert (left.trajectory["heading_deg"].iloc[-1] < 0) and (left.trajectory["x_m"].iloc[-1] < 0)


def test_halving_the_time_step_changes_the_40_deg_error_by_under_1_percent(right_turn):
    fine = turn(sim=SimParams(dt_s=SimParams().dt_s / 2), radius_m=30.0, speed_m_s=0.7)
    assert abs(fine.error_at(40.0) / right_turn.error_at(40.0) - 1) < 0.01


def test_basic_law_turns_wider_than_commanded_and_the_error_grows(right_turn):
    s = right_turn.samples[right_turn.samples["theta_deg"] > 0]
    assert np.all(np.diff(s["error_mm"]) > 0)
    # Wider: it must drive further than on the target circle to reach each heading.
    theta = np.radians(s["theta_deg"].to_numpy())
    assert np.all(s["y_mm"].to_numpy() > 30000.0 * np.sin(theta))
    # Radius of the circle through start and the 40 deg point, tangent to the initial heading.
    x, y = s["x_mm"].iloc[-1], s["y_mm"].iloc[-1]
    radius_mm = (x * x + y * y) / (2 * x)
    assert radius_mm > 30000.0


def test_time_limit_is_reported():
    run = turn(radius_m=30.0, speed_m_s=0.7, time_limit_s=5.0)
    assert run.status == "time_limit"
    assert "time limit" in run.reason
    assert math.isclose(run.sim_time_s, 5.0, abs_tol=0.01)


def test_trajectory_columns_and_rate(right_turn):
    traj = right_turn.trajectory
    dt = np.diff(traj["t_s"].to_numpy())
    assert_allclose(dt[:-1], 1.0 / SimParams().output_rate_hz, atol=SimParams().dt_s)
    for i in range(1, 5):
        assert_allclose(traj[f"row_{i}_actual_rad_s"].iloc[-1], traj[f"row_{i}_cmd_rad_s"].iloc[-1],
                        rtol=1e-6)
    # Outer rows drive (positive torque), inner rows brake, in a right turn.
    assert traj["row_1_torque_n_m"].iloc[-2] > 0 > traj["row_4_torque_n_m"].iloc[-2]
    assert_allclose(traj["speed_m_s"].iloc[len(traj) // 2], 0.7, rtol=0.05)
