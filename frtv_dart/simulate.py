"""One turn on the DART model: step, apply the contact law and the steering law, record."""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from typing import Callable

import numpy as np
import pandas as pd

from frtv_dart import kinematics, metrics
from frtv_dart.contact import TrackContact
from frtv_dart.forces import VehicleForces
from frtv_dart.params import GroundParams, RunParams, SimParams, VehicleParams
from frtv_dart.record import (STATUS_COMPLETED, STATUS_FAILED, STATUS_TIME_LIMIT,
                              TRAJECTORY_COLUMNS, RunRecord, rows_at_rate)
from frtv_dart.steering import SteeringLaw
from frtv_dart.vehicle import build_model, place

Progress = Callable[[float, float], None]


class _Recorder:
    """Per-step state in preallocated arrays (growing by doubling)."""

    def __init__(self, n_dofs: int, n_rows: int, capacity: int) -> None:
        self.n = 0
        self.t = np.empty(capacity)
        self.q = np.empty((capacity, n_dofs))
        self.dq = np.empty((capacity, n_dofs))
        self.cmd = np.empty((capacity, n_rows))
        self.torque = np.empty((capacity, n_rows))
        self.theta = np.empty(capacity)

    def add(self, t, q, dq, cmd, torque, theta) -> None:
        if self.n == len(self.t):
            for name in ("t", "q", "dq", "cmd", "torque", "theta"):
                old = getattr(self, name)
                new = np.empty((2 * len(old),) + old.shape[1:])
                new[: self.n] = old[: self.n]
                setattr(self, name, new)
        k = self.n
        self.t[k] = t
        self.q[k] = q
        self.dq[k] = dq
        self.cmd[k] = cmd
        self.torque[k] = torque
        self.theta[k] = theta
        self.n = k + 1

    def view(self, name: str) -> np.ndarray:
        return getattr(self, name)[: self.n]


def simulate(vehicle: VehicleParams, ground: GroundParams, sim: SimParams, run: RunParams,
             steering: SteeringLaw, steering_config: dict | None = None,
             progress: Progress | None = None) -> RunRecord:
    """Drive one turn until the maximum heading or the time limit.

    Args:
        vehicle, ground, sim, run: validated parameters.
        steering: the law that commands the sprocket speeds.
        steering_config: plain description of the law, stored in the record's config.
        progress: called now and then with (rotated angle deg, simulated s).

    Returns:
        The run's record; its trajectory and samples are in the start frame.
    """
    model = build_model(vehicle, ground, sim.dt_s)
    place(model, run.initial_heading_deg)
    contact = TrackContact(vehicle, ground)
    skeleton, world = model.skeleton, model.world
    dt = sim.dt_s
    n_rows = len(model.sprockets)
    sprocket_bodies = [j.getChildBodyNode() for j in model.sprockets]
    sr = vehicle.sprocket_radius_m
    sign = 1.0 if run.direction == "right" else -1.0

    # The sprocket axis is body -x (see vehicle.py), as VehicleForces assumes.
    assert tuple(model.sprocket_axis_body) == (-1.0, 0.0, 0.0)
    forces = VehicleForces(contact, sr, model.buoyancy_force_n,
                           float(model.buoyancy_centre_body_m[2]))
    set_torques = [body.setExtTorque for body in sprocket_bodies]
    torques, commands = forces.torques, forces.commands

    def apply_forces(q, dq, omega_cmd) -> float:
        heading = forces.update(q, dq, omega_cmd)
        for set_torque, row_torque in zip(set_torques, torques):
            set_torque(row_torque)
        skeleton.setCommands(commands)
        return heading

    # Settle on the ground with the sprockets held still.
    zero = np.zeros(n_rows)
    for _ in range(int(round(sim.settle_s / dt))):
        apply_forces(skeleton.getPositions(), skeleton.getVelocities(), zero)
        world.step()

    q0 = skeleton.getPositions().copy()
    rotation0 = kinematics.rotation_from_rotvec(q0[:3])
    heading0 = float(kinematics.heading_deg(rotation0))
    limit_s = run.effective_time_limit_s
    max_steps = int(math.ceil(limit_s / dt))
    recorder = _Recorder(skeleton.getNumDofs(), n_rows, capacity=min(max_steps + 1, 200_000))

    status, reason = STATUS_TIME_LIMIT, f"time limit {limit_s:g} s reached"
    theta = 0.0
    heading_prev = heading0
    progress_every = max(1, int(round(1.0 / dt)))
    watch = _Watchdog(sim, run, dt)
    torque = np.zeros(n_rows)  # the motor torque of the last step, for rows that end the run
    wall_start = time.perf_counter()
    step = 0
    for step in range(max_steps + 1):
        t = step * dt
        q = skeleton.getPositions()
        dq = skeleton.getVelocities()
        omega_cmd = steering.sprocket_speeds_rad_s(t, theta)
        heading = apply_forces(q, dq, omega_cmd)
        theta += sign * kinematics.wrap_deg(heading - heading_prev)
        heading_prev = heading
        if step % watch.every == 0:
            fault = watch.check(t, q, dq, forces.rotation)
            if fault:
                recorder.add(t, q, dq, omega_cmd, torque, theta)
                status, reason = STATUS_FAILED, fault
                break
        if theta >= run.max_heading_deg:
            recorder.add(t, q, dq, omega_cmd, torque, theta)
            status, reason = STATUS_COMPLETED, ""
            break
        if step == max_steps:
            recorder.add(t, q, dq, omega_cmd, torque, theta)
            break
        world.step()
        torque = skeleton.getJointConstraintImpulses()[6:] / dt
        recorder.add(t, q, dq, omega_cmd, torque, theta)
        if progress is not None and step % progress_every == 0:
            progress(theta, t)
    wall_s = time.perf_counter() - wall_start

    trajectory_full = _derive(recorder, q0, heading0)
    samples = metrics.samples_table(
        recorder.view("theta"), trajectory_full["x_m"].to_numpy(),
        trajectory_full["y_m"].to_numpy(), run.radius_m, run.direction,
        metrics.sample_angles_deg(run.max_heading_deg, run.theta_step_deg))
    trajectory = rows_at_rate(trajectory_full, sim.output_rate_hz)
    config = {"vehicle": asdict(vehicle), "ground": asdict(ground), "sim": asdict(sim),
              "run": asdict(run), "steering": dict(steering_config or {"law": steering.name})}
    return RunRecord(config=config, status=status, reason=reason,
                     sim_time_s=float(recorder.view("t")[-1]) if recorder.n else 0.0,
                     wall_s=wall_s, steps=step, trajectory=trajectory, samples=samples)


class _Watchdog:
    """Stops a run whose physics went wrong, checked every 0.1 s of simulated time."""

    def __init__(self, sim: SimParams, run: RunParams, dt: float) -> None:
        self.every = max(1, int(round(0.1 / dt)))
        self.sim = sim
        self.run = run
        self.max_speed = sim.max_speed_factor * run.speed_m_s + 0.5
        self.sin_tilt = math.sin(math.radians(sim.max_tilt_deg))
        self.history: list[tuple[float, float, float]] = []

    def check(self, t: float, q: np.ndarray, dq: np.ndarray, rotation: np.ndarray) -> str:
        """Empty when all is well, else why the run fails."""
        if not (np.isfinite(q).all() and np.isfinite(dq).all()):
            return f"non-finite state at t={t:.2f} s"
        # rotation[2, 0] and rotation[2, 1]: how far the right and forward axes left the plane.
        if abs(rotation[2, 0]) > self.sin_tilt or abs(rotation[2, 1]) > self.sin_tilt:
            return f"tipped past sim.max_tilt_deg={self.sim.max_tilt_deg:g} at t={t:.2f} s"
        # The body origin lies on the track-ground plane, so -z is how deep the tracks are.
        if -q[5] > self.sim.max_sinkage_m:
            return f"sank more than sim.max_sinkage_m={self.sim.max_sinkage_m:g} at t={t:.2f} s"
        speed = math.hypot(dq[3], dq[4])
        if speed > self.max_speed:
            return f"speed ran away to {speed:.2f} m/s at t={t:.2f} s"
        self.history.append((t, q[3], q[4]))
        window = self.sim.stall_window_s
        start = self.run.ramp_s
        if t >= start + window:
            while self.history and self.history[0][0] < t - window:
                self.history.pop(0)
            t0, x0, y0 = self.history[0]
            moved = math.hypot(q[3] - x0, q[4] - y0)
            if moved < 0.05 * self.run.speed_m_s * (t - t0):
                return f"no progress: {moved:.2f} m in the last {t - t0:.1f} s at t={t:.2f} s"
        return ""


def _derive(rec: _Recorder, q0: np.ndarray, heading0_deg: float) -> pd.DataFrame:
    """Per-step time series in the start frame from the recorded generalised coordinates."""
    q, dq = rec.view("q"), rec.view("dq")
    rotations = kinematics.rotations_from_rotvecs(q[:, :3])
    start = kinematics.start_frame_rotation(heading0_deg)
    d = q[:, 3:5] - q0[3:5]
    quat = kinematics.quaternions_xyzw(start.T @ rotations)
    heading = kinematics.wrap_deg(kinematics.heading_deg(rotations) - heading0_deg)
    columns = {
        "t_s": rec.view("t"),
        "x_m": d @ start[:2, 0],
        "y_m": d @ start[:2, 1],
        "z_m": q[:, 5],
        "heading_deg": heading,
        "roll_deg": kinematics.roll_deg(rotations),
        "pitch_deg": kinematics.pitch_deg(rotations),
        "speed_m_s": np.hypot(dq[:, 3], dq[:, 4]),
        # Heading grows clockwise (seen from above), so the yaw rate is -omega_z.
        "yaw_rate_deg_s": -np.degrees(dq[:, 2]),
        "theta_deg": rec.view("theta"),
        "qx": quat[:, 0], "qy": quat[:, 1], "qz": quat[:, 2], "qw": quat[:, 3],
    }
    cmd, torque = rec.view("cmd"), rec.view("torque")
    for i in range(cmd.shape[1]):
        columns[f"row_{i + 1}_cmd_rad_s"] = cmd[:, i]
        columns[f"row_{i + 1}_actual_rad_s"] = dq[:, 6 + i]
        columns[f"row_{i + 1}_torque_n_m"] = torque[:, i]
    return pd.DataFrame(columns, columns=TRAJECTORY_COLUMNS)
