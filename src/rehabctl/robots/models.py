"""MuJoCo models of the papers' robots, built from example-robot-data's URDFs with ``MjSpec``.

Every loader returns a :class:`Robot`: the compiled ``mujoco.MjModel`` (and the ``MjSpec`` it was
compiled from) plus what a controller needs — the actuated joints in order, their torque limits
(the URDF's ``effort`` values, read from the XML), position ranges, a home configuration, and the
names of the end-effector sites and the force/torque sensor.

Common treatment:

* Timestep 1 ms, ``implicitfast`` integrator, gravity (0, 0, −9.81) m/s² in a z-up world.
* One ``motor`` actuator per arm joint (gear 1, torque = ctrl [N·m]), ``ctrlrange`` = ±effort,
  in the order of :attr:`Robot.joint_names`; a keyframe ``"home"``.
* Bodies of fixed URDF joints are kept (``fusestatic=false``) so URDF frames such as
  ``panda_link8`` or ``tool0`` stay addressable; they carry no degrees of freedom.
* Self-collision is off: robot geoms get ``contype=2, conaffinity=1``, so they never collide
  with each other but do collide with environment geoms of the default ``contype=conaffinity=1``.
  (The Panda's collision primitives are conservative and overlap at ordinary postures: at the
  ready pose link1 and link3 interpenetrate by 4.4 cm.)
* Force/torque sensing (Panda, UR10): a rigid ``handle`` body (default 0.2 kg, a cylinder of
  length 0.10 m and radius 0.02 m along the mounting frame's +z axis, centre of mass at its
  middle) is welded to the flange. Site ``ft_sensor`` is the handle's mounting frame (coincident
  with the flange), site ``grip`` is the grip point (the handle's centre of mass, where the
  operator's force acts). Sensors ``ft_force``/``ft_torque`` are MuJoCo ``force``/``torque``
  sensors at ``ft_sensor``: they report the wrench that the flange exerts *on the handle*,
  expressed in the ``ft_sensor`` frame, the torque taken about the ``ft_sensor`` origin. In static
  equilibrium with an operator force f and torque t applied at the grip point (world frame),
  ``R_sᵀ ft_force = −f − m_h g`` and ``R_sᵀ ft_torque = −t − (c − s) × (f + m_h g)`` with R_s the
  sensor frame's rotation, c the grip point, s the sensor origin and g the gravity vector; so
  the operator's wrench is recovered by subtracting the handle's weight (verified in
  ``tests/test_robots.py``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import casadi as ca
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, scalar, vector
from ..errors import ParameterError
from .assets import asset_path, urdf_joint_limits, urdf_spec
from .kinematics import forward_kinematics

PANDA_URDF = "panda_description/urdf/panda_collision.urdf"
UR10_URDF = "ur_description/urdf/ur10_robot.urdf"
HUMAN_URDF = "human_description/robots/human.urdf"

TIMESTEP = 1e-3
FORCE_SENSOR = "ft_force"
TORQUE_SENSOR = "ft_torque"
SENSOR_SITE = "ft_sensor"
HANDLE_BODY = "handle"
HANDLE_SITE = "grip"
FLANGE_SITE = "flange"
_ROBOT_CONTYPE, _ROBOT_CONAFFINITY = 2, 1


def _readonly(a: ArrayLike, dtype: type = np.float64) -> NDArray:
    arr = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Robot:
    """A compiled MuJoCo robot model and the facts a controller needs about it.

    Arrays are read-only and ordered like :attr:`joint_names` (the actuated joints; actuator i
    drives joint i). Units: rad, N·m, m, kg.

    Attributes:
        name: short name (``"panda"``, ``"ur10"``, ``"human_arms"``).
        model: the compiled model.
        spec: the ``mujoco.MjSpec`` it was compiled from (edit and ``compile()`` for variants).
        source: the URDF file it was built from.
        joint_names: the actuated (arm) joints.
        joint_ids, qpos_ids, dof_ids, actuator_ids: their MuJoCo indices.
        torque_limits: |τ_i| ≤ ``torque_limits[i]`` [N·m], the URDF ``effort`` values.
        joint_ranges: (n, 2) position limits [rad] from the URDF.
        home: (n,) a configuration inside the limits, also stored as keyframe ``"home"``.
        ee_sites: end-effector sites (the Panda/UR10 grip point; the human's right then left
            wrist).
        groups: named index ranges into the joint vector (e.g. ``{"right": (0..6), ...}``).
        flange_site, sensor_site, force_sensor, torque_sensor, handle_body: names, or ``None``
            for a model without them.
    """

    name: str
    model: mujoco.MjModel
    spec: mujoco.MjSpec
    source: Path
    joint_names: tuple[str, ...]
    joint_ids: NDArray
    qpos_ids: NDArray
    dof_ids: NDArray
    actuator_ids: NDArray
    torque_limits: NDArray
    joint_ranges: NDArray
    home: NDArray
    ee_sites: tuple[str, ...]
    groups: Mapping[str, tuple[int, ...]] = field(default_factory=dict)
    flange_site: str | None = None
    sensor_site: str | None = None
    force_sensor: str | None = None
    torque_sensor: str | None = None
    handle_body: str | None = None

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return len(self.joint_names)

    @property
    def ee_site(self) -> str:
        """The first end-effector site (the only one of a single arm)."""
        return self.ee_sites[0]

    def qpos(self, q: ArrayLike | None = None) -> NDArray:
        """A full ``model.nq`` configuration: ``model.qpos0`` with the arm joints set to ``q``.

        Args:
            q: The arm joints (default :attr:`home`).

        Returns:
            The configuration (``model.nq``).
        """
        full = np.array(self.model.qpos0, dtype=np.float64)
        full[self.qpos_ids] = self.home if q is None else vector("q", q, self.n)
        return full

    def make_data(self, q: ArrayLike | None = None) -> mujoco.MjData:
        """New ``MjData`` at rest at an arm configuration, after ``mj_forward``.

        Args:
            q: The arm joints (default home).

        Returns:
            The data.
        """
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.qpos(q)
        mujoco.mj_forward(self.model, data)
        return data

    def sensor_wrench(self, data: mujoco.MjData) -> NDArray:
        """[force (N); torque (N·m)] of the F/T sensor.

        The wrench the flange exerts on the handle, in the ``ft_sensor`` frame (see the module notes
        for the sign convention).

        Args:
            data: The simulation's data (after a forward pass).

        Returns:
            The wrench (6).
        """
        if self.force_sensor is None or self.torque_sensor is None:
            raise ParameterError(f"robot {self.name!r} has no force/torque sensor")
        return np.concatenate(
            [data.sensor(self.force_sensor).data, data.sensor(self.torque_sensor).data]
        )

    def fk(self, frame: str | None = None, *, jacobian: bool = False) -> ca.Function:
        """``f(q) -> (p, R[, J])`` of a frame over the arm joints.

        See :func:`rehabctl.robots.forward_kinematics`; the other joints are held at ``qpos0``.

        Args:
            frame: The site or body (default :attr:`ee_site`).
            jacobian: Also return the geometric Jacobian.

        Returns:
            The CasADi function.
        """
        return forward_kinematics(
            self.model, frame or self.ee_site, list(self.joint_ids), jacobian=jacobian
        )

    def summary(self) -> str:
        """One line of model statistics (counts, total mass, timestep).

        Returns:
            The line.
        """
        m = self.model
        return (
            f"{self.name}: nbody={m.nbody} njnt={m.njnt} nq={m.nq} nv={m.nv} nu={m.nu} "
            f"ngeom={m.ngeom} nsite={m.nsite} nsensor={m.nsensor} "
            f"mass={float(np.sum(m.body_mass)):.3f} kg timestep={m.opt.timestep:g} s "
            f"arm joints={self.n} torque limits={self.torque_limits.tolist()} N·m"
        )


# ----------------------------------------------------------------------------- shared steps
def _robot_collisions(spec: mujoco.MjSpec) -> None:
    """Collide with the environment, never with itself (see the module notes)."""
    for g in spec.geoms:
        if g.contype or g.conaffinity:
            g.contype, g.conaffinity = _ROBOT_CONTYPE, _ROBOT_CONAFFINITY


def _add_handle(
    spec: mujoco.MjSpec, parent: str, mass: float, length: float, radius: float
) -> None:
    """A rigid handle along the parent's +z axis, with the F/T sensor at its mounting frame."""
    body = spec.body(parent)
    h = body.add_body(name=HANDLE_BODY)
    h.explicitinertial = True
    h.mass = mass
    h.ipos = [0.0, 0.0, length / 2]
    ixx = mass * (3 * radius**2 + length**2) / 12.0
    h.inertia = [ixx, ixx, mass * radius**2 / 2.0]
    h.add_geom(
        name=HANDLE_BODY,
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[radius, length / 2, 0.0],
        pos=[0.0, 0.0, length / 2],
        density=0.0,
        rgba=[0.9, 0.6, 0.2, 1.0],
        contype=_ROBOT_CONTYPE,
        conaffinity=_ROBOT_CONAFFINITY,
    )
    h.add_site(name=SENSOR_SITE, size=[0.01, 0.0, 0.0])
    h.add_site(name=HANDLE_SITE, pos=[0.0, 0.0, length / 2], size=[0.012, 0.0, 0.0])
    for name, kind in ((FORCE_SENSOR, "mjSENS_FORCE"), (TORQUE_SENSOR, "mjSENS_TORQUE")):
        spec.add_sensor(
            name=name,
            type=getattr(mujoco.mjtSensor, kind),
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=SENSOR_SITE,
        )


def _delete_joints(spec: mujoco.MjSpec, names: Sequence[str]) -> None:
    """Weld joints (delete them) together with the equality constraints that couple them (URDF
    ``<mimic>`` becomes a joint equality in MuJoCo)."""
    gone = set(names)
    for eq in list(spec.equalities):
        if eq.type == mujoco.mjtEq.mjEQ_JOINT and {eq.name1, eq.name2} & gone:
            spec.delete(eq)
    for name in names:
        spec.delete(spec.joint(name))


def _add_motors(spec: mujoco.MjSpec, joints: Sequence[str], effort: NDArray) -> None:
    for name, tau in zip(joints, effort, strict=True):
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_motor()
        act.ctrlrange = [-tau, tau]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE


def _limits(source: str, joints: Sequence[str]) -> tuple[NDArray, NDArray]:
    """(effort (n,), range (n, 2)) of ``joints`` read from the URDF XML."""
    table = urdf_joint_limits(source)
    effort, ranges = [], []
    for j in joints:
        lim = table.get(j)
        if lim is None or lim.effort is None or lim.lower is None or lim.upper is None:
            raise ParameterError(f"URDF {source!r} gives no effort/lower/upper limit for {j!r}")
        effort.append(lim.effort)
        ranges.append((lim.lower, lim.upper))
    return np.array(effort), np.array(ranges)


def _build(
    *,
    name: str,
    spec: mujoco.MjSpec,
    source: str,
    joints: Sequence[str],
    home: ArrayLike,
    ee_sites: Sequence[str],
    groups: Mapping[str, Sequence[int]],
    with_handle: bool,
) -> Robot:
    effort, ranges = _limits(source, joints)
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -9.81]
    _robot_collisions(spec)
    _add_motors(spec, joints, effort)
    model = spec.compile()
    jids = np.array([model.joint(j).id for j in joints], dtype=np.int64)
    qpos_ids = np.array(model.jnt_qposadr[jids], dtype=np.int64)
    home = vector("home", home, len(joints))
    if np.any(home < ranges[:, 0]) or np.any(home > ranges[:, 1]):
        raise ParameterError(f"'home' {home} is outside the joint ranges {ranges.tolist()}")
    qpos = np.array(model.qpos0, dtype=np.float64)
    qpos[qpos_ids] = home
    spec.add_key(name="home", qpos=qpos.tolist())
    model = spec.compile()
    return Robot(
        name=name,
        model=model,
        spec=spec,
        source=asset_path(source),
        joint_names=tuple(joints),
        joint_ids=_readonly(jids, np.int64),
        qpos_ids=_readonly(qpos_ids, np.int64),
        dof_ids=_readonly(model.jnt_dofadr[jids], np.int64),
        actuator_ids=_readonly([model.actuator(j).id for j in joints], np.int64),
        torque_limits=_readonly(effort),
        joint_ranges=_readonly(ranges),
        home=_readonly(home),
        ee_sites=tuple(ee_sites),
        groups=MappingProxyType({k: tuple(v) for k, v in groups.items()}),
        flange_site=FLANGE_SITE if with_handle else None,
        sensor_site=SENSOR_SITE if with_handle else None,
        force_sensor=FORCE_SENSOR if with_handle else None,
        torque_sensor=TORQUE_SENSOR if with_handle else None,
        handle_body=HANDLE_BODY if with_handle else None,
    )


def _handle_args(mass: float, length: float, radius: float) -> tuple[float, float, float]:
    m = positive("handle_mass", mass)
    L = positive("handle_length", length)
    r = positive("handle_radius", radius)
    return m, L, r


def _arm_with_handle(
    name: str,
    spec: mujoco.MjSpec,
    source: str,
    joints: Sequence[str],
    home: ArrayLike,
    flange: str,
    mount: str,
    handle: tuple[float, float, float],
) -> Robot:
    """One arm with the F/T handle (Panda, UR10): site ``flange`` on body ``flange``, the handle
    (mass, length, radius) on body ``mount``, the grip point its end effector, every joint in
    group ``"arm"``."""
    spec.body(flange).add_site(name=FLANGE_SITE, size=[0.01, 0.0, 0.0])
    _add_handle(spec, mount, *handle)
    return _build(
        name=name,
        spec=spec,
        source=source,
        joints=joints,
        home=home,
        ee_sites=(HANDLE_SITE,),
        groups={"arm": range(len(joints))},
        with_handle=True,
    )


# ----------------------------------------------------------------------------- the robots
PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
#: Franka's "ready" pose (q4 must stay in [−3.07, −0.07] rad, so qpos0 = 0 is outside the range)
PANDA_HOME = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)


def panda(
    *,
    gripper: bool = False,
    handle_mass: float = 0.2,
    handle_length: float = 0.10,
    handle_radius: float = 0.02,
) -> Robot:
    """Franka Emika Panda (``panda_collision.urdf``), torque-controlled, with an F/T handle.

    The URDF has 9 joints (7 arm + 2 prismatic fingers). By default (``gripper=False``) the
    Franka hand and its fingers are removed and the handle is mounted on the flange
    (``panda_link8``, 0.107 m along link7's z axis), as in a rehabilitation set-up. With
    ``gripper=True`` the hand (0.73 kg) is kept, its finger joints are removed (fingers welded
    closed) and the handle is mounted at the hand's TCP frame (``panda_hand_tcp``, 0.1034 m beyond
    the hand, rotated −45° about z from the flange). Either way the model has the 7 arm joints
    only. Site ``flange`` is the ``panda_link8`` frame; :attr:`Robot.ee_site` is the grip point
    ``handle``. Torque limits 87/87/87/87/12/12/12 N·m come from the URDF.

    Args:
        gripper: Keep the Franka hand (fingers welded closed) and mount the handle at its TCP.
        handle_mass: The F/T handle's mass [kg].
        handle_length: Its length [m].
        handle_radius: Its radius [m].

    Returns:
        The robot: its MuJoCo model, joints, limits, F/T site and grip.
    """
    m, L, r = _handle_args(handle_mass, handle_length, handle_radius)
    spec = urdf_spec(PANDA_URDF)
    if gripper:
        _delete_joints(spec, ("panda_finger_joint1", "panda_finger_joint2"))
        mount = "panda_hand_tcp"
    else:
        spec.delete(spec.body("panda_hand"))
        mount = "panda_link8"
    return _arm_with_handle(
        "panda", spec, PANDA_URDF, PANDA_JOINTS, PANDA_HOME, "panda_link8", mount, (m, L, r)
    )


UR10_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
#: forearm forward and level, tool pointing down, ~0.7 m in front of the base
UR10_HOME = (0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0)


def ur10(
    *,
    handle_mass: float = 0.2,
    handle_length: float = 0.10,
    handle_radius: float = 0.02,
) -> Robot:
    """Universal Robots UR10 (``ur10_robot.urdf``), a stand-in for the V-Rex industrial arm.

    Six revolute joints (effort 330/330/150/54/54/54 N·m from the URDF, ranges ±2π except the
    elbow ±π). The collision meshes (STL) are resolved to the installed files. Site ``flange`` is
    the URDF's ``tool0`` frame (its z axis points out of the tool flange); the F/T handle is
    mounted there; :attr:`Robot.ee_site` is the grip point ``grip``.

    Args:
        handle_mass, handle_length, handle_radius: As in :func:`panda`.

    Returns:
        The robot: its MuJoCo model, joints, limits, F/T site and grip.
    """
    m, L, r = _handle_args(handle_mass, handle_length, handle_radius)
    spec = urdf_spec(UR10_URDF)
    return _arm_with_handle(
        "ur10", spec, UR10_URDF, UR10_JOINTS, UR10_HOME, "tool0", "tool0", (m, L, r)
    )


_ARM = ("shoulder_Z", "shoulder_X", "shoulder_Y", "elbow_Z", "elbow_Y", "wrist_Z", "wrist_X")
HUMAN_JOINTS = tuple(f"{side}_{j}" for side in ("right", "left") for j in _ARM)
#: per arm: shoulder flexion 0.3, abduction 0.2, elbow flexion π/2 (forearm forward), rest 0
HUMAN_HOME = (0.3, 0.2, 0.0, np.pi / 2, 0.0, 0.0, 0.0) * 2
HUMAN_BOUNDMASS = 1e-4
HUMAN_BOUNDINERTIA = 1e-8


def human_arms(*, base_height: float = 1.0, visual: bool = True) -> Robot:
    """Both arms of example-robot-data's human model (``human.urdf``), 2 × 7 revolute joints.

    Joint order (:attr:`Robot.joint_names`): right arm then left arm, each shoulder Z/X/Y,
    elbow Z/Y, wrist Z/X (``groups["right"] = 0..6``, ``groups["left"] = 7..13``). All other
    joints of the URDF — legs, lumbar/thoracic/cervical spine and both clavicles — are removed,
    i.e. welded at 0 (upright posture). Actuators are torque motors limited by the URDF efforts.

    Frames: the URDF is y-up (x forward, y up, z to the subject's right). The pelvis is placed at
    (0, 0, ``base_height``) m and turned +90° about x, so the world is z-up with x forward and y
    to the subject's left; body frames keep the URDF's axes. Per arm at q = 0 the arm hangs along
    −y of its body frames; positive Z rotations flex forward, positive X rotations abduct.
    Sites ``right_wrist``/``left_wrist`` are the hand frames at the wrist joint centres
    (:attr:`Robot.ee_sites`).

    Masses: the URDF's virtual links (between the axes of one joint group) have no inertial,
    so the model is compiled with ``boundmass`` = 1e-4 kg and ``boundinertia`` = 1e-8 kg·m²
    (only those links are affected; the segments keep their URDF inertials). ``visual=True``
    imports the STL visual meshes as massless, non-colliding geoms (the model has no collision
    geometry of its own).

    Args:
        base_height: The pelvis height [m].
        visual: Keep the visual meshes.

    Returns:
        The robot (14 joints, two wrist sites).
    """
    height = scalar("base_height", base_height)
    spec = urdf_spec(HUMAN_URDF, discard_visual=not visual)
    spec.compiler.boundmass = HUMAN_BOUNDMASS
    spec.compiler.boundinertia = HUMAN_BOUNDINERTIA
    keep = set(HUMAN_JOINTS)
    _delete_joints(spec, [j.name for j in spec.joints if j.name not in keep])
    pelvis = spec.body("middle_pelvis")
    pelvis.pos = [0.0, 0.0, height]
    pelvis.quat = [np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0]
    for side in ("right", "left"):
        spec.body(f"{side}_hand").add_site(name=f"{side}_wrist", size=[0.015, 0.0, 0.0])
    return _build(
        name="human_arms",
        spec=spec,
        source=HUMAN_URDF,
        joints=HUMAN_JOINTS,
        home=HUMAN_HOME,
        ee_sites=("right_wrist", "left_wrist"),
        groups={"right": range(7), "left": range(7, 14)},
        with_handle=False,
    )
