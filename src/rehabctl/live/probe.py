"""What the operating system did to the loop thread during a cycle (Linux; zeros elsewhere).

The loop's own clock says *that* a cycle was late or slow; these counters say *why*:

* ``cpu`` [s] — the thread's CPU time (``CLOCK_THREAD_CPUTIME_ID``). Wall time of a cycle's
  compute minus its CPU time is time the thread was not running: a preemption, an interrupt,
  or the hypervisor running another guest (steal).
* ``faults`` — page faults (minor + major, ``getrusage(RUSAGE_THREAD)``): first touches of
  memory, or pages the kernel took away.
* ``switches`` — context switches (voluntary + involuntary): during a cycle's compute a
  voluntary one means the thread blocked (a lock, I/O), an involuntary one that it was
  preempted.
* ``run_delay`` [s] — time the thread was runnable but waiting for a CPU
  (``/proc/thread-self/schedstat``, 2nd field): after the wake-up from the sleep before a
  deadline, this is the scheduling latency.

:meth:`ThreadProbe.sample` writes the cumulative values into a preallocated array (about
1–2 µs a call, nothing allocated but Python integers): the loop takes two samples per cycle and
records the differences.
"""

from __future__ import annotations

import ctypes
import os
import sys
import time

import numpy as np
from numpy.typing import NDArray

#: the order of :meth:`ThreadProbe.sample`'s output
FIELDS = ("cpu", "faults", "switches", "run_delay")
_RUSAGE_THREAD = 1  # Linux <sys/resource.h>


class _Rusage(ctypes.Structure):
    # struct rusage of Linux (two timevals, then 14 longs)
    _fields_ = [("utime", ctypes.c_long * 2), ("stime", ctypes.c_long * 2)] + [
        (n, ctypes.c_long)
        for n in (
            "maxrss ixrss idrss isrss minflt majflt nswap inblock oublock "
            "msgsnd msgrcv nsignals nvcsw nivcsw"
        ).split()
    ]


class ThreadProbe:
    """Cumulative OS counters of the calling thread (module doc).

    Create it in the thread it observes. ``available`` is False off Linux (then every
    sample is zeros)."""

    def __init__(self) -> None:
        self.available = sys.platform.startswith("linux")
        self._ru = _Rusage()
        self._fd = -1
        if not self.available:
            return
        # resource.getrusage builds a 16-field result object per call; the loop calls this
        # twice per 1 ms cycle, so it fills one preallocated struct through ctypes instead.
        libc = ctypes.CDLL(None, use_errno=True)
        self._getrusage = libc.getrusage
        self._getrusage.argtypes = [ctypes.c_int, ctypes.c_void_p]
        self._ref = ctypes.addressof(self._ru)
        try:
            self._fd = os.open("/proc/thread-self/schedstat", os.O_RDONLY)
        except OSError:  # schedstats not compiled in: run_delay stays 0
            self._fd = -1

    def sample(self, out: NDArray) -> NDArray:
        """``out[:4]`` ← (cpu [s], faults, switches, run_delay [s]), cumulative.

        Args:
            out: the output array (:func:`new_sample`).

        Returns:
            ``out``; zeros if the probe is not available.
        """
        if not self.available:
            out[:4] = 0.0
            return out
        ru = self._ru
        self._getrusage(_RUSAGE_THREAD, self._ref)
        out[0] = time.thread_time()
        out[1] = ru.minflt + ru.majflt
        out[2] = ru.nvcsw + ru.nivcsw
        if self._fd >= 0:
            s = os.pread(self._fd, 64, 0)
            out[3] = int(s.split(None, 2)[1]) * 1e-9
        return out

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def new_sample() -> NDArray:
    """An output array for :meth:`ThreadProbe.sample`.

    Returns:
        Zeros, one per field.
    """
    return np.zeros(len(FIELDS))
