"""The 1 kHz loop in its own process, and its handle in the UI process.

Why a process: the UI (viser's asyncio server, the plots, the recorder) runs Python code
whenever the browser talks to it. In one process those threads share the interpreter lock with
the loop, and a thread holding it delays the loop by up to the interpreter's switch interval
(5 ms by default) — measured overruns of several ms. In its own process the loop shares
nothing but memory (:mod:`.shm`): it *reads* the latest hand set-point and heartbeat, *writes*
a snapshot, a per-cycle record and timing statistics, and polls a pipe for commands every
10 cycles. It never waits on the UI.

The process is split by purpose: :mod:`.scheduler` paces it, :mod:`.cycle` is the body of one
cycle and its recorder (record rows, snapshots), :mod:`.layouts` the shared memory's fields.

Timing: on a robot (``franka://``), the robot's clock paces the loop: ``read()`` blocks until
the robot's next state, and the loop reads, computes and writes, without sleeping or spinning
(:class:`.scheduler.RobotClock`). On a simulated device, absolute deadlines t_k = t_0 + k·Δt:
the loop sleeps until ~0.2 ms before t_k and spins the rest (``time.sleep`` alone wakes up
50–100 µs late and jitters; :class:`.scheduler.DeadlineScheduler`). On Linux it asks for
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

Faults: a device fault (a libfranka error or reflex, a lost connection, a late cycle, a robot
that stops answering) stops the controller as well (the device has already stopped
commanding); the run is marked *aborted* (snapshot, farewell, metrics.json) with everything
recorded so far kept. Only the UI's Recover (the ``recover`` command) clears it.
"""

from __future__ import annotations

import gc
import multiprocessing as mp
import signal
import threading
import time

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError, RehabctlError
from .controller import LiveConfig, LiveController, LiveMode
from .cycle import Cycle, Recorder
from .layouts import (
    HEARTBEAT_PERIOD,
    HIST_BINS,
    RECORD,
    RECORD_COLUMNS,
    RING_ROWS,
    SETPOINT,
    Names,
    snapshot_layout,
)
from .rt import make_realtime
from .shm import Ring, SeqLock, _Block

WRENCH_SOURCES = ("simulated", "estimate", "sensor")


def check_hand(url: str, hand: str, sensor: str | None = None) -> None:
    """The wrench source of a live run on the device ``url``, checked before anything starts:
    the one check of ``rehabctl live``, ``rehabctl study run --live``, :func:`open_live_device`
    and :class:`LoopProcess` (its messages name the command line's options).

    Args:
        url: the device URL (``sim:…``, ``franka://HOST``, …).
        hand: one of :data:`WRENCH_SOURCES`.
        sensor: the F/T sensor's address, with ``hand="sensor"`` only.

    Raises:
        ParameterError: an unknown source; a ``sim:`` device with another than the simulated
            hand; ``sensor`` without an address, or an address with another source (it would
            be ignored).
    """
    if hand not in WRENCH_SOURCES:
        raise ParameterError(f"'--hand' must be one of {', '.join(WRENCH_SOURCES)}, got {hand!r}")
    if url.startswith("sim:") and hand != "simulated":
        raise ParameterError(f"'--hand' {hand}: a sim: device has the simulated hand only")
    if hand == "sensor" and not sensor:
        raise ParameterError("'--sensor' is needed with '--hand sensor'")
    if sensor and hand != "sensor":
        raise ParameterError(
            f"'--sensor' is read with '--hand sensor' only, not with '--hand {hand}': "
            "add --hand sensor, or leave --sensor out"
        )


def device_url(device: str) -> str:
    """A device URL; a bare simulated robot name (``panda``, the ``--robot`` alias) means
    ``sim:NAME``.

    Args:
        device: a device URL (``sim:panda``, ``franka://HOST``, …) or a robot name.

    Returns:
        The URL (checked: :func:`rehabctl.devices.parse_device_url`).
    """
    from ..devices import ROBOTS, parse_device_url

    url = f"sim:{device}" if device in ROBOTS else device
    parse_device_url(url)
    return url


def open_live_device(url: str, hand: str = "simulated", sensor: str | None = None):
    """The device of a live run and its simulated hand (None when a person acts).

    Args:
        url: the device URL.
        hand: where the handle's wrench comes from on a robot: ``simulated`` (the simulated
            hand, for a simulated robot such as franka-sim: :class:`.environment.HandWrench`,
            with franka-sim's flange correction), ``estimate`` (the robot's own estimate) or
            ``sensor`` (an ATI Net F/T sensor at ``sensor``). A ``sim:`` device always has the
            simulated hand.
        sensor: the F/T sensor's address (``hand="sensor"``).

    Returns:
        (device, hand or None); nothing is started.
    """
    from ..devices import open_device, parse_device_url
    from .environment import Hand, HandPort, HandWrench

    scheme, _ = parse_device_url(url)
    check_hand(url, hand, sensor)
    if scheme == "sim":
        h = Hand()
        return HandPort(open_device(url), h), h
    if hand == "simulated":
        from ..devices.franka_sim import FrankaSim
        from .controller import controller_robot

        h = Hand()
        robot = controller_robot("franka")
        m = robot.model
        mass = float(m.body_subtreemass[m.body(robot.handle_body).id])
        src = HandWrench(h, robot, mass)
        return open_device(url, wrench=src, **FrankaSim.device_options()), h
    if hand == "sensor":
        from ..devices.ati import NetFTSensor

        return open_device(url, wrench=NetFTSensor(sensor)), None
    return open_device(url), None


# ----------------------------------------------------------------------------- loop process
def run_loop(
    device: str,
    names: Names,
    conn,
    realtime: bool,
    cfg: LiveConfig,
    hand: str = "simulated",
    sensor: str | None = None,
) -> None:
    """The loop process's main function (module doc).

    Args:
        device: the device URL.
        names: the shared-memory blocks.
        conn: the command pipe.
        realtime: ask for SCHED_FIFO.
        cfg: fixed choices.
        hand: the wrench source (:func:`open_live_device`).
        sensor: the F/T sensor's address (``hand="sensor"``).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the UI's: it sends "shutdown"
    from .scheduler import DeadlineScheduler, RobotClock

    try:
        dev, h = open_live_device(device, hand, sensor)
        lc = LiveController(dev, cfg, hand=h, start=False)
    except Exception as exc:  # report, do not hang the UI
        conn.send(("failed", f"{type(exc).__name__}: {exc}"))
        return
    snap_l = snapshot_layout(names.n_bodies)
    snap = SeqLock(snap_l.size, names.snapshot)
    sp = SeqLock(SETPOINT.size, names.setpoint)
    ring = Ring(RECORD.size, RING_ROWS, names.ring)
    hist_block = _Block(HIST_BINS, names.hist, create=False)  # keep it referenced
    granted = make_realtime(50 if realtime else None, lock_memory=realtime)
    paced = not device.startswith("sim:")
    clock = (RobotClock if paced else DeadlineScheduler)(lc.dt)
    info = {
        "center": lc.center.tolist(),
        "home_grip": lc.home_grip.tolist(),
        "path": lc.path.to_dict(),
        "describe": lc.describe(),
        "scheduler": granted["scheduler"],
        "realtime": granted,
        "stop_cycles": lc.safety_config.stop_cycles,
        "clock": "the robot's" if paced else "the loop's deadlines",
        # a robot moves to an exercise's start: the page checks the start is in reach first
        "grip_rotation": None if lc.R0 is None or not lc.on_robot else lc.R0.tolist(),
    }
    gc.collect()
    gc.freeze()
    gc.disable()
    rec = Recorder(lc, ring, snap, snap_l, names.n_bodies)
    cycle = Cycle(lc, clock, sp, rec, hist_block.buf, conn, cfg.watchdog_timeout)
    try:
        lc.reset()  # started now: a robot wants a command every cycle from here on
    except Exception as exc:
        conn.send(("failed", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", info))
    if not paced:
        clock.t_next = time.perf_counter() + lc.dt
    try:
        while cycle.run_once():
            pass
    finally:
        lc.device.close()
    conn.send(("bye", cycle.farewell()))
    gc.enable()


# ----------------------------------------------------------------------------- UI side
class LoopProcess:
    """Starts the loop process and talks to it (set-point, heartbeat, commands, snapshot,
    records, timing) from the UI process.

    Args:
        device: a device URL (``sim:panda``, ``franka://HOST``, …) or a simulated robot's name
            (``panda``: ``sim:panda``).
        realtime: ask for SCHED_FIFO in the loop process.
        cfg: fixed choices.
        hand: the wrench source on a robot (:func:`open_live_device`).
        sensor: the F/T sensor's address (``hand="sensor"``).
    """

    def __init__(
        self,
        device: str,
        realtime: bool = True,
        cfg: LiveConfig | None = None,
        hand: str = "simulated",
        sensor: str | None = None,
    ) -> None:
        from ..devices import parse_device_url
        from .controller import controller_robot
        from .poses import display_bodies

        self.url = device_url(device)
        check_hand(self.url, hand, sensor)  # here too: before the loop process is spawned
        scheme, target = parse_device_url(self.url)
        self.robot_name = target if scheme == "sim" else scheme
        self.hand_source = hand
        self.cfg = cfg or LiveConfig()
        self.robot = controller_robot(self.robot_name)  # the UI's own copy (meshes, bodies)
        self.display_bodies = display_bodies(self.robot.model)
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
            args=(self.url, self.names, child, realtime, self.cfg, hand, sensor),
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
    def set_hand_target(self, x: NDArray) -> int:
        """New hand set-point.

        Args:
            x: the hand's target, world frame [m].

        Returns:
            The set-point's id (echoed in the snapshot).

        Raises:
            ParameterError: ``x`` is not 3 finite numbers.
        """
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
        """A driving client is (not) connected; ``False`` trips the watchdog at once.

        Args:
            connected: whether a driving client is connected.
        """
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
        """Send a command and wait for its reply.

        Args:
            cmd: the command (:func:`rehabctl.live.cycle.apply_command`).
            timeout: how long to wait for the reply [s].

        Returns:
            The reply: ``("ok", …)`` or ``("error", message)`` (also when none came in time).
        """
        with self._pipe_lock:  # not the set-point lock: the heartbeat goes on meanwhile
            self._conn.send(cmd)
            if not self._conn.poll(timeout):
                return ("error", f"no reply from the loop to {cmd[0]!r} within {timeout} s")
            return self._conn.recv()

    # reading
    def snapshot(self) -> dict[str, NDArray] | None:
        """The loop's latest snapshot (:func:`rehabctl.live.layouts.snapshot_layout`).

        Returns:
            A copy of each field by name, or None before the first snapshot.
        """
        v = self.snap.read()
        if v is None:
            return None
        return {n: v[s].copy() for n, s in self.snapshot_layout.slices.items()}

    def timing(self) -> dict:
        """Period error percentiles [ms] from the histogram, counts, max.

        Returns:
            The keys of :func:`rehabctl.live.floor.timing_from_histogram`, plus ``max_ms``,
            ``missed``, ``busy_max_ms`` and ``heartbeat_age_max_ms`` once a snapshot exists.
        """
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
        """Start the timing statistics afresh (histogram and maxima).

        Returns:
            The loop's cycle count k at the reset (the statistics count the periods of cycles
            k + 1 on).

        Raises:
            RehabctlError: the loop did not reset.
        """
        reply = self.send("reset_timing")
        if reply[0] != "ok":
            raise RehabctlError(f"the loop did not reset its timing: {reply[1]}")
        return int(reply[2])

    def drain(self) -> NDArray:
        """New record rows since the last call (see :data:`RECORD`).

        Returns:
            The rows, shape (n, RECORD.size).
        """
        return self.ring.drain()

    def close(self, timeout: float = 10.0) -> dict | None:
        """Controlled stop, then end the loop process and free the shared memory.

        The rows not drained yet stay in ``final_rows``; when the loop ended on its own
        ("bye"), its last snapshot and :meth:`timing` stay in ``final_snapshot`` and
        ``final_timing``.

        Args:
            timeout: how long to wait for the loop's farewell [s].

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


__all__ = [
    "RECORD",
    "RECORD_COLUMNS",
    "WRENCH_SOURCES",
    "LiveMode",
    "LoopProcess",
    "check_hand",
    "device_url",
    "open_live_device",
    "run_loop",
]
