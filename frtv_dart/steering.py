"""Steering laws: from what the vehicle measures (time, rotated angle) to sprocket speeds.

Every law answers ``sprocket_speeds_rad_s(time_s, rotated_deg)`` with one angular velocity
per row, left to right. The basic law is the study's Eqs. 16-17; other laws (the compensated
one) schedule the radius they command by the rotated angle and reuse the same equations.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from frtv_dart.params import RunParams, VehicleParams


class SteeringLaw(Protocol):
    """What the simulation asks of a steering law."""

    name: str

    def sprocket_speeds_rad_s(self, time_s: float, rotated_deg: float) -> np.ndarray:
        """Commanded sprocket angular velocity of each row (4,), rad/s, positive forward."""
        ...


def signed_offsets_m(row_offsets_m, direction: str) -> np.ndarray:
    """The study's D_i: row offsets signed positive on the outside of the turn.

    Rows at +x (right) are inside a right turn, so D_i = -x_i turning right, +x_i left.
    """
    offsets = np.asarray(row_offsets_m, dtype=float)
    return -offsets if direction == "right" else offsets


def row_speeds_m_s(radius_m: float, speed_m_s: float, signed_offsets: np.ndarray) -> np.ndarray:
    """Eq. 16: V_i = V_n (R + D_i) / R."""
    return speed_m_s * (radius_m + signed_offsets) / radius_m


def sprocket_speeds_from_row_speeds(row_speeds: np.ndarray, sprocket_radius_m: float) -> np.ndarray:
    """Eq. 17: omega_i = V_i / SR."""
    return row_speeds / sprocket_radius_m


def ramp_factor(time_s: float, ramp_s: float) -> float:
    """Smooth 0-to-1 start-up over ``ramp_s`` seconds (1 at once when ramp_s is 0)."""
    if ramp_s <= 0.0 or time_s >= ramp_s:
        return 1.0
    if time_s <= 0.0:
        return 0.0
    s = time_s / ramp_s
    return s * s * (3.0 - 2.0 * s)


class BasicSteering:
    """The study's basic law: the target radius goes straight into Eqs. 16-17."""

    name = "basic"

    def __init__(self, vehicle: VehicleParams, run: RunParams) -> None:
        self.ramp_s = run.ramp_s
        offsets = signed_offsets_m(vehicle.row_offsets_m, run.direction)
        self._omega = sprocket_speeds_from_row_speeds(
            row_speeds_m_s(run.radius_m, run.speed_m_s, offsets), vehicle.sprocket_radius_m)

    def sprocket_speeds_rad_s(self, time_s: float, rotated_deg: float) -> np.ndarray:
        return self._omega * ramp_factor(time_s, self.ramp_s)


class StraightSteering:
    """Equal speed on every row: the reference for straight-line drift checks."""

    name = "straight"

    def __init__(self, vehicle: VehicleParams, run: RunParams) -> None:
        self.ramp_s = run.ramp_s
        self._omega = np.full(len(vehicle.row_offsets_m),
                              run.speed_m_s / vehicle.sprocket_radius_m)

    def sprocket_speeds_rad_s(self, time_s: float, rotated_deg: float) -> np.ndarray:
        return self._omega * ramp_factor(time_s, self.ramp_s)
