"""Real-time set-up of a process on Linux: what the 1 kHz loop asks the kernel for.

:func:`make_realtime` asks, each step on its own (a refused step is reported, not fatal):

* ``SCHED_FIFO`` priority (``os.sched_setscheduler``): the thread runs as soon as it wakes,
  ahead of every normal process (the browser, the UI, other users' work);
* timer slack 1 ns (``prctl(PR_SET_TIMERSLACK)``): a normal thread's sleeps may end up to
  50 µs late by default so that the kernel can group wake-ups (the kernel ignores slack for
  SCHED_FIFO threads, so this matters when real-time scheduling is refused);
* locked memory (``mlockall(MCL_CURRENT | MCL_FUTURE)``): no page of the process — code of
  the loaded libraries included — is taken away under memory pressure and faulted back in
  the middle of a cycle;
* optionally a CPU (``os.sched_setaffinity``).

``prctl`` and ``mlockall`` have no wrapper in Python's standard library; they are one C call
each, made through ``ctypes`` (a dependency for two calls is not worth it).
"""

from __future__ import annotations

import ctypes
import os
import sys

PR_SET_TIMERSLACK = 29  # <linux/prctl.h>
MCL_CURRENT, MCL_FUTURE = 1, 2  # <sys/mman.h>


def _libc():
    return ctypes.CDLL(None, use_errno=True)


def make_realtime(
    priority: int | None = 50, lock_memory: bool = True, cpu: int | None = None
) -> dict[str, str]:
    """Ask for real-time treatment of the calling process (module doc).

    Args:
        priority: SCHED_FIFO priority (1–99), or None for normal scheduling.
        lock_memory: lock all current and future pages in RAM.
        cpu: pin to this CPU, or None to let the kernel choose.

    Returns:
        What was granted, per step (``"scheduler"``, ``"timer_slack"``, ``"memory"``,
        ``"cpu"``), as short human-readable strings.
    """
    out = {"scheduler": "normal", "timer_slack": "default", "memory": "not locked", "cpu": "any"}
    if not sys.platform.startswith("linux"):
        out["scheduler"] = f"normal (not Linux: {sys.platform})"
        return out
    if priority is not None:
        if not 1 <= int(priority) <= 99:
            from ..errors import ParameterError

            raise ParameterError(f"'priority' must be in [1, 99], got {priority}")
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
            out["scheduler"] = f"SCHED_FIFO {int(priority)}"
        except (PermissionError, OSError):
            out["scheduler"] = "normal (SCHED_FIFO not permitted)"
    libc = _libc()
    if libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(1), 0, 0, 0) == 0:
        out["timer_slack"] = "1 ns"
    if lock_memory:
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            out["memory"] = "locked"
        else:
            out["memory"] = f"not locked ({os.strerror(ctypes.get_errno())})"
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {int(cpu)})
            out["cpu"] = str(int(cpu))
        except (OSError, ValueError) as exc:
            out["cpu"] = f"any ({exc})"
    return out


def timer_slack_ns() -> int:
    """The calling thread's timer slack [ns] (Linux; -1 elsewhere).

    Returns:
        The timer slack [ns], or -1 off Linux.
    """
    if not sys.platform.startswith("linux"):
        return -1
    PR_GET_TIMERSLACK = 30
    return int(_libc().prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0))
