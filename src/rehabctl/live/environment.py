"""The simulated side of the live app: the person's hand (the only place a simulated person
enters a live run).

The controller (:mod:`.controller`) sees a :class:`rehabctl.devices.Device` and nothing else;
the hand acts on the robot from outside it, as a person would:

* :class:`Hand` — the hand's force for this cycle from the grip point's position and velocity:
  the virtual coupling to the browser's gizmo (``mouse``, :mod:`.coupling`) or a simulated
  patient's drive signal (``patient``, :meth:`rehabctl.sim.patient.PatientModel.kernel`,
  F = sat(drive − K_h x − B_h ẋ));
* on a simulated device (``sim:``), :class:`HandPort` wraps the device: every ``read()`` takes
  the simulator's ground-truth grip point and applies the hand's force at the handle through
  the device's hand port (the simulated F/T sensor then measures it, one sample later);
* on a robot (``franka://``), :class:`HandWrench` is the device's
  :class:`~rehabctl.devices.WrenchSource`: it computes the grip point from the measured flange
  pose, and reports the reading the handle's sensor would give under the hand's force (the
  robot applies the force as Jᵀ F, :class:`rehabctl.devices.base.WrenchSource`). With a real
  person on a real robot there is no :class:`Hand`: the F/T sensor or the robot's estimate is
  the source.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..devices import Device, SimulatedDevice, WrenchSource
from ..devices.wrench import grip_motion, sensor_reading
from ..errors import ParameterError
from .coupling import VirtualCoupling

HANDS = ("mouse", "patient")
#: how long a change of hand takes to take hold [s of the device's time]
GRAB_S = 0.25


class Hand:
    """The simulated person's hand (module doc): ``mouse`` (the coupling to :attr:`setpoint`)
    or ``patient`` (a drive signal sampled every cycle)."""

    def __init__(self) -> None:
        self.coupling = VirtualCoupling()
        self.setpoint = np.zeros(3)  # the gizmo's position [m, world]
        self.kind = "mouse"
        self.force = np.zeros(3)  # this cycle's force on the grip point [N, world]
        self.patient_done = False
        #: the robot is not running (stopped, stopping, faulted): a patient waits, holding the
        #: drive it has reached, instead of walking on along its plan against a held handle
        self.waiting = False
        self._patient: list | None = None  # [drive, kernel, index]
        from ..sim.patient import PatientModel

        # built here, before the loop runs: the first build in a process takes ~0.1 s, and a
        # robot aborts its motion after 20 ms without a command
        self._kernel = PatientModel().kernel()
        #: a change of hand takes hold over GRAB_S: the force blends from the old hand's
        #: (held at the switch) to the new one's, as a hand closing on the handle does (a
        #: step of the simulated force is a step of the robot's command)
        self._grab = 1.0
        self._grab_t0: float | None = None  # the device's time of the first cycle after a switch
        self._grab_from, self._grab_tmp = np.zeros(3), np.zeros(3)

    def set(self, kind: str, drive: NDArray | None = None) -> None:
        """``mouse`` or ``patient`` with its drive signal (steps, 3), sampled every cycle — the
        default patient's K_h, B_h, F_max (:class:`rehabctl.sim.patient.PatientModel`).

        Args:
            kind: one of :data:`HANDS`.
            drive: the patient's drive [N] per cycle (``patient`` only).
        """
        if kind not in HANDS:
            raise ParameterError(f"'hand' must be one of {', '.join(HANDS)}, got {kind!r}")
        if kind == "patient":
            d = None if drive is None else np.asarray(drive, dtype=np.float64)
            if d is None or d.ndim != 2 or d.shape[1] != 3 or not np.all(np.isfinite(d)):
                raise ParameterError("'drive' must be a finite (steps, 3) array")
            self._patient = [d, self._kernel, 0]
            self.patient_done = False
        else:
            self._patient = None
        self.kind = kind
        self._grab_from[:] = self.force
        self._grab_t0 = None
        self._grab = 0.0

    @property
    def drive_index(self) -> int:
        """How many cycles of the patient's drive have been used (0 for ``mouse``)."""
        return 0 if self._patient is None else int(self._patient[2])

    def update(self, x: NDArray, xd: NDArray, t: float) -> NDArray:
        """The force of this cycle at grip point ``x`` moving at ``xd`` [N, world].

        Args:
            x: the grip point [m].
            xd: its velocity [m/s].
            t: the device's time [s] (a change of hand takes hold over :data:`GRAB_S` of it,
                whatever the device's cycle time).

        Returns:
            :attr:`force` (overwritten every cycle).
        """
        pat = self._patient
        if pat is None:
            self.force[:] = self.coupling.force(self.setpoint, x, xd)
        else:
            drive, kernel, i = pat
            if i < len(drive):
                kernel.call(drive[i], x, xd)
                self.force[:] = kernel.outputs["force"]
                if not self.waiting:
                    pat[2] = i + 1
            else:
                self.force[:] = 0.0
                self.patient_done = True
        if self._grab < 1.0:  # taking hold (set): from the old hand's force to this one's
            if self._grab_t0 is None:
                self._grab_t0 = t
            self._grab = min(1.0, (t - self._grab_t0) / GRAB_S)
            self.force *= self._grab
            self.force += np.multiply(self._grab_from, 1.0 - self._grab, out=self._grab_tmp)
        return self.force


class HandPort(Device):
    """A simulated device with the hand acting through its hand port (module doc).

    Everything else is the wrapped device's; ``grip`` and ``body_poses`` stay available for the
    display (ground truth of the simulation, never used by the controller).

    Args:
        device: a simulated device (``sim:``).
        hand: the hand.
    """

    def __init__(self, device: SimulatedDevice, hand: Hand) -> None:
        if not isinstance(device, SimulatedDevice):
            raise ParameterError(f"'device' must be a simulated device, got {device!r}")
        self.inner, self.hand = device, hand
        self.name, self.n, self.dt = device.name, device.n, device.dt

    def reset(self, q0: ArrayLike | None = None) -> None:
        """The wrapped device's :meth:`~rehabctl.devices.Device.reset`.

        Args:
            q0: the joint configuration, shape (n,) [rad]; None for the home pose.
        """
        self.inner.reset(q0)

    def read(self):
        r = self.inner.read()
        x, xd = self.inner.grip
        self.inner.apply_hand_force(self.hand.update(x, xd, r.t))
        return r

    def write(self, tau: ArrayLike) -> None:
        """The wrapped device's :meth:`~rehabctl.devices.Device.write`.

        Args:
            tau: the joint torques, shape (n,) [N·m].
        """
        self.inner.write(tau)

    @property
    def state(self):
        return self.inner.state

    @property
    def faults(self):
        return self.inner.faults

    @property
    def torque_limits(self) -> NDArray:
        return self.inner.torque_limits

    def recover(self) -> None:
        self.inner.recover()

    def close(self) -> None:
        self.inner.close()

    @property
    def grip(self) -> tuple[NDArray, NDArray]:
        """The simulator's ground truth (x, ẋ) of the grip point (display, tests)."""
        return self.inner.grip

    def body_poses(self, out: NDArray) -> NDArray:
        """The wrapped device's world poses of the displayed bodies (display only).

        Args:
            out: the buffer to fill, shape (bodies, 7): position [m] then unit quaternion.

        Returns:
            ``out``, filled.
        """
        return self.inner.body_poses(out)


class HandWrench(WrenchSource):
    """The simulated hand as a robot's wrench source (module doc).

    The grip point and the sensor frame follow from the measured flange pose T_f through fixed
    offsets of the controller's robot model (T_f⁻¹ T_grip, T_f⁻¹ T_sensor at any q); the reading
    is what :meth:`rehabctl.control.impedance.CartesianImpedance.sense` inverts to the hand's
    force: R_s f_s = −F_h − m_h g and R_s t_s = (x − p_s) × (R_s f_s), so that ``sense``
    gives F_h and no torque.

    Args:
        hand: the hand.
        robot: the controller's model (a :class:`rehabctl.robots.Robot` with flange, sensor and
            grip sites).
        handle_mass: m_h [kg] the controller compensates (the model's handle mass).
    """

    simulated = True

    def __init__(self, hand: Hand, robot, handle_mass: float) -> None:
        q = np.asarray(robot.home, dtype=np.float64)

        def T(frame: str | None) -> NDArray:
            p, R = robot.fk(frame)(q)[:2]
            out = np.eye(4)
            out[:3, :3], out[:3, 3] = np.array(R), np.array(p).ravel()
            return out

        Tf_inv = np.linalg.inv(T(robot.flange_site))
        self._fs = Tf_inv @ T(robot.sensor_site)  # flange → sensor
        self._fg = (Tf_inv @ T(None))[:3, 3]  # the grip point in the flange frame
        self.hand = hand
        self.handle_mass = float(handle_mass)
        self.gravity = np.asarray(robot.model.opt.gravity, dtype=np.float64).copy()
        self._w = np.zeros(6)
        self.x = np.zeros(3)
        self.x_dot = np.zeros(3)
        # the cycle's buffers (update() allocates nothing per cycle)
        self._r, self._R_s, self._p_s = np.zeros(3), np.zeros((3, 3)), np.zeros(3)
        self._f_world, self._tmp = np.zeros(3), np.zeros(3)

    def update(self, t, pose, twist, estimate=None) -> NDArray:
        """The sensor reading under the hand's force this cycle (class doc).

        Args:
            t: the device's time [s] (the hand's, :meth:`Hand.update`).
            pose: the measured flange pose, 4×4 homogeneous, base frame [m].
            twist: the flange's (v, ω) [m/s, rad/s], base frame.
            estimate: the robot's own external-wrench estimate (unused).

        Returns:
            (6,) force [N] then torque [N·m] in the sensor frame (a buffer reused every cycle).
        """
        R, p, tmp = pose[:3, :3], pose[:3, 3], self._tmp
        grip_motion(pose, twist, self._fg, self._r, self.x, self.x_dot)
        f = self.hand.update(self.x, self.x_dot, t)
        R_s = np.matmul(R, self._fs[:3, :3], out=self._R_s)
        p_s = np.add(p, np.matmul(R, self._fs[:3, 3], out=tmp), out=self._p_s)
        f_world = np.negative(f, out=self._f_world)  # R_s f_s
        f_world -= np.multiply(self.gravity, self.handle_mass, out=tmp)
        lever = np.subtract(self.x, p_s, out=self._p_s)  # sensor origin → grip point
        return sensor_reading(R_s, lever, f_world, self._w, tmp)

    @property
    def applied_force(self) -> NDArray:
        return self.hand.force

    @property
    def applied_at(self) -> NDArray:
        return self.x


__all__ = ["HANDS", "Hand", "HandPort", "HandWrench"]
