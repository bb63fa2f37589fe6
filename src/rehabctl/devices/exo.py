"""The bimanual exoskeleton of the vcac-bimanual reproduction behind the device seam: MuJoCo,
three six-axis F/T cuffs per arm (:mod:`rehabctl.sim.exo` has the model and the fusion's math).

:class:`ExoDevice` is a :class:`rehabctl.devices.Device`: ``read()`` gives q, q̇ and the fused
cuff torques as the reading's ``tau_ext``, ``write(τ)`` one physics step, and
:meth:`ExoDevice.apply_hand_wrenches` is the simulated side's port for the operator's hands.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..errors import NumericalError
from ..robots.models import Robot
from ..sim.exo import ExoGains
from .base import Device, DeviceState, Fault, Reading, StoredStatus

SEGMENTS = ("upperarm", "lowerarm", "hand")
GRAVITY = np.array([0.0, 0.0, -9.81])


def with_cuffs(robot: Robot, cuff_mass: float) -> tuple[Robot, list[str]]:
    """A copy of the two-arm model with three sensor cuffs per arm.

    Each cuff is a body on the upper arm, lower arm and hand of each side, carrying an F/T
    site with a force and a torque sensor.

    Args:
        robot: The two-arm model (bodies ``{right,left}_{upperarm,lowerarm,hand}``).
        cuff_mass: Each cuff's mass [kg].

    Returns:
        ``(robot, cuffs)``: the robot with the recompiled model, and the cuff body names
        (right arm first).
    """
    spec = robot.spec.copy() if hasattr(robot.spec, "copy") else robot.spec
    cuffs = []
    for side in ("right", "left"):
        for seg in SEGMENTS:
            parent = spec.body(f"{side}_{seg}")
            name = f"{side}_{seg}_cuff"
            body = parent.add_body(
                name=name, pos=[0, 0, 0] if seg == "hand" else list(0.6 * np.asarray(parent.ipos))
            )
            body.mass = cuff_mass
            body.inertia = [1e-5, 1e-5, 1e-5]
            body.explicitinertial = True
            body.add_site(name=f"{name}_ft", size=[0.01, 0, 0])
            spec.add_sensor(
                name=f"{name}_force",
                type=mujoco.mjtSensor.mjSENS_FORCE,
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                objname=f"{name}_ft",
            )
            spec.add_sensor(
                name=f"{name}_torque",
                type=mujoco.mjtSensor.mjSENS_TORQUE,
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                objname=f"{name}_ft",
            )
            cuffs.append(name)
    model = spec.compile()
    return replace(robot, model=model, spec=spec), cuffs


class ExoDevice(StoredStatus, Device):
    """The simulated exoskeleton behind the device seam (module doc): sensing and fusion in
    ``read()``, one physics step in ``write()``.

    Args:
        robot: The two-arm model (bodies ``{right,left}_{upperarm,lowerarm,hand}``).
        gains: Sensor noise and cuff mass (the tracking gains are :class:`JointTracker`'s).
        seed: The sensor noise's seed.
    """

    name = "exo"

    def __init__(self, robot: Robot, gains: ExoGains | None = None, seed: int = 0) -> None:
        self.gains = gains or ExoGains()
        self.robot, self.cuffs = with_cuffs(robot, self.gains.cuff_mass)
        m = self.model = self.robot.model
        self.dt = float(m.opt.timestep)
        self.data = mujoco.MjData(m)
        self.n = self.robot.n
        self._q, self._v, self._a = self.robot.qpos_ids, self.robot.dof_ids, self.robot.actuator_ids
        self._sites = [m.site(f"{c}_ft").id for c in self.cuffs]
        self._bodies = [m.body(c).id for c in self.cuffs]
        self._adr = [
            (
                int(m.sensor_adr[m.sensor(f"{c}_force").id]),
                int(m.sensor_adr[m.sensor(f"{c}_torque").id]),
            )
            for c in self.cuffs
        ]
        self._weights = np.array([float(m.body_mass[b]) * GRAVITY for b in self._bodies])
        self._sensor_idx = np.array(
            [np.r_[fa : fa + 3, ta : ta + 3] for fa, ta in self._adr]
        ).ravel()
        g = self.gains
        self._noise_scale = np.array([[g.force_noise] * 3, [g.torque_noise] * 3])
        self._hands = [m.body(f"{side}_hand_cuff").id for side in ("right", "left")]
        self._jac = np.zeros((6, m.nv))
        self._rng = np.random.default_rng(seed)
        self._limits = np.asarray(self.robot.torque_limits)
        self._wrenches = np.zeros((2, 6))  # the hands' wrenches for the next write
        self._k = 0
        self._state, self._faults = DeviceState.IDLE, Fault.NONE
        n = self.robot.n
        self._reading = Reading(0.0, 0, np.zeros(n), np.zeros(n), np.zeros(6), tau_ext=np.zeros(n))

    def reset(self, q0=None) -> None:
        """At rest at configuration q0 (default: the robot's home), holding torques applied
        (static first sensor readings), no external wrench; RUNNING.

        Args:
            q0: The joint configuration, shape (n,) [rad].
        """
        q = self.robot.home if q0 is None else q0
        d = self.data
        d.qpos[:] = self.robot.qpos(q)
        d.qvel[:] = 0.0
        d.xfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, d)
        d.ctrl[self._a] = d.qfrc_bias[self._v]  # start in equilibrium (static sensor readings)
        mujoco.mj_forward(self.model, d)
        self._wrenches[:] = 0.0
        self._k = 0
        self._state, self._faults = DeviceState.RUNNING, Fault.NONE

    def read(self) -> Reading:
        """The sample: t, the step count, q, q̇ and ``tau_ext``, the fused cuff torques
        (:meth:`fused_torque`: one draw of the sensor noise); ``wrench`` stays zero.

        Returns:
            The device's reading, overwritten by the next call.
        """
        r, d = self._reading, self.data
        r.t, r.sample_id = self._k * self.dt, self._k
        r.q[:] = d.qpos[self._q]
        r.dq[:] = d.qvel[self._v]
        r.tau_ext[:] = self.fused_torque()
        return r

    def apply_hand_wrenches(self, right: NDArray, left: NDArray) -> None:
        """The operator's wrench at each hand cuff for the next :meth:`write` (the simulated
        side's port).

        Args:
            right: The right hand's wrench (force; torque), shape (6,) [N; N·m], world axes.
            left: The left hand's wrench, likewise.
        """
        self._wrenches[0], self._wrenches[1] = right, left

    def write(self, tau) -> None:
        """Send the joint torques with the hands' wrenches and advance the simulator one step
        (ignored unless RUNNING); a diverged simulation latches ``DIVERGED``.

        Args:
            tau: The joint torques, shape (n,) [N·m].
        """
        if self._state != DeviceState.RUNNING:
            return
        try:
            self.apply(tau, self._wrenches[0], self._wrenches[1])
        except NumericalError:
            self._faults |= Fault.DIVERGED
            self._state = DeviceState.FAULT
        self._k += 1

    def fused_torque(self) -> NDArray:
        """Σ J_sᵀ W_s from the (noisy) cuff sensor readings, joint order of the robot.

        Each cuff's reading is rotated to world axes and compensated for the cuff's weight;
        white noise of ``force_noise`` [N] / ``torque_noise`` [N·m] per axis is added first.

        Returns:
            The operator's estimated joint torques, shape (n,) [N·m].
        """
        d = self.data
        readings = d.sensordata[self._sensor_idx].reshape(-1, 2, 3)  # (cuffs, force/torque, 3)
        noise = self._rng.normal(size=readings.shape) * self._noise_scale
        R = d.site_xmat[self._sites].reshape(-1, 3, 3)
        f = -np.einsum("sij,sj->si", R, readings[:, 0] + noise[:, 0]) - self._weights
        t = -np.einsum("sij,sj->si", R, readings[:, 1] + noise[:, 1])
        tau = np.zeros(self.model.nv)
        for i, site in enumerate(self._sites):
            mujoco.mj_jacSite(self.model, d, self._jac[:3], self._jac[3:], site)
            tau += self._jac[:3].T @ f[i] + self._jac[3:].T @ t[i]
        return tau[self._v]

    def apply(self, tau: NDArray, wrench_right: NDArray, wrench_left: NDArray) -> None:
        """Send torques, apply the operator's wrench at each hand cuff, advance the simulator.

        Args:
            tau: The joint torques, shape (n,) [N·m].
            wrench_right: The right hand's wrench (force; torque), shape (6,) [N; N·m], world
                axes.
            wrench_left: The left hand's wrench, likewise.

        Raises:
            NumericalError: The simulation diverged (non-finite joint positions).
        """
        d = self.data
        d.ctrl[self._a] = tau
        d.xfrc_applied[self._hands[0]] = wrench_right
        d.xfrc_applied[self._hands[1]] = wrench_left
        mujoco.mj_step(self.model, d)
        if not np.all(np.isfinite(d.qpos)):
            raise NumericalError("the exoskeleton simulation diverged")


__all__ = ["ExoDevice", "with_cuffs"]
