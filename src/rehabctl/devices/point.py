"""The point robot: a 3-DoF Cartesian carriage with the F/T handle, in MuJoCo.

The simplest robot that has what the reproductions' arms have — torque-controlled joints, an
F/T sensor under a handle, gravity — without their nonlinear kinematics: a 2 kg carriage on
three orthogonal slide joints (x, y, z, so q is the carriage's displacement in metres from
``origin``), each driven by a ±200 N force motor, with the standard handle of
:mod:`rehabctl.robots.models` (0.2 kg, 0.10 m long along +z, grip point at its middle, sensors
``ft_force``/``ft_torque``). It stands in for an end-effector rehabilitation device (a planar or
3-D manipulandum) and for the point mass of paper 000 §III-A.
"""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, vector
from ..robots import models as _m
from ..robots.models import Robot

POINT_JOINTS = ("point_x", "point_y", "point_z")
#: grip point of the point robot at q = 0 (a table-top workspace in front of a user)
POINT_ORIGIN = (0.5, 0.0, 0.35)


def point_robot(
    *,
    origin: ArrayLike = POINT_ORIGIN,
    mass: float = 2.0,
    force_limit: float = 200.0,
    travel: float = 0.6,
) -> Robot:
    """The point robot of the module doc as a :class:`rehabctl.robots.Robot`.

    Args:
        origin: world position of the grip point at q = 0 [m].
        mass: carriage mass [kg] (the handle's 0.2 kg comes on top).
        force_limit: |τ_i| ≤ this [N] per axis.
        travel: joint range ±travel [m].

    Returns:
        A three-joint (x, y, z prismatic) robot with an F/T handle.
    """
    o = vector("origin", origin, 3)
    m = positive("mass", mass)
    f = positive("force_limit", force_limit)
    r = positive("travel", travel)
    spec = mujoco.MjSpec()
    spec.option.timestep = _m.TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -9.81]
    _add_carriage(spec, o, m, r)
    _m._add_handle(spec, "carriage", 0.2, 0.10, 0.02)
    _m._add_motors(spec, POINT_JOINTS, [f, f, f])
    return _point(spec, spec.compile(), f, r)


def _add_carriage(spec: mujoco.MjSpec, origin: NDArray, mass: float, travel: float) -> None:
    """The base plate and the carriage on its three slide joints (±``travel``), with the flange
    site at the carriage; ``origin`` is the grip point at q = 0."""
    base = spec.worldbody.add_body(name="point_base", pos=(origin - [0.0, 0.0, 0.05]).tolist())
    base.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.04, 0.04, 0.005],
        pos=[0.0, 0.0, -0.01],
        rgba=[0.5, 0.5, 0.55, 1.0],
        contype=0,
        conaffinity=0,
    )
    cart = base.add_body(name="carriage")
    cart.explicitinertial = True
    cart.mass = mass
    cart.inertia = [1e-3, 1e-3, 1e-3]
    for name, axis in zip(POINT_JOINTS, np.eye(3), strict=True):
        j = cart.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis.tolist())
        j.range = [-travel, travel]
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    cart.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.025, 0.0, 0.0],
        density=0.0,
        rgba=[0.3, 0.45, 0.7, 1.0],
        contype=0,
        conaffinity=0,
    )
    cart.add_site(name=_m.FLANGE_SITE, size=[0.01, 0.0, 0.0])


def _point(spec: mujoco.MjSpec, model: mujoco.MjModel, f: float, r: float) -> Robot:
    """The compiled point robot as a :class:`Robot` (force limit ``f``, travel ``r``)."""
    jids = np.array([model.joint(j).id for j in POINT_JOINTS], dtype=np.int64)
    ro = _m._readonly
    return Robot(
        name="point",
        model=model,
        spec=spec,
        source=Path(__file__),
        joint_names=POINT_JOINTS,
        joint_ids=ro(jids, np.int64),
        qpos_ids=ro(model.jnt_qposadr[jids], np.int64),
        dof_ids=ro(model.jnt_dofadr[jids], np.int64),
        actuator_ids=ro([model.actuator(j).id for j in POINT_JOINTS], np.int64),
        torque_limits=ro([f, f, f]),
        joint_ranges=ro([[-r, r]] * 3),
        home=ro([0.0, 0.0, 0.0]),
        ee_sites=(_m.HANDLE_SITE,),
        groups=MappingProxyType({"arm": (0, 1, 2)}),
        flange_site=_m.FLANGE_SITE,
        sensor_site=_m.SENSOR_SITE,
        force_sensor=_m.FORCE_SENSOR,
        torque_sensor=_m.TORQUE_SENSOR,
        handle_body=_m.HANDLE_BODY,
    )
