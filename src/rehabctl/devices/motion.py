"""Moving a robot to a joint configuration through the device seam, before a controller takes
over: a real arm starts where it stands, and an exercise starts where the exercise is.

:func:`move_to` runs a minimum-jerk joint trajectory from where the arm stands to ``q_target``
(peak joint speed at most ``speed``: a quintic's peak speed is 1.875 Δq / T), tracked by the
joint impedance of libfranka's example (:data:`rehabctl.devices.bench.HOLD_STIFFNESS`,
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
from .bench import HOLD_DAMPING, HOLD_STIFFNESS, hold_torque

#: the default peak joint speed of :func:`move_to` [rad/s] (a slow, visible move)
APPROACH_SPEED = 0.3
#: the default time at rest at the target [s]
APPROACH_REST_S = 0.5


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
    positive("speed", speed)
    scalar("rest", rest, low=0.0)
    q_target = np.asarray(q_target, dtype=np.float64)
    if q_target.shape != (dev.n,) or not np.all(np.isfinite(q_target)):
        raise ParameterError(f"'q_target' must be a finite ({dev.n},) array, got {q_target!r}")
    if dev.state != DeviceState.RUNNING:
        raise ParameterError("'dev' must be running (call reset() first)")
    K, D = np.asarray(HOLD_STIFFNESS), np.asarray(HOLD_DAMPING)
    r = dev.read()
    qa = r.q.copy()
    span = q_target - qa
    T = max(1.0, 1.875 * float(np.max(np.abs(span))) / speed)
    t0 = r.t
    tau, q_ref, tmp = np.zeros(dev.n), np.zeros(dev.n), np.zeros(dev.n)
    while not dev.faults:
        u = min(1.0, (r.t - t0) / T)
        np.add(qa, np.multiply(span, u**3 * (10.0 - 15.0 * u + 6.0 * u * u), out=q_ref), out=q_ref)
        hold_torque(q_ref, r.q, r.dq, K, D, tau, tmp)
        dev.write(tau)
        if dev.faults or r.t - t0 >= T + rest:
            break
        r = dev.read()
    return tau.copy()
