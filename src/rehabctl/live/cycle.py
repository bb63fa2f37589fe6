"""The body of one live-loop cycle in the loop's process: inputs → controller → recorder →
commands (:class:`Cycle`), and the recorder that writes each cycle's record row and, every
4th cycle, the page's snapshot (:class:`Recorder`).

Inputs: the hand set-point and the heartbeat (:data:`.layouts.SETPOINT`). No driving tab
(noticed in the next cycle), or a heartbeat older than ``LiveConfig.watchdog_timeout``, trips
the watchdog: a controlled stop, latched until Start. Commands from the UI are polled every 10
cycles. A device fault (latched by the controller) is recorded and makes the run *aborted*.
"""

from __future__ import annotations

import time

import numpy as np

from ..devices import DeviceState
from ..errors import ParameterError, RehabctlError
from .controller import CONSTRAINTS, HANDS, LiveController
from .layouts import HIST_BINS, RECORD, SETPOINT
from .poses import ModelPoses
from .probe import ThreadProbe, new_sample
from .shm import _Block

# fixed indices, made once (the cycle builds no slice per record)
_METRICS = slice(RECORD["deviation"].start, RECORD["force_tangential"].stop)
_PROXY = slice(RECORD["s"].start, RECORD["s_dot"].stop)
_SP_ID, _SP_X = SETPOINT["id"].start, SETPOINT["x"]
_SP_CONNECTED, _SP_HEARTBEAT = SETPOINT["connected"].start, SETPOINT["heartbeat"].start


def apply_command(lc: LiveController, cmd: tuple) -> tuple:
    """One UI command; returns the reply (``("ok", …)`` or ``("error", message)``).

    Args:
        lc: the controller.
        cmd: ``("set", name, value)``, ``("mode", mode, constraint)``, ``("path", dict)``,
            ``("hand", kind[, block, steps])``, ``("stop",)``, ``("start",)``,
            ``("recover",)`` or ``("refused",)`` (why the last switch was refused).

    Returns:
        The reply tuple.
    """
    kind = cmd[0]
    if kind == "set":
        return ("ok", "set", cmd[1], lc.set_parameter(cmd[1], cmd[2]))
    if kind == "mode":
        lc.request_mode(cmd[1], cmd[2])
        return ("ok", "mode", cmd[1], cmd[2])
    if kind == "refused":
        return ("ok", "refused", lc.refused)
    if kind == "path":
        from ..paths import Path

        lc.request_path(Path.from_dict(cmd[1]))
        return ("ok", "path")
    if kind == "hand":
        if cmd[1] == "patient":
            block = _Block(cmd[3] * 3, cmd[2], create=False)  # attach: no copy
            lc.set_hand("patient", block.buf.reshape(cmd[3], 3))
            lc._drive_block = block  # keep the mapping alive while it is used
        else:
            lc.set_hand(cmd[1])
        return ("ok", "hand", cmd[1])
    if kind == "stop":
        lc.stop()
        return ("ok", "stop")
    if kind == "start":
        if lc.device_fault:
            raise ParameterError("the robot has a fault: press Recover first")
        lc.start()
        return ("ok", "start")
    if kind == "recover":
        lc.recover()
        return ("ok", "recover")
    raise ParameterError(f"unknown command {kind!r}")


class Recorder:
    """Writes the cycle's record row into the ring and the snapshot into its seqlock.

    Args:
        lc: the controller.
        ring: the record ring (:class:`.shm.Ring`).
        snap: the snapshot seqlock and its layout.
        n_bodies: the displayed bodies.
    """

    def __init__(self, lc: LiveController, ring, snap, snap_layout, n_bodies: int) -> None:
        self.lc, self.ring, self.snap = lc, ring, snap
        self.S = snap_layout.slices
        self.poses = np.zeros((n_bodies, 7))
        self._poses_flat = self.poses.reshape(-1)  # a view: the snapshot's row order
        self.display = ModelPoses(lc.robot)

    def record(self, k: int, c: Cycle, t0: float) -> np.ndarray:
        """The record row of cycle ``k`` (its cost fields are filled by ``Cycle._finish``).

        Args:
            k: the cycle's index (from 0).
            c: the loop's state (period error, wake-up lateness, set-point id).
            t0: :func:`time.perf_counter` at the cycle's start [s].

        Returns:
            The row, the ring's slot for cycle ``k`` (published once its cost fields are filled).
        """
        lc, R = self.lc, RECORD.slices
        row = self.ring.slot(k)
        row[R["t"]] = k * lc.dt
        row[R["tick"]] = k
        row[R["mode"]] = int(lc.mode)
        row[R["constraint"]] = CONSTRAINTS.index(lc.constraint)
        row[R["hand"]] = HANDS.index(lc.hand)
        row[R["gamma"]] = lc.gamma_applied
        row[R["safety_mode"]] = int(lc.safety_mode)
        row[R["setpoint"]] = lc.setpoint
        row[R["hand_force"]] = lc.hand_force
        row[R["x"]] = lc.x_sensed
        row[R["x_dot"]] = lc.xd_sensed
        row[R["command"]] = lc.command[0]
        row[R["command_velocity"]] = lc.command[1]
        row[R["f_el"]] = lc.f_el
        row[R["force_sensed"]] = lc.f_sensed
        row[R["force_guarded"]] = lc.tau_guard
        row[_METRICS] = lc.metrics
        row[_PROXY] = lc.proxy
        row[R["period_error_ms"]] = c.err * 1e3
        row[R["wake_late_ms"]] = c.wake * 1e3
        row[R["events"]] = lc.filter.events.total
        row[R["setpoint_id"]] = c.sp_id
        row[R["wall"]] = t0  # perf_counter (CLOCK_MONOTONIC) at the cycle's start
        return row

    def snapshot(self, k: int, c: Cycle, q: np.ndarray) -> None:
        """The page's snapshot after cycle ``k``.

        Args:
            k: the cycle's index (from 0).
            c: the loop's state (timing statistics, aborted).
            q: the joint positions read in this cycle, shape (n,) [rad] (the displayed poses).
        """
        lc, S, sv = self.lc, self.S, self.snap.data
        self.snap.begin()
        sv[S["tick"]] = k
        sv[S["t_sim"]] = k * lc.dt
        sv[S["mode"]] = int(lc.mode)
        sv[S["constraint"]] = CONSTRAINTS.index(lc.constraint)
        sv[S["hand"]] = HANDS.index(lc.hand)
        sv[S["safety_mode"]] = int(lc.safety_mode)
        sv[S["stop_reason"]] = int(lc.filter.stop_reason)
        sv[S["user_stopped"]] = lc.user_stopped
        sv[S["watchdog"]] = lc.watchdog_tripped
        sv[S["pending"]] = lc.switching
        sv[S["refusals"]] = lc.refusals
        sv[S["gamma"]] = lc.gamma_applied
        sv[S["setpoint_id"]] = c.sp_id
        sv[S["setpoint"]] = lc.setpoint
        sv[S["x"]] = lc.x_sensed
        sv[S["command"]] = lc.command[0]
        sv[S["reference"]] = lc.reference
        sv[S["hand_force"]] = lc.hand_force
        sv[S["force_sensed"]] = lc.f_sensed
        sv[S["metrics"]] = lc.metrics
        sv[S["proxy"]] = lc.proxy
        sv[S["events"]] = lc.filter.events.total
        sv[S["faults"]] = int(lc.device.faults)
        sv[S["device_state"]] = int(lc.device.state)
        sv[S["aborted"]] = c.aborted
        sv[S["patient_done"]] = lc.patient_done
        sv[S["n_periods"]] = c.n_periods
        sv[S["max_error"]] = c.max_err
        sv[S["missed"]] = c.clock.missed
        sv[S["busy_max"]] = c.busy_max
        sv[S["heartbeat_age_max"]] = c.hb_max
        sv[S["last_stop_cycles"]] = lc.last_stop_cycles
        self.display.update(q, self.poses)
        sv[S["poses"]] = self._poses_flat
        sv[S["t_pub"]] = time.perf_counter()
        self.snap.write()


class Cycle:
    """The loop's state and one cycle (module doc).

    Args:
        lc: the controller (its device started).
        clock: a :mod:`.scheduler` clock.
        setpoint: the set-point seqlock.
        recorder: the :class:`Recorder`.
        hist: the period-error histogram (µs bins).
        conn: the command pipe.
        timeout: the watchdog's heartbeat timeout [s].
    """

    def __init__(self, lc, clock, setpoint, recorder, hist, conn, timeout: float) -> None:
        self.lc, self.clock, self.sp, self.rec = lc, clock, setpoint, recorder
        self.hist, self.conn, self.timeout = hist, conn, timeout
        self.spbuf = np.zeros(SETPOINT.size)
        # the UI's set-point ids start at 1: a block it has not written yet (id 0, zeros) is
        # no set-point (taken as one, the hand's coupling pulled at the origin with 60 N)
        self.sp_id = 0.0
        self.k = 0
        self.t_prev = 0.0
        self.n_periods, self.max_err, self.busy_max, self.hb_max = 0, 0.0, 0.0, 0.0
        self.err = self.wake = 0.0
        self.shutdown, self.shutdown_deadline = False, 0.0
        self.aborted = False
        self.probe = ThreadProbe()
        self.p0, self.p1, self.p_end = new_sample(), new_sample(), new_sample()
        self.probe.sample(self.p_end)

    def _period(self, t0: float) -> None:
        self.period = t0 - self.t_prev if self.k else 0.0
        if self.k:
            self.err = err = abs(t0 - self.t_prev - self.lc.dt)
            self.hist[min(int(err * 1e6), HIST_BINS - 1)] += 1.0
            self.n_periods += 1
            self.max_err = max(self.max_err, err)
        self.t_prev = t0

    def _inputs(self, t0: float) -> None:
        got = self.sp.read(self.spbuf)
        if got is None:
            return
        lc = self.lc
        if got[_SP_ID] != self.sp_id:
            self.sp_id = got[_SP_ID]
            lc.setpoint[:] = got[_SP_X]
        connected = got[_SP_CONNECTED] > 0.5
        age = t0 - got[_SP_HEARTBEAT]
        if connected and age > self.hb_max:
            self.hb_max = age
        if not (connected and age <= self.timeout) and not lc.watchdog_tripped:
            lc.trip_watchdog()

    def _commands(self, t0: float) -> None:
        conn = self.conn
        if self.k % 10 or not conn.poll():
            return
        cmd = conn.recv()
        if cmd[0] == "shutdown":
            self.lc.stop()
            self.shutdown, self.shutdown_deadline = True, t0 + 5.0
        elif cmd[0] == "reset_timing":  # the loop is the only writer: no lost reset
            self.hist[:] = 0.0
            self.max_err, self.clock.missed, self.busy_max, self.hb_max = 0.0, 0, 0.0, 0.0
            conn.send(("ok", "reset_timing", self.k))
        else:
            try:
                conn.send(apply_command(self.lc, cmd))
            except (RehabctlError, ValueError, TypeError) as exc:
                conn.send(("error", str(exc)))

    def run_once(self) -> bool:
        """One cycle: wait (own clock only), inputs, tick, record, snapshot, commands.

        Returns:
            False when the loop ends (shut down and at rest, or past the shutdown deadline).
        """
        lc, k = self.lc, self.k
        self.wake = self.clock.wait()
        t0 = time.perf_counter()
        self.probe.sample(self.p0)
        self._period(t0)
        self._inputs(t0)
        lc.tick()
        if lc.device_fault:
            self.aborted = True
        row = self.rec.record(k, self, t0)
        if k % 4 == 0:  # 250 Hz; the display runs at ≤ 60 Hz
            self.rec.snapshot(k, self, lc.q)
        self._commands(t0)
        self._finish(row, k, t0)
        if self.shutdown and (lc.filter.mode == 2 or t0 > self.shutdown_deadline):
            return False
        self.k += 1
        self.clock.advance(self.period)
        return True

    def _finish(self, row, k: int, t0: float) -> float:
        """The cycle's cost (all of it: step, record, snapshot, commands) and what the OS did."""
        p0, p1 = self.p0, self.p1
        R = RECORD.slices
        self.probe.sample(p1)
        busy = time.perf_counter() - t0
        row[R["busy_ms"]] = busy * 1e3
        row[R["cpu_ms"]] = (p1[0] - p0[0]) * 1e3
        row[R["faults"]] = p1[1] - p0[1]
        row[R["switches"]] = p1[2] - p0[2]
        row[R["run_delay_ms"]] = (p1[3] - self.p_end[3]) * 1e3
        self.p_end[:] = p1
        self.rec.ring.publish(k + 1)
        self.busy_max = max(self.busy_max, busy)
        return busy

    def farewell(self) -> dict:
        """The loop's last word: its safety mode, cycle count, device state and faults.

        Returns:
            ``mode`` (the filter's safety mode), ``ticks``, ``aborted``, ``device_state`` (its
            name) and ``device_faults`` (the fault bits).
        """
        lc = self.lc
        return {
            "mode": int(lc.filter.mode),
            "ticks": self.k,
            "aborted": self.aborted,
            "device_state": DeviceState(lc.device.state).name,
            "device_faults": int(lc.device.faults),
        }
