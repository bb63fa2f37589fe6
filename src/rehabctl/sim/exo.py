"""A bimanual exoskeleton in MuJoCo, EXO-UL8 style (paper 000 §III-B.1, ref. [22]).

Each arm carries three six-axis force/torque sensors — at the upper arm, the forearm and the
wrist — modelled as small cuff bodies welded to the segments, each with a MuJoCo force and
torque sensor at its origin. The operator pushes on the cuffs (here: the wrist cuffs, where the
hands hold the handles). The readings (with seeded Gaussian noise) are fused into joint torques

    τ = Σ_s J_s(q)ᵀ W_s,   W_s = (f_s, t_s) the operator's wrench on cuff s at its origin,

with J_s the cuff's geometric Jacobian at the *measured* q, and f_s = −R_s F_s − m_s g,
t_s = −R_s T_s (the cuff's COM is at its origin). The virtual joint state is tracked by a
computed-torque controller τ = M(q)(θ̈ + K_d(θ̇ − q̇) + K_p(θ − q)) + b(q, q̇) with M and b from the
controller's own model; the physical joint limits are enforced by the simulator.

The loop sees the exoskeleton through the device seam
(:class:`rehabctl.devices.exo.ExoDevice`, a :class:`rehabctl.devices.Device`): ``read()`` gives q, q̇ and the fused cuff torques as the
reading's ``tau_ext`` (the external joint torques a device measures; one flange wrench does not
describe three cuffs per arm), ``write(τ)`` one physics step; the operator's hand wrenches enter
through :meth:`~rehabctl.devices.exo.ExoDevice.apply_hand_wrenches`, the simulated side's port. The computed-torque
tracking is the controller's (:class:`JointTracker`, its own model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..robots.models import Robot
from .model_dynamics import ModelDynamics


@dataclass(frozen=True)
class ExoGains:
    omega_n: float = 100.0  # rad/s per joint, computed torque (ωₙ·dt = 0.1)
    zeta: float = 1.0
    force_noise: float = 0.3  # N, per axis, white
    torque_noise: float = 0.01  # N m
    cuff_mass: float = 0.05  # kg


class JointTracker:
    """The exoskeleton's computed-torque joint tracking, on the controller's own model (module
    doc): τ = M(q)(θ̈ + K_d(θ̇ − q̇) + K_p(θ − q)) + b(q, q̇), clipped at the torque limits.

    Args:
        robot: The controller's model (:attr:`rehabctl.devices.exo.ExoDevice.robot`).
        gains: ω_n and ζ per joint.
        dt: The cycle [s].
    """

    def __init__(self, robot: Robot, gains: ExoGains, dt: float) -> None:
        self.gains, self.dt = gains, dt
        self._dyn = ModelDynamics(robot)
        self._dtheta_prev = np.zeros(robot.n)
        self._tau_max = np.asarray(robot.torque_limits)
        self.saturated_steps = 0

    def torque(self, theta: NDArray, dtheta: NDArray, q: NDArray, dq: NDArray) -> NDArray:
        """Computed-torque joint command towards the virtual state.

        Args:
            theta: The virtual joint positions, shape (n,) [rad].
            dtheta: The virtual joint velocities, shape (n,) [rad/s] (the feed-forward
                acceleration is their difference to the previous call's over dt).
            q: The measured joint positions, shape (n,) [rad].
            dq: The measured joint velocities, shape (n,) [rad/s].

        Returns:
            The joint torques, shape (n,) [N·m], clipped at the torque limits.
        """
        g = self.gains
        M, bias = self._dyn.update(q, dq)
        ddtheta = (dtheta - self._dtheta_prev) / self.dt
        self._dtheta_prev = dtheta.copy()
        kp, kd = g.omega_n**2, 2 * g.zeta * g.omega_n
        tau = M @ (ddtheta + kd * (dtheta - dq) + kp * (theta - q)) + bias
        clipped = np.clip(tau, -self._tau_max, self._tau_max)
        self.saturated_steps += int(np.any(clipped != tau))
        return clipped
