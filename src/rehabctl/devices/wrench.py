"""Wrench sources (:class:`rehabctl.devices.base.WrenchSource`) that need no hardware.

* :class:`RobotEstimate` — the robot's own estimate of the external wrench (franka:
  ``O_F_ext_hat_K``, the force and torque the environment exerts on the robot at its stiffness
  frame, base frame), turned into the reading a massless handle's sensor at the flange would
  give: f_s = −Rᵀ F_ext, t_s = −Rᵀ T_ext (R the flange orientation).
* :class:`SimulatedHand` — a person simulated on rehabctl's side: a spring–damper from the
  measured grip point towards a target (fixed, or a function of time),
  F_h = K (x_target − x) − D ẋ, saturated at ``max_force``. It reports the reading the flange's
  sensor would give under that force and a handle of mass m_h at the grip point (the
  convention :meth:`rehabctl.control.impedance.CartesianImpedance.sense` inverts:
  R f_s = −F_h − m_h g, R t_s = (c − s) × (R f_s)) and, being simulated, the force the device
  must apply (:attr:`SimulatedHand.applied_force`).
* :class:`ZeroWrench` — nobody touches the handle.

All work with the flange pose a device measures; none imports a simulator.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, scalar, vector
from ..errors import ParameterError
from .base import WrenchSource


def cross_into(a: NDArray, b: NDArray, out: NDArray) -> NDArray:
    """a × b of two 3-vectors into ``out``, term by term as ``np.cross`` computes it (the same
    numbers), without its temporaries.

    Args:
        a: the first vector.
        b: the second vector.
        out: (3,) buffer (not ``a`` or ``b``).

    Returns:
        ``out``.
    """
    a0, a1, a2 = a
    b0, b1, b2 = b
    out[0] = a1 * b2 - a2 * b1
    out[1] = a2 * b0 - a0 * b2
    out[2] = a0 * b1 - a1 * b0
    return out


def grip_motion(pose: NDArray, twist: NDArray, offset: NDArray, r, x, x_dot) -> None:
    """The grip point ``offset`` (flange frame) in the base frame, from the flange's pose and
    twist: r = R offset, x = p + r, ẋ = v + ω × r, written into ``r``, ``x`` and ``x_dot``.

    Args:
        pose: the flange pose (4×4).
        twist: the flange twist (v, ω).
        offset: the grip point in the flange frame [m].
        r: (3,) buffer: flange origin → grip point, base frame.
        x: (3,) buffer: the grip point [m].
        x_dot: (3,) buffer: its velocity [m/s].
    """
    np.matmul(pose[:3, :3], offset, out=r)
    np.add(pose[:3, 3], r, out=x)
    cross_into(twist[3:], r, x_dot)
    x_dot += twist[:3]


def sensor_reading(R_s: NDArray, lever: NDArray, f_world: NDArray, out, tmp) -> NDArray:
    """The reading (f_s, t_s) of a sensor with orientation ``R_s`` under the force ``f_world``
    [N, base frame] applied ``lever`` from its origin: f_s = R_sᵀ F, t_s = R_sᵀ (lever × F).

    Args:
        R_s: the sensor's orientation (3×3).
        lever: sensor origin → point of application [m, base frame].
        f_world: the force the sensor carries [N, base frame].
        out: (6,) buffer for the reading.
        tmp: (3,) scratch.

    Returns:
        ``out``.
    """
    np.matmul(R_s.T, f_world, out=out[:3])
    np.matmul(R_s.T, cross_into(lever, f_world, tmp), out=out[3:])
    return out


class ZeroWrench(WrenchSource):
    """No external wrench: the reading is zero every cycle."""

    def __init__(self) -> None:
        self._w = np.zeros(6)

    def update(self, t, pose, twist, estimate=None) -> NDArray:
        """A zero reading.

        Args:
            t: The device's time [s] (unused).
            pose: The flange pose, 4×4 homogeneous, base frame [m] (unused).
            twist: The flange's (v, ω) [m/s, rad/s], base frame (unused).
            estimate: The robot's external-wrench estimate (force [N], torque [N·m] on the
                robot, base frame), or None (unused).

        Returns:
            (6,) zeros: the source's buffer.
        """
        return self._w


class RobotEstimate(WrenchSource):
    """The robot's estimated external wrench as a flange-sensor reading (module doc).

    Args:
        scale: multiply the estimate (1.0; −1.0 if a robot reports the wrench the robot exerts).
    """

    def __init__(self, scale: float = 1.0) -> None:
        self.scale = scalar("scale", scale)
        self._w = np.zeros(6)
        self._missing = False

    def update(self, t, pose, twist, estimate=None) -> NDArray:
        """The estimate rotated into the flange frame and negated (times ``scale``): the wrench
        the flange exerts on the handle. A missing estimate gives zeros and latches
        :attr:`fault`.

        Args:
            t: The device's time [s] (unused).
            pose: The flange pose, 4×4 homogeneous, base frame [m]; its rotation is used.
            twist: The flange's (v, ω) [m/s, rad/s], base frame (unused).
            estimate: The robot's external-wrench estimate (force [N], torque [N·m] on the
                robot, base frame), or None.

        Returns:
            (6,) force [N] then torque [N·m] in the flange frame: the source's buffer,
            overwritten by the next call.
        """
        if estimate is None:
            self._missing = True
            self._w[:] = 0.0
            return self._w
        R, w = pose[:3, :3], self._w
        e = np.asarray(estimate, dtype=np.float64)
        np.matmul(R.T, e[:3], out=w[:3])
        np.matmul(R.T, e[3:], out=w[3:])
        w *= -self.scale
        return w

    @property
    def fault(self) -> str | None:
        return "the device reports no external-wrench estimate" if self._missing else None


class GripHand(WrenchSource):
    """A simulated hand on the grip point, the base of :class:`SimulatedHand` and of the virtual
    patient's source (:func:`rehabctl.sessions.simulate.patient_source`).

    Each cycle a subclass finds the grip point (:meth:`_grip`), computes the hand's force F
    [N, base frame] on it into :attr:`applied_force` and returns :meth:`_reading`: what the
    flange's sensor reads under F and the weight of a handle of mass m_h at the grip point
    (module doc). Being simulated, the device applies F itself.

    Args:
        grip_offset: the grip point in the flange frame [m] (0: the flange itself).
        handle_mass: m_h [kg] of the handle beyond the sensor (its weight enters the reading).
        gravity: g [m/s²], base frame.
    """

    simulated = True

    def __init__(self, grip_offset: ArrayLike, handle_mass: float, gravity: ArrayLike) -> None:
        self.grip_offset = vector("grip_offset", grip_offset, 3)
        self.handle_mass = scalar("handle_mass", handle_mass, low=0.0)
        self.gravity = vector("gravity", gravity, 3)
        self._force = np.zeros(3)
        self._w = np.zeros(6)
        self.x = np.zeros(3)  # the grip point of the last cycle [m]
        self.x_dot = np.zeros(3)  # its velocity [m/s]
        self._r, self._f_world, self._tmp = np.zeros(3), np.zeros(3), np.zeros(3)

    def _grip(self, pose: NDArray, twist: NDArray) -> None:
        """The grip point and its velocity (:attr:`x`, :attr:`x_dot`) and the lever sensor →
        grip, from the flange's pose and twist (:func:`grip_motion`)."""
        grip_motion(pose, twist, self.grip_offset, self._r, self.x, self.x_dot)

    def _reading(self, pose: NDArray, f: NDArray) -> NDArray:
        """The sensor's reading under the hand's force ``f`` [N, base frame] at the grip point
        and the handle's weight: R f_s = −F − m_h g, R t_s = (x − s) × (R f_s).

        Args:
            pose: the flange pose (4×4), as given to :meth:`_grip` this cycle.
            f: the hand's force.

        Returns:
            (6,) the source's buffer, overwritten by the next call.
        """
        f_world = np.negative(f, out=self._f_world)  # R f_s: the flange on the handle
        f_world -= np.multiply(self.gravity, self.handle_mass, out=self._tmp)
        return sensor_reading(pose[:3, :3], self._r, f_world, self._w, self._tmp)

    @property
    def applied_force(self) -> NDArray:
        return self._force

    @property
    def applied_at(self) -> NDArray:
        return self.x


class SimulatedHand(GripHand):
    """A simulated person's hand on the handle: a spring–damper towards a target (module doc).

    Args:
        target: the hand's target position [m, base frame] — a (3,) array, or a function
            t [s] → (3,) for a moving hand; None holds the grip point of the first cycle.
        stiffness: K [N/m].
        damping: D [N·s/m].
        max_force: |F_h| ≤ this [N].
        grip_offset: the grip point in the flange frame [m] (0: the flange itself).
        handle_mass: m_h [kg] of the handle beyond the sensor (its weight enters the reading).
        gravity: g [m/s²], base frame.
    """

    def __init__(
        self,
        target: ArrayLike | Callable[[float], ArrayLike] | None = None,
        *,
        stiffness: float = 300.0,
        damping: float = 30.0,
        max_force: float = 40.0,
        grip_offset: ArrayLike = (0.0, 0.0, 0.0),
        handle_mass: float = 0.0,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
    ) -> None:
        if target is not None and not callable(target):
            target = vector("target", target, 3)
        self.target = target
        self.stiffness = scalar("stiffness", stiffness, low=0.0)
        self.damping = scalar("damping", damping, low=0.0)
        self.max_force = positive("max_force", max_force)
        super().__init__(grip_offset, handle_mass, gravity)
        self._hold: NDArray | None = None

    def reset(self) -> None:
        """Forget the held target (a None target re-captures on the next cycle)."""
        self._hold = None

    def _target(self, t: float, x: NDArray) -> NDArray:
        if self.target is None:
            if self._hold is None:
                self._hold = x.copy()
            return self._hold
        if callable(self.target):
            out = np.asarray(self.target(t), dtype=np.float64)
            if out.shape != (3,) or not np.all(np.isfinite(out)):
                raise ParameterError(f"'target'({t}) must give a finite (3,) position")
            return out
        return self.target

    def update(self, t, pose, twist, estimate=None) -> NDArray:
        """The hand's spring–damper force towards its target at the grip point (saturated at
        ``max_force``), plus the handle's weight, as the flange sensor reads it.

        Args:
            t: The device's time [s]; a callable target is evaluated at it.
            pose: The flange pose, 4×4 homogeneous, base frame [m].
            twist: The flange's (v, ω) [m/s, rad/s], base frame.
            estimate: The robot's external-wrench estimate (force [N], torque [N·m] on the
                robot, base frame), or None (unused).

        Returns:
            (6,) force [N] then torque [N·m] in the sensor (flange) frame: the source's buffer,
            overwritten by the next call.

        Raises:
            ParameterError: A callable target gave no finite (3,) position.
        """
        x = self.x
        self._grip(pose, twist)
        target = self._target(t, x)
        f = np.subtract(target, x, out=self._force)
        f *= self.stiffness
        f -= np.multiply(self.x_dot, self.damping, out=self._tmp)
        norm = float(np.linalg.norm(f))
        if norm > self.max_force:
            f *= self.max_force / norm
        return self._reading(pose, f)
