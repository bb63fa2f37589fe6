"""The platform's floor: the timing of a loop that does nothing but keep the schedule.

A 1 kHz loop can be late for its own reasons (its computation) or for the machine's (the
kernel or the hypervisor not running it when it should run). To tell them apart,
:func:`run_floor` runs, in its own process and with the same real-time set-up
(:func:`rehabctl.live.rt.make_realtime`) and the same schedule as the live loop (absolute
deadlines, sleep until 0.2 ms before each, spin the rest), a cycle whose work is a fixed
amount of arithmetic (≈ the live loop's median cycle, calibrated at start). Its period error
histogram is the best any Python loop can do on this machine at this moment: periods beyond
2 ms in the floor are the platform's, not the controller's.

:class:`FloorProcess` runs it alongside the live loop (the benchmark does, so both see the
same load) and reads the histogram and counts from shared memory.
"""

from __future__ import annotations

import gc
import multiprocessing as mp
import time

import numpy as np

from .shm import _Block

HIST_BINS = 5001  # |period error| in µs, as the live loop's
#: layout of the floor's shared block: [done, periods, missed, wake_late_1ms, stalls_1ms,
#: max_error_s, work_s, histogram…]
_HEAD = 7


def _work(n: int) -> int:
    x = 0
    for i in range(n):
        x += i
    return x


def calibrate(target_s: float) -> int:
    """Iterations of :func:`_work` that take about ``target_s`` seconds here (median of 20).

    Args:
        target_s: the work's duration [s].

    Returns:
        The number of iterations (at least 1).
    """
    n = 1000
    times = []
    for _ in range(20):
        t0 = time.perf_counter()
        _work(n)
        times.append(time.perf_counter() - t0)
    per = float(np.median(times)) / n
    return max(1, int(target_s / per))


def run_floor(name: str, seconds: float, work_s: float, realtime: bool = True) -> None:
    """The floor loop (module doc); writes into the shared block ``name`` (see ``_HEAD``).

    Args:
        name: the shared memory block's name.
        seconds: how long to run [s].
        work_s: the fixed work per period [s].
        realtime: ask for SCHED_FIFO 50 and locked memory.
    """
    from .rt import make_realtime

    blk = _Block(_HEAD + HIST_BINS, name, create=False)
    b = blk.buf
    n_work = calibrate(work_s)
    make_realtime(50 if realtime else None, lock_memory=realtime)
    gc.collect()
    gc.disable()
    hist = b[_HEAD:]
    perf = time.perf_counter
    dt = 1e-3
    n = round(seconds / dt)
    t_next = perf() + dt
    t_prev = 0.0
    for k in range(n):
        rem = t_next - perf()
        if rem > 3e-4:
            time.sleep(rem - 2e-4)
            if perf() - (t_next - 2e-4) > 1e-3:
                b[3] += 1.0  # the sleep returned > 1 ms late
        while perf() < t_next:
            pass
        t0 = perf()
        if k:
            err = abs(t0 - t_prev - dt)
            hist[min(int(err * 1e6), HIST_BINS - 1)] += 1.0
            b[1] += 1.0
            if err > b[5]:
                b[5] = err
        t_prev = t0
        _work(n_work)
        if perf() - t0 > work_s + 1e-3:
            b[4] += 1.0  # the fixed work took > 1 ms longer than calibrated
        t_next += dt
        if perf() > t_next + dt:
            b[2] += 1.0
            t_next = perf() + dt
    b[6] = work_s
    b[0] = 1.0
    gc.enable()


class FloorProcess:
    """Runs :func:`run_floor` in its own process; :meth:`result` reads its numbers.

    Args:
        seconds: how long the floor loop runs.
        work_s: the fixed work per cycle [s] (≈ the live loop's median cycle).
        realtime: ask for SCHED_FIFO, as the live loop does.
    """

    def __init__(self, seconds: float, work_s: float = 2e-4, realtime: bool = True) -> None:
        if not seconds > 0:
            from ..errors import ParameterError

            raise ParameterError(f"'seconds' must be > 0, got {seconds}")
        self.seconds = float(seconds)
        self._blk = _Block(_HEAD + HIST_BINS, None, create=True)
        ctx = mp.get_context("spawn")
        self.process = ctx.Process(
            target=run_floor,
            args=(self._blk.name, self.seconds, float(work_s), realtime),
            name="rehabctl-live-floor",
            daemon=True,
        )
        self.process.start()

    def result(self, timeout: float | None = None) -> dict:
        """Wait for the floor loop to end (at most ``timeout`` s) and return its timing, in the
        keys of :meth:`rehabctl.live.loop.LoopProcess.timing` plus the platform counts.

        Args:
            timeout: the longest wait [s], or None to wait for the end.

        Returns:
            The timing, plus ``finished``, ``max_ms``, ``missed``, ``wake_late_over_1ms`` and
            ``work_stalls_over_1ms``.
        """
        self.process.join(timeout)
        b = self._blk.buf.copy()
        out = timing_from_histogram(b[_HEAD:])
        out.update(
            finished=bool(b[0]),
            max_ms=float(b[5]) * 1e3,
            missed=int(b[2]),
            wake_late_over_1ms=int(b[3]),
            work_stalls_over_1ms=int(b[4]),
        )
        return out

    def close(self) -> None:
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(2.0)
        self._blk.close()


def timing_from_histogram(h: np.ndarray) -> dict:
    """Period error percentiles [ms] and counts from a 1 µs histogram (last bin ≥ 5 ms).

    Args:
        h: the counts per 1 µs bin of period error.

    Returns:
        ``periods``, and if any: ``p50_ms``, ``p99_ms``, ``p999_ms``, ``over_0.2ms``,
        ``over_1ms`` and ``over_2ms``.
    """
    h = np.asarray(h, dtype=np.float64)
    n = float(h.sum())
    out: dict = {"periods": int(n)}
    if n:
        c = np.cumsum(h) / n
        out["p50_ms"] = float(np.searchsorted(c, 0.5)) * 1e-3
        out["p99_ms"] = float(np.searchsorted(c, 0.99)) * 1e-3
        out["p999_ms"] = float(np.searchsorted(c, 0.999)) * 1e-3
        out["over_0.2ms"] = int(h[200:].sum())
        out["over_1ms"] = int(h[1000:].sum())
        out["over_2ms"] = int(h[2000:].sum())
    return out
