"""Plain parameter records of the model: vehicle, ground, simulation and one run.

These dataclasses are the only inputs the core accepts. They check their own ranges in
``__post_init__`` so that a bad value is refused before any simulation starts, with a message
that names the setting by its full config key (``run.radius_m must be > 0, got -5``).
The pipeline registers the same classes as Hydra structured-config schemas.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

DIRECTIONS = ("right", "left")


class ConfigError(ValueError):
    """A setting is outside its allowed range; the message names the setting."""


def _require(ok: bool, key: str, value: object, allowed: str) -> None:
    if not ok:
        raise ConfigError(f"{key} must be {allowed}, got {value!r}")


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _positive(key: str, value: object) -> None:
    _require(_is_number(value) and value > 0, key, value, "a finite number > 0")


def _non_negative(key: str, value: object) -> None:
    _require(_is_number(value) and value >= 0, key, value, "a finite number >= 0")


@dataclass
class VehicleParams:
    """Geometry, masses and drive of the four-row tracked vehicle.

    Frame convention (body frame): origin at the vehicle's plan centre on the track-ground
    plane, +x to the right, +y forward, +z up. Row offsets are the rows' lateral centre
    positions along +x (the study's D_i are these, signed by the turn direction).
    """

    name: str = "frtv"
    total_mass_kg: float = 25000.0
    underwater_weight_kg: float = 10000.0
    sprocket_radius_m: float = 0.2245
    row_offsets_m: list[float] = field(default_factory=lambda: [-2.1, -1.1, 1.1, 2.1])
    track_contact_length_m: float = 2.6
    track_width_m: float = 0.8
    row_mass_kg: float = 2000.0
    row_height_m: float = 1.0
    row_length_m: float = 3.4
    sprocket_mass_kg: float = 150.0
    body_size_m: list[float] = field(default_factory=lambda: [5.0, 6.0, 2.8])
    body_com_height_m: float = 2.3
    buoyancy_centre_height_m: float = 2.8
    max_motor_torque_n_m: float = 60000.0

    def __post_init__(self) -> None:
        p = "vehicle"
        _require(isinstance(self.name, str) and self.name != "", f"{p}.name", self.name,
                 "a non-empty string")
        for key in ("total_mass_kg", "sprocket_radius_m", "track_contact_length_m",
                    "track_width_m", "row_mass_kg", "row_height_m", "row_length_m",
                    "sprocket_mass_kg", "body_com_height_m", "buoyancy_centre_height_m",
                    "max_motor_torque_n_m"):
            _positive(f"{p}.{key}", getattr(self, key))
        _require(_is_number(self.underwater_weight_kg)
                 and 0 < self.underwater_weight_kg <= self.total_mass_kg,
                 f"{p}.underwater_weight_kg", self.underwater_weight_kg,
                 f"in (0, vehicle.total_mass_kg={self.total_mass_kg}]")
        _require(len(self.body_size_m) == 3 and all(_is_number(v) and v > 0
                                                   for v in self.body_size_m),
                 f"{p}.body_size_m", list(self.body_size_m), "three numbers > 0 (x, y, z)")
        offsets = list(self.row_offsets_m)
        _require(len(offsets) == 4 and all(_is_number(v) for v in offsets),
                 f"{p}.row_offsets_m", offsets, "four finite numbers (m, +x to the right)")
        _require(offsets == sorted(offsets), f"{p}.row_offsets_m", offsets,
                 "sorted from left to right")
        gaps = [b - a for a, b in zip(offsets, offsets[1:])]
        _require(min(gaps) >= self.track_width_m, f"{p}.row_offsets_m", offsets,
                 f"spaced at least vehicle.track_width_m={self.track_width_m} apart "
                 "(rows would overlap)")
        _require(self.track_contact_length_m <= self.row_length_m,
                 f"{p}.track_contact_length_m", self.track_contact_length_m,
                 f"<= vehicle.row_length_m={self.row_length_m}")
        parts_kg = 4 * (self.row_mass_kg + self.sprocket_mass_kg)
        _require(parts_kg < self.total_mass_kg, f"{p}.row_mass_kg", self.row_mass_kg,
                 f"small enough that 4 rows and 4 sprockets weigh less than "
                 f"vehicle.total_mass_kg={self.total_mass_kg}")

    @property
    def body_mass_kg(self) -> float:
        """Mass of the rigidly joined device, frame and buoyancy module."""
        return self.total_mass_kg - 4 * (self.row_mass_kg + self.sprocket_mass_kg)


@dataclass
class GroundParams:
    """The study's track-ground contact law (Eqs. 1-3) and its coefficients.

    f_n = k * delta**n + c(delta) * delta_dot, c ramping from 0 to c_max over d_max;
    f_f = mu(v) * f_n with mu rising to mu_s at v_s and blending to mu_d at v_d.
    Stiffness and damping are per contact point.
    """

    name: str = "hard"
    stiffness_n_per_m_n: float = 2.0e7
    exponent_n: float = 1.5
    damping_max_n_s_per_m: float = 3.0e4
    damping_depth_m: float = 0.002
    mu_static: float = 0.6
    mu_dynamic: float = 0.5
    static_speed_m_s: float = 0.02
    dynamic_speed_m_s: float = 0.1
    points_along: int = 8
    points_across: int = 1

    def __post_init__(self) -> None:
        p = "ground"
        for key in ("stiffness_n_per_m_n", "exponent_n", "damping_depth_m",
                    "static_speed_m_s"):
            _positive(f"{p}.{key}", getattr(self, key))
        _non_negative(f"{p}.damping_max_n_s_per_m", self.damping_max_n_s_per_m)
        _require(_is_number(self.exponent_n) and 1.0 <= self.exponent_n <= 3.0,
                 f"{p}.exponent_n", self.exponent_n, "in [1, 3]")
        _require(_is_number(self.mu_static) and 0 < self.mu_static <= 2.0,
                 f"{p}.mu_static", self.mu_static, "in (0, 2]")
        _require(_is_number(self.mu_dynamic) and 0 < self.mu_dynamic <= self.mu_static,
                 f"{p}.mu_dynamic", self.mu_dynamic, f"in (0, ground.mu_static={self.mu_static}]")
        _require(_is_number(self.dynamic_speed_m_s)
                 and self.dynamic_speed_m_s > self.static_speed_m_s,
                 f"{p}.dynamic_speed_m_s", self.dynamic_speed_m_s,
                 f"> ground.static_speed_m_s={self.static_speed_m_s}")
        _require(isinstance(self.points_along, int) and not isinstance(self.points_along, bool)
                 and 8 <= self.points_along <= 256, f"{p}.points_along", self.points_along,
                 "an integer in [8, 256]")
        _require(isinstance(self.points_across, int) and not isinstance(self.points_across, bool)
                 and 1 <= self.points_across <= 8, f"{p}.points_across", self.points_across,
                 "an integer in [1, 8]")


@dataclass
class SimParams:
    """Time stepping and output sampling."""

    dt_s: float = 0.005
    settle_s: float = 0.5
    output_rate_hz: float = 20.0
    max_tilt_deg: float = 30.0
    max_sinkage_m: float = 0.5
    max_speed_factor: float = 3.0
    stall_window_s: float = 10.0

    def __post_init__(self) -> None:
        p = "sim"
        _require(_is_number(self.max_tilt_deg) and 0 < self.max_tilt_deg < 90,
                 f"{p}.max_tilt_deg", self.max_tilt_deg, "in (0, 90) deg")
        _positive(f"{p}.max_sinkage_m", self.max_sinkage_m)
        _require(_is_number(self.max_speed_factor) and self.max_speed_factor > 1,
                 f"{p}.max_speed_factor", self.max_speed_factor, "a number > 1")
        _positive(f"{p}.stall_window_s", self.stall_window_s)
        _require(_is_number(self.dt_s) and 0 < self.dt_s <= 0.02, f"{p}.dt_s", self.dt_s,
                 "in (0, 0.02] s")
        _non_negative(f"{p}.settle_s", self.settle_s)
        _require(_is_number(self.output_rate_hz) and 0 < self.output_rate_hz <= 1.0 / self.dt_s,
                 f"{p}.output_rate_hz", self.output_rate_hz,
                 f"in (0, 1/sim.dt_s={1.0 / self.dt_s:g}] Hz")


@dataclass
class RunParams:
    """One commanded turn: the target circle and how far to drive it."""

    radius_m: float = 30.0
    speed_m_s: float = 0.7
    direction: str = "right"
    initial_heading_deg: float = 0.0
    max_heading_deg: float = 40.0
    theta_step_deg: float = 5.0
    ramp_s: float = 0.5
    time_limit_s: float | None = None

    def __post_init__(self) -> None:
        p = "run"
        _require(_is_number(self.radius_m) and 1.0 <= self.radius_m <= 10000.0,
                 f"{p}.radius_m", self.radius_m, "in [1, 10000] m")
        _require(_is_number(self.speed_m_s) and 0 < self.speed_m_s <= 5.0,
                 f"{p}.speed_m_s", self.speed_m_s, "in (0, 5] m/s")
        _require(self.direction in DIRECTIONS, f"{p}.direction", self.direction,
                 " or ".join(DIRECTIONS))
        _require(_is_number(self.initial_heading_deg), f"{p}.initial_heading_deg",
                 self.initial_heading_deg, "a finite number (deg)")
        _require(_is_number(self.max_heading_deg) and 0 < self.max_heading_deg < 360,
                 f"{p}.max_heading_deg", self.max_heading_deg, "in (0, 360) deg")
        _require(_is_number(self.theta_step_deg) and 0 < self.theta_step_deg <= self.max_heading_deg,
                 f"{p}.theta_step_deg", self.theta_step_deg,
                 f"in (0, run.max_heading_deg={self.max_heading_deg}] deg")
        _non_negative(f"{p}.ramp_s", self.ramp_s)
        if self.time_limit_s is not None:
            _positive(f"{p}.time_limit_s", self.time_limit_s)

    @property
    def effective_time_limit_s(self) -> float:
        """The run's time limit: the given one, or three times the ideal driving time."""
        if self.time_limit_s is not None:
            return float(self.time_limit_s)
        ideal_s = math.radians(self.max_heading_deg) * self.radius_m / self.speed_m_s
        return 3.0 * ideal_s + self.ramp_s + 10.0


def check_time_step(vehicle: VehicleParams, ground: GroundParams, sim: SimParams) -> None:
    """Refuse a time step too large for the contact law's stiffest modes.

    The vertical contact mode (all points at static sinkage, total mass) must have
    omega * dt <= 0.5, and the friction's slope at zero slip (a damper c = 2 mu_s W / v_s on the
    full mass) must satisfy c dt / m <= 1.5. Semi-implicit Euler is stable to c dt / m < 2; on the
    default ground the 20 deg error moves by 0.1 % at the limit and by 5 % at 1.25 times it.
    """
    g = 9.81
    n_points = 4 * ground.points_along * ground.points_across
    weight_n = vehicle.underwater_weight_kg * g
    sinkage = (weight_n / n_points / ground.stiffness_n_per_m_n) ** (1.0 / ground.exponent_n)
    stiffness = n_points * ground.exponent_n * ground.stiffness_n_per_m_n * sinkage ** (
        ground.exponent_n - 1.0)
    omega = math.sqrt(stiffness / vehicle.total_mass_kg)
    dt_contact = 0.5 / omega
    dt_friction = 1.5 * vehicle.total_mass_kg * ground.static_speed_m_s / (
        2.0 * ground.mu_static * weight_n)
    limit = min(dt_contact, dt_friction)
    _require(sim.dt_s <= limit, "sim.dt_s", sim.dt_s,
             f"<= {limit:.4g} s for this ground (contact stiffness and friction slope)")
