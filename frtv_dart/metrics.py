"""The study's trajectory metrics, in the start frame.

Start frame: origin at the vehicle centre when driving starts, +y along the initial heading,
+x to its right. The ideal right turn at rotated angle theta is (R(1 - cos theta), R sin theta);
a left turn mirrors x. The error at a sample is the distance from the ideal point at the
heading actually reached there (see the study's definition), in percent of R_target.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

SAMPLE_COLUMNS = ["theta_deg", "x_mm", "y_mm", "tan_theta", "error_mm", "error_pct"]


def ideal_point_m(theta_rad, radius_m: float, direction: str = "right"):
    """Ideal circle point (x, y) at rotated angle theta for the target radius."""
    theta_rad = np.asarray(theta_rad, dtype=float)
    x = radius_m * (1.0 - np.cos(theta_rad))
    y = radius_m * np.sin(theta_rad)
    return (x if direction == "right" else -x), y


def position_error(x, y, theta_rad, radius, direction: str = "right"):
    """The study's error: |(x, y) - ideal point at theta|, in the units of x, y and radius."""
    ix, iy = ideal_point_m(theta_rad, radius, direction)
    return np.hypot(np.asarray(x, dtype=float) - ix, np.asarray(y, dtype=float) - iy)


def crossings(theta_deg: np.ndarray, values: np.ndarray, targets_deg: np.ndarray) -> np.ndarray:
    """Values at the first crossing of each target angle, interpolated between steps.

    Args:
        theta_deg: rotated angle at each step (n,).
        values: quantities at each step (n, m).
        targets_deg: angles to find (k,).

    Returns:
        (k, m) array; a row is NaN where the angle is never reached.
    """
    theta_deg = np.asarray(theta_deg, dtype=float)
    values = np.asarray(values, dtype=float).reshape(len(theta_deg), -1)
    out = np.full((len(targets_deg), values.shape[1]), np.nan)
    running_max = np.maximum.accumulate(theta_deg)
    for i, target in enumerate(targets_deg):
        k = int(np.searchsorted(running_max, target, side="left"))
        if k >= len(theta_deg):
            continue
        if k == 0 or theta_deg[k] == target:
            out[i] = values[k]
            continue
        t0, t1 = theta_deg[k - 1], theta_deg[k]
        w = (target - t0) / (t1 - t0)
        out[i] = values[k - 1] + w * (values[k] - values[k - 1])
    return out


def sample_angles_deg(max_heading_deg: float, step_deg: float) -> np.ndarray:
    """0, step, 2 step, ... up to the maximum heading (inclusive when it lands on a step)."""
    n = int(np.floor(max_heading_deg / step_deg + 1e-9))
    return step_deg * np.arange(n + 1)


def samples_table(theta_deg: np.ndarray, x_m: np.ndarray, y_m: np.ndarray, radius_m: float,
                  direction: str, targets_deg: np.ndarray) -> pd.DataFrame:
    """One row per reached target angle, in the source's table layout (mm, deg)."""
    xy = crossings(theta_deg, np.column_stack([x_m, y_m]), targets_deg)
    reached = ~np.isnan(xy[:, 0])
    theta = np.asarray(targets_deg, dtype=float)[reached]
    x_mm, y_mm = 1000.0 * xy[reached, 0], 1000.0 * xy[reached, 1]
    radius_mm = 1000.0 * radius_m
    error_mm = position_error(x_mm, y_mm, np.radians(theta), radius_mm, direction)
    return pd.DataFrame({
        "theta_deg": theta,
        "x_mm": x_mm,
        "y_mm": y_mm,
        "tan_theta": np.tan(np.radians(theta)),
        "error_mm": error_mm,
        "error_pct": 100.0 * error_mm / radius_mm,
    }, columns=SAMPLE_COLUMNS)


def table_error_mm(table: pd.DataFrame) -> np.ndarray:
    """The study's error recomputed from a table in the source's layout (radius_mm, tan_theta)."""
    theta = np.arctan(table["tan_theta"].to_numpy(dtype=float))
    return position_error(table["x_mm"], table["y_mm"], theta,
                          table["radius_mm"].to_numpy(dtype=float))
