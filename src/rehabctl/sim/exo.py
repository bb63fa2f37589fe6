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
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..errors import NumericalError
from ..robots.models import Robot
from .model_dynamics import ModelDynamics

SEGMENTS = ("upperarm", "lowerarm", "hand")
GRAVITY = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class ExoGains:
    omega_n: float = 100.0  # rad/s per joint, computed torque (ωₙ·dt = 0.1)
    zeta: float = 1.0
    force_noise: float = 0.3  # N, per axis, white
    torque_noise: float = 0.01  # N m
    cuff_mass: float = 0.05  # kg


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


class Exoskeleton:
    """The simulated exoskeleton: sensing, fusion, joint tracking, one physics step."""

    def __init__(self, robot: Robot, gains: ExoGains | None = None, seed: int = 0) -> None:
        self.gains = gains or ExoGains()
        self.robot, self.cuffs = with_cuffs(robot, self.gains.cuff_mass)
        m = self.model = self.robot.model
        self.dt = float(m.opt.timestep)
        self.data = mujoco.MjData(m)
        self._dyn = ModelDynamics(self.robot)  # controller's own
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
        self._dtheta_prev = np.zeros(self.robot.n)
        self._tau_max = np.asarray(self.robot.torque_limits)
        self.saturated_steps = 0

    def reset(self, q: NDArray) -> None:
        """At rest at configuration q, holding torques applied (static first sensor readings),
        no external wrench.

        Args:
            q: The joint configuration, shape (n,) [rad].
        """
        d = self.data
        d.qpos[:] = self.robot.qpos(q)
        d.qvel[:] = 0.0
        d.xfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, d)
        d.ctrl[self._a] = d.qfrc_bias[self._v]  # start in equilibrium (static sensor readings)
        mujoco.mj_forward(self.model, d)
        self._dtheta_prev[:] = 0.0

    @property
    def q(self) -> NDArray:
        return self.data.qpos[self._q].copy()

    @property
    def dq(self) -> NDArray:
        return self.data.qvel[self._v].copy()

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

    def track(self, theta: NDArray, dtheta: NDArray) -> NDArray:
        """Computed-torque joint command towards the virtual state (controller's own model).

        Args:
            theta: The virtual joint positions, shape (n,) [rad].
            dtheta: The virtual joint velocities, shape (n,) [rad/s] (the feed-forward
                acceleration is their difference to the previous call's over dt).

        Returns:
            The joint torques, shape (n,) [N·m], clipped at the torque limits.
        """
        g = self.gains
        q, dq = self.data.qpos[self._q], self.data.qvel[self._v]
        M, bias = self._dyn.update(q, dq)
        ddtheta = (dtheta - self._dtheta_prev) / self.dt
        self._dtheta_prev = dtheta.copy()
        kp, kd = g.omega_n**2, 2 * g.zeta * g.omega_n
        tau = M @ (ddtheta + kd * (dtheta - dq) + kp * (theta - q)) + bias
        clipped = np.clip(tau, -self._tau_max, self._tau_max)
        self.saturated_steps += int(np.any(clipped != tau))
        return clipped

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
