"""A robot-in-the-loop cycle for any controller behind the safety filter: an arm over a device.

The virtual loop of :mod:`.safe_loop` assumes perfect tracking (the hand is at the command).
Here the controller's output is the reference of a simulated arm (:class:`~.arm.TaskSpaceArm`,
paper 000 §III-A.1: the V-Rex set-up), and the operator pushes the arm's real handle. The loop
sees the robot through the device seam only (the arm's ``device``, a
:class:`rehabctl.devices.SimulatedDevice`, e.g. ``MujocoDevice(ur10())``): per cycle one
``read()`` (q, q̇, the F/T wrench and the sensor frame's pose R_s), the ground-truth grip point
the simulated operator couples to (``grip``), ``apply_hand_force(F_op)`` and ``write(τ_j)``.
Each cycle of Δt (the device's cycle time):

    F_op  = operator(t, p_g, ṗ_g, w_t)               (the person, on the handle: grip point p_g)
    F_m   = −R_s F_s − m_h g                          (the F/T reading, the handle's weight
                                                       compensated; its inertial force is not)
    τ     = guard(F_m, sample id, p_g, ṗ_g)           (SafetyFilter's input guard)
    θ_p, θ̇_p, z⁺, u = controller(θ, θ̇, z, τ, Δt)     (the law and the virtual dynamics)
    θ, θ̇  = limit(θ_p, θ̇_p)                          (SafetyFilter's output limiter)
    q_r, q̇_r, τ_j = track(q_r, q̇_r, q, q̇, M, b, θ, θ̇)   (differential IK + computed torque)
    device: F_op at the handle (hand port), τ_j at the joints (write: one step), read

Everything but the device's step is one compiled kernel (the guard and limiter are the very
graphs :class:`rehabctl.safety.SafetyFilter` compiles, the tracking law the arm's own,
:meth:`~.arm.TaskSpaceArm.tracking_function`); per cycle Python copies the reading into the
kernel's preallocated input buffers, calls it, and hands the force and torques to the device
(the controller's own model M(q), b(q, q̇) comes from :class:`~.model_dynamics.ModelDynamics`,
never the simulator's state). The device's simulator cannot run inside a compiled graph, so
this loop cannot be one rollout kernel as :class:`~.safe_loop.SafeLoop` is; fusing the rest
into one call per cycle is what makes it cheap (one kernel call instead of six).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, vector
from ..errors import NumericalError, ParameterError
from ..kernels import KernelSpec, Port, build
from ..safety import SafetyConfig, SafetyFilter, initial_state, param_vector
from ..safety.filter import state_layout
from .arm import TaskSpaceArm
from .model_dynamics import ModelDynamics
from .safe_loop import (
    CompiledLoop,
    LoopTrace,
    drive_inputs,
    event_summary,
    merge_flags,
    split_columns,
    trace_fields,
    trace_sizes,
)

#: the per-cycle readings the kernel takes, in its input order (name, size)
READINGS = (
    ("grip", 3),
    ("grip_velocity", 3),
    ("wrench", 6),  # the reading's: force [N], torque [N·m], sensor frame
    ("pose", 16),  # the reading's sensor-frame pose, row-major 4×4
    ("q", 6),
    ("dq", 6),
    ("M", 36),
    ("bias", 6),
)


@dataclass
class RobotTrace(LoopTrace):
    """:class:`~.safe_loop.LoopTrace` of a robot-in-the-loop trial (θ: the admittance
    reference, ``tau_operator``: the true force on the handle, ``tau``: the guarded F/T
    reading) plus what the robot did."""

    grip: NDArray | None = None  # the handle's grip point [m, task coordinates]
    grip_velocity: NDArray | None = None  # [m/s]
    force_measured: NDArray | None = None  # the F/T reading before the guard [N]
    torque_saturated: NDArray | None = None  # 1 where a joint torque hit its limit

    @property
    def tracking_error(self) -> NDArray:
        """‖p_g − θ‖ per cycle [m]: the robot's own share of any deviation."""
        return np.linalg.norm(self.grip - self.theta, axis=1)

    def columns(self, stride: int = 1) -> dict[str, NDArray]:
        """The :class:`~.safe_loop.LoopTrace` columns plus the robot's signals.

        Args:
            stride: Keep every ``stride``-th cycle.

        Returns:
            Column name → 1-D array: those of :meth:`LoopTrace.columns` plus ``grip_i`` [m],
            ``grip_velocity_i`` [m/s], ``force_measured_i`` [N] and ``torque_saturated``.
        """
        out = super().columns(stride)
        for name in ("grip", "grip_velocity", "force_measured"):
            arr = getattr(self, name)[::stride]
            for i in range(arr.shape[1]):
                out[f"{name}_{i + 1}"] = arr[:, i]
        out["torque_saturated"] = self.torque_saturated[::stride]
        return out


class SafeRobotLoop(CompiledLoop):
    """Operator on the handle → F/T → guard → controller → limiter → arm (module doc).

    Args:
        controller: a controller with the tick interface of
            :mod:`rehabctl.control.baselines.adapter` in task space (n = 3).
        operator: the simulated person acting on the handle (``expression(t, x, ẋ, w)``,
            ``noise_dim``; e.g. :class:`~.safe_loop.DriveOperator`).
        arm: the arm tracking the controller's command, over its simulated device; the
            device's cycle time is the loop's.
        safety: the filter's limits (``cycle_time`` = the device's cycle time, n = 3).
        backend: see :func:`rehabctl.kernels.build`.
    """

    def __init__(
        self,
        controller,
        operator,
        arm: TaskSpaceArm,
        safety: SafetyConfig,
        backend: str = "auto",
    ) -> None:
        if not isinstance(arm, TaskSpaceArm):
            raise ParameterError(f"'arm' must be a TaskSpaceArm, got {arm!r}")
        n = int(controller.n)
        if n != 3:
            raise ParameterError(f"the robot loop needs a task-space controller (n = 3), got {n}")
        if int(getattr(operator, "dim", n)) != n:
            raise ParameterError(f"the operator acts in {operator.dim}-D, the controller in 3-D")
        if not isinstance(safety, SafetyConfig) or safety.n != n:
            raise ParameterError("'safety' must be a SafetyConfig with n = 3")
        self.dt = positive("dt", arm.dt)
        if abs(safety.cycle_time - self.dt) > 1e-15:
            raise ParameterError(
                f"the safety filter's cycle_time ({safety.cycle_time}) must equal the "
                f"device's cycle time ({self.dt})"
            )
        self.controller, self.operator, self.arm, self.safety = controller, operator, arm, safety
        self.n, self.nz = n, int(controller.nz)
        self.info_names = tuple(controller.step_info_names)
        self._dyn = ModelDynamics(arm.robot)
        self._build(backend)

    def _build(self, backend: str) -> None:
        n, nz = self.n, self.nz
        step = self.controller.step_function()
        track, p_arm = self.arm.tracking_function()
        guard_f, limit_f = SafetyFilter(self.safety, backend=backend).functions()
        lay = state_layout(n)
        ns = lay.size
        p_ctrl = np.asarray(self.controller.params, dtype=float)
        p_safe = param_vector(self.safety)
        blocks = [("ctrl", len(p_ctrl)), ("safe", len(p_safe)), ("arm", len(p_arm))]
        blocks += [("origin", 3), ("weight", 3)]
        off, sl = 0, {}
        for name, size in blocks:
            sl[name] = slice(off, off + size)
            off += size
        params = np.concatenate([p_ctrl, p_safe, p_arm, self.arm.origin, self.arm.handle_weight])
        nn = int(self.operator.noise_dim)
        xs = ca.SX.sym("x", ns + nz + 12)  # filter state, controller state, q_ref, q̇_ref
        w = ca.SX.sym("w", 2 + nn)  # (t, sample id, operator data)
        r = {name: ca.SX.sym(name, size) for name, size in READINGS}
        p = ca.SX.sym("p", off)
        st, z = xs[:ns], xs[ns : ns + nz]
        q_ref, dq_ref = xs[ns + nz : ns + nz + 6], xs[ns + nz + 6 :]
        origin, weight = p[sl["origin"]], p[sl["weight"]]
        grip = r["grip"] - origin
        f_op = self.operator.expression(w[0], grip, r["grip_velocity"], w[2:])
        R_s = ca.reshape(r["pose"], 4, 4).T[:3, :3]  # row-major from the reading
        f_meas = -ca.mtimes(R_s, r["wrench"][:3]) - weight
        th, dth = st[lay.slices["x"]], st[lay.slices["v"]]
        st1, tau, fl1 = guard_f(st, f_meas, w[1], grip, r["grip_velocity"], 0.0, 0.0, p[sl["safe"]])
        th_p, dth_p, z1, u, info = step(th, dth, z, tau, self.dt, p[sl["ctrl"]])
        st2, th_c, dth_c, fl2 = limit_f(st1, th_p, dth_p, p[sl["safe"]])
        q_ref1, dq_ref1, tau_j, sat = track(
            q_ref, dq_ref, r["q"], r["dq"], r["M"], r["bias"], th_c, dth_c, p[sl["arm"]]
        )
        flags = merge_flags(fl1, fl2)
        x_next = ca.vertcat(st2, z1, q_ref1, dq_ref1)
        y = ca.vertcat(th, dth, f_op, tau, u, z1, info, flags, grip, r["grip_velocity"])
        y = ca.vertcat(y, f_meas, sat)
        self._sizes = [
            *trace_sizes(n, nz, len(self.info_names), int(flags.shape[0])),
            ("grip", 3),
            ("grip_velocity", 3),
            ("force_measured", 3),
            ("torque_saturated", 1),
        ]
        ins = [xs, w, *(r[name] for name, _ in READINGS)]
        spec = KernelSpec(
            "robot_cycle",
            ca.Function("robot_cycle", [*ins, p], [x_next, tau_j, f_op, y]),
            (
                Port("x", int(xs.numel())),
                Port("w", 2 + nn),
                *(Port(name, size) for name, size in READINGS),
            ),
            (Port("x", int(xs.numel())), Port("tau", 6), Port("force", 3), Port("y", y.numel())),
            off,
            doc="operator on the handle + F/T + safety guard + controller + limiter + arm law",
        )
        self._ns = ns
        self._n_ctrl = len(p_ctrl)
        self._layout = lay
        self._lib = build([spec], params, backend)
        self._kernel = self._lib["robot_cycle"]

    def run(
        self,
        theta0: ArrayLike,
        duration: float,
        noise: NDArray,
        *,
        t0: float = 0.0,
    ) -> RobotTrace:
        """Simulate ``duration`` seconds from the arm at rest with its grip at θ₀.

        The device is reset to that rest (:meth:`~.arm.TaskSpaceArm.reset`) and then stepped
        once per cycle through ``apply_hand_force``/``write``/``read``.

        Args:
            theta0: the start [m, task coordinates] (the command and the grip point).
            noise: the operator's per-cycle data, shape (steps, noise_dim).
            t0: time of the first cycle [s].

        Returns:
            The trial's :class:`RobotTrace`, one row per cycle, with the grip point, its
            velocity, the F/T reading and the torque saturation.

        Raises:
            NumericalError: The kernel failed (e.g. non-finite operator data) or the device
                latched a fault.
        """
        th0 = vector("theta0", theta0, 3)
        steps = round(positive("duration", duration) / self.dt)
        t, w_all = drive_inputs(self.operator, noise, steps, self.dt, t0)
        self.sync_params()
        arm, k = self.arm, self._kernel
        arm.reset(th0)
        st = initial_state(self.safety, th0)
        x = k.inputs["x"]
        x[:] = np.concatenate([st, self.controller.initial_state(th0), arm.q_ref, arm.dq_ref])
        return self._trace(t, self._cycles(t, w_all))

    def _cycles(self, t: NDArray, w_all: NDArray) -> NDArray:
        """Step the kernel and the device once per cycle of :meth:`run` (the kernel's state
        input ``x`` set up): the grip's ground truth, the reading and the arm's dynamics in,
        the hand force and the joint torques out.

        Args:
            t: The cycles' times [s].
            w_all: The operator's inputs per cycle (:func:`~.safe_loop.drive_inputs`).

        Returns:
            The kernel's output ``y`` per cycle, shape (steps, size of y).

        Raises:
            NumericalError: As in :meth:`run`.
        """
        steps = len(w_all)
        arm, k = self.arm, self._kernel
        x = k.inputs["x"]
        y = np.zeros((steps, int(k.spec.outputs[3].size)))
        ins, outs = k.inputs, k.outputs
        w_in, x_out, y_out = ins["w"], outs["x"], outs["y"]
        grip, vel, wrench = ins["grip"], ins["grip_velocity"], ins["wrench"]
        pose = ins["pose"].reshape(4, 4)  # a view of the kernel's input buffer
        q, dq, M_in, b_in = ins["q"], ins["dq"], ins["M"], ins["bias"]
        tau_out, f_out = outs["tau"], outs["force"]
        dev, r = arm.device, arm.reading
        M_flat = self._dyn.M.reshape(-1)  # a view: ModelDynamics rewrites it in place
        for i in range(steps):
            x_g, v_g = dev.grip  # ground truth at this sample: what the operator's hand feels
            grip[:] = x_g
            vel[:] = v_g
            wrench[:] = r.wrench
            pose[:] = r.pose
            q[:] = r.q
            dq[:] = r.dq
            self._dyn.update(q, dq)
            M_in[:] = M_flat
            b_in[:] = self._dyn.bias
            w_in[:] = w_all[i]
            status = k()
            if status:
                raise NumericalError(
                    f"the robot loop failed at cycle {i} (t = {t[i]:.3f} s) with status {status}"
                )
            x[:] = x_out
            y[i] = y_out
            dev.apply_hand_force(f_out)
            dev.write(tau_out)
            if dev.faults:
                raise NumericalError(
                    f"the device faulted at cycle {i} (t = {t[i]:.3f} s): {dev.faults!r}"
                )
            r = dev.read()
        arm.reading = r
        return y

    def _trace(self, t: NDArray, y: NDArray) -> RobotTrace:
        """The :class:`RobotTrace` of :meth:`run`'s cycles ``y`` (the final state from the
        kernel's state input)."""
        x = self._kernel.inputs["x"]
        cols, info = split_columns(y, self._sizes, self.info_names)
        return RobotTrace(
            **trace_fields(t, cols, info),
            flags=cols["flags"],
            events=event_summary(cols["flags"], self.dt),
            final={"state": x[: self._ns].copy(), "z": x[self._ns : self._ns + self.nz].copy()},
            grip=cols["grip"],
            grip_velocity=cols["grip_velocity"],
            force_measured=cols["force_measured"],
            torque_saturated=cols["torque_saturated"][:, 0],
        )


__all__ = ["READINGS", "RobotTrace", "SafeRobotLoop"]
