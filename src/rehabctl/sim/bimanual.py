"""A simulated operator moving a virtual object with both hands (paper 000 §III-B, Fig. 6).

The person's intent is the pose of a virtual object T_O(t) = (c(t), R_O(t)) — a tray held with
both hands — in three phases:

1. ``[0, t_grasp)``: both hands move independently from their rest poses to the grasp points
   on either side of the object (γ = 0 in the experiment);
2. ``[t_grasp, t_release)``: the object moves (lateral, vertical and fore–aft sines, a yaw and a
   pitch oscillation) — each hand's intent is its grasp pose carried by T_O(t), with the hands
   squeezing the object slightly (intents ``squeeze`` closer than the grasp) as people do;
3. ``[t_release, ∞)``: the hands let go: both move outwards and down, independently.

Each hand is an impedance towards its intent, with band-limited noise and saturation:

    F = sat(K (p* − p) + B (v* − v) + n_F),   T = sat(K_r log(R* Rᵀ)^∨ − B_r ω + n_T),

and the joint torques it produces on the 14 joints are τ = J_rᵀ[F_r; T_r] + J_lᵀ[F_l; T_l]
(J the world-frame geometric Jacobians of the wrists). The pitch amplitude is part of the task
design: tilting the tray far enough flexes the right wrist to its −30° limit, as happened in
the paper's experiment (Fig. 8). Every parameter is written to the outputs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..constraints.kinematic import so3_log
from ..kernels import KernelSpec, Port, build
from .operator import BandLimitedNoise, saturate


def _smoothstep(x: ca.SX) -> ca.SX:
    x = ca.fmin(ca.fmax(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def _rot_zy(yaw: ca.SX, pitch: ca.SX) -> ca.SX:
    cz, sz, cy, sy = ca.cos(yaw), ca.sin(yaw), ca.cos(pitch), ca.sin(pitch)
    Rz = ca.vertcat(ca.horzcat(cz, -sz, 0), ca.horzcat(sz, cz, 0), ca.horzcat(0, 0, 1))
    Ry = ca.vertcat(ca.horzcat(cy, 0, sy), ca.horzcat(0, 1, 0), ca.horzcat(-sy, 0, cy))
    return ca.mtimes(Rz, Ry)


@dataclass(frozen=True)
class ObjectTask:
    """The virtual object's motion (all lengths in m, angles in rad, times in s)."""

    t_grasp: float = 5.0
    t_release: float = 30.0
    center: tuple[float, float, float] = (0.40, 0.0, 1.10)  # grasp-time object centre
    width: float = 0.40  # distance between the grasp points (along world y)
    squeeze: float = 0.01  # each hand's intent is this much inside the grasp point
    lateral: tuple[float, float] = (0.10, 12.5)  # amplitude, period of the y motion
    vertical: tuple[float, float] = (0.06, 8.3)
    fore_aft: tuple[float, float] = (0.04, 6.25)
    yaw: tuple[float, float] = (0.25, 15.0)
    pitch: tuple[float, float] = (0.80, 10.0)  # tilting the tray 46°: beyond the wrist limit
    ramp: float = 1.0  # s to blend the motion in after the grasp
    release_out: float = 0.10  # each hand moves this far outwards after the release
    release_down: float = 0.05


@dataclass
class BimanualOperator:
    """Two hands as impedances towards their object-carried intents (module docstring).

    Args:
        fk_right: ``q7 -> (p, R, J)`` of the right wrist (``forward_kinematics(...,
            jacobian=True)``), J the 6×7 world-frame geometric Jacobian (linear; angular).
        fk_left: The same for the left wrist.
        rest_right: ((3,), (3, 3)) right wrist pose at rest (start of phase 1) [m].
        rest_left: ((3,), (3, 3)) left wrist pose at rest [m].
        task: the object's motion.
        stiffness: Translational stiffness per hand [N/m].
        damping: Translational damping per hand [N·s/m].
        rot_stiffness: Rotational stiffness per hand [N·m/rad].
        rot_damping: Rotational damping per hand [N·m·s/rad].
        max_force: Saturation of ‖F‖ per hand [N].
        max_torque: Saturation of ‖T‖ per hand [N·m].
        force_noise: Band-limited force noise [N].
        torque_noise: Band-limited torque noise [N·m].
    """

    fk_right: ca.Function
    fk_left: ca.Function
    rest_right: tuple[NDArray, NDArray]
    rest_left: tuple[NDArray, NDArray]
    task: ObjectTask = field(default_factory=ObjectTask)
    stiffness: float = 300.0  # N/m
    damping: float = 30.0  # N s/m
    rot_stiffness: float = 5.0  # N m/rad (a relaxed wrist)
    rot_damping: float = 0.5  # N m s/rad
    max_force: float = 60.0  # N per hand
    max_torque: float = 5.0  # N m per hand
    force_noise: BandLimitedNoise = field(default_factory=lambda: BandLimitedNoise(2.0, 2.0))
    torque_noise: BandLimitedNoise = field(default_factory=lambda: BandLimitedNoise(0.1, 2.0))

    dim = 14
    noise_dim = 12  # (F_r, T_r, F_l, T_l) noise

    # ------------------------------------------------------------------ the intent
    def object_pose(self, t: ca.SX) -> tuple[ca.SX, ca.SX]:
        """(c(t), R_O(t)) of the object during and after phase 2 (identity before).

        Args:
            t: Time [s], a CasADi scalar.

        Returns:
            The object's centre (3,) [m] and rotation (3, 3), as CasADi expressions.
        """
        k = self.task
        tau = ca.fmin(ca.fmax(t - k.t_grasp, 0.0), k.t_release - k.t_grasp)
        blend = _smoothstep(tau / k.ramp)

        def sine(spec):
            return spec[0] * ca.sin(2 * np.pi * tau / spec[1])

        c = ca.DM(k.center) + blend * ca.vertcat(
            sine(k.fore_aft), sine(k.lateral), sine(k.vertical)
        )
        R = _rot_zy(blend * sine(k.yaw), blend * sine(k.pitch))
        return c, R

    def intent(self, t: ca.SX, side: str) -> tuple[ca.SX, ca.SX]:
        """(p*(t), R*(t)) of one hand (``"right"`` at −y, ``"left"`` at +y).

        Args:
            t: Time [s], a CasADi scalar.
            side: ``"right"`` or ``"left"`` (anything else is read as left).

        Returns:
            The hand's intended wrist position (3,) [m] and rotation (3, 3), as CasADi
            expressions.
        """
        k = self.task
        sign = -1.0 if side == "right" else 1.0
        rest_p, rest_R = self.rest_right if side == "right" else self.rest_left
        grasp = np.array(k.center) + sign * np.array([0.0, k.width / 2, 0.0])
        # phase 1: rest → grasp point
        s1 = _smoothstep((t - 0.5) / (k.t_grasp - 1.5))
        p1 = ca.DM(rest_p) + s1 * ca.DM(grasp - rest_p)
        # phase 2: carried by the object, squeezing it
        c, R = self.object_pose(t)
        offset = sign * np.array([0.0, k.width / 2 - k.squeeze, 0.0])
        p2 = c + ca.mtimes(R, ca.DM(offset))
        R2 = ca.mtimes(R, ca.DM(rest_R))
        # phase 3: outwards and down from where the object was released
        s3 = _smoothstep((t - k.t_release) / 2.0)
        p3 = p2 + s3 * ca.DM([0.0, sign * k.release_out, -k.release_down])
        in2 = ca.logic_and(t >= k.t_grasp, t < k.t_release)
        p = ca.if_else(t < k.t_grasp, p1, ca.if_else(in2, p2, p3))
        Rs = ca.if_else(t < k.t_grasp, ca.DM(rest_R), R2)
        return p, Rs

    # ------------------------------------------------------------------ forces
    def _hand(self, t, q, dq, side, noise):
        fk = self.fk_right if side == "right" else self.fk_left
        p, R, J = fk(q)
        twist = ca.mtimes(J, dq)
        p_star, R_star = self.intent(t, side)
        dt = 1e-4  # intent velocity by a central difference of the closed-form intent
        v_star = (self.intent(t + dt, side)[0] - self.intent(t - dt, side)[0]) / (2 * dt)
        F = self.stiffness * (p_star - p) + self.damping * (v_star - twist[0:3]) + noise[0:3]
        T = (
            self.rot_stiffness * so3_log(ca.mtimes(R_star, R.T))
            - self.rot_damping * twist[3:6]
            + noise[3:6]
        )
        return ca.vertcat(saturate(F, self.max_force), saturate(T, self.max_torque)), J

    def wrenches(self, t: ca.SX, theta: ca.SX, dtheta: ca.SX, noise: ca.SX):
        """((F_r; T_r), (F_l; T_l), J_r, J_l) at the wrists, world frame.

        Args:
            t: Time [s].
            theta: The 14 joint positions (right arm first) [rad].
            dtheta: The 14 joint velocities [rad/s].
            noise: (n_F,r, n_T,r, n_F,l, n_T,l), (12,) [N, N·m].

        Returns:
            The saturated wrenches (6,) [N; N·m] of the right and left hand and the two 6×7
            Jacobians, as CasADi expressions.
        """
        wr, Jr = self._hand(t, theta[0:7], dtheta[0:7], "right", noise[0:6])
        wl, Jl = self._hand(t, theta[7:14], dtheta[7:14], "left", noise[6:12])
        return wr, wl, Jr, Jl

    @staticmethod
    def _joint_torques(wr, wl, Jr, Jl) -> ca.SX:
        return ca.vertcat(ca.mtimes(Jr.T, wr), ca.mtimes(Jl.T, wl))

    def expression(self, t: ca.SX, theta: ca.SX, dtheta: ca.SX, noise: ca.SX) -> ca.SX:
        """τ = J_rᵀ W_r + J_lᵀ W_l (14 joint torques).

        Args:
            t, theta, dtheta, noise: As in :meth:`wrenches`.

        Returns:
            The joint torques τ, (14,) [N·m], a CasADi expression.
        """
        return self._joint_torques(*self.wrenches(t, theta, dtheta, noise))

    def kernel(self):
        """A compiled kernel ``(t, q, dq, noise) -> (right, left, tau)`` for loops stepped from
        Python: the wrist wrenches and their joint torques (:meth:`expression`)."""
        d, nd = self.dim, self.noise_dim
        t, q, dq, n = ca.SX.sym("t"), ca.SX.sym("q", d), ca.SX.sym("dq", d), ca.SX.sym("n", nd)
        wr, wl, Jr, Jl = self.wrenches(t, q, dq, n)
        tau = self._joint_torques(wr, wl, Jr, Jl)
        spec = KernelSpec(
            "bimanual_operator",
            ca.Function("bimanual_operator", [t, q, dq, n, ca.SX.sym("p", 0)], [wr, wl, tau]),
            (Port("t", 1), Port("q", d), Port("dq", d), Port("noise", nd)),
            (Port("right", 6), Port("left", 6), Port("tau", d)),
            0,
            doc="the two-hand operator's wrist wrenches and their joint torques",
        )
        return build([spec], np.zeros(0))["bimanual_operator"]

    def noise_sequence(self, steps: int, dt: float, seed: int) -> NDArray:
        """The per-cycle force and torque noise of both hands.

        Args:
            steps: The number of cycles.
            dt: The cycle's time step [s].
            seed: Seeds the force noise (the torque noise uses ``seed + 7919``).

        Returns:
            Shape (steps, 12): (n_F,r, n_T,r, n_F,l, n_T,l) [N, N·m].
        """
        f = self.force_noise.sample(steps, dt, 6, seed)
        tq = self.torque_noise.sample(steps, dt, 6, seed + 7919)
        return np.ascontiguousarray(np.column_stack([f[:, :3], tq[:, :3], f[:, 3:], tq[:, 3:]]))

    def describe(self) -> dict:
        """The model, its parameters with units and the task, for the outputs.

        Returns:
            A JSON-ready dict.
        """
        return {
            "model": "per hand: F = sat(K (p* - p) + B (v* - v) + n_F), "
            "T = sat(K_r log(R* R^T) - B_r w + n_T); tau = sum J^T [F; T]",
            "stiffness_N_per_m": self.stiffness,
            "damping_Ns_per_m": self.damping,
            "rot_stiffness_Nm_per_rad": self.rot_stiffness,
            "rot_damping_Nms_per_rad": self.rot_damping,
            "max_force_N": self.max_force,
            "max_torque_Nm": self.max_torque,
            "force_noise": asdict(self.force_noise),
            "torque_noise": asdict(self.torque_noise),
            "task": asdict(self.task),
        }
