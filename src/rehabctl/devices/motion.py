"""Moving a robot to a joint configuration through the device seam, before a controller takes
over: a real arm starts where it stands, and an exercise starts where the exercise is.

:class:`JointMove` is one such move, a cycle at a time (a loop that keeps its own cycle, such as
the live app's, calls :meth:`JointMove.torque` with each reading); :func:`move_to` runs one to
the end. The move is a minimum-jerk joint trajectory from where the arm stands to ``q_target``
(peak joint speed at most ``speed``: a quintic's peak speed is 1.875 Δq / T), tracked by the
joint impedance of libfranka's example (:data:`rehabctl.devices.timing.HOLD_STIFFNESS`,
``HOLD_DAMPING``; the robot compensates gravity itself), then holds the target for ``rest``
seconds so the arm is at rest when the controller starts. It stops at the first device fault;
the caller decides what the fault means.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, scalar
from ..errors import ParameterError
from .base import Device, DeviceState
from .timing import HOLD_DAMPING, HOLD_STIFFNESS, hold_torque

#: the default peak joint speed of :func:`move_to` [rad/s] (a slow, visible move)
APPROACH_SPEED = 0.3
#: the default time at rest at the target [s]
APPROACH_REST_S = 0.5


class JointMove:
    """A minimum-jerk joint move to a target, then a rest there, one cycle at a time (module doc).

    It starts at the first :meth:`torque` call, from that reading's q and time.

    Args:
        q_target: the joint configuration to reach, shape (n,) [rad].
        speed: the peak joint speed [rad/s]; the move lasts at least 1 s.
        rest: how long to hold the target at the end [s].
    """

    def __init__(
        self, q_target: ArrayLike, *, speed: float = APPROACH_SPEED, rest: float = APPROACH_REST_S
    ) -> None:
        self.speed = positive("speed", speed)
        self.rest = scalar("rest", rest, low=0.0)
        q = np.asarray(q_target, dtype=np.float64)
        if q.ndim != 1 or not np.all(np.isfinite(q)):
            raise ParameterError(f"'q_target' must be a finite (n,) array, got {q_target!r}")
        self.q_target = q.copy()
        n = len(q)
        self._K, self._D = np.asarray(HOLD_STIFFNESS)[:n], np.asarray(HOLD_DAMPING)[:n]
        self._qa, self._span = np.zeros(n), np.zeros(n)
        self.tau, self._q_ref, self._tmp = np.zeros(n), np.zeros(n), np.zeros(n)
        self.t0: float | None = None
        self.duration = 0.0  # T, set at the start [s]
        self.done = False  # the rest at the target is over

    def torque(self, r) -> NDArray:
        """This cycle's torque for reading ``r`` (gravity not included: the robot adds it).

        Args:
            r: the device's reading (``t`` [s], ``q``, ``dq``).

        Returns:
            :attr:`tau` (overwritten every cycle), shape (n,) [N·m].
        """
        if self.t0 is None:
            self.t0 = r.t
            self._qa[:] = r.q
            np.subtract(self.q_target, self._qa, out=self._span)
            self.duration = max(1.0, 1.875 * float(np.max(np.abs(self._span))) / self.speed)
        u = min(1.0, (r.t - self.t0) / self.duration)
        q_ref = np.multiply(self._span, u**3 * (10.0 - 15.0 * u + 6.0 * u * u), out=self._q_ref)
        q_ref += self._qa
        hold_torque(q_ref, r.q, r.dq, self._K, self._D, self.tau, self._tmp)
        self.done = r.t - self.t0 >= self.duration + self.rest
        return self.tau


def move_to(
    dev: Device,
    q_target: ArrayLike,
    *,
    speed: float = APPROACH_SPEED,
    rest: float = APPROACH_REST_S,
) -> NDArray:
    """Move a running device's arm to ``q_target`` on a minimum-jerk path (module doc).

    Args:
        dev: a device after :meth:`~rehabctl.devices.Device.reset` (RUNNING), whose ``write``
            takes torques without gravity (a robot that compensates gravity itself).
        q_target: the joint configuration to reach, shape (n,) [rad].
        speed: the peak joint speed [rad/s]; the move lasts at least 1 s.
        rest: how long to hold the target at the end [s].

    Returns:
        The last torque written, shape (n,) [N·m] (a controller that takes over can start
        from it: a real robot's torque must be continuous).

    Raises:
        ParameterError: The device is not running, or a bad argument.
    """
    move = JointMove(q_target, speed=speed, rest=rest)
    if move.q_target.shape != (dev.n,):
        raise ParameterError(f"'q_target' must be a finite ({dev.n},) array, got {q_target!r}")
    if dev.state != DeviceState.RUNNING:
        raise ParameterError("'dev' must be running (call reset() first)")
    r = dev.read()
    while not dev.faults:
        dev.write(move.torque(r))
        if dev.faults or move.done:
            break
        r = dev.read()
    return move.tau.copy()
