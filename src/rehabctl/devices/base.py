"""The device seam: the one interface between a 1 kHz control loop and a robot.

A :class:`Device` is what a loop sees of a robot, simulated or real — nothing more:

* :meth:`Device.read` blocks until the robot's next sample and returns a :class:`Reading`: joint
  positions q [rad or m], velocities q̇ [rad/s or m/s], the handle's wrench (force [N], torque
  [N·m], in the sensor frame) and, where the device reports it, the flange pose, stamped with the
  device's time [s] and a sample counter that increases with every new sample (a repeated
  counter means "no new sample": the safety layer's stale-data watchdog counts those). On a
  robot the robot's clock paces the loop (libfranka hands out one state per millisecond); a
  simulated device keeps its own clock behind the same call when asked to (``paced=True``);
* :meth:`Device.write` sends the command of this cycle — joint torques [N·m] (an *effort*
  interface, what libfranka's torque control and ros2_control's ``effort`` command interface
  take) — and, on a simulated device, advances the physics by one cycle;
* :attr:`Device.state` and :attr:`Device.faults` report whether the device accepts commands
  and what went wrong (a fault latches until :meth:`Device.recover`, an explicit user action;
  a faulted device commands nothing);
* a :class:`WrenchSource` says where a robot's handle wrench comes from: the robot's own
  estimate, an F/T sensor, or a simulated hand.

The arrays of a :class:`Reading` are the device's own buffers, overwritten by the next
:meth:`Device.read` (no allocation per cycle); copy what you keep.

A simulated device also has a *hand port* (:class:`SimulatedDevice`): the force the person's
hand applies at the handle (on a real robot the person pushes the handle physically; the F/T
sensor then measures it) and the ground-truth handle position the hand coupling needs, plus the
world poses of the bodies for display.

This module imports numpy only (no simulator, no vendor library).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import IntEnum, IntFlag
from operator import attrgetter

import numpy as np
from numpy.typing import ArrayLike, NDArray


class DeviceState(IntEnum):
    """Whether the device accepts commands."""

    IDLE = 0  # not started (before reset)
    RUNNING = 1  # commands are applied every cycle
    FAULT = 2  # a fault latched: commands are ignored until reset


class Fault(IntFlag):
    """What went wrong (bits; latched until :meth:`Device.reset`)."""

    NONE = 0
    NONFINITE_COMMAND = 1  # a command held NaN/±inf: brakes on, the command is not applied
    DIVERGED = 2  # the simulation (or the robot's state estimate) became non-finite
    TIMEOUT = 4  # no command within the device's timeout, or a robot that stopped answering
    ROBOT_ERROR = 8  # the robot reported an error or a reflex (libfranka's ControlException)
    CONNECTION_LOST = 16  # the network connection to the robot broke
    LATE_CYCLE = 32  # a cycle came late (a gap in the robot's clock beyond the device's bound)
    SENSOR = 64  # the wrench source failed (an F/T sensor's error status or silence)


@dataclass(slots=True)
class Reading:
    """One sample of the robot: time [s], sample counter, q, q̇, wrench (6: F [N], T [N·m]) and,
    where the device reports them, the flange pose (4×4 homogeneous, base frame [m]) and the
    external joint torques it measures or estimates, ``tau_ext`` (n, [N·m]: an exoskeleton's
    fused cuff sensors, :class:`rehabctl.devices.exo.ExoDevice`)."""

    t: float
    sample_id: int
    q: NDArray
    dq: NDArray
    wrench: NDArray
    pose: NDArray | None = None
    tau_ext: NDArray | None = None


class Device(ABC):
    """A robot as a control loop sees it (module doc)."""

    #: a short name ("panda", "ur10", "point")
    name: str
    #: number of actuated joints
    n: int
    #: the device's cycle time [s]
    dt: float

    @abstractmethod
    def reset(self, q0: ArrayLike | None = None) -> None:
        """Bring the device to rest at q0 (default: its home pose), clear faults, RUNNING.

        Args:
            q0: The joint configuration, shape (n,) [rad]; None for the home pose.
        """

    @abstractmethod
    def read(self) -> Reading:
        """The next sample (the device's buffers; see the module doc).

        Returns:
            The sample; its arrays may be the device's own buffers, overwritten by the next read.
        """

    @abstractmethod
    def write(self, tau: ArrayLike) -> None:
        """The joint torques of this cycle [N·m] (non-finite → fault, zero torque applied).

        Args:
            tau: The joint torques, shape (n,) [N·m].
        """

    @property
    @abstractmethod
    def state(self) -> DeviceState: ...

    @property
    @abstractmethod
    def faults(self) -> Fault: ...

    @property
    @abstractmethod
    def torque_limits(self) -> NDArray:
        """|τ_i| ≤ ``torque_limits[i]`` [N·m]."""

    def recover(self) -> None:
        """Clear latched faults after a fault, on an explicit user action (default: :meth:`reset`).

        A hardware adapter runs the robot's own error recovery here; nothing else clears a
        fault."""
        self.reset()

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the robot (end the control session, close connections); idempotent."""


class WrenchSource(ABC):
    """Where a device's handle wrench comes from, chosen at run time.

    Implementations: :class:`rehabctl.devices.wrench.RobotEstimate` (the robot's own estimated
    external wrench, franka's ``O_F_ext_hat_K``), :class:`rehabctl.devices.ati.NetFTSensor` (an
    F/T sensor on the flange streaming over UDP) and :class:`rehabctl.devices.wrench.SimulatedHand`
    (a simulated person: the only place one enters a run on a robot).

    Every cycle the device calls :meth:`update` with what it measured; the source returns the
    sensor-frame reading (force [N], then torque [N·m], what the flange exerts on the handle —
    the convention of :class:`Reading`). A *simulated* source (:attr:`simulated`) also states
    the force its hand applies (:attr:`applied_force`, world frame, at the grip point): no
    physical hand pushes the robot, so the device adds that force's joint torques to the command
    it sends: Jᵀ [F; (x − p) × F], the force and its moment about the flange p, for a force at
    the grip point x (:attr:`applied_at`).
    """

    #: True when the force is not physical (a simulated hand): the device must apply it
    simulated: bool = False

    def start(self) -> None:  # noqa: B027 - optional hook
        """Begin delivering samples (connect, start streaming); idempotent."""

    @abstractmethod
    def update(
        self, t: float, pose: NDArray, twist: NDArray, estimate: NDArray | None = None
    ) -> NDArray:
        """The wrench of this cycle.

        Args:
            t: the device's time [s].
            pose: the flange pose, 4×4 homogeneous, base frame [m].
            twist: the flange's (v, ω) [m/s, rad/s], base frame.
            estimate: the robot's own external-wrench estimate (force, torque on the robot,
                base frame), when it has one.

        Returns:
            (6,) force [N] then torque [N·m] in the sensor (flange) frame.
        """

    @property
    def sample_id(self) -> int | None:
        """The source's own sample counter (a sensor with its own clock), else None."""
        return None

    @property
    def applied_force(self) -> NDArray | None:
        """For a simulated source: the hand's force on the grip point [N, world], else None."""
        return None

    @property
    def applied_at(self) -> NDArray | None:
        """For a simulated source: the grip point the force acts on [m, world] (the device then
        adds the force's moment about the flange, (x − p) × F, with it), else None."""
        return None

    @property
    def fault(self) -> str | None:
        """Why the source failed (then the device latches ``Fault.SENSOR``), else None."""
        return None

    def close(self) -> None:  # noqa: B027 - optional hook
        """Stop and release the source; idempotent."""


class StoredStatus:
    """:attr:`Device.state`, :attr:`Device.faults` and :attr:`Device.torque_limits` read from
    the attributes ``_state``, ``_faults`` and ``_limits`` that the device keeps itself; list
    it before :class:`Device` in the bases."""

    _state: DeviceState
    _faults: Fault
    _limits: NDArray

    state = property(attrgetter("_state"))
    faults = property(attrgetter("_faults"))
    torque_limits = property(attrgetter("_limits"))


class SimulatedDevice(Device):
    """A :class:`Device` in simulation, with the hand port (module doc)."""

    @abstractmethod
    def apply_hand_force(self, force: ArrayLike) -> None:
        """The hand's force at the grip point [N, world frame] for the next :meth:`write`.

        Args:
            force: The force, shape (3,) [N, world frame].
        """

    @property
    @abstractmethod
    def grip(self) -> tuple[NDArray, NDArray]:
        """Ground truth (x, ẋ) of the grip point [m, m/s, world] at the last :meth:`read`."""

    @abstractmethod
    def body_poses(self, out: NDArray) -> NDArray:
        """World poses of the displayed bodies, rows (x, y, z, qw, qx, qy, qz), into ``out``.

        Args:
            out: The buffer to fill, shape (bodies, 7): position [m] then unit quaternion.

        Returns:
            ``out``, filled.
        """


def clip_torque(
    tau: ArrayLike,
    limits: NDArray,
    out: NDArray,
    scratch: NDArray | None = None,
    flags: NDArray | None = None,
) -> tuple[Fault, bool]:
    """``out`` ← τ clipped to ±limits; (fault, clipped). A non-finite τ gives
    ``NONFINITE_COMMAND`` and ``out`` = 0 (the caller brakes).

    Args:
        tau: The commanded joint torques, shape (n,) [N·m].
        limits: The torque limits, shape (n,) [N·m], > 0.
        out: Receives the command to send, shape (n,) [N·m].
        scratch: Float workspace for |τ|, the shape of ``out`` (made here when None), so that
            a device's cycle allocates nothing.
        flags: Bool workspace for the checks, the shape of ``out`` (made here when None).

    Returns:
        ``(fault, clipped)``: ``Fault.NONFINITE_COMMAND`` or ``Fault.NONE``, and whether any
        joint was clipped (False on a fault).
    """
    np.copyto(out, tau)
    if scratch is None:
        scratch = np.empty_like(out)
    if flags is None:
        flags = np.empty(out.shape, dtype=bool)
    if not np.isfinite(out, out=flags).all():
        out[:] = 0.0
        return Fault.NONFINITE_COMMAND, False
    clipped = bool(np.greater(np.abs(out, out=scratch), limits, out=flags).any())
    if clipped:
        np.clip(out, -limits, limits, out=out)
    return Fault.NONE, clipped
