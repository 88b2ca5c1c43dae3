"""The FRTV as a DART multibody model.

One free body for the rigidly joined device, frame, buoyancy module and track rows (the rows
lumped into it, or welded on as bodies of their own on request); four sprockets on
torque-driven revolute joints, which ``frtv_dart.forces`` servoes to the commanded angular
velocity within the motor torque limit.
The ground is not a DART body: the contact force element (``frtv_dart.contact``) applies the
track-ground forces, so DART's collision, friction pyramid and constraint solver have nothing
to do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import dartpy as dart
import numpy as np

from frtv_dart.params import VehicleParams

GRAVITY_M_S2 = 9.81


def row_name(i: int) -> str:
    """Name of row i (1 = leftmost)."""
    return f"row_{i}"


def sprocket_name(i: int) -> str:
    """Name of the sprocket of row i."""
    return f"sprocket_{i}"


# The frame's free joint comes first in the skeleton's generalised coordinates: rotation
# vector (3), then translation (3), both in the world frame; then one angle per sprocket.
# Only the accessors below index into them.
_ROTATION = slice(0, 3)
_TRANSLATION = slice(3, 6)
_X, _Y = _TRANSLATION.start, _TRANSLATION.start + 1
_SPROCKETS = 6


@dataclass
class FrtvModel:
    """The DART world with the vehicle and what the simulation needs to drive it.

    State accessors take the skeleton's positions ``q`` or velocities ``dq`` (as returned by
    ``positions()`` and ``velocities()``) so that a loop reads them once per step.
    """

    world: dart.simulation.World
    skeleton: dart.dynamics.Skeleton
    frame: dart.dynamics.BodyNode
    sprockets: list
    sprocket_axis_body: np.ndarray
    buoyancy_force_n: float
    buoyancy_centre_body_m: np.ndarray
    static_sinkage_m: float
    sprocket_inertia_kg_m2: float  # of each sprocket about its axis (what its motor drives)
    dt_s: float

    def stepper(self):
        """A function advancing the vehicle by one time step from the generalised forces set
        (``skeleton.setCommands``): DART's forward dynamics of the skeleton, then its
        semi-implicit Euler step of velocities and positions. That is what ``World.step`` does
        for a skeleton that no constraint acts on, as here (the ground is a force element, the
        model has no shapes to collide and no joint limits), without the world's collision,
        constraint and sleeping passes, which cost a fifth of its time. The commands stay set.
        """
        dynamics = self.skeleton.computeForwardDynamics
        velocities = self.skeleton.integrateVelocities
        positions = self.skeleton.integratePositions
        dt = self.dt_s

        def step() -> None:
            dynamics()
            velocities(dt)
            positions(dt)
        return step

    @property
    def n_rows(self) -> int:
        """Number of track rows (one sprocket each)."""
        return len(self.sprockets)

    def positions(self) -> np.ndarray:
        """Generalised positions of the skeleton (a fresh array)."""
        return self.skeleton.getPositions()

    def velocities(self) -> np.ndarray:
        """Generalised velocities of the skeleton (a fresh array)."""
        return self.skeleton.getVelocities()

    @staticmethod
    def frame_rotvec(q: np.ndarray) -> np.ndarray:
        """Rotation vector of the frame (axis times angle, rad), world frame."""
        return q[_ROTATION]

    @staticmethod
    def frame_position_m(q: np.ndarray) -> np.ndarray:
        """Body origin (the vehicle centre on the track-ground plane) in the world (3,)."""
        return q[_TRANSLATION]

    @staticmethod
    def frame_xy_m(q: np.ndarray) -> tuple[float, float]:
        """The body origin's x and y in the world, as floats (the loop's cheapest read)."""
        return q.item(_X), q.item(_Y)

    @staticmethod
    def frame_angular_velocity_rad_s(dq: np.ndarray) -> np.ndarray:
        """Angular velocity of the frame, world frame (3,)."""
        return dq[_ROTATION]

    @staticmethod
    def frame_velocity_m_s(dq: np.ndarray) -> np.ndarray:
        """Velocity of the body origin, world frame (3,)."""
        return dq[_TRANSLATION]

    @staticmethod
    def sprocket_speeds_rad_s(dq: np.ndarray) -> np.ndarray:
        """Angular velocity of every sprocket, positive driving forward (n_rows,)."""
        return dq[_SPROCKETS:]


def _box_inertia(mass_kg: float, size_m) -> tuple[float, float, float]:
    sx, sy, sz = size_m
    return (mass_kg * (sy * sy + sz * sz) / 12.0, mass_kg * (sx * sx + sz * sz) / 12.0,
            mass_kg * (sx * sx + sy * sy) / 12.0)


def _translation(xyz) -> dart.math.Isometry3:
    transform = dart.math.Isometry3()
    transform.set_translation(np.asarray(xyz, dtype=float))
    return transform


def sprocket_inertia_kg_m2(vehicle: VehicleParams) -> float:
    """Moment of inertia of a sprocket (a disc of SR) about its axis."""
    return 0.5 * vehicle.sprocket_mass_kg * vehicle.sprocket_radius_m ** 2


def sprocket_position_body(vehicle: VehicleParams, i: int) -> np.ndarray:
    """Sprocket centre of row i (1-based) in the body frame: at the rear, raised by SR."""
    return np.array([vehicle.row_offsets_m[i - 1],
                     -0.5 * vehicle.row_length_m + vehicle.sprocket_radius_m,
                     vehicle.row_height_m - vehicle.sprocket_radius_m])


def rigid_parts(vehicle: VehicleParams) -> list[tuple[str, float, np.ndarray, np.ndarray]]:
    """The parts that move as one rigid body, each as (name, mass kg, centre of mass in the
    body frame (3,), inertia about that centre in body axes (3, 3)): the device, frame and
    buoyancy module ("frame"), then every track row ("row_i") on its contact patch.

    The frame's own centre of mass is placed so that the whole vehicle's, sprockets included,
    lies ``com_forward_m`` ahead of the patches' centre (the sprockets sit at the rows' rear).
    """
    sprockets_moment = sum(vehicle.sprocket_mass_kg * sprocket_position_body(vehicle, i)[1]
                           for i in range(1, vehicle.n_rows + 1))
    body_mass = vehicle.body_mass_kg
    body_com_forward_m = (vehicle.com_forward_m * vehicle.total_mass_kg
                          - sprockets_moment) / body_mass
    parts = [("frame", body_mass, np.array([0.0, body_com_forward_m, vehicle.body_com_height_m]),
              np.diag(_box_inertia(body_mass, vehicle.body_size_m)))]
    row_size = (vehicle.track_width_m, vehicle.row_length_m, vehicle.row_height_m)
    for i, offset in enumerate(vehicle.row_offsets_m, start=1):
        parts.append((row_name(i), vehicle.row_mass_kg,
                      np.array([offset, 0.0, 0.5 * vehicle.row_height_m]),
                      np.diag(_box_inertia(vehicle.row_mass_kg, row_size))))
    return parts


def lumped(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about it (body axes) of rigidly joined parts given as
    ``rigid_parts`` gives them: each part's inertia carried to the common centre of mass by the
    parallel-axis theorem."""
    mass = sum(m for _, m, _, _ in parts)
    com = sum(m * c for _, m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for _, m, c, own in parts:
        d = c - com
        inertia += own + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def _set_inertia(body, mass_kg: float, com: np.ndarray, inertia: np.ndarray) -> None:
    body.setMass(mass_kg)
    body.setLocalCOM(com)
    body.setMomentOfInertia(inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1],
                            inertia[0, 2], inertia[1, 2])


def build_model(vehicle: VehicleParams, ground, dt_s: float,
                rows_as_bodies: bool = False) -> FrtvModel:
    """Build the DART world holding the vehicle at rest at its static sinkage (on any ground:
    its ``static_sinkage_m``).

    The track rows move rigidly with the frame, so by default they are lumped into its body
    (their masses and inertias added to the frame's, ``lumped``), as simulators lump the links
    of a fixed joint: DART's forward dynamics costs per body, and rows welded on as bodies of
    their own would double the bodies for the same motion. ``rows_as_bodies`` builds them so
    (``row_i`` on ``row_i_joint``), for inspection and for the test that both are one
    dynamics.
    """
    skeleton = dart.dynamics.Skeleton("frtv")
    joint_props = dart.dynamics.FreeJointProperties()
    joint_props.mName = "frame_joint"
    _, frame = skeleton.createFreeJointAndBodyNodePair(None, joint_props)
    frame.setName("frame")
    parts = rigid_parts(vehicle)
    _set_inertia(frame, *lumped(parts[:1] if rows_as_bodies else parts))

    # Positive sprocket speed drives the vehicle forward (+y): the wheel spins about -x.
    axis = np.array([-1.0, 0.0, 0.0])
    sprockets = []
    for i, (name, mass_kg, centre_m, inertia) in enumerate(parts[1:], start=1):
        parent, origin = frame, np.zeros(3)
        if rows_as_bodies:  # the row's body frame at its centre of mass
            weld, parent = skeleton.createWeldJointAndBodyNodePair(frame)
            weld.setName(f"{name}_joint")
            weld.setTransformFromParentBodyNode(_translation(centre_m))
            parent.setName(name)
            _set_inertia(parent, mass_kg, np.zeros(3), inertia)
            origin = centre_m
        revolute_props = dart.dynamics.RevoluteJointProperties()
        revolute_props.mName = f"{sprocket_name(i)}_joint"
        revolute_props.mAxis = axis
        revolute_props.mT_ParentBodyToJoint = _translation(
            sprocket_position_body(vehicle, i) - origin)
        joint, sprocket = skeleton.createRevoluteJointAndBodyNodePair(parent, revolute_props)
        sprocket.setName(sprocket_name(i))
        r = vehicle.sprocket_radius_m
        m = vehicle.sprocket_mass_kg
        sprocket.setMass(m)
        sprocket.setMomentOfInertia(sprocket_inertia_kg_m2(vehicle), 0.25 * m * r * r,
                                    0.25 * m * r * r)
        # Its generalised force is the motor's torque plus the belt's load (forces.py); the
        # torque limit is the motor's, applied there, not a bound on that sum.
        joint.setActuatorType(dart.dynamics.ActuatorType.FORCE)
        sprockets.append(joint)

    world = dart.simulation.World()
    world.setGravity(np.array([0.0, 0.0, -GRAVITY_M_S2]))
    world.setTimeStep(dt_s)
    world.addSkeleton(skeleton)

    sinkage = ground.static_sinkage_m(vehicle)
    buoyancy_n = (vehicle.total_mass_kg - vehicle.underwater_weight_kg) * GRAVITY_M_S2
    return FrtvModel(world=world, skeleton=skeleton, frame=frame, sprockets=sprockets,
                     sprocket_axis_body=axis, buoyancy_force_n=buoyancy_n,
                     buoyancy_centre_body_m=np.array([0.0, vehicle.com_forward_m,
                                                      vehicle.buoyancy_centre_height_m]),
                     static_sinkage_m=sinkage,
                     sprocket_inertia_kg_m2=sprocket_inertia_kg_m2(vehicle), dt_s=dt_s)


def place(model: FrtvModel, heading_deg: float) -> None:
    """Put the vehicle at rest at the world origin facing ``heading_deg``, at static sinkage."""
    q = np.zeros(model.skeleton.getNumDofs())
    q[_ROTATION] = [0.0, 0.0, -math.radians(heading_deg)]
    q[_TRANSLATION] = [0.0, 0.0, -model.static_sinkage_m]
    model.skeleton.setPositions(q)
    model.skeleton.setVelocities(np.zeros_like(q))
