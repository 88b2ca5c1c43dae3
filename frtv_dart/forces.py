"""Everything applied to the vehicle each physics step, assembled in one compiled call.

The contact law (``frtv_dart.contact``), buoyancy at the centre of buoyancy, and the ground's
pull on each belt loading its sprocket, turned into the generalised forces of the frame's free
joint (world-frame torque about the body origin, then force) and a world-frame torque on each
sprocket body. Numbers are those of ``reference_forces``, which spells the same out in numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from frtv_dart.contact import TrackContact, _contact_kernel
from frtv_dart.kinematics import rotation_from_rotvec


@njit(cache=True)
def _rotation_into(rotvec, out):
    x, y, z = rotvec[0], rotvec[1], rotvec[2]
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        s, c = 1.0, 0.0
    else:
        s = math.sin(angle) / angle
        c = (1.0 - math.cos(angle)) / (angle * angle)
    out[0, 0] = 1.0 - c * (y * y + z * z)
    out[0, 1] = c * x * y - s * z
    out[0, 2] = c * x * z + s * y
    out[1, 0] = c * x * y + s * z
    out[1, 1] = 1.0 - c * (x * x + z * z)
    out[1, 2] = c * y * z - s * x
    out[2, 0] = c * x * z - s * y
    out[2, 1] = c * y * z + s * x
    out[2, 2] = 1.0 - c * (x * x + y * y)


@njit(cache=True)
def _step_kernel(points, q, dq, omega_cmd, sprocket_radius, buoyancy_n, buoyancy_height,
                 points_per_row, k, n_exp, c_max, d_max, mu_s, mu_d, v_s, v_d,
                 wrench, traction, belt, rotation, commands, torques):
    _rotation_into(q[0:3], rotation)
    n_rows = belt.shape[0]
    for i in range(n_rows):
        belt[i] = dq[6 + i] * sprocket_radius
    _contact_kernel(points, rotation, q[3:6], dq[0:3], dq[3:6], belt, points_per_row,
                    k, n_exp, c_max, d_max, mu_s, mu_d, v_s, v_d, wrench, traction)
    for j in range(6):
        commands[j] = wrench[j]
    # Buoyancy (0, 0, F) at height h along the body's z axis: torque (h R12 F, -h R02 F, 0).
    commands[0] += buoyancy_height * rotation[1, 2] * buoyancy_n
    commands[1] -= buoyancy_height * rotation[0, 2] * buoyancy_n
    commands[5] += buoyancy_n
    # Each sprocket turns about body -x; the belt's load on it is -SR x traction, and the row
    # (welded to the frame) carries the reaction.
    ax, ay, az = -rotation[0, 0], -rotation[1, 0], -rotation[2, 0]
    total = 0.0
    for i in range(n_rows):
        load = -sprocket_radius * traction[i]
        total += load
        torques[i, 0] = load * ax
        torques[i, 1] = load * ay
        torques[i, 2] = load * az
    commands[0] -= total * ax
    commands[1] -= total * ay
    commands[2] -= total * az
    for i in range(n_rows):
        commands[6 + i] = omega_cmd[i]
    return math.degrees(math.atan2(rotation[0, 1], rotation[1, 1]))


class VehicleForces:
    """Fills, each step, the frame's commands and the sprockets' torques from the state.

    Args:
        contact: the contact force element (geometry and law).
        sprocket_radius_m: SR.
        buoyancy_n: upward buoyancy force.
        buoyancy_height_m: height of the centre of buoyancy above the body origin.
    """

    def __init__(self, contact: TrackContact, sprocket_radius_m: float, buoyancy_n: float,
                 buoyancy_height_m: float) -> None:
        self.contact = contact
        self.sprocket_radius_m = float(sprocket_radius_m)
        self.buoyancy_n = float(buoyancy_n)
        self.buoyancy_height_m = float(buoyancy_height_m)
        n_rows = contact.n_rows
        self.commands = np.zeros(6 + n_rows)
        self.torques = np.zeros((n_rows, 3))
        self.rotation = np.zeros((3, 3))
        self._scratch = (np.zeros(6), np.zeros(n_rows), np.zeros(n_rows))

    def update(self, q: np.ndarray, dq: np.ndarray, omega_cmd: np.ndarray) -> float:
        """Fill ``commands``, ``torques`` and ``rotation``; return the heading (deg)."""
        wrench, traction, belt = self._scratch
        return _step_kernel(self.contact.points_body, q, dq, np.asarray(omega_cmd, dtype=float),
                            self.sprocket_radius_m, self.buoyancy_n, self.buoyancy_height_m,
                            *self.contact._law, wrench, traction, belt, self.rotation,
                            self.commands, self.torques)

    def reference(self, q: np.ndarray, dq: np.ndarray, omega_cmd: np.ndarray):
        """The same commands and torques from the numpy contact law (for tests)."""
        rotation = rotation_from_rotvec(q)
        sr = self.sprocket_radius_m
        wrench, traction, _ = self.contact.evaluate_reference(rotation, q[3:6], dq[:3], dq[3:6],
                                                              dq[6:] * sr)
        commands = np.zeros_like(self.commands)
        commands[:6] = wrench
        buoyancy = np.array([0.0, 0.0, self.buoyancy_n])
        commands[:3] += np.cross(rotation @ np.array([0.0, 0.0, self.buoyancy_height_m]), buoyancy)
        commands[3:6] += buoyancy
        axis = rotation @ np.array([-1.0, 0.0, 0.0])
        load = -sr * traction
        torques = load[:, None] * axis[None, :]
        commands[:3] -= load.sum() * axis
        commands[6:] = omega_cmd
        return commands, torques
