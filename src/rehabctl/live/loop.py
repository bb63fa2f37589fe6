"""The 1 kHz loop in its own process, and its handle in the UI process.

Why a process: the UI (viser's asyncio server, the plots, the recorder) runs Python code
whenever the browser talks to it. In one process those threads share the interpreter lock with
the loop, and a thread holding it delays the loop by up to the interpreter's switch interval
(5 ms by default) — measured overruns of several ms. In its own process the loop shares
nothing but memory (:mod:`.shm`): it *reads* the latest hand set-point and heartbeat, *writes*
a snapshot, a per-cycle record and timing statistics, and polls a pipe for commands every
10 cycles. It never waits on the UI.

Timing: absolute deadlines t_k = t_0 + k·Δt; the loop sleeps until ~0.2 ms before t_k and
spins the rest (``time.sleep`` alone wakes up 50–100 µs late and jitters); on Linux it asks for
``SCHED_FIFO`` priority, a 1 ns timer slack and locked memory when allowed
(:func:`rehabctl.live.rt.make_realtime`). The cyclic garbage collector is
disabled after set-up (the cycle allocates only small acyclic arrays, freed by reference
counting). Each cycle's period error |(t_k − t_{k−1}) − Δt| goes into a 1 µs histogram; a
cycle that starts more than one period late is counted as *missed* and the schedule re-anchored
(the simulation then runs slower than real time for that moment — never faster). Each
record also says what the cycle cost (``busy_ms``: all of it) and what the operating system did
meanwhile (:mod:`.probe`: CPU time, page faults, context switches, run delay, how late the
sleep returned), so that a late period can be traced to its cause.

Watchdog: the UI process writes a heartbeat every 20 ms while a driving browser tab is
connected and clears ``connected`` when it disconnects. No driver (noticed in the next cycle),
or a heartbeat older than ``LiveConfig.watchdog_timeout`` (1 s: a stalled UI process — the
garbage collector of a large Python process alone was measured to pause it for 0.67 s), starts
a controlled stop (latched until Start).
"""

from __future__ import annotations

import gc
import multiprocessing as mp
import signal
import threading
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError, RehabctlError
from .controller import CONSTRAINTS, HANDS, LiveConfig, LiveController, LiveMode
from .probe import ThreadProbe, new_sample
from .rt import make_realtime
from .shm import Ring, SeqLock, _Block

HIST_BINS = 5001  # |period error| in µs, 0 … 5000 (the last bin: ≥ 5 ms)
RING_ROWS = 16384  # 16 s of records at 1 kHz
HEARTBEAT_PERIOD = 0.02  # s, the UI's heartbeat


class Layout:
    """Named slices of a float64 vector."""

    def __init__(self, fields: list[tuple[str, int]]) -> None:
        self.slices: dict[str, slice] = {}
        off = 0
        for name, size in fields:
            self.slices[name] = slice(off, off + size)
            off += size
        self.size = off
        self.names = [n for n, _ in fields]

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]


SETPOINT = Layout([("id", 1), ("t_sent", 1), ("x", 3), ("heartbeat", 1), ("connected", 1)])

RECORD = Layout(
    [
        ("t", 1),
        ("tick", 1),
        ("mode", 1),
        ("constraint", 1),
        ("hand", 1),
        ("gamma", 1),
        ("safety_mode", 1),
        ("setpoint", 3),
        ("hand_force", 3),
        ("x", 3),
        ("x_dot", 3),
        ("command", 3),
        ("command_velocity", 3),
        ("force_sensed", 3),
        ("force_guarded", 3),
        ("deviation", 1),
        ("force_normal", 1),
        ("force_tangential", 1),
        ("s", 1),
        ("s_dot", 1),
        ("period_error_ms", 1),
        ("busy_ms", 1),
        ("wake_late_ms", 1),
        ("cpu_ms", 1),
        ("faults", 1),
        ("switches", 1),
        ("run_delay_ms", 1),
        ("events", 1),
        ("setpoint_id", 1),
        ("wall", 1),
        ("f_el", 3),  # the fixture's band force F_el (exercise mode; the robot renders −F_el)
    ]
)

#: Parquet column names of a record row (vectors as name_1, name_2, name_3)
RECORD_COLUMNS = [
    n if RECORD[n].stop - RECORD[n].start == 1 else f"{n}_{i + 1}"
    for n in RECORD.names
    for i in range(RECORD[n].stop - RECORD[n].start)
]


def snapshot_layout(n_bodies: int) -> Layout:
    return Layout(
        [
            ("tick", 1),
            ("t_sim", 1),
            ("t_pub", 1),
            ("mode", 1),
            ("constraint", 1),
            ("hand", 1),
            ("safety_mode", 1),
            ("stop_reason", 1),
            ("user_stopped", 1),
            ("watchdog", 1),
            ("pending", 1),
            ("gamma", 1),
            ("setpoint_id", 1),
            ("setpoint", 3),
            ("x", 3),
            ("command", 3),
            ("reference", 3),
            ("hand_force", 3),
            ("force_sensed", 3),
            ("metrics", 3),
            ("proxy", 2),
            ("events", 1),
            ("faults", 1),
            ("patient_done", 1),
            ("n_periods", 1),
            ("max_error", 1),
            ("missed", 1),
            ("busy_max", 1),
            ("heartbeat_age_max", 1),
            ("last_stop_cycles", 1),
            ("poses", 7 * n_bodies),
        ]
    )


@dataclass(frozen=True)
class Names:
    """Shared-memory block names handed to the loop process."""

    snapshot: str
    setpoint: str
    ring: str
    hist: str
    n_bodies: int


# ----------------------------------------------------------------------------- loop process
def _apply(lc: LiveController, cmd: tuple) -> tuple:
    """One UI command; returns the reply (``("ok", …)`` or ``("error", message)``)."""
    kind = cmd[0]
    if kind == "set":
        return ("ok", "set", cmd[1], lc.set_parameter(cmd[1], cmd[2]))
    if kind == "mode":
        lc.request_mode(cmd[1], cmd[2])
        return ("ok", "mode", cmd[1], cmd[2])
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
        lc.start()
        return ("ok", "start")
    raise ParameterError(f"unknown command {kind!r}")


def run_loop(robot: str, names: Names, conn, realtime: bool, cfg: LiveConfig) -> None:
    """The loop process's main function (module doc)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the UI's: it sends "shutdown"
    from ..devices import make_device

    try:
        device = make_device(robot)
        lc = LiveController(device, cfg)
    except Exception as exc:  # report, do not hang the UI
        conn.send(("failed", f"{type(exc).__name__}: {exc}"))
        return
    snap_l = snapshot_layout(names.n_bodies)
    snap = SeqLock(snap_l.size, names.snapshot)
    sp = SeqLock(SETPOINT.size, names.setpoint)
    ring = Ring(RECORD.size, RING_ROWS, names.ring)
    hist_block = _Block(HIST_BINS, names.hist, create=False)  # keep it referenced
    hist = hist_block.buf
    granted = make_realtime(50 if realtime else None, lock_memory=realtime)
    scheduler = granted["scheduler"]
    conn.send(
        (
            "ready",
            {
                "center": lc.center.tolist(),
                "home_grip": lc.home_grip.tolist(),
                "path": lc.path.to_dict(),
                "describe": lc.describe(),
                "scheduler": scheduler,
                "realtime": granted,
                "stop_cycles": lc.safety_config.stop_cycles,
            },
        )
    )
    gc.collect()
    gc.freeze()
    gc.disable()
    dt = lc.dt
    sv = snap.data
    S = snap_l.slices
    R = RECORD.slices
    spbuf = np.zeros(SETPOINT.size)
    poses = np.zeros((names.n_bodies, 7))
    sp_id = -1.0
    perf = time.perf_counter
    t_next = perf() + dt
    t_prev = 0.0
    k = 0
    n_periods = 0
    max_err = 0.0
    missed = 0
    busy_max = 0.0
    hb_max = 0.0
    err = 0.0
    shutdown = False
    shutdown_deadline = 0.0
    timeout = cfg.watchdog_timeout
    probe = ThreadProbe()
    p0, p1, p_end = new_sample(), new_sample(), new_sample()
    probe.sample(p_end)
    wake = 0.0
    while True:
        rem = t_next - perf()
        if rem > 3e-4:
            time.sleep(rem - 2e-4)
            wake = perf() - (t_next - 2e-4)  # how late the sleep returned
        else:
            wake = 0.0
        while perf() < t_next:
            pass
        t0 = perf()
        probe.sample(p0)
        if k:
            err = abs(t0 - t_prev - dt)
            hist[min(int(err * 1e6), HIST_BINS - 1)] += 1.0
            n_periods += 1
            if err > max_err:
                max_err = err
        t_prev = t0
        # inputs: hand set-point and heartbeat
        got = sp.read(spbuf)
        if got is not None:
            if got[SETPOINT["id"]][0] != sp_id:
                sp_id = got[SETPOINT["id"]][0]
                lc.setpoint[:] = got[SETPOINT["x"]]
            connected = got[SETPOINT["connected"]][0] > 0.5
            age = t0 - got[SETPOINT["heartbeat"]][0]
            if connected and age > hb_max:
                hb_max = age
            alive = connected and age <= timeout
            if not alive and not lc.watchdog_tripped:
                lc.trip_watchdog()
        lc.tick()
        # record
        row = ring.slot(k)
        row[R["t"]] = k * dt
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
        row[R["deviation"].start : R["force_tangential"].stop] = lc.metrics
        row[R["s"].start : R["s_dot"].stop] = lc.proxy
        row[R["period_error_ms"]] = err * 1e3
        row[R["wake_late_ms"]] = wake * 1e3
        row[R["events"]] = lc.filter.events.total
        row[R["setpoint_id"]] = sp_id
        row[R["wall"]] = t0  # perf_counter (CLOCK_MONOTONIC) at the cycle's start
        # snapshot (every 4th cycle: 250 Hz, the display runs at ≤ 60 Hz)
        if k % 4 == 0:
            snap.begin()
            sv[S["tick"]] = k
            sv[S["t_sim"]] = k * dt
            sv[S["mode"]] = int(lc.mode)
            sv[S["constraint"]] = CONSTRAINTS.index(lc.constraint)
            sv[S["hand"]] = HANDS.index(lc.hand)
            sv[S["safety_mode"]] = int(lc.safety_mode)
            sv[S["stop_reason"]] = int(lc.filter.stop_reason)
            sv[S["user_stopped"]] = lc.user_stopped
            sv[S["watchdog"]] = lc.watchdog_tripped
            sv[S["pending"]] = lc._pending is not None
            sv[S["gamma"]] = lc.gamma_applied
            sv[S["setpoint_id"]] = sp_id
            sv[S["setpoint"]] = lc.setpoint
            sv[S["x"]] = lc.device.grip[0]
            sv[S["command"]] = lc.command[0]
            sv[S["reference"]] = lc.reference
            sv[S["hand_force"]] = lc.hand_force
            sv[S["force_sensed"]] = lc.f_sensed
            sv[S["metrics"]] = lc.metrics
            sv[S["proxy"]] = lc.proxy
            sv[S["events"]] = lc.filter.events.total
            sv[S["faults"]] = int(lc.device.faults)
            sv[S["patient_done"]] = lc.patient_done
            sv[S["n_periods"]] = n_periods
            sv[S["max_error"]] = max_err
            sv[S["missed"]] = missed
            sv[S["busy_max"]] = busy_max
            sv[S["heartbeat_age_max"]] = hb_max
            sv[S["last_stop_cycles"]] = lc.last_stop_cycles
            lc.device.body_poses(poses)
            sv[S["poses"]] = poses.ravel()
            sv[S["t_pub"]] = perf()
            snap.write()
        # commands (every 10th cycle)
        if k % 10 == 0 and conn.poll():
            cmd = conn.recv()
            if cmd[0] == "shutdown":
                lc.stop()
                shutdown, shutdown_deadline = True, t0 + 5.0
            elif cmd[0] == "reset_timing":  # the loop is the only writer: no lost reset
                hist[:] = 0.0
                max_err, missed, busy_max, hb_max = 0.0, 0, 0.0, 0.0
                conn.send(("ok", "reset_timing", k))
            else:
                try:
                    conn.send(_apply(lc, cmd))
                except (RehabctlError, ValueError, TypeError) as exc:
                    conn.send(("error", str(exc)))
        # the cycle's cost (all of it: step, record, snapshot, commands) and what the OS did
        probe.sample(p1)
        busy = perf() - t0
        row[R["busy_ms"]] = busy * 1e3
        row[R["cpu_ms"]] = (p1[0] - p0[0]) * 1e3
        row[R["faults"]] = p1[1] - p0[1]
        row[R["switches"]] = p1[2] - p0[2]
        row[R["run_delay_ms"]] = (p1[3] - p_end[3]) * 1e3
        p_end[:] = p1
        ring.publish(k + 1)
        if busy > busy_max:
            busy_max = busy
        if shutdown and (lc.filter.mode == 2 or t0 > shutdown_deadline):
            break
        k += 1
        t_next += dt
        if perf() > t_next + dt:  # more than a period behind: count it and re-anchor
            missed += 1
            t_next = perf() + dt
    conn.send(("bye", {"mode": int(lc.filter.mode), "ticks": k}))
    gc.enable()


# ----------------------------------------------------------------------------- UI side
class LoopProcess:
    """Starts the loop process and talks to it (set-point, heartbeat, commands, snapshot,
    records, timing) from the UI process.

    Args:
        robot: ``"panda"``, ``"ur10"`` or ``"point"``.
        realtime: ask for SCHED_FIFO in the loop process.
        cfg: fixed choices.
    """

    def __init__(self, robot: str, realtime: bool = True, cfg: LiveConfig | None = None) -> None:
        from ..devices import ROBOTS, MujocoDevice, make_robot

        if robot not in ROBOTS:
            raise ParameterError(f"'robot' must be one of {', '.join(ROBOTS)}, got {robot!r}")
        self.robot_name = robot
        self.cfg = cfg or LiveConfig()
        self.robot = make_robot(robot)  # the UI's own copy (meshes, body order)
        self.display_bodies = MujocoDevice(self.robot).display_bodies
        nb = len(self.display_bodies)
        self.snapshot_layout = snapshot_layout(nb)
        self.snap = SeqLock(self.snapshot_layout.size, create=True)
        self.setpoint = SeqLock(SETPOINT.size, create=True)
        self.ring = Ring(RECORD.size, RING_ROWS, create=True)
        self._hist = _Block(HIST_BINS, None, create=True)
        self.names = Names(self.snap.name, self.setpoint.name, self.ring.name, self._hist.name, nb)
        self._sp = np.zeros(SETPOINT.size)
        self._sp_id = 0
        self._lock = threading.Lock()
        self._pipe_lock = threading.Lock()
        self._replies: list[tuple] = []
        self._connected = False
        self.final_rows = np.zeros((0, RECORD.size))
        self.final_snapshot: dict[str, NDArray] | None = None
        self.final_timing: dict | None = None
        ctx = mp.get_context("spawn")  # never fork a process with the UI's threads
        self._conn, child = ctx.Pipe()
        self.process = ctx.Process(
            target=run_loop,
            args=(robot, self.names, child, realtime, self.cfg),
            name="rehabctl-live-loop",
            daemon=True,
        )
        self.process.start()
        t_end = time.monotonic() + 120.0
        while not self._conn.poll(0.1):
            if not self.process.is_alive() or time.monotonic() > t_end:
                self.close()
                raise RehabctlError("the loop process did not start (it exited or took > 120 s)")
        msg = self._conn.recv()
        if msg[0] != "ready":
            self.close()
            raise RehabctlError(f"the loop process failed: {msg[1]}")
        self.info = msg[1]
        self.center = np.array(self.info["center"])
        self.home_grip = np.array(self.info["home_grip"])
        self.set_hand_target(self.home_grip)
        self._hb_stop = threading.Event()
        self._hb = threading.Thread(target=self._heartbeat, name="live-heartbeat", daemon=True)
        self._hb.start()
        gc.freeze()  # what exists now is long-lived: later collections skip it (short pauses)

    # set-point and heartbeat
    def _write_setpoint(self) -> None:
        with self._lock:
            self.setpoint.write(self._sp)

    def set_hand_target(self, x: NDArray) -> int:
        """New hand set-point (world frame, m); returns its id (echoed in the snapshot)."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (3,) or not np.all(np.isfinite(x)):
            raise ParameterError(f"'hand target' must be 3 finite numbers, got {x!r}")
        with self._lock:
            self._sp_id += 1
            self._sp[SETPOINT["id"]] = self._sp_id
            self._sp[SETPOINT["t_sent"]] = time.perf_counter()
            self._sp[SETPOINT["x"]] = x
            self._sp[SETPOINT["heartbeat"]] = time.perf_counter()
            self.setpoint.write(self._sp)
            return self._sp_id

    def set_connected(self, connected: bool) -> None:
        """A driving client is (not) connected; ``False`` trips the watchdog at once."""
        self._connected = bool(connected)
        with self._lock:
            self._sp[SETPOINT["connected"]] = 1.0 if connected else 0.0
            self._sp[SETPOINT["heartbeat"]] = time.perf_counter()
            self.setpoint.write(self._sp)

    def _heartbeat(self) -> None:
        while not self._hb_stop.wait(HEARTBEAT_PERIOD):
            with self._lock:
                self._sp[SETPOINT["heartbeat"]] = time.perf_counter()
                self.setpoint.write(self._sp)

    def pause_heartbeat(self) -> None:
        """Stop the heartbeat thread (tests of the stale-input watchdog)."""
        self._hb_stop.set()

    # commands
    def send(self, *cmd, timeout: float = 5.0) -> tuple:
        """Send a command and wait for its reply (``("ok", …)`` or ``("error", message)``)."""
        with self._pipe_lock:  # not the set-point lock: the heartbeat goes on meanwhile
            self._conn.send(cmd)
            if not self._conn.poll(timeout):
                return ("error", f"no reply from the loop to {cmd[0]!r} within {timeout} s")
            return self._conn.recv()

    # reading
    def snapshot(self) -> dict[str, NDArray] | None:
        v = self.snap.read()
        if v is None:
            return None
        return {n: v[s].copy() for n, s in self.snapshot_layout.slices.items()}

    def timing(self) -> dict:
        """Period error percentiles [ms] from the histogram, counts, max."""
        from .floor import timing_from_histogram

        out = timing_from_histogram(self._hist.buf.copy())
        snap = self.snapshot() or {}
        if snap:
            out["max_ms"] = float(snap["max_error"][0]) * 1e3
            out["missed"] = int(snap["missed"][0])
            out["busy_max_ms"] = float(snap["busy_max"][0]) * 1e3
            out["heartbeat_age_max_ms"] = float(snap["heartbeat_age_max"][0]) * 1e3
        return out

    def reset_timing(self) -> int:
        """Start the timing statistics afresh (histogram and maxima); returns the loop's
        cycle count k at the reset (the statistics count the periods of cycles k + 1 on)."""
        reply = self.send("reset_timing")
        if reply[0] != "ok":
            raise RehabctlError(f"the loop did not reset its timing: {reply[1]}")
        return int(reply[2])

    def drain(self) -> NDArray:
        """New record rows since the last call (see :data:`RECORD`)."""
        return self.ring.drain()

    def close(self, timeout: float = 10.0) -> dict | None:
        """Controlled stop, then end the loop process and free the shared memory.

        The rows not drained yet stay in ``final_rows``; when the loop ended on its own
        ("bye"), its last snapshot and :meth:`timing` stay in ``final_snapshot`` and
        ``final_timing``.

        Returns:
            The loop's farewell (its mode and last cycle count ``ticks``), or None.
        """
        bye = None
        if getattr(self, "_hb_stop", None) is not None:
            self._hb_stop.set()
        if self.process.is_alive():
            try:
                with self._pipe_lock:
                    self._conn.send(("shutdown",))
                    t_end = time.monotonic() + timeout
                    while time.monotonic() < t_end and self._conn.poll(
                        max(0.0, t_end - time.monotonic())
                    ):
                        msg = self._conn.recv()
                        if msg[0] == "bye":
                            bye = msg[1]
                            break
            except (BrokenPipeError, EOFError, OSError):
                pass
            self.process.join(timeout)
            if self.process.is_alive():
                self.process.terminate()
                self.process.join(2.0)
        self.final_rows = self.ring.drain() if self.ring.buf.size else np.zeros((0, RECORD.size))
        if bye is not None:  # the loop has ended: its last snapshot and statistics are final
            self.final_snapshot, self.final_timing = self.snapshot(), self.timing()
        for blk in (self.snap, self.setpoint, self.ring, self._hist):
            try:
                blk.close()
            except (FileNotFoundError, BufferError):
                pass
        return bye


__all__ = ["RECORD", "RECORD_COLUMNS", "LiveMode", "LoopProcess", "run_loop"]
