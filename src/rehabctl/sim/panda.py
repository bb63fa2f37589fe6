"""The Franka Panda in MuJoCo with the paper 002 controller in the loop (1 kHz).

Three separate parts, as on a real set-up:

* :class:`PandaSim` — the simulator (the "real robot"): the Panda with the F/T handle of
  :func:`rehabctl.robots.panda`, torque-controlled. Each tick runs ``mj_step1`` (kinematics and
  velocities of the current state), hands out q, q̇ and the F/T wrench, takes the joint torques
  and the operator's force (``xfrc_applied`` at the handle's centre of mass = the grip point)
  and runs ``mj_step2``. The F/T sensor is an acceleration-stage sensor computed inside the
  step, so a reading taken at tick k is the wrench of tick k − 1 (one sample of delay, as a
  real sensor sampled with the controller). Contacts are disabled (the arm's self-collision is
  off and there is no environment, so they only cost time); joint limits stay active.
* :class:`ControllerModel` — the controller's own model: M(q) and b(q, q̇) = C q̇ + g computed
  from q, q̇ alone on a private ``MjData`` (mj_kinematics, mj_comPos, mj_crb, mj_comVel,
  mj_rne, mj_fullM), never from the simulator's state.
* :class:`PandaFixtureLoop` — one trial: a simulated device + :class:`~rehabctl.control.
  impedance.FixtureImpedanceController` + a simulated patient (:mod:`rehabctl.sim.patient`),
  logging every tick, including the storage function of eq. (17) and what the passivity
  balance needs (:class:`TrialLog`, :func:`passivity_balance`). The loop sees the robot only
  through the device seam (:class:`rehabctl.devices.SimulatedDevice`; for the reproduction a
  :class:`rehabctl.devices.mujoco_device.MujocoDevice` over :class:`PandaSim`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import vector
from ..control.impedance import FixtureImpedanceController, joint_range_objective
from ..errors import NumericalError, ParameterError, RehabctlError
from ..robots.models import Robot
from ..safety.torque import TorqueSafetyFilter
from .device_check import require_simulated_device
from .model_dynamics import ModelDynamics
from .patient import PatientModel, PatientPlan


def _index(ids: NDArray) -> slice | NDArray:
    """A slice for contiguous indices (views instead of copies), else the index array."""
    ids = np.asarray(ids)
    if len(ids) and np.all(np.diff(ids) == 1):
        return slice(int(ids[0]), int(ids[-1]) + 1)
    return ids


ControllerModel = ModelDynamics  # the controller's own model (shared with the other loops)


class PandaSim:
    """The simulated robot (module doc). Not seen by the controller except through
    :attr:`q`, :attr:`dq` and :attr:`wrench` after :meth:`begin_tick`."""

    def __init__(self, robot: Robot, contacts: bool = False) -> None:
        if robot.force_sensor is None or robot.handle_body is None:
            raise ParameterError(f"robot {robot.name!r} has no F/T sensor and handle")
        self.robot = robot
        self.model = robot.model
        if not contacts:
            self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.dt = float(m.opt.timestep)
        self._q, self._v = _index(robot.qpos_ids), _index(robot.dof_ids)
        self._a = _index(robot.actuator_ids)
        self._site = m.site(robot.ee_site).id
        self._handle = m.body(robot.handle_body).id
        adr = [int(m.sensor_adr[m.sensor(s).id]) for s in (robot.force_sensor, robot.torque_sensor)]
        self._wrench_idx = np.r_[adr[0] : adr[0] + 3, adr[1] : adr[1] + 3]
        self.q = np.zeros(robot.n)
        self.dq = np.zeros(robot.n)
        self.wrench = np.zeros(6)
        self.x = np.zeros(3)
        self.x_dot = np.zeros(3)
        self._vel6 = np.zeros(6)

    def reset(self, q: ArrayLike) -> None:
        """At rest at configuration q, holding torques applied (so the first F/T reading is
        the static one), no operator force.

        Args:
            q: The joint configuration, shape (n,) [rad].
        """
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[self._q] = vector("q", q, self.robot.n)
        mujoco.mj_forward(self.model, d)
        d.ctrl[self._a] = d.qfrc_bias[self._v]
        mujoco.mj_forward(self.model, d)

    def begin_tick(self) -> None:
        """Position/velocity stages of the current state; fills q, dq, wrench, x, x_dot."""
        m, d = self.model, self.data
        mujoco.mj_step1(m, d)
        self.q[:] = d.qpos[self._q]
        self.dq[:] = d.qvel[self._v]
        self.wrench[:] = d.sensordata[self._wrench_idx]
        self.x[:] = d.site_xpos[self._site]
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, self._site, self._vel6, 0)
        self.x_dot[:] = self._vel6[3:]

    def end_tick(self, tau: NDArray, force: NDArray) -> None:
        """Apply joint torques and the operator's force at the grip; advance by one step.

        Args:
            tau: The joint torques, shape (n,) [N·m].
            force: The operator's force at the grip, shape (3,) [N, world axes].

        Raises:
            NumericalError: The simulation diverged (non-finite joint positions).
        """
        d = self.data
        d.ctrl[self._a] = tau
        d.xfrc_applied[self._handle, :3] = force
        mujoco.mj_step2(self.model, d)
        if not np.all(np.isfinite(d.qpos)):
            raise NumericalError("the simulation diverged (non-finite joint positions)")


def inverse_kinematics(
    robot: Robot,
    x: ArrayLike,
    orientation: ArrayLike,
    q_start: ArrayLike | None = None,
    *,
    iterations: int = 500,
    tol: float = 1e-12,
    nullspace_step: float = 0.5,
) -> NDArray:
    """A configuration with the grip at ``x`` and orientation R_d, and w(q) of eq. (32) made
    small in the null space (set-up only; Newton steps from ``q_start``, default home).

    Args:
        robot: The arm.
        x: The grip position, shape (3,) [m, world].
        orientation: R_d, the grip's rotation matrix, shape (3, 3).
        q_start: The first iterate, shape (n,) [rad]; None for the robot's home pose.
        iterations: The maximum number of Newton steps (the null-space term acts in the
            first half only).
        tol: Convergence threshold on the stacked position [m] and rotation [rad] error.
        nullspace_step: The gain of the null-space descent of w(q).

    Returns:
        The configuration, shape (n,) [rad], clipped to the joint ranges.

    Raises:
        NumericalError: The residual is above 1e-9 after ``iterations`` steps.
    """
    m = robot.model
    d = mujoco.MjData(m)
    site = m.site(robot.ee_site).id
    target = vector("x", x, 3)
    R_d = np.asarray(orientation, dtype=np.float64)
    q = np.array(robot.home if q_start is None else q_start, dtype=np.float64)
    jac = np.zeros((6, m.nv))
    ranges = robot.joint_ranges
    mid, span = ranges.mean(axis=1), ranges[:, 1] - ranges[:, 0]
    err = np.full(6, np.inf)
    for it in range(iterations):
        d.qpos[robot.qpos_ids] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, jac[:3], jac[3:], site)
        J = jac[:, robot.dof_ids]
        Re = R_d @ d.site_xmat[site].reshape(3, 3).T
        w = 0.5 * np.array([Re[2, 1] - Re[1, 2], Re[0, 2] - Re[2, 0], Re[1, 0] - Re[0, 1]])
        err = np.r_[target - d.site_xpos[site], w]
        Jp = np.linalg.pinv(J)
        grad = (q - mid) / (robot.n * span**2)
        step = (
            Jp @ err
            - (nullspace_step if it < iterations // 2 else 0.0)
            * ((np.eye(robot.n) - Jp @ J) @ grad)
            * robot.n
            * np.max(span) ** 2
        )
        q = np.clip(q + step, ranges[:, 0], ranges[:, 1])
        if np.linalg.norm(err) < tol and np.linalg.norm(step) < 1e-10:
            return q
    if np.linalg.norm(err) > 1e-9:
        raise NumericalError(
            f"IK did not converge to {target} (residual {np.linalg.norm(err):.2e})"
        )
    return q


@dataclass
class TrialLog:
    """Per-tick log of one trial (rows k = 0 … N−1 at t_k = k·dt), SI units, world frame.

    Proxy state (s, ṡ) and every fixture output refer to the state *before* the proxy step of
    tick k, i.e. the same instant as x_k. ``f_true`` is the patient's force applied during
    [t_k, t_k+1]; ``f_meas`` the controller's estimate F̂_h from the (one-sample-old) F/T
    reading; ``x_next`` the true grip position at t_{k+1}.
    """

    t: NDArray
    s: NDArray
    s_dot: NDArray
    x: NDArray
    x_next: NDArray
    x_dot: NDArray
    x_d: NDArray
    tangent: NDArray
    f_true: NDArray
    f_meas: NDArray
    f_el: NDArray
    f_tan: NDArray  # F_∥ = t̂ᵀF̂_h (eq. 8)
    normal_deviation: NDArray
    tangential_deviation: NDArray
    storage: NDArray  # (N, 6): S, ½mṡ², ½x̃̇ᵀM_A x̃̇, U_∥, U_⊥, curvature power
    xe_dot: NDArray  # x̃̇ = ẋ − ẋ_d (controller's ẋ)
    tau: NDArray
    q: NDArray
    w: NDArray
    orientation_error: NDArray
    torque_saturated: NDArray
    barrier_saturated: NDArray
    breached: NDArray
    force_clipped: NDArray
    intent: NDArray
    dt: float
    path_length: float
    closed: bool
    parameters: dict = field(default_factory=dict)
    #: the controller's torque before the torque safety layer (None: no layer in the loop)
    tau_command: NDArray | None = None

    @property
    def steps(self) -> int:
        return len(self.t)

    def arc_increments(self) -> NDArray:
        """s_{k+1} − s_k (unwrapped on a closed path), length N − 1.

        Returns:
            The arc-length increments, shape (N − 1,) [m].
        """
        ds = np.diff(self.s)
        if self.closed:
            L = self.path_length
            ds = (ds + 0.5 * L) % L - 0.5 * L
        return ds


@dataclass(frozen=True)
class PassivityBalance:
    """The energy balance of eq. (17)–(20) along a trial (arrays of length N, J).

    ``stored`` = S_k − S_0; ``human`` = Σ_{j<k} F_h,jᵀ(x_{j+1} − x_j) (the work of the patient's
    force, exact for a force held over the step); the accounted injections the paper's eq. (20)
    omits: ``assist`` = Σ F_a Δs, ``curvature`` = Σ P_curv dt (the tangent of eq. 24 turns with
    s), ``sensing`` = Σ t̂ᵀ(F̂_h − F_h) Δs (the proxy is driven by the measurement: handle
    inertia and one sample of sensor delay); ``dissipated`` = Σ (b ṡ² + x̃̇ᵀK_D x̃̇) dt;
    ``limiter`` = Σ |(τ_j − τ_cmd,j)ᵀ(q_{j+1} − q_j)|, the most work the torque safety layer's
    change of the command (Franka's rate and torque limits) can have done on the arm — a
    term of the balance's error, not of the energy supplied (0 without the layer or where it
    passes the command unchanged).

    margin_k = human + assist + curvature + sensing + tolerance − stored ≥ 0 is the passivity
    inequality; residual_k = stored − (human + assist + curvature + sensing − dissipated) is
    what the discretisation leaves of the energy balance (first order in the time step).
    ``worst_excess_J`` in :meth:`summary` is max_{k ≥ 1}(stored − supplied): ≤ 0 means the
    inequality holds without any tolerance.
    """

    stored: NDArray
    human: NDArray
    assist: NDArray
    curvature: NDArray
    sensing: NDArray
    dissipated: NDArray
    tolerance: float
    limiter: NDArray | None = None

    @property
    def supplied(self) -> NDArray:
        return self.human + self.assist + self.curvature + self.sensing

    @property
    def margin(self) -> NDArray:
        return self.supplied + self.tolerance - self.stored

    @property
    def residual(self) -> NDArray:
        return self.stored - (self.supplied - self.dissipated)

    @property
    def holds(self) -> bool:
        return bool(np.all(self.margin >= 0.0))

    def summary(self) -> dict:
        """The balance's verdict and final terms (class doc), in joules.

        Returns:
            A JSON-ready dict: ``holds``, ``tolerance_J``, ``min_margin_J``, ``worst_excess_J``,
            ``max_abs_residual_J``, the final value of each term and ``limiter_work_abs_J``.
        """
        return {
            "holds": self.holds,
            "tolerance_J": self.tolerance,
            "min_margin_J": float(np.min(self.margin)),
            "worst_excess_J": float(np.max((self.stored - self.supplied)[1:]))
            if len(self.stored) > 1
            else 0.0,
            "max_abs_residual_J": float(np.max(np.abs(self.residual))),
            "final_stored_J": float(self.stored[-1]),
            "final_human_work_J": float(self.human[-1]),
            "final_assist_J": float(self.assist[-1]),
            "final_curvature_J": float(self.curvature[-1]),
            "final_sensing_J": float(self.sensing[-1]),
            "final_dissipated_J": float(self.dissipated[-1]),
            "limiter_work_abs_J": float(self.limiter[-1]) if self.limiter is not None else 0.0,
        }


def passivity_balance(
    log: TrialLog, damping: float, K_D: NDArray, f_assist: float, tolerance: float
) -> PassivityBalance:
    """The balance of :class:`PassivityBalance` from a trial log.

    Args:
        log: The trial's log.
        damping: b, the proxy's damping [N·s/m].
        K_D: The Cartesian damping, shape (3, 3) [N·s/m].
        f_assist: F_a, the assist force [N].
        tolerance: The passivity inequality's tolerance [J].

    Returns:
        The cumulative terms along the trial, each of length N [J].
    """
    ds = log.arc_increments()
    n = log.steps

    def cum(p: NDArray) -> NDArray:
        out = np.zeros(n)
        out[1:] = np.cumsum(p[: n - 1])
        return out

    human = cum(np.sum(log.f_true * (log.x_next - log.x), axis=1))
    assist = cum(np.r_[f_assist * ds, 0.0])
    curvature = cum(log.storage[:, 5] * log.dt)
    mismatch = np.sum(log.tangent * (log.f_meas - log.f_true), axis=1)
    sensing = cum(np.r_[mismatch[:-1] * ds, 0.0])
    xe = log.xe_dot
    diss = (damping * log.s_dot**2 + np.einsum("ki,ij,kj->k", xe, K_D, xe)) * log.dt
    limiter = None
    if log.tau_command is not None:
        dq = np.diff(log.q, axis=0)
        change = np.nan_to_num(log.tau - log.tau_command)[:-1]  # a stopped arm: no command
        limiter = cum(np.r_[np.abs(np.sum(change * dq, axis=1)), 0.0])
    return PassivityBalance(
        stored=log.storage[:, 0] - log.storage[0, 0],
        human=human,
        assist=assist,
        curvature=curvature,
        sensing=sensing,
        dissipated=cum(diss),
        tolerance=float(tolerance),
        limiter=limiter,
    )


class _TrialArrays:
    """The per-tick arrays of one :meth:`PandaFixtureLoop.run`, named as the :class:`TrialLog`
    fields they become: 3-vectors in ``L``, scalars in ``S``; a row of each is written by
    :meth:`record` every tick."""

    def __init__(self, steps: int, n: int, guarded: bool) -> None:
        z3 = lambda: np.zeros((steps, 3))  # noqa: E731
        L = {k: z3() for k in ("x", "x_next", "x_dot", "x_d", "tangent", "f_true", "f_meas")}
        L.update({k: z3() for k in ("f_el", "xe_dot")})
        self.L = L
        self.S = {
            k: np.zeros(steps)
            for k in (
                "s",
                "s_dot",
                "f_tan",
                "normal_deviation",
                "tangential_deviation",
                "w",
                "orientation_error",
            )
        }
        #: torque_saturated, barrier_saturated, breached, force_clipped
        self.flags = np.zeros((steps, 4))
        self.storage = np.zeros((steps, 6))
        self.tau, self.q = np.zeros((steps, n)), np.zeros((steps, n))
        #: the controller's torque before the safety layer (written by the loop; None unguarded)
        self.tau_command = np.zeros((steps, n)) if guarded else None

    def record(self, k, x, x_dot, f, out, sensed, state, info, storage, tau, q) -> None:
        """Row ``k``: the grip (x, ẋ), the patient's force ``f``, the fixture's outputs ``out``,
        the impedance's ``sensed`` grip and ``info``, the proxy ``state`` (s, ṡ), the storage
        terms, the torque sent and q."""
        L, S = self.L, self.S
        L["x"][k] = x
        L["x_dot"][k] = x_dot
        L["x_d"][k] = out.x_d
        L["tangent"][k] = out.tangent
        L["f_true"][k] = f
        L["f_meas"][k] = sensed.force
        L["f_el"][k] = out.elastic_force
        L["xe_dot"][k] = sensed.x_dot - out.xd_dot
        S["s"][k], S["s_dot"][k] = state
        S["f_tan"][k] = out.tangential_force
        S["normal_deviation"][k] = out.normal_deviation
        S["tangential_deviation"][k] = out.tangential_deviation
        S["w"][k] = info[1]
        S["orientation_error"][k] = info[2]
        self.flags[k] = (info[0], out.barrier_saturated, out.breached, out.force_clipped)
        self.storage[k] = storage
        self.tau[k] = tau
        self.q[k] = q


class PandaFixtureLoop:
    """Device + controller + patient for one trial at a time (module doc).

    The loop sees the robot through the device seam only: :meth:`run` calls ``reset(q0)``,
    then per tick ``read()`` (q, q̇ and the F/T wrench, one sample old), ``grip`` (the ground
    truth the patient's hand couples to), ``apply_hand_force(F_h)`` and ``write(τ)``, and
    stops with :class:`~rehabctl.errors.NumericalError` when the device latches a fault.
    :mod:`rehabctl.sim` ranks below :mod:`rehabctl.devices` in the layer table, so the loop
    takes the device rather than building one: pass ``MujocoDevice(panda())``.

    Args:
        device: the simulated robot, a :class:`rehabctl.devices.SimulatedDevice` (the hand
            port carries the simulated patient), e.g.
            :class:`rehabctl.devices.mujoco_device.MujocoDevice` of
            :func:`rehabctl.robots.panda` (whose URDF torque clipping never acts here: the
            controller saturates at the same limits).
        controller: the fixture + impedance controller.
        patient: the simulated patient.
        safety: the torque safety layer between the device and the controller
            (:class:`~rehabctl.safety.TorqueSafetyFilter`): the controller sees the guarded
            wrench and readings, the device gets the limited torque; ``None`` for none.
        robot: the model the controller's own dynamics (:class:`ControllerModel`, a separate
            ``MjData``) are computed from (default: ``device.robot``).
    """

    def __init__(
        self,
        device,
        controller: FixtureImpedanceController,
        patient: PatientModel,
        safety: TorqueSafetyFilter | None = None,
        *,
        robot: Robot | None = None,
    ) -> None:
        require_simulated_device(device)
        if safety is not None and not isinstance(safety, TorqueSafetyFilter):
            raise ParameterError(f"'safety' must be a TorqueSafetyFilter, got {safety!r}")
        self.device = device
        self.robot = device.robot if robot is None else robot
        if self.robot.n != device.n:
            raise ParameterError(f"the robot has {self.robot.n} joints, the device {device.n}")
        self.dynamics = ControllerModel(self.robot)
        self.controller = controller
        self.patient = patient
        self.safety = safety
        self._patient_kernel = patient.kernel()
        self.dt = float(device.dt)

    def set_patient(self, patient: PatientModel) -> None:
        """Use another patient's K_h, B_h and F_max from the next :meth:`run` (written into the
        compiled patient kernel's parameters: no recompilation).

        Args:
            patient: The new patient model.
        """
        if not isinstance(patient, PatientModel):
            raise ParameterError(f"'patient' must be a PatientModel, got {patient!r}")
        self.patient = patient
        self._patient_kernel.params[:] = (patient.stiffness, patient.damping, patient.max_force)

    def run(self, q0: ArrayLike, plan: PatientPlan, s0: float | None = None) -> TrialLog:
        """One trial from rest at q0 (proxy at ``s0``, default the closest path point).

        Args:
            q0: The start configuration [rad] (at rest).
            plan: The patient's plan, sampled at the robot's time step.
            s0: The proxy's start on the path [m] (default: the closest path point).

        Returns:
            The trial's :class:`TrialLog`.
        """
        if abs(plan.dt - self.dt) > 1e-15:
            raise ParameterError(f"the plan's dt ({plan.dt}) must be the model's ({self.dt})")
        dev, dyn, ctl = self.device, self.dynamics, self.controller
        fx, imp = ctl.fixture, ctl.impedance
        n, N, dt = self.robot.n, plan.steps, self.dt
        dev.reset(q0)
        r = dev.read()  # the first tick's sample: the arm at rest at q0
        ctl.reset(r.q.copy(), s0)
        safe = self.safety
        if safe is not None:  # the torque being sent: the one that holds the arm at rest
            safe.reset(r.q.copy(), dyn.update(r.q, np.zeros(n))[1].copy())
        nan, idle = np.full(n, np.nan), np.zeros(n)
        tau_cmd = np.zeros(n)  # the limited torque, written in place each tick
        rows = _TrialArrays(N, n, guarded=safe is not None)
        cmd_log = rows.tau_command
        k_store = fx.kernel("storage")
        k_pat = self._patient_kernel
        out = ctl.fixture_output
        state = np.zeros(2)
        drive = plan.drive
        sensed = ctl.sensed
        info = imp.control_info
        for k in range(N):
            if safe is None:
                q, dq, wrench, running = r.q, r.dq, r.wrench, True
            else:
                wrench, q, dq = safe.guard(r.wrench, r.sample_id, r.q, r.dq)
                running = safe.running
            M, b = dyn.update(q, dq)
            if running:
                try:
                    tau = ctl.step(q, dq, wrench, M, b, dt)
                except RehabctlError:
                    if safe is None:
                        raise
                    tau = nan  # a controller fault: the safety layer stops the arm
            if safe is not None:
                cmd_log[k] = tau if running else np.nan  # stopped: no command
                tau = safe.limit(tau if running else idle, b, out=tau_cmd)
            x, x_dot = dev.grip
            status = k_pat.call(drive[k], x, x_dot)
            if status:
                k_pat.raise_for_status(status)
            f = k_pat.outputs["force"]
            state[0], state[1] = out.s, out.s_dot
            status = k_store.call(state, sensed.x, sensed.x_dot, imp.cartesian_inertia)
            if status:
                k_store.raise_for_status(status)
            rows.record(k, x, x_dot, f, out, sensed, state, info, k_store.outputs["values"], tau, q)
            dev.apply_hand_force(f)
            dev.write(tau)
            if dev.faults:
                raise NumericalError(f"the device faulted at tick {k}: {dev.faults!r}")
            r = dev.read()  # the next tick's sample (after the last tick: x_next)
        rows.L["x_next"][:-1] = rows.L["x"][1:]
        rows.L["x_next"][-1] = dev.grip[0]
        return self._trial_log(plan, q0, rows)

    def _trial_log(self, plan, q0, rows: _TrialArrays) -> TrialLog:
        """The :class:`TrialLog` of a finished trial from the per-tick arrays of :meth:`run`."""
        fx, safe, flags = self.controller.fixture, self.safety, rows.flags
        return TrialLog(
            t=plan.t.copy(),
            **rows.L,
            **rows.S,
            storage=rows.storage,
            tau=rows.tau,
            q=rows.q,
            torque_saturated=flags[:, 0],
            barrier_saturated=flags[:, 1],
            breached=flags[:, 2],
            force_clipped=flags[:, 3],
            intent=plan.intent.copy(),
            dt=self.dt,
            path_length=fx.path.length,
            closed=fx.path.closed,
            parameters={
                "fixture": fx.params,
                "w0": joint_range_objective(q0, self.robot.joint_ranges),
                "safety": None if safe is None else safe.events.summary(),
            },
            tau_command=rows.tau_command,
        )
