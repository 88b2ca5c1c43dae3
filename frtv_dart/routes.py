"""Routes of straights and arcs, four ways to drive them, and the errors along them.

A route starts at the vehicle centre's start (the start frame's origin, heading +y) and chains
segments: a straight of a length, or an arc of a radius, a swept angle and a direction. The
drivers answer the simulation loop with sprocket speeds from the vehicle's position and heading:

- ``basic``: Eqs. 16-17 per segment (straights at equal row speeds), each segment ending when
  the vehicle has passed its end (an arc: when it has swept its angle about the arc's ideal
  centre);
- ``compensated``: the same, each arc driven by the compensated law, theta being the angle swept
  about that arc's own ideal centre from the arc's start;
- ``tracker``: pure pursuit of the route geometry: the curvature that reaches the route point a
  lookahead distance ahead, turned into row speeds through Eqs. 16-17;
- ``tracker_ff``: the tracker around the compensated law's curvature as feed-forward.

Curvature is signed positive for a right turn; with row offsets x_i (+ right), Eqs. 16-17 give
omega_i = V (1 - x_i kappa) / SR for any kappa, straight included.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from frtv_dart import kinematics, metrics
from frtv_dart.params import ConfigError, VehicleParams, _is_number, _require
from frtv_dart.steering import ramp_factor

MAX_SEGMENTS = 24
DRIVERS = ("basic", "compensated", "tracker", "tracker_ff")
COMPENSATED = ("compensated", "tracker_ff")
ROUTE_SAMPLE_COLUMNS = ["t_s", "s_m", "segment", "x_m", "y_m", "cross_track_m",
                        "heading_error_deg"]


@dataclass
class Segment:
    """A straight (``length_m``) or an arc (``radius_m``, ``angle_deg``, ``direction``)."""

    kind: str = "straight"
    length_m: float | None = None
    radius_m: float | None = None
    angle_deg: float | None = None
    direction: str = "right"


@dataclass
class RouteParams:
    """A route: its name and its segments (see ``Segment``)."""

    name: str = "route"
    segments: list = field(default_factory=list)

    def __post_init__(self) -> None:
        _require(isinstance(self.name, str) and self.name.strip() != "", "route.name",
                 self.name, "a non-empty name")
        _require(isinstance(self.segments, list) and 1 <= len(self.segments) <= MAX_SEGMENTS,
                 "route.segments", self.segments, f"a list of 1 to {MAX_SEGMENTS} segments")
        self.segments = [s if isinstance(s, Segment) else _segment(s, k)
                         for k, s in enumerate(self.segments)]

    @property
    def length_m(self) -> float:
        return float(sum(p.length_m for p in place(self)))

    def check_for(self, vehicle: VehicleParams) -> None:
        """Refuse arcs tighter than the vehicle can drive with its inner row moving forward."""
        minimum = max(abs(x) for x in vehicle.row_offsets_m)
        for k, seg in enumerate(self.segments):
            if seg.kind == "arc":
                _require(seg.radius_m > minimum, f"route.segments[{k}].radius_m", seg.radius_m,
                         f"> {minimum:g} m (the outermost row's offset: the vehicle's "
                         "tightest turn with every row driving forward)")

    def mirrored(self) -> "RouteParams":
        """The same route with every arc's direction swapped."""
        flip = {"right": "left", "left": "right"}
        return RouteParams(self.name, [Segment(s.kind, s.length_m, s.radius_m, s.angle_deg,
                                               flip[s.direction] if s.kind == "arc"
                                               else s.direction) for s in self.segments])


@dataclass
class DriveParams:
    """How a route is driven: the driver, its speed, the tracker's gain and the update rate."""

    driver: str = "tracker"
    speed_m_s: float = 0.7
    lookahead_m: float = 4.0
    control_period_s: float = 0.02
    ramp_s: float = 0.5
    time_limit_s: float | None = None  # null: three times the ideal driving time, plus 10 s

    def __post_init__(self) -> None:
        p = "drive"
        _require(self.driver in DRIVERS, f"{p}.driver", self.driver, "one of "
                 + ", ".join(DRIVERS))
        _require(_is_number(self.speed_m_s) and 0 < self.speed_m_s <= 5, f"{p}.speed_m_s",
                 self.speed_m_s, "in (0, 5] m/s")
        _require(_is_number(self.lookahead_m) and 0.5 <= self.lookahead_m <= 50,
                 f"{p}.lookahead_m", self.lookahead_m, "in [0.5, 50] m")
        _require(_is_number(self.control_period_s) and 0 < self.control_period_s <= 0.5,
                 f"{p}.control_period_s", self.control_period_s, "in (0, 0.5] s")
        _require(_is_number(self.ramp_s) and 0 <= self.ramp_s <= 60, f"{p}.ramp_s",
                 self.ramp_s, "in [0, 60] s")
        _require(self.time_limit_s is None or (_is_number(self.time_limit_s)
                                               and self.time_limit_s > 0),
                 f"{p}.time_limit_s", self.time_limit_s, "null or a number > 0 (s)")

    def effective_time_limit_s(self, route: "RouteParams") -> float:
        """The given time limit, or three times the route's ideal driving time plus 10 s."""
        if self.time_limit_s is not None:
            return float(self.time_limit_s)
        return 3.0 * route.length_m / self.speed_m_s + self.ramp_s + 10.0


def _segment(value, k: int) -> Segment:
    key = f"route.segments[{k}]"
    if not isinstance(value, dict):
        raise ConfigError(f"{key} must be a segment (kind: straight or arc), got {value!r}")
    unknown = set(value) - set(Segment.__dataclass_fields__)
    if unknown:
        raise ConfigError(f"{key}.{sorted(unknown)[0]} is not a segment setting")
    seg = Segment(**value)
    _require(seg.kind in ("straight", "arc"), f"{key}.kind", seg.kind, "straight or arc")
    for name in (("radius_m", "angle_deg") if seg.kind == "straight" else ("length_m",)):
        if getattr(seg, name) is not None:
            raise ConfigError(f"{key}.{name} is not a setting of a {seg.kind} segment "
                              f"(a straight has length_m; an arc radius_m, angle_deg, direction)")
    if seg.kind == "straight":
        _require(_is_number(seg.length_m) and 0 < seg.length_m <= 10000, f"{key}.length_m",
                 seg.length_m, "in (0, 10000] m")
    else:
        _require(_is_number(seg.radius_m) and 0 < seg.radius_m <= 10000, f"{key}.radius_m",
                 seg.radius_m, "in (0, 10000] m")
        _require(_is_number(seg.angle_deg) and 0 < seg.angle_deg <= 360, f"{key}.angle_deg",
                 seg.angle_deg, "in (0, 360] deg")
        _require(seg.direction in ("right", "left"), f"{key}.direction", seg.direction,
                 "right or left")
    return seg


def _right(heading_rad: float) -> np.ndarray:
    """The right-hand unit vector of a heading (clockwise from +y)."""
    return np.array([math.cos(heading_rad), -math.sin(heading_rad)])


def _forward(heading_rad: float) -> np.ndarray:
    return np.array([math.sin(heading_rad), math.cos(heading_rad)])


@dataclass(frozen=True)
class Placed:
    """A segment placed in the start frame: its start pose, length and (arcs) centre."""

    index: int
    segment: Segment
    start: np.ndarray
    heading_rad: float
    length_m: float
    s0_m: float
    centre: np.ndarray | None = None
    sign: float = 0.0  # +1 right arc, -1 left arc, 0 straight

    @property
    def curvature_1_m(self) -> float:
        return self.sign / self.segment.radius_m if self.sign else 0.0

    def progress(self, x: float, y: float) -> float:
        """How far along the segment the point (x, y) is: metres (straight) or, for an arc,
        the angle swept about its ideal centre from its start ray, in degrees. (Plain floats:
        the drivers call it at their update rate.)"""
        (sx, sy), h = self.start.tolist(), self.heading_rad
        if not self.sign:
            return (x - sx) * math.sin(h) + (y - sy) * math.cos(h)
        cx, cy = self.centre.tolist()
        r0x, r0y, rx, ry = sx - cx, sy - cy, x - cx, y - cy
        swept = math.atan2(r0x * ry - r0y * rx, r0x * rx + r0y * ry)  # counter-clockwise +
        return math.degrees(-self.sign * swept)

    def end_progress(self) -> float:
        return self.length_m if not self.sign else self.segment.angle_deg


def place(route: RouteParams) -> list[Placed]:
    """Every segment with its start pose, in order."""
    placed, p, heading, s = [], np.zeros(2), 0.0, 0.0
    for k, seg in enumerate(route.segments):
        if seg.kind == "straight":
            placed.append(Placed(k, seg, p.copy(), heading, seg.length_m, s))
            p = p + seg.length_m * _forward(heading)
        else:
            sign = 1.0 if seg.direction == "right" else -1.0
            centre = p + sign * seg.radius_m * _right(heading)
            length = seg.radius_m * math.radians(seg.angle_deg)
            placed.append(Placed(k, seg, p.copy(), heading, length, s, centre, sign))
            heading += sign * math.radians(seg.angle_deg)
            p = centre - sign * seg.radius_m * _right(heading)
        s += placed[-1].length_m
    return placed


@dataclass
class Polyline:
    """The route densely sampled: points, headings, curvatures and arc lengths."""

    xy: np.ndarray
    heading_rad: np.ndarray
    curvature_1_m: np.ndarray
    s_m: np.ndarray
    segment: np.ndarray

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])


def polyline(route: RouteParams, spacing_m: float = 0.05) -> Polyline:
    """The route as points ``spacing_m`` apart (each segment's ends included)."""
    xy, heading, curvature, s, segment = [], [], [], [], []
    for seg in place(route):
        n = max(2, int(math.ceil(seg.length_m / spacing_m)) + 1)
        u = np.linspace(0.0, seg.length_m, n)
        if not seg.sign:
            pts = seg.start + np.outer(u, _forward(seg.heading_rad))
            hd = np.full(n, seg.heading_rad)
        else:
            hd = seg.heading_rad + seg.sign * u / seg.segment.radius_m
            pts = seg.centre - seg.sign * seg.segment.radius_m * np.column_stack(
                [np.cos(hd), -np.sin(hd)])
        xy.append(pts)
        heading.append(hd)
        curvature.append(np.full(n, seg.curvature_1_m))
        s.append(seg.s0_m + u)
        segment.append(np.full(n, seg.index))
    return Polyline(np.vstack(xy), np.concatenate(heading), np.concatenate(curvature),
                    np.concatenate(s), np.concatenate(segment))


def row_speeds(vehicle: VehicleParams, speed_m_s: float, curvature_1_m: float) -> np.ndarray:
    """Eqs. 16-17 for a signed curvature: omega_i = V (1 - x_i kappa) / SR."""
    offsets = np.asarray(vehicle.row_offsets_m, dtype=float)
    return speed_m_s * (1.0 - offsets * curvature_1_m) / vehicle.sprocket_radius_m


class RouteTask:
    """What the simulation loop drives for a route (see ``frtv_dart.simulate.drive_task``).

    The open-loop drivers (basic, compensated) execute the segment list from where the vehicle
    is: each segment is laid from the vehicle's pose when it starts (a straight along the
    heading it has then, an arc about the ideal centre R to its side), as a vehicle without a
    position fix would. The trackers follow the route as planned. Either way the task keeps
    each segment as it was laid and when (``starts``: segment, t, and the start x, y and
    heading of the segment as laid).

    The driver's command is refreshed every ``drive.control_period_s`` (a vehicle
    controller's rate, independent of the physics step) and held in between.

    Args:
        vehicle, route, drive: validated parameters.
        compensation: the fitted compensation (``compensation.Compensation``) the compensated
            drivers need, valid for theta up to ``max_theta_deg`` (held beyond it).
    """

    def __init__(self, vehicle: VehicleParams, route: RouteParams, drive: DriveParams,
                 compensation=None, max_theta_deg: float = 360.0,
                 use_alpha: bool = True) -> None:
        if drive.driver in COMPENSATED and compensation is None:
            raise ConfigError(f"drive.driver={drive.driver} needs fitted coefficients "
                              "(drive.coefficients)")
        self.vehicle, self.route, self.drive = vehicle, route, drive
        self.driver = drive.driver
        self.open_loop = drive.driver in ("basic", "compensated")
        self.compensation, self.max_theta_deg, self.use_alpha = (compensation, max_theta_deg,
                                                                 use_alpha)
        self.planned = place(route)
        self.path = polyline(route)
        # The route's points as floats for the nearest-point walk, each joint's repeated point
        # once (the first, as the segment that ends there), with their indices in the path.
        xy = self.path.xy
        distinct = np.r_[True, np.hypot(*np.diff(xy, axis=0).T) > 1e-9]
        self._walk = np.flatnonzero(distinct).tolist()
        self._path_x, self._path_y = xy[distinct, 0].tolist(), xy[distinct, 1].tolist()
        # The pursuit's look-up of the route, as floats too.
        self._s, self._xy = self.path.s_m.tolist(), xy.tolist()
        self._curvature = self.path.curvature_1_m.tolist()
        self._ramp_s, self._period_s = drive.ramp_s, drive.control_period_s - 1e-9
        self.current = 0
        self.segment = self.planned[0]  # as driven: re-laid from the vehicle for open loop
        self.starts: list[tuple[int, float, float, float, float]] = []
        self.progress = 0.0  # along the current segment: deg swept on an arc, m on a straight
        self.theta = 0.0  # the angle swept about the current arc's ideal centre (0 on straights)
        self._nearest = 0
        self._raw: float | None = None  # the current arc's last wrapped swept angle
        self._unwrapped = 0.0
        self._next_update_s = -math.inf
        self._speeds = np.zeros(len(vehicle.row_offsets_m))
        self.finished = False

    # -------------------------------------------------------------------------- geometry
    def _begin(self, index: int, t: float, x: float, y: float, heading_deg: float) -> None:
        self.current = index
        planned = self.planned[index]
        self.segment = (relay(planned, np.array([x, y]), math.radians(heading_deg))
                        if self.open_loop else planned)
        laid = self.segment
        self.starts.append((index, t, float(laid.start[0]), float(laid.start[1]),
                            math.degrees(laid.heading_rad)))
        self._raw = None

    def _progress(self, seg: Placed, x: float, y: float) -> float:
        """The segment's progress, an arc's swept angle unwrapped across +-180 deg (atan2
        alone could never reach the end of an arc of 180 deg or more)."""
        raw = seg.progress(x, y)
        if not seg.sign:
            return raw
        if self._raw is None:
            self._raw, self._unwrapped = raw, raw
        else:
            self._unwrapped += kinematics.wrap_deg(raw - self._raw)
            self._raw = raw
        return self._unwrapped

    def _project(self, x: float, y: float) -> int:
        """Index of the route point nearest (x, y), walked to from the last one (the vehicle
        moves along the route a few centimetres per update, and the distance to a route whose
        radii are metres has one minimum near it)."""
        xs, ys = self._path_x, self._path_y
        k, last = self._nearest, len(xs) - 1
        best = (xs[k] - x) ** 2 + (ys[k] - y) ** 2
        for step in (1, -1):
            while 0 <= k + step <= last:
                d2 = (xs[k + step] - x) ** 2 + (ys[k + step] - y) ** 2
                if d2 >= best:
                    break
                k, best = k + step, d2
        self._nearest = k
        return self._walk[k]

    def _feed_forward(self) -> float:
        seg = self.segment
        if not seg.sign:
            return 0.0
        if self.driver == "basic":
            return seg.curvature_1_m
        theta = min(max(self.progress, 0.0), self.max_theta_deg)
        radius = self.compensation.commanded_radius_m(seg.segment.radius_m, theta,
                                                      self.use_alpha)
        return seg.sign / radius

    def _pursuit(self, x: float, y: float, heading_rad: float) -> tuple[float, float]:
        """Pure pursuit's curvature, and the route's curvature at the vehicle."""
        k = self._project(x, y)
        s, length = self._s, self._s[-1]
        s_target = s[k] + self.drive.lookahead_m
        if s_target <= length:  # the first route point at or past it
            tx, ty = self._xy[min(bisect.bisect_left(s, s_target), len(s) - 1)]
        else:  # past the end: straight on along the last heading
            (tx, ty), last = self._xy[-1], float(self.path.heading_rad[-1])
            tx, ty = (tx + (s_target - length) * math.sin(last),
                      ty + (s_target - length) * math.cos(last))
        dx, dy = tx - x, ty - y
        x_l = dx * math.cos(heading_rad) - dy * math.sin(heading_rad)  # to the right
        distance2 = dx * dx + dy * dy
        return (2.0 * x_l / distance2 if distance2 > 1e-9 else 0.0), self._curvature[k]

    # -------------------------------------------------------------------------- loop
    def command(self, t: float, x: float, y: float, heading_deg: float) -> np.ndarray:
        if t >= self._next_update_s:
            self._next_update_s = t + self._period_s
            self._update(t, x, y, heading_deg)
        if t >= self._ramp_s:
            return self._speeds
        return self._speeds * ramp_factor(t, self._ramp_s)

    def _update(self, t: float, x: float, y: float, heading_deg: float) -> None:
        if not self.starts:
            self._begin(0, t, x, y, heading_deg)
        self.progress = self._progress(self.segment, x, y)
        while self.progress >= self.segment.end_progress():
            if self.current == len(self.planned) - 1:
                self.finished = True
                break
            self._begin(self.current + 1, t, x, y, heading_deg)
            self.progress = self._progress(self.segment, x, y)
        self.theta = self.progress if self.segment.sign else 0.0
        if self.open_loop:
            curvature = self._feed_forward()
        else:
            pursuit, on_route = self._pursuit(x, y, math.radians(heading_deg))
            curvature = pursuit if self.driver == "tracker" else (
                self._feed_forward() + pursuit - on_route)
        self._speeds = row_speeds(self.vehicle, self.drive.speed_m_s, curvature)

    def observe(self, x: float, y: float, heading_deg: float) -> None:
        pass

    def done(self) -> bool:
        return self.finished


def relay(planned: Placed, start: np.ndarray, heading_rad: float) -> Placed:
    """A segment laid from another pose: same shape, its start and (arcs) centre moved."""
    centre = None
    if planned.sign:
        centre = start + planned.sign * planned.segment.radius_m * _right(heading_rad)
    return Placed(planned.index, planned.segment, np.asarray(start, float).copy(), heading_rad,
                  planned.length_m, planned.s0_m, centre, planned.sign)


def segment_of_rows(t_s: np.ndarray, starts) -> np.ndarray:
    """The segment being driven at each time (the last one started at or before it)."""
    times = np.array([s[1] for s in starts], dtype=float)
    index = np.array([s[0] for s in starts], dtype=int)
    k = np.searchsorted(times, np.asarray(t_s, float), side="right") - 1
    return index[np.clip(k, 0, len(index) - 1)]


def route_samples(route: RouteParams, trajectory: pd.DataFrame, starts) -> pd.DataFrame:
    """The route errors at every trajectory row, against the segment being driven (as
    planned): the distance along the route, the signed cross-track error (positive right of
    the route) and the heading error."""
    t = trajectory["t_s"].to_numpy(float)
    xy = trajectory[["x_m", "y_m"]].to_numpy(dtype=float)
    heading = trajectory["heading_deg"].to_numpy(float)
    segment = segment_of_rows(t, starts) if len(t) else np.zeros(0, int)
    s = np.empty(len(t))
    cross = np.empty(len(t))
    planned_heading = np.empty(len(t))
    for seg in place(route):
        rows = segment == seg.index
        if not rows.any():
            continue
        d = xy[rows] - seg.start
        if not seg.sign:
            along = d @ _forward(seg.heading_rad)
            cross[rows] = d @ _right(seg.heading_rad)
            s[rows] = seg.s0_m + np.clip(along, 0.0, seg.length_m)
            planned_heading[rows] = seg.heading_rad
            continue
        r = xy[rows] - seg.centre
        r0 = seg.start - seg.centre
        swept = np.unwrap(np.arctan2(r0[0] * r[:, 1] - r0[1] * r[:, 0], r @ r0))
        swept = np.clip(-seg.sign * swept, 0.0, math.radians(seg.segment.angle_deg))
        radius = seg.segment.radius_m
        cross[rows] = seg.sign * (radius - np.hypot(r[:, 0], r[:, 1]))
        s[rows] = seg.s0_m + radius * swept
        planned_heading[rows] = seg.heading_rad + seg.sign * swept
    heading_error = (heading - np.degrees(planned_heading) + 180.0) % 360.0 - 180.0
    return pd.DataFrame({"t_s": t, "s_m": s, "segment": segment, "x_m": xy[:, 0],
                         "y_m": xy[:, 1], "cross_track_m": cross,
                         "heading_error_deg": heading_error}, columns=ROUTE_SAMPLE_COLUMNS)


def arc_error(seg: Placed, start: tuple, trajectory: pd.DataFrame, end_s: float) -> float:
    """The source's error of one arc as its driver laid it (open loop: from the vehicle's pose
    when the arc began; trackers: as planned): |rho - R| (m) where the path crosses the ray at
    the arc's angle about the arc's ideal centre; NaN when the path does not reach that ray by about
    ``end_s`` (the time the arc was done)."""
    _, t0, x0, y0, heading0_deg = start
    # The arc ends on the driver's clock, between two output rows: read a little past it.
    rows = trajectory[(trajectory["t_s"] >= t0 - 1e-9) & (trajectory["t_s"] <= end_s + 1.0)]
    if len(rows) < 2:
        return float("nan")
    h = math.radians(heading0_deg)
    d = rows[["x_m", "y_m"]].to_numpy(float) - np.array([x0, y0])
    # The arc's own start frame, from the exact pose it was laid from.
    x_local = np.concatenate([[0.0], d @ _right(h)])
    y_local = np.concatenate([[0.0], d @ _forward(h)])
    direction = seg.segment.direction
    radius = seg.segment.radius_m
    theta = metrics.swept_angle_deg_series(x_local, y_local, radius, direction)
    hit = metrics.ray_crossings(theta, x_local, y_local, radius, direction,
                                np.array([seg.segment.angle_deg]))[0]
    if np.isnan(hit[0]):
        return float("nan")
    return float(abs(metrics.radial_error(hit[0], hit[1], radius, direction)))


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e * e))) if len(e) else float("nan")


def _max_abs(e: np.ndarray) -> float:
    return float(np.abs(e).max()) if len(e) else float("nan")


def route_metrics(route: RouteParams, samples: pd.DataFrame, trajectory: pd.DataFrame,
                  starts) -> dict:
    """Per segment and overall: cross-track error (max, RMS, at the segment's end) and heading
    error against the route; per arc also the source's error of the arc as laid (m and % of R,
    see ``arc_error``); the distance along the route reached and the time."""
    begun = {s[0]: s for s in starts}
    t_end = float(trajectory["t_s"].max()) if len(trajectory) else 0.0
    out = {"segments": []}
    placed = place(route)
    for seg in placed:
        g = samples[samples["segment"] == seg.index]
        e = g["cross_track_m"].to_numpy(float)
        nxt = begun.get(seg.index + 1)
        end_s = nxt[1] if nxt else t_end
        completed = seg.index in begun and (nxt is not None or samples["s_m"].max()
                                            >= seg.s0_m + seg.length_m - 1e-6)
        row = {"segment": seg.index, "kind": seg.segment.kind, "length_m": seg.length_m,
               "radius_m": seg.segment.radius_m, "angle_deg": seg.segment.angle_deg,
               "direction": seg.segment.direction if seg.sign else None,
               "completed": bool(completed),
               "max_cross_track_m": _max_abs(e), "rms_cross_track_m": _rms(e),
               "end_cross_track_m": float(e[-1]) if len(e) else float("nan"),
               "max_heading_error_deg": _max_abs(g["heading_error_deg"].to_numpy(float)),
               "end_heading_error_deg": float(g["heading_error_deg"].iloc[-1]) if len(g)
               else float("nan"), "arc_error_m": None, "arc_error_pct": None}
        if seg.sign and seg.index in begun:
            err = arc_error(seg, begun[seg.index], trajectory, end_s)
            row["arc_error_m"] = err
            row["arc_error_pct"] = 100.0 * err / seg.segment.radius_m
        out["segments"].append(row)
    e = samples["cross_track_m"].to_numpy(float)
    arcs = [r["arc_error_pct"] for r in out["segments"]
            if r["arc_error_pct"] is not None and math.isfinite(r["arc_error_pct"])]
    out.update(max_cross_track_m=_max_abs(e), rms_cross_track_m=_rms(e),
               end_cross_track_m=float(e[-1]) if len(e) else float("nan"),
               max_heading_error_deg=_max_abs(samples["heading_error_deg"].to_numpy(float)),
               max_arc_error_pct=float(max(arcs)) if arcs else None,
               distance_m=float(samples["s_m"].max()) if len(e) else 0.0,
               time_s=t_end, route_length_m=float(sum(s.length_m for s in placed)))
    return _plain(out)


def _plain(value):
    """Numbers that are not finite become None (strict JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
