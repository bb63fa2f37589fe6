"""An arm in MuJoCo tracking an admittance reference in task space (the V-Rex set-up).

Paper 000 §III-A.1: the admittance output (the virtual point) is turned into joint references by
inverse kinematics and tracked by the arm's own joint controller; the force/torque sensor at the
end effector measures the operator. Here, for any 6-DoF arm model from :mod:`rehabctl.robots`:

* differential IK of the virtual point with the tool orientation held:
  q̇_r = J(q_r)⁻¹([ẋ_d; 0] + K_ik [p_d − p(q_r); log(R_d R(q_r)ᵀ)^∨]), integrated (damped
  least squares near singularities);
* a computed-torque joint controller τ = M(q)(q̈_r + K_d(q̇_r − q̇) + K_p(q_r − q)) + b(q, q̇) with
  M and b from the controller's *own* copy of the model (never the simulator's state),
  saturated at the URDF torque limits;
* the operator's force applied at the handle (``xfrc_applied``) and *measured* through the
  simulated F/T sensor, compensated for the handle's known weight — that reading, not the
  true force, feeds the admittance controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import vector
from ..constraints.kinematic import so3_log
from ..dynamics.models import spd_solve
from ..errors import NumericalError, ParameterError
from ..kernels import KernelSpec, Port, build
from ..robots.kinematics import forward_kinematics
from ..robots.models import Robot
from .model_dynamics import ModelDynamics

GRAVITY = np.array([0.0, 0.0, -9.81])


def _log_so3(R: NDArray) -> NDArray:
    """Rotation vector of R (numpy; small-angle safe)."""
    w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = np.linalg.norm(w)
    c = 0.5 * (np.trace(R) - 1.0)
    return w if s < 1e-9 else (np.arctan2(s, c) / s) * w


@dataclass(frozen=True)
class ArmGains:
    """Joint tracking (ωₙ, ζ per joint, computed torque) and IK error gain."""

    omega_n: float = 150.0  # rad/s: stiff position control (~15 kN/m at the grip), ωₙ·dt = 0.15
    zeta: float = 1.0
    ik_gain: float = 200.0  # 1/s
    ik_damping: float = 1e-4  # damped least squares λ² near singularities


class TaskSpaceArm:
    """A simulated arm whose grip point follows a task-space reference.

    Args:
        robot: a 6-DoF arm from :mod:`rehabctl.robots` with an F/T handle (e.g. ``ur10()``).
        task_origin: world position of the task frame's origin [m]; task axes = world axes.
        q0: initial joint configuration (default: the robot's home pose).
        gains: tracking and IK gains.
    """

    def __init__(
        self,
        robot: Robot,
        task_origin: ArrayLike,
        q0: ArrayLike | None = None,
        gains: ArmGains | None = None,
    ) -> None:
        if robot.n != 6:
            raise ParameterError(f"TaskSpaceArm needs a 6-DoF arm, got {robot.name} with {robot.n}")
        if robot.force_sensor is None or robot.handle_body is None:
            raise ParameterError(f"robot {robot.name!r} has no F/T sensor and handle")
        self.robot, self.model = robot, robot.model
        self.origin = vector("task_origin", task_origin, 3)
        self.gains = gains or ArmGains()
        self.dt = float(self.model.opt.timestep)
        self.data = robot.make_data(q0)  # the simulator
        self._dyn = ModelDynamics(robot)  # controller's own
        self._ik = mujoco.MjData(self.model)  # reference configuration for IK
        m = self.model
        self._q, self._v, self._a = robot.qpos_ids, robot.dof_ids, robot.actuator_ids
        self._site = m.site(robot.ee_site).id
        self._sensor_site = m.site(robot.sensor_site).id
        self._handle = m.body(robot.handle_body).id
        self._handle_gravity = float(m.body_subtreemass[self._handle]) * GRAVITY  # m g
        sid = m.sensor(robot.force_sensor).id
        self._force_adr = slice(int(m.sensor_adr[sid]), int(m.sensor_adr[sid]) + 3)
        self._tau_max = np.asarray(robot.torque_limits)
        self.q_ref = self.data.qpos[self._q].copy()
        self.dq_ref = np.zeros(6)
        self.R_des = self.data.site_xmat[self._site].reshape(3, 3).copy()
        self._jac = np.zeros((6, m.nv))
        self._vel6 = np.zeros(6)
        self.saturated_steps = 0
        self._kernel = self._build_kernel()

    # ------------------------------------------------------------------ set-up
    def grip_task(self) -> NDArray:
        """Grip point in task coordinates [m].

        Returns:
            The grip (end-effector site) position minus the task origin, shape (3,) [m].
        """
        return self.data.site_xpos[self._site] - self.origin

    def grip_velocity(self) -> NDArray:
        """The grip point's linear velocity [m/s, world axes].

        Returns:
            A new array of shape (3,) [m/s].
        """
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._site, self._vel6, 0
        )
        return self._vel6[3:].copy()

    def _ik_eval(self, q: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        d = self._ik
        d.qpos[self._q] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        mujoco.mj_jacSite(self.model, d, self._jac[:3], self._jac[3:], self._site)
        J = self._jac[:, self._v]
        return d.site_xpos[self._site].copy(), d.site_xmat[self._site].reshape(3, 3).copy(), J

    def solve_ik(self, x_task: ArrayLike, iterations: int = 200, tol: float = 1e-10) -> NDArray:
        """Joint configuration placing the grip at ``x_task`` with orientation R_des.

        Gauss–Newton iterations from the current joint reference ``q_ref``.

        Args:
            x_task: The grip target in task coordinates, shape (3,) [m].
            iterations: The maximum number of iterations.
            tol: Convergence threshold on the norm of the stacked position [m] and rotation [rad]
                error.

        Returns:
            The joint configuration, shape (6,) [rad].

        Raises:
            NumericalError: The iteration did not converge within ``iterations``.
        """
        target = vector("x_task", x_task, 3) + self.origin
        q = self.q_ref.copy()
        for _ in range(iterations):
            p, R, J = self._ik_eval(q)
            err = np.concatenate([target - p, _log_so3(self.R_des @ R.T)])
            if np.linalg.norm(err) < tol:
                return q
            q = q + np.linalg.solve(J.T @ J + 1e-9 * np.eye(6), J.T @ err)
        raise NumericalError(
            f"IK did not converge to {x_task} (residual {np.linalg.norm(err):.2e})"
        )

    def reset(self, x_task: ArrayLike) -> None:
        """Place the arm at rest with its grip at ``x_task``; references follow.

        Args:
            x_task: The grip position in task coordinates, shape (3,) [m].
        """
        q = self.solve_ik(x_task)
        self.data.qpos[self._q] = q
        self.data.qvel[:] = 0.0
        self.data.xfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        # start in equilibrium: holding torques, so the first sensor reading is static
        self.data.ctrl[self._a] = self.data.qfrc_bias[self._v]
        mujoco.mj_forward(self.model, self.data)
        self.q_ref, self.dq_ref = q.copy(), np.zeros(6)

    # ------------------------------------------------------------------ one control cycle
    def measured_force(self) -> NDArray:
        """Operator force on the handle [N, task/world axes] from the F/T sensor reading.

        The sensor gives the wrench the flange exerts on the handle, in its own frame: in
        equilibrium F_s = R_sᵀ(−f − m g), so f ≈ −R_s F_s − m g (the handle's inertial force
        m·a is the remaining, unmodelled error — as on a real device).

        Returns:
            The estimated operator force f, shape (3,) [N].
        """
        Fs = self.data.sensordata[self._force_adr]
        Rs = self.data.site_xmat[self._sensor_site].reshape(3, 3)
        return -(Rs @ Fs) - self._handle_gravity

    @property
    def handle_weight(self) -> NDArray:
        """m g of the handle [N, world axes] (what :meth:`measured_force` compensates)."""
        return self._handle_gravity.copy()

    def read_into(
        self, grip: NDArray, grip_vel: NDArray, wrench: NDArray, R_sensor: NDArray, q, dq
    ) -> None:
        """One cycle's raw readings into preallocated buffers (filled in place).

        Args:
            grip: Receives the grip point, shape (3,) [m, world].
            grip_vel: Receives the grip point's linear velocity, shape (3,) [m/s, world].
            wrench: Receives the F/T sensor's force, shape (3,) [N, sensor frame].
            R_sensor: Receives the sensor frame's rotation, row-major, shape (9,).
            q: Receives the joint positions, shape (6,) [rad].
            dq: Receives the joint velocities, shape (6,) [rad/s].
        """
        d = self.data
        grip[:] = d.site_xpos[self._site]
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_SITE, self._site, self._vel6, 0)
        grip_vel[:] = self._vel6[3:]
        wrench[:] = d.sensordata[self._force_adr]
        R_sensor[:] = d.site_xmat[self._sensor_site]
        q[:] = d.qpos[self._q]
        dq[:] = d.qvel[self._v]

    def _build_kernel(self):
        """IK update + computed torque as one compiled kernel (M and b come in from MuJoCo)."""
        fn, params = self.tracking_function()
        n = 6
        names = ("q_ref", "dq_ref", "q", "dq", "M", "bias", "x_ref", "dx_ref")
        spec = KernelSpec(
            "arm",
            fn,
            tuple(Port(k, fn.numel_in(i)) for i, k in enumerate(names)),
            (Port("q_ref", n), Port("dq_ref", n), Port("tau", n), Port("saturated", 1)),
            len(params),
            doc="differential IK of the task reference + computed-torque joint control",
        )
        return build([spec], params)["arm"]

    def tracking_function(self) -> tuple[ca.Function, NDArray]:
        """The tracking law as a symbolic function and its parameter vector, for composing
        with a controller's graph (:class:`rehabctl.sim.robot_loop.SafeRobotLoop`):

        (q_ref, q̇_ref, q, q̇, M (row-major 36), b, x_ref, ẋ_ref, p) → (q_ref⁺, q̇_ref⁺, τ,
        saturated), x_ref in task coordinates [m], τ [N·m] clipped at the torque limits.

        Returns:
            ``(fn, params)``: the CasADi function above and its parameter vector p, shape (23,):
            task origin (3) [m], R_des row-major (9), ωₙ², 2ζωₙ, IK gain [1/s], IK damping λ²,
            dt [s], torque limits (6) [N·m].
        """
        n = 6
        fk = forward_kinematics(
            self.model, self.robot.ee_site, list(self.robot.joint_ids), jacobian=True
        )
        sym = {
            name: ca.SX.sym(name, size)
            for name, size in (
                ("q_ref", n),
                ("dq_ref", n),
                ("q", n),
                ("dq", n),
                ("M", n * n),
                ("bias", n),
                ("x_ref", 3),
                ("dx_ref", 3),
            )
        }
        p = ca.SX.sym("p", 3 + 9 + 5 + n)
        origin, R_des = p[0:3], ca.reshape(p[3:12], 3, 3).T
        kp, kd, k_ik, lam, dt = (p[12 + i] for i in range(5))
        tau_max = p[17 : 17 + n]
        pos, R, J = fk(sym["q_ref"])
        err = ca.vertcat(sym["x_ref"] + origin - pos, so3_log(ca.mtimes(R_des, R.T)))
        twist = ca.vertcat(sym["dx_ref"], ca.SX.zeros(3)) + k_ik * err
        dq_new = spd_solve(ca.mtimes(J.T, J) + lam * ca.SX.eye(n), ca.mtimes(J.T, twist))
        q_new = sym["q_ref"] + dt * dq_new
        ddq = (dq_new - sym["dq_ref"]) / dt
        M = ca.reshape(sym["M"], n, n)
        tau = ca.mtimes(M, ddq + kd * (dq_new - sym["dq"]) + kp * (q_new - sym["q"])) + sym["bias"]
        clipped = ca.fmin(ca.fmax(tau, -tau_max), tau_max)
        sat = ca.if_else(ca.sum1(ca.fabs(clipped - tau)) > 0, 1.0, 0.0)
        names = ("q_ref", "dq_ref", "q", "dq", "M", "bias", "x_ref", "dx_ref")
        fn = ca.Function("arm", [sym[k] for k in names] + [p], [q_new, dq_new, clipped, sat])
        g = self.gains
        params = np.concatenate(
            [
                self.origin,
                self.R_des.ravel(),
                [g.omega_n**2, 2 * g.zeta * g.omega_n, g.ik_gain, g.ik_damping, self.dt],
                self._tau_max,
            ]
        )
        return fn, params

    def track(self, x_ref: NDArray, dx_ref: NDArray) -> NDArray:
        """Update the joint reference by differential IK and return the joint torques.

        Args:
            x_ref: The grip reference in task coordinates, shape (3,) [m].
            dx_ref: Its velocity, shape (3,) [m/s].

        Returns:
            The joint torques τ, shape (6,) [N·m], clipped at the torque limits (the kernel's
            output buffer, overwritten by the next call).
        """
        q, dq = self.data.qpos[self._q], self.data.qvel[self._v]
        M, bias = self._dyn.update(q, dq)
        k = self._kernel
        status = k.call(self.q_ref, self.dq_ref, q, dq, M.ravel(), bias, x_ref, dx_ref)
        if status:
            k.raise_for_status(status)
        o = k.outputs
        self.q_ref, self.dq_ref = o["q_ref"].copy(), o["dq_ref"].copy()
        self.saturated_steps += int(o["saturated"][0])
        return o["tau"]

    def apply(self, tau: NDArray, operator_force: NDArray) -> None:
        """Send torques, apply the operator's force at the handle, advance the simulator.

        Args:
            tau: The joint torques, shape (6,) [N·m].
            operator_force: The operator's force on the handle, shape (3,) [N, world axes].

        Raises:
            NumericalError: The simulation diverged (non-finite joint positions).
        """
        self.data.ctrl[self._a] = tau
        self.data.xfrc_applied[self._handle, :3] = operator_force
        mujoco.mj_step(self.model, self.data)
        if not np.all(np.isfinite(self.data.qpos)):
            raise NumericalError("the simulation diverged (non-finite joint positions)")
