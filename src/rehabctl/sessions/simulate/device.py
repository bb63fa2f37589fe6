"""An exercise through the device seam (:class:`DeviceRuntime`): ``sim:panda`` or a Franka,
the virtual patient as the wrench source (:func:`patient_source`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...devices.motion import APPROACH_REST_S, APPROACH_SPEED
from ...devices.timing import wait_times_ms
from ...errors import ParameterError, RehabctlError
from ...sim.patient import PatientPlan, VirtualPatient
from ..exercises import Exercise
from .runtimes import (
    DT,
    ORIENTATION,
    ExerciseRuntime,
    RepetitionResult,
    VcacRuntime,
    _safety_events,
    _vec,
    fixture_assistance,
    vcac_assistance,
)

#: K_t [N/m] and K_D [N·s/m] of the Cartesian tracking that makes the arm follow the VCAC
#: point (the live app's admittance-family tracking, rehabctl.live.controller.LiveConfig)
VCAC_TRACKING_STIFFNESS = 3000.0
VCAC_TRACKING_DAMPING = 150.0
#: the approach to a repetition's start (a real arm starts where it stands):
#: :func:`rehabctl.devices.motion.move_to` at its defaults, APPROACH_SPEED [rad/s] at most,
#: then APPROACH_REST_S [s] at rest


def _on_device_clock(cols: dict[str, NDArray], t_dev: NDArray, every: int) -> dict[str, NDArray]:
    """The recorded columns (one row per cycle) on the device's clock, every ``every``-th
    sample of a uniform grid of step :data:`DT`: a robot that skipped a cycle (libfranka's
    next state 2 ms after the last) moved for 2 ms, and a series indexed by cycles would show
    a kink there (a spike in the jerk). Columns are linearly interpolated at the grid's times
    (flags: the nearest earlier cycle); ``t`` becomes the grid."""
    t = np.arange(round(t_dev[-1] / DT) + 1) * DT
    sl = slice(0, None, every)
    ts = t[sl]
    if len(t_dev) == len(t) and np.allclose(t_dev, t, atol=1e-9):  # no cycle skipped
        out = {k: np.ascontiguousarray(np.asarray(v)[sl]) for k, v in cols.items()}
        out["t"] = np.ascontiguousarray(ts)
        return out
    out = {"t": np.ascontiguousarray(ts)}
    idx = np.clip(np.searchsorted(t_dev, ts + 1e-9, side="right") - 1, 0, len(t_dev) - 1)
    for k, v in cols.items():
        if k == "t":
            continue
        v = np.asarray(v, dtype=np.float64)
        out[k] = v[idx] if k == "safety_event" else np.interp(ts, t_dev, v)
    return out


def _clock_ratio(x: NDArray, v: NDArray) -> float:
    """How far the grip moves per cycle of the device's clock over what its reported velocity
    says: median of ‖Δx‖ / (‖ẋ‖ Δt) over the moving samples (‖ẋ‖ > 1 cm/s). 1 on a robot
    (and in MuJoCo); franka-sim on a loaded machine steps its physics on its own clock, so its
    published states can be more than 1 ms of physics apart (nan if the grip never moved)."""
    if len(x) < 3:
        return float("nan")
    dx = np.linalg.norm(np.diff(x, axis=0), axis=1) / DT
    sp = np.linalg.norm(0.5 * (v[1:] + v[:-1]), axis=1)
    moving = sp > 0.01
    return float(np.median(dx[moving] / sp[moving])) if np.any(moving) else float("nan")


class DeviceFaulted(RehabctlError):
    """A device fault ended a repetition in a controlled stop (:attr:`info` says which)."""

    def __init__(self, message: str, info: dict) -> None:
        super().__init__(message)
        self.info = info


class PatientWrench:
    """The virtual patient's hand on the handle, as a :class:`rehabctl.devices.WrenchSource`
    (:func:`patient_source` makes one): F = sat_{F_max}(drive_k − K_h x − B_h ẋ) at the grip
    point x (the measured flange pose × the grip offset), k the device's cycle since
    :meth:`begin` (the plan's drive, :class:`rehabctl.sim.patient.PatientPlan`); zero outside
    a repetition. The reading is what the flange's sensor gives under that force and the
    handle's weight (:class:`rehabctl.devices.wrench.GripHand`, as for a ``SimulatedHand``); a
    ``franka://`` device adds Jᵀ F to its command, a ``sim:`` device gets F through its hand
    port (:meth:`force_at`)."""


def patient_source(grip_offset: NDArray, handle_mass: float, gravity: NDArray):
    """A :class:`PatientWrench` (the class is built here so that importing this module does not
    import the device package).

    Args:
        grip_offset: the grip point in the flange frame [m].
        handle_mass: the handle's mass beyond the sensor [kg].
        gravity: g [m/s²], base frame.

    Returns:
        The wrench source (``begin(plan, model)``, ``end()``, ``force_at(x, ẋ)``).
    """
    from ...devices.wrench import GripHand

    class _PatientWrench(GripHand, PatientWrench):
        def __init__(self) -> None:
            super().__init__(grip_offset, handle_mass, gravity)
            self._drive: NDArray | None = None
            self._kernel = None
            self.k = 0

        def begin(self, plan: PatientPlan, model) -> None:
            if self._kernel is None:
                self._kernel = model.kernel()
            self._kernel.params[:] = (model.stiffness, model.damping, model.max_force)
            self._drive, self.k = plan.drive, 0

        def end(self) -> None:
            self._drive = None
            self._force[:] = 0.0

        def force_at(self, x: NDArray, x_dot: NDArray) -> NDArray:
            self.x[:], self.x_dot[:] = x, x_dot
            d = self._drive
            if d is None or self.k >= len(d):
                self._force[:] = 0.0
            else:
                k = self._kernel
                status = k.call(d[self.k], x, x_dot)
                if status:
                    k.raise_for_status(status)
                self._force[:] = k.outputs["force"]
                self.k += 1
            return self._force

        def update(self, t, pose, twist, estimate=None) -> NDArray:
            self._grip(pose, twist)
            return self._reading(pose, self.force_at(self.x, self.x_dot))

    return _PatientWrench()


class DeviceRuntime(ExerciseRuntime):
    """An exercise through the device seam (:mod:`rehabctl.devices`), on ``sim:panda`` or a
    Franka (``franka://HOST``, libfranka), with the virtual patient as the wrench source.

    The controller sees only the device's reading (q, q̇, wrench; the pose and time stay with
    the device and the patient): the torque safety layer (:class:`rehabctl.safety.
    TorqueSafetyFilter`, :func:`rehabctl.safety.presets.panda_torque`) guards the reading,
    then paper 002's controllers on the Panda model propose joint torques, which the layer
    limits before :meth:`~rehabctl.devices.Device.write`:

    * fixture: :class:`~rehabctl.control.impedance.FixtureImpedanceController` (the guiding
      fixture + Cartesian impedance, as ``--robot``);
    * VCAC: :class:`~rehabctl.control.VirtualConstraintController` on the exercise's ellipse
      (the admittance, eq. 12), its point tracked by the Cartesian impedance with a K_t =
      3000 N/m spring and K_D = 150 N·s/m (the live app's tracking).

    M(q) and b(q, q̇) come from the robot's model: libfranka's ``mass`` and ``coriolis`` on a
    Franka (the robot adds gravity itself), the MuJoCo controller model on ``sim:``. Each
    repetition starts at rest at the path's start (the grip pointing down): a ``sim:`` device
    is placed there; a Franka starts torque control where it stands, moves there with a joint
    impedance (minimum jerk, ≤ 0.3 rad/s, then 0.5 s at rest; not recorded) and ends the
    motion after the repetition (the robot holds the arm while the repetition is stored). A
    device fault ends the repetition in the device's controlled stop and raises
    :class:`DeviceFaulted`.

    Args:
        exercise: the exercise.
        url: ``sim:panda`` or ``franka://HOST``.
        device_options: passed to :func:`rehabctl.devices.open_device` (e.g. franka-sim's
            ``ee_offset``).
    """

    def __init__(self, exercise: Exercise, url: str, device_options: dict | None = None) -> None:
        super().__init__(exercise, False)
        from ...control.impedance import (
            CartesianImpedance,
            FixtureImpedanceController,
            ImpedanceGains,
        )
        from ...devices import parse_device_url
        from ...robots import panda
        from ...safety import TorqueSafetyFilter, presets
        from ...sim.panda import inverse_kinematics

        scheme, target = parse_device_url(url)
        if (scheme, target) not in (("sim", "panda"),) and scheme != "franka":
            raise ParameterError(
                f"'--device': a session runs on sim:panda or franka://HOST, got {url!r}"
            )
        self.url = url
        self.franka = scheme == "franka"
        self.device_options = dict(device_options or {})
        self.robot = panda()
        rob = self.robot
        self.R_d = np.array(ORIENTATION)
        c = exercise.controller
        if exercise.kind == "fixture":
            from ...control.fixture import GuidingFixture

            self.fixture = GuidingFixture(
                self.path, c["mass"], c["damping"], c["chi"], c["delta"], c["kappa"],
                c["f_assist"], c["max_force"],
            )  # fmt: skip
            self.impedance = CartesianImpedance.from_robot(rob, self.R_d)
            self.controller = FixtureImpedanceController(self.fixture, self.impedance)
        else:
            vc = VcacRuntime(exercise)
            self._vcac = vc
            self.controller = vc.controller
            gains = ImpedanceGains(damping=VCAC_TRACKING_DAMPING)
            self.impedance = CartesianImpedance.from_robot(rob, self.R_d, gains)
        lo, hi = np.asarray(rob.joint_ranges).T
        self.safety = TorqueSafetyFilter(presets.panda_torque(lo, hi))
        try:
            self.q0 = inverse_kinematics(rob, self.path.position(0.0), self.R_d)
        except RehabctlError as exc:
            raise ParameterError(
                f"exercise {exercise.name!r}: its start {self.path.position(0.0).round(3)} m is "
                f"out of the Panda's reach with the handle down ({exc})"
            ) from exc
        m = rob.model
        pg, _ = (np.array(a) for a in rob.fk()(self.q0))
        pf, Rf = (np.array(a) for a in rob.fk("flange")(self.q0))
        grip_offset = Rf.T @ (pg.ravel() - pf.ravel())
        handle_mass = float(m.body_subtreemass[m.body(rob.handle_body).id])
        self.source = patient_source(grip_offset, handle_mass, np.asarray(m.opt.gravity))
        self.dynamics = None
        if not self.franka:
            from ...sim.model_dynamics import ModelDynamics

            self.dynamics = ModelDynamics(rob)
        self.device = None
        self.last_device: dict = {}

    # ------------------------------------------------------------------ the device
    def open(self):
        """Open the device (once; a Franka connects at :meth:`start`)."""
        if self.device is None:
            from ...devices import open_device

            if self.franka:
                self.device = open_device(self.url, wrench=self.source, **self.device_options)
            else:
                self.device = open_device(self.url, **self.device_options)
        return self.device

    def close(self) -> None:
        """Release the device (a controlled stop if it still runs)."""
        if self.device is not None:
            self.device.close()

    def _model(self, r):
        dev = self.device
        if self.franka:
            return dev.mass_matrix(), dev.coriolis()
        return self.dynamics.update(r.q, r.dq)

    def _approach(self) -> NDArray:
        """A Franka: start torque control and move to q0 (class doc); the last torque sent."""
        from ...devices.motion import move_to

        self.device.reset()
        tau = move_to(self.device, self.q0, speed=APPROACH_SPEED, rest=APPROACH_REST_S)
        self._raise_fault(-1)
        return tau

    def _release(self) -> None:
        """A Franka after a repetition: hold the arm where it is with the joint impedance for
        0.5 s (the patient gone, the controller's torques fade under the rate limiter and the arm
        comes to rest), then end the motion, whose final command (zero) is then continuous; the
        robot holds the arm while the repetition is stored."""
        from ...devices.timing import HOLD_DAMPING, HOLD_STIFFNESS, hold_torque

        dev = self.device
        K, D = np.asarray(HOLD_STIFFNESS), np.asarray(HOLD_DAMPING)
        r = dev.read()
        q_h, t0 = r.q.copy(), r.t
        tau, tmp = np.zeros(7), np.zeros(7)
        while not dev.faults and r.t - t0 < APPROACH_REST_S:
            hold_torque(q_h, r.q, r.dq, K, D, tau, tmp)
            dev.write(tau)
            r = dev.read()
        self._raise_fault(-2)
        dev.close()

    def _raise_fault(self, k: int) -> None:
        dev = self.device
        if not dev.faults:
            return
        info = {
            "device": self.url,
            "faults": dev.faults.name or str(int(dev.faults)),
            "error": getattr(dev, "last_error", None),
            "cycle": k,
            "t": None if k < 0 else k * DT,
            "phase": {-1: "approach", -2: "release"}.get(k, "repetition"),
        }
        wait = ""
        if hasattr(dev, "longest_wait"):  # a robot: whose time a lost command was
            info.update(wait_times_ms(dev), late_cycles=int(getattr(dev, "late_cycles", 0)))
            wait = f" ({dev.wait_report})"
        dev.close()
        where = f"the {info['phase']}" if k < 0 else f"t = {k * DT:.3f} s of the repetition"
        raise DeviceFaulted(
            f"{self.url}: {info['faults']} ({info['error']}) at {where}: controlled stop{wait}",
            info,
        )

    def _start(self, fixture: bool):
        """Bring the device to the repetition's start at rest (class doc) and reset the safety
        layer, the impedance and the fixture there.

        Args:
            fixture: a fixture exercise (else VCAC).

        Returns:
            ``(r, M, b)``: the device's reading at the start and the model's M(q), b(q, q̇).
        """
        dev, imp, safe = self.device, self.impedance, self.safety
        if self.franka:
            tau0 = self._approach()
        else:
            dev.reset(self.q0)
            tau0 = None
        r = dev.read()
        M, b = self._model(r)
        safe.reset(r.q.copy(), b.copy() if tau0 is None else tau0, r.dq.copy())
        imp.reset()
        if fixture:
            self.controller.reset(r.q, 0.0)
        return r, M, b

    def _simulate(self, plan, model, assistance):
        ex, dev = self.exercise, self.open()
        fixture = ex.kind == "fixture"
        if fixture:
            fixture_assistance(self.fixture, ex, assistance)
        else:
            vcac_assistance(self.controller, ex, assistance)
        src, imp, safe = self.source, self.impedance, self.safety
        r, M, b = self._start(fixture)
        sensed = imp.sense(r.q, r.dq, r.wrench)
        theta, dtheta = sensed.x.copy(), np.zeros(3)
        th_out = (np.zeros(3), np.zeros(3))
        acc, f_el = np.zeros(3), np.zeros(3)
        N, n = plan.steps, 7
        rec = {k: np.zeros((N, 3)) for k in ("x", "v", "f_h", "f_robot", "x_d")}
        S = {k: np.zeros(N) for k in ("s", "s_dot", "f_tan", "nd", "flag", "t_dev")}
        idle, tau_cmd = np.zeros(n), np.zeros(n)  # tau_cmd: the safety layer's out= buffer
        src.begin(plan, model)
        k = 0
        try:
            for k in range(N):
                if k:
                    r = dev.read()
                    M, b = self._model(r)
                if dev.faults:
                    break
                S["t_dev"][k] = r.t
                if self.franka:
                    f = src.applied_force  # computed in read() from the measured pose
                else:
                    f = src.force_at(*dev.grip)
                    dev.apply_hand_force(f)
                rec["f_h"][k] = f
                wrench, q, dq = safe.guard(r.wrench, float(r.sample_id), r.q, r.dq)
                running = safe.running
                sensed = imp.sense(q, dq, wrench)
                rec["x"][k], rec["v"][k] = sensed.x, sensed.x_dot
                tau = idle
                if fixture:
                    if running:
                        tau = self.controller.step(q, dq, wrench, M, b, DT)
                    out = self.controller.fixture_output
                    rec["x_d"][k] = out.x_d
                    rec["f_robot"][k] = -out.elastic_force
                    S["s"][k], S["s_dot"][k] = out.s, out.s_dot
                    S["f_tan"][k] = out.tangential_force
                    S["nd"][k] = out.normal_deviation
                    S["flag"][k] = max(out.barrier_saturated, out.breached, out.force_clipped)
                elif running:
                    self.controller.step(theta, dtheta, sensed.force, DT, out=th_out)
                    np.subtract(th_out[1], dtheta, out=acc)
                    acc /= DT
                    theta[:], dtheta[:] = th_out
                    info = self.controller.last_step_info
                    rec["f_robot"][k] = info["u"] - sensed.force
                    S["flag"][k] = float(info["saturated"])
                    np.subtract(sensed.x, theta, out=f_el)
                    f_el *= VCAC_TRACKING_STIFFNESS
                    rec["x_d"][k] = theta
                    tau = imp.torque(q, dq, M, b, dtheta, acc, f_el, DT)
                if not running:
                    S["flag"][k] = 1.0
                dev.write(safe.limit(tau, b, out=tau_cmd))
                if dev.faults:
                    break
            else:
                k = N
        finally:
            src.end()
        self._finish(k, N, rec["x"], rec["v"], S["t_dev"])
        return self._series(plan, rec, S, fixture)

    def _finish(self, k: int, N: int, x: NDArray, v: NDArray, t_dev: NDArray) -> None:
        """After the loop: the device's report (:attr:`last_device`), then a fault's
        :class:`DeviceFaulted` or a Franka's release.

        Args:
            k: the cycles run (``N`` when the repetition completed).
            N: the repetition's cycles.
            x, v: the grip point's recorded position and velocity (N, 3).
            t_dev: the device's time of each cycle (N,).

        Raises:
            DeviceFaulted: the device faulted at cycle ``k``.
        """
        self.last_device = self._device_report(t_dev[: max(k, 1)])
        self.last_device["physics_per_clock"] = _clock_ratio(x[:k], v[:k])
        if k < N:
            self._raise_fault(k)
        if self.franka:
            self._release()

    def _device_report(self, t_dev: NDArray) -> dict:
        dev = self.device
        out = {"device": self.url, "cycles": len(t_dev)}
        if len(t_dev) > 1:
            per = np.diff(t_dev)
            out["period_ms_p99"] = float(np.percentile(per, 99) * 1e3)
            out["period_ms_max"] = float(per.max() * 1e3)
        for key in ("mean_success_rate", "min_success_rate", "late_cycles",
                    "rate_limited_cycles", "clipped_cycles"):  # fmt: skip
            v = getattr(dev, key, None)
            if v is not None:
                out[key] = float(v) if isinstance(v, float) else int(v)
        out.update(wait_times_ms(dev))
        return out

    def _series(self, plan, rec, S, fixture):
        N = plan.steps
        t = np.arange(N) * DT  # the device's cycles (the patient's clock)
        if fixture:
            L = self.path.length
            ds = np.diff(S["s"])
            ds = (ds + 0.5 * L) % L - 0.5 * L if self.path.closed else ds
            s = np.r_[0.0, np.cumsum(ds)] + S["s"][0]
            f_patient_path = S["f_tan"]
            f_robot_path = np.zeros(N)
            f_assist = np.full(N, self.fixture.f_assist)
            s_dot = S["s_dot"]
            extra = {"normal_deviation": S["nd"]}
        else:
            s = self._vcac._progress(rec["x"])
            tangent = self.path.tangent(self.path.wrap(s))
            s_dot = np.sum(tangent * rec["v"], axis=1)
            f_patient_path = np.sum(tangent * rec["f_h"], axis=1)
            f_robot_path = np.sum(tangent * rec["f_robot"], axis=1)
            f_assist = np.zeros(N)
            extra = {}
        cols = {
            "t": t,
            **_vec("x", rec["x"]),
            "s": s,
            "s_dot": s_dot,
            **_vec("f_h", rec["f_h"]),
            **_vec("f_robot", rec["f_robot"]),
            "f_patient_path": f_patient_path,
            "f_robot_path": f_robot_path,
            "f_assist_path": f_assist,
            **_vec("x_d", rec["x_d"]),
            **_vec("intent", plan.intent),
            **extra,
            "safety_event": S["flag"],
        }
        series = _on_device_clock(cols, S["t_dev"] - S["t_dev"][0], self.every)
        events = _safety_events(t, {"safety": S["flag"]})
        ev = self.safety.events.summary()
        c = self.exercise.controller
        if fixture:
            controller = {"kind": "fixture", **self.fixture.params}
            loop = "Cartesian impedance (paper 002)"
        else:
            controller = {
                "kind": "vcac",
                **{k: c[k] for k in ("mass", "damping", "omega_n", "zeta", "max_correction")},
                "gamma": self.controller.strength,
                "tracking_stiffness_N_per_m": VCAC_TRACKING_STIFFNESS,
                "tracking_damping_Ns_per_m": VCAC_TRACKING_DAMPING,
            }
            loop = "VCAC point tracked by the Cartesian impedance"
        controller.update(
            loop=f"{self.url}: {loop}, torque safety layer",
            device=self.last_device,
            safety=ev,
        )
        return series, controller, events

    def run(self, patient: VirtualPatient, assistance: dict[str, float]) -> RepetitionResult:
        """One repetition on the device (:meth:`ExerciseRuntime.run`).

        Args:
            patient: the virtual patient.
            assistance: a value per name of the exercise's ``bounds``.

        Returns:
            The repetition's result, its ``params`` with ``mode = "device"`` and the device.
        """
        res = super().run(patient, assistance)
        res.params["mode"] = "device"
        res.params["device"] = self.url
        return res
