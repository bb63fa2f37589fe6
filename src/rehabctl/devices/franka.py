"""``franka://HOST``: a Franka Panda or FR3 through libfranka (pylibfranka), torque control at 1 kHz.

:class:`FrankaDevice` is a :class:`rehabctl.devices.base.Device` over Franka's official Python
bindings (``pip install rehabctl[franka]``, pylibfranka ≥ 0.21):

* :meth:`~FrankaDevice.reset` connects (``Robot(host, RealtimeConfig.kIgnore)``, or ``kEnforce``
  with ``realtime=True``) and starts torque control (``start_torque_control()``);
* :meth:`~FrankaDevice.read` is ``readOnce()``: it blocks until the robot's next state, so the
  robot's clock paces the loop. It fills q, q̇, the flange pose (``O_T_EE``, column-major in the
  state), the time (``state.time``) and the wrench of the chosen source (default
  :class:`~rehabctl.devices.wrench.RobotEstimate`, from ``O_F_ext_hat_K``);
* :meth:`~FrankaDevice.write` is ``writeOnce(Torques)``: the command for that cycle, with the
  limits of libfranka's own control loop applied as ``Robot::control`` applies them (the
  active-control interface pylibfranka exposes sends the command as given): clipped to the
  rated torques, libfranka's ``lowpassFilter`` (first order, 100 Hz cut-off,
  ``kDefaultCutoffFrequency``) and ``limitRate`` (|Δτ| ≤ 999.9 N·m/s per joint against the
  last commanded torque ``tau_J_d``: ``kMaxTorqueRate`` less a margin for the state's single
  precision, see :data:`MAX_TORQUE_RATE`). The robot compensates gravity
  itself: the torque written is the controller's torque without g(q). With a simulated wrench
  source the hand's joint torques Jᵀ [F_h; (x − p) × F_h] (libfranka's ``zero_jacobian`` at the
  flange p; the force acts at the grip point x, so its moment about the flange counts too) are
  added: nothing physical pushes the handle.

Faults. libfranka's ``ControlException`` (an error or a reflex the robot reports: ``joint_reflex``,
``joint_velocity_violation``, ``communication_constraints_violation`` …) latches
``Fault.ROBOT_ERROR`` (and ``LATE_CYCLE`` for the communication constraint); a
``NetworkException`` ``CONNECTION_LOST`` (and ``TIMEOUT`` when the robot stopped answering: libfranka
waits up to its UDP timeout for a state); a gap in the robot's clock between two of our cycles
longer than ``late_limit`` latches ``LATE_CYCLE``; a non-finite command ``NONFINITE_COMMAND``; a
failing wrench source ``SENSOR``. Any fault stops commanding: a fault the robot did not raise
itself ends the motion with a final zero torque (``motion_finished``), which hands the arm back
to the robot's own controller (a controlled stop). Nothing is retried: :meth:`recover` (an
explicit user action) runs libfranka's automatic error recovery and restarts torque control.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, positive_vector, scalar
from ..errors import ParameterError, RehabctlError
from .base import Device, DeviceState, Fault, Reading, StoredStatus, WrenchSource
from .franka_command import (  # re-exported: part of this module's interface
    DEFAULT_CUTOFF,
    FR3_JOINT_RANGES,
    FRANKA_TORQUE_LIMITS,
    MAX_TORQUE_RATE,
    limit_rate,
    lowpass,
)
from .franka_thread import _DrivingThread

#: libfranka's command port (research_interface::robot::kCommandPort; not configurable)
FCI_PORT = 1337


class DeviceUnavailable(RehabctlError, ConnectionError):
    """The robot could not be reached or refused the connection (the message says which)."""


def _pylibfranka():
    try:
        import pylibfranka
    except ImportError as exc:  # pragma: no cover - the extra is part of the test extra
        raise DeviceUnavailable(
            "franka:// needs pylibfranka: pip install 'rehabctl[franka]'"
        ) from exc
    return pylibfranka


class FrankaDevice(StoredStatus, _DrivingThread, Device):
    """A Franka arm through pylibfranka (module doc).

    Args:
        host: the robot's address (the FCI port 1337 is fixed by libfranka).
        wrench: the wrench source (default :class:`~rehabctl.devices.wrench.RobotEstimate`).
        realtime: ask libfranka for real-time scheduling (``RealtimeConfig.kEnforce``; needs a
            real-time kernel and the rights to use it) instead of ``kIgnore``.
        late_limit: the longest gap in the robot's clock between two cycles before
            ``LATE_CYCLE`` latches [s] (20 ms: the FCI's own bound is 20 lost cycles).
        cutoff_frequency: the low-pass filter's cut-off [Hz] (≥ 1000 turns it off, as in
            libfranka).
        limit_rate: apply libfranka's torque-rate limiter.
        collision_thresholds: (lower, upper) joint-torque [N·m] and Cartesian-force [N, N·m]
            thresholds for ``set_collision_behavior`` as ((7,), (7,), (6,), (6,)); None keeps
            the robot's.
        ee_offset: a shift along the reported EE frame's z axis added to ``O_T_EE`` [m] so that
            the pose names the point libfranka's model (``zero_jacobian``) describes: 0 on a real
            robot; franka-sim 1.1.7 reports link 7's origin, 0.107 m before the flange
            (:meth:`rehabctl.devices.franka_sim.FrankaSim.device_options` sets it).
        connect_timeout: how long to wait for the robot's command port before calling it
            unreachable [s] (libfranka itself waits much longer).
        priority: the SCHED_FIFO priority of the thread that drives the robot, from
            :meth:`reset` to :meth:`close` (where permitted; a thread already real-time keeps
            its own; None leaves the caller's scheduling). The robot expects a command every
            millisecond: at normal priority a session run on 2 cores lost 20 commands in a row
            and the robot aborted the motion (``communication_constraints_violation``).
            The same span runs without pauses of Python's cyclic garbage collector (disabled,
            as in the live loop's process; enabled again at :meth:`close`): one full
            collection in a large process (a test run's, 1000 tests in) takes longer than the
            robot's 20 ms and aborted a VCAC session the same way. The loop allocates little
            and frees it by reference counting; what cycles it makes wait for :meth:`close`.
    """

    name = "franka"
    n = 7
    dt = 1e-3

    def __init__(
        self,
        host: str,
        *,
        wrench: WrenchSource | None = None,
        realtime: bool = False,
        late_limit: float = 0.02,
        cutoff_frequency: float = DEFAULT_CUTOFF,
        limit_rate: bool = True,
        collision_thresholds: tuple | None = None,
        ee_offset: float = 0.0,
        connect_timeout: float = 3.0,
        priority: int | None = 50,
    ) -> None:
        if not isinstance(host, str) or not host or "/" in host:
            raise ParameterError(
                f"'host' must be the robot's address (franka://HOST), got {host!r}"
            )
        if wrench is None:
            from .wrench import RobotEstimate

            wrench = RobotEstimate()
        if not isinstance(wrench, WrenchSource):
            raise ParameterError(f"'wrench' must be a WrenchSource, got {type(wrench).__name__}")
        self.host = host
        self.wrench_source = wrench
        self.realtime = bool(realtime)
        self.late_limit = positive("late_limit", late_limit)
        self.cutoff_frequency = positive("cutoff_frequency", cutoff_frequency)
        self.limit_rate = bool(limit_rate)
        self.collision_thresholds = collision_thresholds
        self.ee_offset = scalar("ee_offset", ee_offset)
        self.connect_timeout = positive("connect_timeout", connect_timeout)
        if priority is not None and not (isinstance(priority, int) and 1 <= priority <= 99):
            raise ParameterError(f"'priority' must be an int in [1, 99] or None, got {priority!r}")
        self.priority = priority
        self._saved_sched: tuple | None = None  # the caller's scheduling while we drive
        self._paused_gc = False  # we disabled the collector (put back at close)
        self._limits = positive_vector("torque_limits", FRANKA_TORQUE_LIMITS, 7)
        self.joint_ranges = np.array(FR3_JOINT_RANGES)
        self._init_cycle_state()

    def _init_cycle_state(self) -> None:
        """No connection yet, the counters at zero, and the cycle's buffers, allocated once
        (:meth:`write` and :meth:`_fill` allocate nothing per cycle)."""
        self._pf = None
        self.robot = None
        self.model = None
        self._ctl = None
        self._state_obj = None
        self._state = DeviceState.IDLE
        self._faults = Fault.NONE
        self.last_error: str | None = None
        self._sample = 0
        self._t_last: float | None = None
        self.period = 0.0  # the robot's clock between the last two reads [s]
        self.success_rate = float("nan")  # libfranka's control_command_success_rate
        self.min_success_rate = float("nan")
        self._rate_sum, self._rate_n = 0.0, 0
        self.cycles = 0
        self.late_cycles = 0  # reads whose gap exceeded one cycle (1.5 dt)
        self.clipped_cycles = 0
        self.rate_limited_cycles = 0
        #: the longest wall time between two states this process read [s], this process's
        #: CPU time (all its threads) in it [s] and the driving thread's own [s]: a wait spent
        #: mostly off the CPU was the host (the process not scheduled, or the robot late), one
        #: spent on it was the process — the loop itself, or another of its threads
        self.longest_wait = 0.0
        self.longest_wait_cpu = 0.0
        self.longest_wait_thread_cpu = 0.0
        self._wall_last = self._cpu_last = self._thread_last = 0.0
        self._q = np.zeros(7)
        self._dq = np.zeros(7)
        self._pose = np.eye(4)
        self._twist = np.zeros(6)
        self._wrench = np.zeros(6)
        self._ext = np.zeros(6)
        self._tau = np.zeros(7)
        self._tau_f = np.zeros(7)
        self._tau_last = np.zeros(7)
        self._tau_sent = np.zeros(7)
        self._jac = np.zeros((6, 7))
        # the cycle's scratch (write() and _fill() allocate nothing per cycle)
        self._tmp, self._neg_limits = np.zeros(7), np.zeros(7)
        self._bounds = np.zeros((2, 7))
        self._flags = np.zeros(7, dtype=bool)
        self._pose_t = self._pose.T  # O_T_EE is column-major: row-major into the transpose
        self._jac_t = self._jac.T  # zero_jacobian likewise
        self._ee_shift = np.zeros(3)
        self._lever, self._moment = np.zeros(3), np.zeros(3)
        self._reading = Reading(0.0, 0, self._q, self._dq, self._wrench, self._pose)

    # ------------------------------------------------------------------ connection
    def connect(self) -> None:
        """Connect to the robot and load its model (once); :class:`DeviceUnavailable` if not."""
        if self.robot is not None:
            return
        pf = self._pf = _pylibfranka()
        _probe(self.host, self.connect_timeout)
        cfg = pf.RealtimeConfig.kEnforce if self.realtime else pf.RealtimeConfig.kIgnore
        try:
            self.robot = self._open_robot(pf, cfg)
            self.model = self.robot.load_model()
            if self.collision_thresholds is not None:
                self.robot.set_collision_behavior(*[list(x) for x in self.collision_thresholds])
        except Exception as exc:  # NetworkException, IncompatibleVersion, RealtimeException
            self.robot = self.model = None
            raise DeviceUnavailable(f"franka://{self.host}: {_one_line(exc)}") from exc

    def _open_robot(self, pf, cfg, attempts: int = 3):
        """``Robot(host, cfg)``, retried on a connection timeout: the FCI serves one client at a
        time from a backlog of one, so a connection that arrives while it still closes an earlier
        one (our own port probe) can time out once."""
        for attempt in range(attempts):
            try:
                with self._keep_scheduling():
                    return pf.Robot(self.host, cfg)
            except pf.NetworkException as exc:
                if "timeout" not in str(exc).lower() or attempt == attempts - 1:
                    raise
                time.sleep(0.2)
        raise AssertionError("unreachable")  # pragma: no cover

    def info(self) -> dict:
        """Versions and the robot's state and limits (for ``rehabctl device check``); connects
        if needed.

        Returns:
            A JSON-ready dict: ``pylibfranka`` version, ``robot_mode``, ``q`` [rad], ``O_T_EE``
            (column-major 4×4), ``errors``, ``torque_limits`` [N·m], ``joint_ranges`` [rad],
            ``max_torque_rate`` [N·m/s] and ``cutoff_frequency`` [Hz].
        """
        self.connect()
        s = self.robot.read_once()
        return {
            "pylibfranka": getattr(self._pf, "__version__", "?"),
            "robot_mode": s.robot_mode.name,
            "q": list(s.q),
            "O_T_EE": list(s.O_T_EE),
            "errors": str(s.current_errors),
            "torque_limits": list(self._limits),
            "joint_ranges": self.joint_ranges.tolist(),
            "max_torque_rate": MAX_TORQUE_RATE,
            "cutoff_frequency": self.cutoff_frequency,
        }

    # ------------------------------------------------------------------ Device
    def reset(self, q0: ArrayLike | None = None) -> None:
        """Start torque control where the arm stands (a real arm cannot be placed at ``q0``:
        a given ``q0`` must match the measured q within 0.05 rad).

        Args:
            q0: The expected configuration, shape (7,) [rad]; None accepts where it stands.

        Raises:
            ParameterError: Faults are latched (call :meth:`recover`), or ``q0`` does not match.
            DeviceUnavailable: Torque control could not be started.
        """
        if self._faults:
            raise ParameterError(
                f"franka://{self.host} has latched faults ({self._faults!r}: {self.last_error});"
                " call recover() (an explicit user action) first"
            )
        self.connect()
        if self._ctl is not None:
            return
        s = self.robot.read_once()
        if q0 is not None:
            q0 = np.asarray(q0, dtype=np.float64)
            if q0.shape != (7,) or np.max(np.abs(q0 - np.asarray(s.q))) > 0.05:
                raise ParameterError(
                    "'q0': a real arm starts where it stands; move it there first "
                    f"(measured q = {np.round(s.q, 3).tolist()})"
                )
        self.wrench_source.start()
        self._pause_collector()  # before torque control: from then on a command every 1 ms
        try:
            with self._keep_scheduling():
                self._ctl = self.robot.start_torque_control()
        except Exception as exc:
            self._restore_scheduling()
            raise DeviceUnavailable(f"franka://{self.host}: {_one_line(exc)}") from exc
        self._drive_realtime()
        self._tau_last[:] = 0.0
        self._sample = 0
        self._t_last = None
        self.cycles = self.late_cycles = self.clipped_cycles = self.rate_limited_cycles = 0
        self.min_success_rate = float("nan")
        self._rate_sum, self._rate_n = 0.0, 0
        self.longest_wait = self.longest_wait_cpu = self.longest_wait_thread_cpu = 0.0
        self._wall_last = 0.0
        self._state = DeviceState.RUNNING

    def read(self) -> Reading:
        """``readOnce()``: blocks until the robot's next state (module doc), updates the cycle
        statistics and the wrench source. After a fault: the robot's state if it still
        answers, else one cycle's wait.

        Returns:
            The device's reading, reused and overwritten by every call.

        Raises:
            ParameterError: :meth:`reset` was never called.
        """
        if self._state == DeviceState.IDLE:
            raise ParameterError("call reset() before read()")
        if self._state == DeviceState.FAULT:
            return self._read_stopped()
        try:
            s, _duration = self._ctl.readOnce()
        except Exception as exc:
            self._wait_until_now()
            self._on_exception(exc)
            return self._reading
        self._wait_until_now()
        self._fill(s)
        if self._t_last is not None:
            self.period = self._reading.t - self._t_last
            if self.period > 1.5 * self.dt:
                self.late_cycles += 1
            if self.period > self.late_limit:
                self._fault(
                    Fault.LATE_CYCLE, f"a gap of {self.period * 1e3:.1f} ms in the robot's clock"
                )
        self._t_last = self._reading.t
        self.success_rate = float(s.control_command_success_rate)
        if self.cycles >= 100:  # libfranka's rate counts the last 100 commands
            m = self.min_success_rate
            self.min_success_rate = self.success_rate if m != m else min(m, self.success_rate)
            self._rate_sum += self.success_rate
            self._rate_n += 1
        self.cycles += 1
        src = self.wrench_source
        if src.simulated or src.fault is None:
            np.copyto(self._wrench, src.update(self._reading.t, self._pose, self._twist, self._ext))
        if src.fault is not None:
            self._fault(Fault.SENSOR, src.fault)
        return self._reading

    def _wait_until_now(self) -> None:
        """The wall, process and thread CPU time since the last state (:attr:`longest_wait`)."""
        wall, cpu, own = time.perf_counter(), time.process_time(), time.thread_time()
        if self._wall_last and wall - self._wall_last > self.longest_wait:
            self.longest_wait = wall - self._wall_last
            self.longest_wait_cpu = cpu - self._cpu_last
            self.longest_wait_thread_cpu = own - self._thread_last
        self._wall_last, self._cpu_last, self._thread_last = wall, cpu, own

    @property
    def wait_report(self) -> str:
        """One line on :attr:`longest_wait` for a fault's message: whose time it was."""
        w, c = self.longest_wait * 1e3, self.longest_wait_cpu * 1e3
        own = self.longest_wait_thread_cpu * 1e3
        return (
            f"this process's longest wait between two states: {w:.1f} ms, {c:.1f} ms on the CPU "
            f"({own:.1f} ms in the driving thread)"
        )

    def _fill(self, s) -> None:
        self._state_obj = s
        r = self._reading
        r.t = s.time.to_sec()
        self._sample += 1
        r.sample_id = self._sample if self.wrench_source.sample_id is None else (
            self.wrench_source.sample_id)  # fmt: skip
        self._q[:] = s.q
        self._dq[:] = s.dq
        self._pose_t.flat = s.O_T_EE
        if self.ee_offset:
            self._pose[:3, 3] += np.multiply(self._pose[:3, 2], self.ee_offset, out=self._ee_shift)
        self._ext[:] = s.O_F_ext_hat_K
        self._tau_last[:] = s.tau_J_d
        if self.model is not None:  # the flange twist J q̇ (the wrench sources use it)
            self._jac_t.flat = self.model.zero_jacobian(s)
            np.matmul(self._jac, self._dq, out=self._twist)

    def _read_stopped(self) -> Reading:
        """After a fault: the robot's state if it still answers (robot-paced), else one cycle's
        wait; the device stays in FAULT."""
        if self.robot is not None and not (self._faults & Fault.CONNECTION_LOST):
            try:
                self._fill(self.robot.read_once())
                return self._reading
            except Exception as exc:  # the connection broke after the fault
                self._faults |= Fault.CONNECTION_LOST
                self.last_error = self.last_error or _one_line(exc)
        time.sleep(self.dt)
        return self._reading

    def write(self, tau: ArrayLike) -> None:
        """``writeOnce(Torques)``: this cycle's command with libfranka's limits applied (module
        doc): clipped to the rated torques, plus Jᵀ F_h of a simulated hand, low-pass
        filtered and rate limited. Ignored unless RUNNING; a non-finite command latches
        ``NONFINITE_COMMAND``.

        Args:
            tau: The joint torques without gravity (the robot adds g(q)), shape (7,) [N·m].
        """
        if self._state != DeviceState.RUNNING:
            return
        t, tmp, flags = self._tau, self._tmp, self._flags
        np.copyto(t, tau)
        if not np.isfinite(t, out=flags).all():
            self._fault(Fault.NONFINITE_COMMAND, "a non-finite torque command")
            return
        if np.greater(np.abs(t, out=tmp), self._limits, out=flags).any():
            self.clipped_cycles += 1
            np.clip(t, np.negative(self._limits, out=self._neg_limits), self._limits, out=t)
        src = self.wrench_source
        if src.simulated:
            f = src.applied_force
            if f is not None:
                t += np.matmul(self._jac[:3].T, f, out=tmp)
                x = src.applied_at
                if x is not None:  # and the force's moment about the flange: (x − p) × F
                    r, m = np.subtract(x, self._pose[:3, 3], out=self._lever), self._moment
                    m[0] = r[1] * f[2] - r[2] * f[1]
                    m[1] = r[2] * f[0] - r[0] * f[2]
                    m[2] = r[0] * f[1] - r[1] * f[0]
                    t += np.matmul(self._jac[3:].T, m, out=tmp)
        if self.cutoff_frequency < 1000.0:
            lowpass(t, self._tau_last, self.cutoff_frequency, self.dt, self._tau_f, tmp)
        else:
            np.copyto(self._tau_f, t)
        out = self._tau_sent
        if self.limit_rate:
            limit_rate(self._tau_f, self._tau_last, MAX_TORQUE_RATE, self.dt, out, self._bounds)
            if np.not_equal(out, self._tau_f, out=flags).any():
                self.rate_limited_cycles += 1
        else:
            np.copyto(out, self._tau_f)
        try:
            self._ctl.writeOnce(self._pf.Torques(out.tolist()))
        except Exception as exc:
            self._on_exception(exc)

    # ------------------------------------------------------------------ faults
    def _on_exception(self, exc: Exception) -> None:
        pf, msg = self._pf, _one_line(exc)
        if isinstance(exc, pf.ControlException):
            bits = Fault.ROBOT_ERROR
            if "communication_constraints_violation" in msg:
                bits |= Fault.LATE_CYCLE
        elif isinstance(exc, pf.NetworkException):
            bits = Fault.CONNECTION_LOST
            if "timeout" in msg.lower():
                bits |= Fault.TIMEOUT
        else:
            bits = Fault.ROBOT_ERROR
        self._ctl = None  # libfranka ended the motion itself
        self._latch(bits, msg)

    def _fault(self, bits: Fault, why: str) -> None:
        """A fault rehabctl detected: latch it and stop commanding (module doc)."""
        self._latch(bits, why)
        self._controlled_stop()

    def _latch(self, bits: Fault, why: str) -> None:
        self._faults |= bits
        if self.last_error is None:
            self.last_error = why
        self._state = DeviceState.FAULT

    def _controlled_stop(self) -> None:
        ctl, self._ctl = self._ctl, None
        if ctl is None:
            return
        try:
            cmd = self._pf.Torques([0.0] * 7)
            cmd.motion_finished = True
            ctl.writeOnce(cmd)
        except Exception:
            try:
                self.robot.stop()
            except Exception:
                self._faults |= Fault.CONNECTION_LOST

    def recover(self) -> None:
        """Clear the faults on an explicit user action: libfranka's automatic error recovery,
        a new connection if it was lost, then torque control again (:meth:`reset`)."""
        self._controlled_stop()
        if self._faults & Fault.CONNECTION_LOST:
            self.robot = self.model = None
        try:
            self.connect()
            self.robot.automatic_error_recovery()
        except DeviceUnavailable:
            raise
        except Exception as exc:
            raise DeviceUnavailable(
                f"franka://{self.host}: recovery failed: {_one_line(exc)}"
            ) from exc
        self._faults = Fault.NONE
        self.last_error = None
        self._state = DeviceState.IDLE
        self.reset()

    def close(self) -> None:
        """End torque control (a final zero command) and drop the connection."""
        if self._state == DeviceState.RUNNING:
            self._controlled_stop()
            self._state = DeviceState.IDLE
        self.wrench_source.close()
        self.robot = self.model = self._ctl = None
        self._restore_scheduling()

    @property
    def mean_success_rate(self) -> float:
        """libfranka's success rate averaged over the cycles since :meth:`reset` (from the
        100th on: the rate counts the last 100 commands); nan before."""
        return self._rate_sum / self._rate_n if self._rate_n else float("nan")

    @property
    def robot_state(self):
        """The last pylibfranka ``RobotState`` (for diagnostics; None before the first read)."""
        return self._state_obj

    @property
    def sent_torque(self) -> NDArray:
        """The torque written in the last cycle, after the filter and the rate limiter [N·m]."""
        return self._tau_sent

    def gravity(self) -> NDArray:
        """g(q) of the robot's model at the last state [N·m] (the robot adds it itself).

        Returns:
            Shape (7,) [N·m].
        """
        return np.asarray(self.model.gravity(self._state_obj))

    def mass_matrix(self) -> NDArray:
        """M(q) of the robot's model at the last state (7×7) [kg·m²].

        Returns:
            Shape (7, 7) [kg·m²].
        """
        return np.asarray(self.model.mass(self._state_obj)).reshape(7, 7, order="F")

    def coriolis(self) -> NDArray:
        """C(q, q̇) q̇ of the robot's model at the last state [N·m].

        Returns:
            Shape (7,) [N·m].
        """
        return np.asarray(self.model.coriolis(self._state_obj))


def _probe(host: str, timeout: float) -> None:
    """One TCP connection to the FCI port: unreachable or refused → :class:`DeviceUnavailable`."""
    import socket

    try:
        with socket.create_connection((host, FCI_PORT), timeout=timeout):
            pass
    except ConnectionRefusedError as exc:
        raise DeviceUnavailable(
            f"franka://{host}: connection refused on port {FCI_PORT} (FCI not active, or no robot)"
        ) from exc
    except OSError as exc:  # timeout, no route, name resolution
        raise DeviceUnavailable(
            f"franka://{host}: unreachable (port {FCI_PORT}: {_one_line(exc)})"
        ) from exc


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text
