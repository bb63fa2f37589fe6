"""MuJoCo robots behind the device seam: the Panda, the UR10 and the point robot.

:class:`MujocoDevice` wraps the simulator of the reproductions, :class:`rehabctl.sim.panda.
PandaSim` (which works for any :class:`rehabctl.robots.Robot` with an F/T handle): each
:meth:`~MujocoDevice.read` runs MuJoCo's position/velocity stages and hands out q, q̇, the F/T
reading (one sample old, as a sensor sampled with the controller) and the pose of the F/T
sensor's frame at the flange (the frame the wrench is given in, from the same q); each
:meth:`~MujocoDevice.write` applies the joint torques (clipped to the URDF efforts) and the
hand's force at the grip point and finishes the step (1 ms). A non-finite command or a diverged
simulation latches a fault: the "brakes" hold the joints where they are (velocities zeroed every
cycle) until :meth:`~MujocoDevice.reset`.

With ``paced=True`` the device keeps its own clock behind :meth:`~MujocoDevice.read`, as a robot
does: each read returns when the wall clock reaches the sample's time (counted from
:meth:`~MujocoDevice.reset`), so a loop over it runs at 1 kHz without pacing itself. Off by
default (the reproductions and sweeps run as fast as they can).
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import vector
from ..errors import NumericalError, ParameterError
from ..robots.models import Robot
from ..sim.panda import PandaSim
from .base import DeviceState, Fault, Reading, SimulatedDevice, StoredStatus, clip_torque


class MujocoDevice(StoredStatus, SimulatedDevice):
    """A :class:`rehabctl.robots.Robot` with an F/T handle, simulated in MuJoCo (module doc).

    Args:
        robot: e.g. :func:`rehabctl.robots.panda`, :func:`rehabctl.robots.ur10` or
            :func:`rehabctl.devices.point_robot`.
        home: the configuration :meth:`reset` uses by default (default: ``robot.home``).
        paced: :meth:`read` blocks until the sample's time on the wall clock (module doc).
    """

    def __init__(self, robot: Robot, home: ArrayLike | None = None, *, paced: bool = False) -> None:
        if robot.force_sensor is None or robot.handle_body is None:
            raise ParameterError(f"robot {robot.name!r} has no F/T sensor and handle")
        self.robot = robot
        self.name = robot.name
        self.n = robot.n
        self.sim = PandaSim(robot)
        self.dt = self.sim.dt
        self.home = np.array(robot.home if home is None else vector("home", home, robot.n))
        self._limits = np.asarray(robot.torque_limits, dtype=np.float64)
        self._tau = np.zeros(self.n)
        self._scratch = np.zeros(self.n)  # clip_torque's |τ| and checks: no allocation per write
        self._flags = np.zeros(self.n, dtype=bool)
        self._hand = np.zeros(3)
        self._hand_ok = np.zeros(3, dtype=bool)
        self._state = DeviceState.IDLE
        self._faults = Fault.NONE
        self._sample = 0
        self.clipped_cycles = 0
        self.paced = bool(paced)
        self._wall0 = 0.0
        m = robot.model
        #: bodies with geometry, in model order (what :meth:`body_poses` reports)
        self.display_bodies = np.array(
            sorted({int(b) for b in m.geom_bodyid if int(b) > 0}), dtype=np.int64
        )
        self._pos = np.zeros((len(self.display_bodies), 3))
        self._quat = np.zeros((len(self.display_bodies), 4))
        # the F/T sensor frame's pose: copied from MuJoCo's site arrays through views made here
        # (MjData's buffers live as long as the data), so read() allocates nothing
        sid = m.site(robot.sensor_site or robot.flange_site).id
        self._pose = np.eye(4)
        self._pose_R, self._pose_p = self._pose[:3, :3], self._pose[:3, 3]
        self._site_R = self.sim.data.site_xmat[sid].reshape(3, 3)
        self._site_p = self.sim.data.site_xpos[sid]
        self._reading = Reading(0.0, 0, self.sim.q, self.sim.dq, self.sim.wrench, self._pose)

    # ------------------------------------------------------------------ Device
    def reset(self, q0: ArrayLike | None = None) -> None:
        """Bring the simulated robot to rest at q0 with holding torques, clear faults and the
        hand force, RUNNING.

        Args:
            q0: The joint configuration, shape (n,) [rad]; None for the home pose.
        """
        q = self.home if q0 is None else vector("q0", q0, self.n)
        self.sim.reset(q)
        self._hand[:] = 0.0
        self._faults = Fault.NONE
        self._state = DeviceState.RUNNING
        self._sample = 0
        self.clipped_cycles = 0
        self._wall0 = time.perf_counter() - float(self.sim.data.time)

    def read(self) -> Reading:
        """The next sample: runs the simulator's position/velocity stage (and, when paced,
        first waits for wall-clock time to catch up with the simulated time).

        Returns:
            The device's reading, reused and overwritten by every call (q, q̇ and the
            one-sample-old F/T wrench are the simulator's buffers; ``pose`` is the F/T sensor
            frame's 4×4 pose in the world [m], at this sample's q).

        Raises:
            ParameterError: :meth:`reset` was never called.
        """
        if self._state == DeviceState.IDLE:
            raise ParameterError("call reset() before read()")
        if self.paced:
            wait = self._wall0 + float(self.sim.data.time) - time.perf_counter()
            if wait > 0.0:
                time.sleep(wait)
        self.sim.begin_tick()
        np.copyto(self._pose_R, self._site_R)
        np.copyto(self._pose_p, self._site_p)
        self._sample += 1
        r = self._reading
        r.t = float(self.sim.data.time)
        r.sample_id = self._sample
        return r

    def write(self, tau: ArrayLike) -> None:
        """Send this cycle's joint torques (clipped at the limits) and advance the simulator.

        A non-finite command latches ``NONFINITE_COMMAND``; a diverged simulation latches
        ``DIVERGED`` and puts the robot back at home. While faulted the joints are braked
        (velocities zeroed, holding torques).

        Args:
            tau: The joint torques, shape (n,) [N·m].
        """
        fault, clipped = clip_torque(tau, self._limits, self._tau, self._scratch, self._flags)
        self.clipped_cycles += clipped
        if fault:
            self._latch(fault)
        d = self.sim.data
        if self._state == DeviceState.FAULT:
            d.qvel[:] = 0.0  # brakes: hold the joints
            self._tau[:] = d.qfrc_bias[self.sim._v]
        try:
            self.sim.end_tick(self._tau, self._hand)
        except NumericalError:
            self._latch(Fault.DIVERGED)
            mujoco.mj_resetData(self.sim.model, d)
            d.qpos[self.sim._q] = self.home
            mujoco.mj_forward(self.sim.model, d)

    def _latch(self, fault: Fault) -> None:
        self._faults |= fault
        self._state = DeviceState.FAULT

    # ------------------------------------------------------------------ hand port
    def apply_hand_force(self, force: ArrayLike) -> None:
        """The hand's force at the grip point for the next :meth:`write` (non-finite → zero).

        Args:
            force: The force, shape (3,) [N, world frame].
        """
        np.copyto(self._hand, force)
        if not np.isfinite(self._hand, out=self._hand_ok).all():
            self._hand[:] = 0.0

    @property
    def grip(self) -> tuple[NDArray, NDArray]:
        return self.sim.x, self.sim.x_dot

    def body_poses(self, out: NDArray) -> NDArray:
        """World poses of :attr:`display_bodies`, rows (x, y, z, qw, qx, qy, qz), into ``out``.

        Args:
            out: The buffer to fill, shape (len(display_bodies), 7): position [m] then unit
                quaternion.

        Returns:
            ``out``, filled.
        """
        d, ids = self.sim.data, self.display_bodies
        np.take(d.xpos, ids, axis=0, out=self._pos)
        np.take(d.xquat, ids, axis=0, out=self._quat)
        out[:, :3] = self._pos
        out[:, 3:] = self._quat
        return out
