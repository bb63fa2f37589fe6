"""An arm tracking an admittance reference in task space (the V-Rex set-up), over a device.

Paper 000 §III-A.1: the admittance output (the virtual point) is turned into joint references by
inverse kinematics and tracked by the arm's own joint controller; the force/torque sensor at the
end effector measures the operator. Here, for any 6-DoF arm model from :mod:`rehabctl.robots`:

* differential IK of the virtual point with the tool orientation held:
  q̇_r = J(q_r)⁻¹([ẋ_d; 0] + K_ik [p_d − p(q_r); log(R_d R(q_r)ᵀ)^∨]), integrated (damped
  least squares near singularities);
* a computed-torque joint controller τ = M(q)(q̈_r + K_d(q̇_r − q̇) + K_p(q_r − q)) + b(q, q̇) with
  M and b from the controller's *own* copy of the model (never the simulator's state),
  saturated at the URDF torque limits;
* the operator's force applied at the handle (the simulated device's hand port) and *measured*
  through the device's F/T reading, compensated for the handle's known weight and rotated by
  the sensor frame's pose from the same reading — that reading, not the true force, feeds the
  admittance controller.

:class:`TaskSpaceArm` is the controller side only: the robot is a
:class:`rehabctl.devices.SimulatedDevice` (for the reproductions
:class:`rehabctl.devices.mujoco_device.MujocoDevice` of the UR10), whose every reading has q,
q̇, the grip point and the sensor pose of one and the same state.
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
from .device_check import require_simulated_device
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
    """The controller side of an arm whose grip point follows a task-space reference, over a
    simulated device.

    The arm is seen through the device seam only (issue 22): :meth:`reset` calls the device's
    ``reset(q)`` and ``read()``; each cycle :meth:`track` turns the reference into joint
    torques from the last reading's q, q̇ (and the controller's own model), :meth:`measured_force`
    compensates the reading's F/T force with its sensor-frame pose, and :meth:`apply` hands the
    operator's force to the device's hand port, sends the torques (``write``) and reads the
    next sample. :mod:`rehabctl.sim` ranks below :mod:`rehabctl.devices`, so the arm takes the
    device rather than building one: pass ``MujocoDevice(ur10())``.

    Args:
        device: the simulated robot, a :class:`rehabctl.devices.SimulatedDevice` of a 6-DoF arm
            with an F/T handle whose reading carries the sensor frame's ``pose`` (e.g.
            :class:`rehabctl.devices.mujoco_device.MujocoDevice` of :func:`rehabctl.robots.ur10`).
        task_origin: world position of the task frame's origin [m]; task axes = world axes.
        q0: the configuration the tool orientation R_des is taken at and the first IK starts
            from (default: the robot's home pose).
        gains: tracking and IK gains.
        robot: the model the controller's own kinematics and dynamics are computed from
            (default: ``device.robot``).
    """

    def __init__(
        self,
        device,
        task_origin: ArrayLike,
        q0: ArrayLike | None = None,
        gains: ArmGains | None = None,
        *,
        robot: Robot | None = None,
    ) -> None:
        require_simulated_device(device)
        robot = device.robot if robot is None else robot
        if robot.n != 6 or device.n != 6:
            raise ParameterError(f"TaskSpaceArm needs a 6-DoF arm, got {robot.name} with {robot.n}")
        if robot.force_sensor is None or robot.handle_body is None:
            raise ParameterError(f"robot {robot.name!r} has no F/T sensor and handle")
        self.device = device
        self.robot, self.model = robot, robot.model
        self.origin = vector("task_origin", task_origin, 3)
        self.gains = gains or ArmGains()
        self.dt = float(device.dt)
        self._dyn = ModelDynamics(robot)  # controller's own
        self._ik = mujoco.MjData(self.model)  # reference configuration for IK
        self._sense = mujoco.MjData(self.model)  # the grip from the reading's q, q̇
        self._sjac = np.zeros((3, self.model.nv))
        self._x_sensed, self._v_sensed = np.zeros(3), np.zeros(3)
        m = self.model
        self._q, self._v = robot.qpos_ids, robot.dof_ids
        self._site = m.site(robot.ee_site).id
        self._handle_gravity = float(m.body_subtreemass[m.body(robot.handle_body).id]) * GRAVITY
        self._tau_max = np.asarray(robot.torque_limits)
        self._jac = np.zeros((6, m.nv))
        self.q_ref = np.array(robot.home if q0 is None else vector("q0", q0, 6), dtype=float)
        self.dq_ref = np.zeros(6)
        self.R_des = self._ik_eval(self.q_ref)[1]
        self.reading = None  # the device's last sample (after reset)
        self.saturated_steps = 0
        self._kernel = self._build_kernel()

    # ------------------------------------------------------------------ set-up
    def grip_task(self) -> NDArray:
        """Grip point in task coordinates [m] (the device's ground truth at the last read).

        Returns:
            The grip (end-effector site) position minus the task origin, shape (3,) [m].
        """
        return self.device.grip[0] - self.origin

    def grip_velocity(self) -> NDArray:
        """The grip point's linear velocity [m/s, world axes] at the last read.

        Returns:
            A new array of shape (3,) [m/s].
        """
        return self.device.grip[1].copy()

    def sensed_grip(self) -> tuple[NDArray, NDArray]:
        """The grip point as the controller knows it: its own kinematics at the last reading's
        q and q̇ (what a real arm's controller has; :meth:`grip_task` is the simulation's
        ground truth, for the simulated operator).

        Returns:
            (x [m, task coordinates], ẋ [m/s, world axes]), buffers overwritten by the next call.
        """
        r, m, d = self.reading, self.model, self._sense
        d.qpos[self._q] = r.q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, self._sjac, None, self._site)
        np.subtract(d.site_xpos[self._site], self.origin, out=self._x_sensed)
        np.matmul(self._sjac[:, self._v], r.dq, out=self._v_sensed)
        return self._x_sensed, self._v_sensed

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
        """Bring the device to rest (holding torques) with its grip at ``x_task`` and read the
        first sample; the joint references follow.

        Args:
            x_task: The grip position in task coordinates, shape (3,) [m].

        Raises:
            ParameterError: The device's reading has no pose (the F/T compensation needs the
                sensor frame's rotation).
        """
        q = self.solve_ik(x_task)
        self.device.reset(q)
        self.reading = self.device.read()
        if self.reading.pose is None:
            raise ParameterError(f"the device {self.device.name!r} reports no pose")
        self.q_ref, self.dq_ref = q.copy(), np.zeros(6)

    # ------------------------------------------------------------------ one control cycle
    def measured_force(self) -> NDArray:
        """Operator force on the handle [N, task/world axes] from the last reading's F/T force.

        The sensor gives the wrench the flange exerts on the handle, in its own frame: in
        equilibrium F_s = R_sᵀ(−f − m g), so f ≈ −R_s F_s − m g with R_s the rotation of the
        reading's ``pose`` (the handle's inertial force m·a is the remaining, unmodelled error —
        as on a real device).

        Returns:
            The estimated operator force f, shape (3,) [N].
        """
        r = self.reading
        return -(r.pose[:3, :3] @ r.wrench[:3]) - self._handle_gravity

    @property
    def handle_weight(self) -> NDArray:
        """m g of the handle [N, world axes] (what :meth:`measured_force` compensates)."""
        return self._handle_gravity.copy()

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
        """Update the joint reference by differential IK and return the joint torques (from
        the last reading's q, q̇ and the controller's own M(q), b(q, q̇)).

        Args:
            x_ref: The grip reference in task coordinates, shape (3,) [m].
            dx_ref: Its velocity, shape (3,) [m/s].

        Returns:
            The joint torques τ, shape (6,) [N·m], clipped at the torque limits (the kernel's
            output buffer, overwritten by the next call).
        """
        q, dq = self.reading.q, self.reading.dq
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
        """The operator's force to the device's hand port, the torques to the device (which
        advances the simulation), then the next sample.

        Args:
            tau: The joint torques, shape (6,) [N·m].
            operator_force: The operator's force on the handle, shape (3,) [N, world axes].

        Raises:
            NumericalError: The device latched a fault (a non-finite command or a diverged
                simulation).
        """
        dev = self.device
        dev.apply_hand_force(operator_force)
        dev.write(tau)
        if dev.faults:
            raise NumericalError(f"the device faulted: {dev.faults!r}")
        self.reading = dev.read()
