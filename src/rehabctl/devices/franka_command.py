"""libfranka's limits on a Franka's torque command, as its own control loop
(``Robot::control``) applies them — the rated torques, the low-pass filter and the torque-rate
limiter — for :class:`rehabctl.devices.franka.FrankaDevice`, whose active-control interface
sends the command as given, and the FR3's joint ranges."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: The torque-rate limit [N·m/s]: the robot's 1000 less a margin of 0.1. libfranka limits to
#: 1000 − kLimitEps (1e-3) against the state's ``tau_J_d``; the state reports ``tau_J_d`` in
#: single precision (franka-sim 1.1.7: 3.5e-9 N·m off at 0.117 N·m), one ulp of a torque above
#: 16 N·m is 1.9e-6 N·m, i.e. 1.9e-3 N·m/s over 1 ms, and a step saturated at 999.999 N·m/s
#: then came out at 1000 against the robot's check: franka-sim aborted a figure-eight exercise
#: after 35 s with ``controller_torque_discontinuity``. 0.1 N·m/s covers the rounding up to
#: the 87 N·m rated torque (7.6e-3 N·m/s) with room to spare, and costs 0.01 % of the rate.
MAX_TORQUE_RATE = 1000.0 - 0.1
#: libfranka's kDefaultCutoffFrequency [Hz] of the low-pass filter of Robot::control
DEFAULT_CUTOFF = 100.0
#: the rated joint torques of the Panda and the FR3 [N·m]
FRANKA_TORQUE_LIMITS = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
#: the FR3's joint ranges [rad] (the franka_description FR3 URDF)
FR3_JOINT_RANGES = (
    (-2.7501, 2.7501),
    (-1.7918, 1.7918),
    (-2.9065, 2.9065),
    (-3.0481, -0.1458),
    (-2.8101, 2.8101),
    (0.54092, 4.5205),
    (-3.0196, 3.0196),
)


def lowpass(
    y: NDArray, y_last: NDArray, cutoff: float, dt: float, out: NDArray, tmp: NDArray
) -> NDArray:
    """libfranka's ``lowpassFilter``: out = a y + (1 − a) y_last, a = dt / (dt + 1/(2π f_c)).

    Args:
        y: The new value, shape (n,).
        y_last: The last filtered value, shape (n,).
        cutoff: f_c, the cut-off frequency [Hz].
        dt: The sample time [s].
        out: Receives the filtered value, shape (n,).
        tmp: Scratch the shape of ``y`` for (1 − a) y_last, so that nothing is allocated.

    Returns:
        ``out``.
    """
    a = dt / (dt + 1.0 / (2.0 * np.pi * cutoff))
    np.multiply(y, a, out=out)
    out += np.multiply(y_last, 1.0 - a, out=tmp)
    return out


def limit_rate(
    tau: NDArray, tau_last: NDArray, max_rate: float, dt: float, out: NDArray, bounds: NDArray
):
    """libfranka's ``limitRate`` for torques: |out − tau_last| ≤ max_rate·dt per joint.

    Args:
        tau: The torque to limit, shape (n,) [N·m].
        tau_last: The last commanded torque, shape (n,) [N·m].
        max_rate: The largest rate of change [N·m/s].
        dt: The cycle time [s].
        out: Receives the limited torque, shape (n,) [N·m].
        bounds: Scratch of shape (2, n) for the lower and upper bounds, so that nothing is
            allocated.

    Returns:
        ``out``.
    """
    step = max_rate * dt
    lo, hi = bounds
    np.subtract(tau_last, step, out=lo)
    np.add(tau_last, step, out=hi)
    np.clip(tau, lo, hi, out=out)
    return out
