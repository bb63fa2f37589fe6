"""Local processes: :class:`concurrent.futures.ProcessPoolExecutor`, no extra dependency.

``workers = 1`` runs the tasks one after the other in the calling process (no pickling, easy to
debug with a breakpoint). Otherwise a process pool, started by :func:`start_method`:

* ``fork`` on Linux when this process runs no other Python thread and no Ray session: the
  workers start at once, without re-importing anything, with the parent's
  :func:`~.task.per_worker` objects already built (the experiments build them in the parent
  first), and a script needs no ``if __name__ == "__main__":`` guard;
* ``spawn`` otherwise (a progress bar's refresh thread, Ray's threads, macOS): forking a
  process whose other threads may hold locks can deadlock the child, so each worker is a fresh
  interpreter (scripts then need the ``__main__`` guard, as for any spawned pool).

The start method changes nothing in the results (tested: every task is seeded by its
arguments and per-worker objects are reset per task). At most ``workers`` tasks are in flight,
so when a worker process dies (killed, out of memory, a crash in C code) the pool reports
``BrokenProcessPool`` and the tasks that were running are known: the pool is replaced and those
tasks are submitted again. Only a task's own death counts against its ``max_retries``: when
several tasks were running, which one killed the worker is unknown, so none is charged and each
is run again alone (one task in flight); a task that dies alone — or is the only task lost — is
charged, and its retries run alone too. An innocent task running beside a killer therefore
always finishes, and the killer is listed as failed after ``max_retries + 1`` deaths of its
own.
``multiprocessing.Pool`` is not used because it hangs on a dead worker's task instead of
reporting it.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import threading
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from ..errors import ParameterError
from .executor import Done, Executor, Failed, TaskFailure
from .task import Task, run_task


def available_cores() -> int:
    """The number of cores this process may use.

    Returns:
        The size of this process's CPU affinity set (the CPU count where that is not
        available), at least 1.
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def start_method() -> str:
    """``"fork"`` where it is safe (module doc), else ``"spawn"``.

    Returns:
        ``"fork"`` on Linux when this process runs no other thread and no Ray session,
        else ``"spawn"``.
    """
    if sys.platform != "linux" or "fork" not in mp.get_all_start_methods():
        return "spawn"
    if threading.active_count() > 1:
        return "spawn"
    ray = sys.modules.get("ray")
    if ray is not None and getattr(ray, "is_initialized", lambda: False)():
        return "spawn"
    return "fork"


class LocalExecutor(Executor):
    """Tasks on ``workers`` local processes (default: the cores available to this process).

    ``start_method`` forces the pool's start method (``"fork"``, ``"spawn"``,
    ``"forkserver"``); default: :func:`start_method` when the pool starts."""

    name = "local"

    def __init__(
        self, workers: int | None = None, max_retries: int = 3, start_method: str | None = None
    ) -> None:
        super().__init__(workers, max_retries)
        methods = mp.get_all_start_methods()
        if start_method is not None and start_method not in methods:
            raise ParameterError(
                f"'start_method' must be one of {methods} or None, got {start_method!r}"
            )
        self.start_method = start_method
        self._pool: ProcessPoolExecutor | None = None

    @property
    def workers(self) -> int:
        return self._workers if self._workers is not None else available_cores()

    # ------------------------------------------------------------------------- execution
    def _execute(self, tasks: list[Task], todo: list[int], done: Done, failed: Failed) -> None:
        if self.workers == 1:
            for i in todo:
                try:
                    value = tasks[i].run()
                except Exception as exc:
                    failed(i, TaskFailure.from_exception(tasks[i].key, exc))
                else:
                    done(i, value)
            return
        pending = deque(todo)  # not run yet (or lost and then cleared): up to `workers` at once
        alone: deque[int] = deque()  # lost in a break beside other tasks: run one at a time
        deaths = dict.fromkeys(todo, 0)  # deaths charged to the task (see below)
        inflight: dict[Future, int] = {}
        ok = False
        try:
            while pending or alone or inflight:
                pool = self._get_pool()
                if alone:  # isolation: nothing else runs beside a suspect
                    if not inflight:
                        i = alone.popleft()
                        inflight[pool.submit(run_task, tasks[i])] = i
                else:
                    while pending and len(inflight) < self.workers:
                        i = pending.popleft()
                        inflight[pool.submit(run_task, tasks[i])] = i
                finished, _ = wait(inflight, return_when=FIRST_COMPLETED)
                lost = []
                for f in finished:
                    i = inflight.pop(f)
                    if self._collect(f, i, tasks, done, failed):
                        lost.append(i)
                if not lost:
                    continue
                # a worker died: the pool is unusable and every task still running is lost
                for f in wait(inflight).done:
                    i = inflight.pop(f)
                    if self._collect(f, i, tasks, done, failed):
                        lost.append(i)
                self._discard_pool(terminate=True)
                if len(lost) > 1:
                    # Which task killed the worker is unknown: blame none of them, run each
                    # alone (an innocent task then finishes, the culprit dies alone).
                    alone.extend(sorted(lost))
                    continue
                (i,) = lost  # died with no other task lost: this task's death
                deaths[i] += 1
                if deaths[i] > self.max_retries:
                    failed(
                        i,
                        TaskFailure(
                            tasks[i].key,
                            f"worker process died ({deaths[i]} attempts)",
                            attempts=deaths[i],
                        ),
                    )
                else:
                    alone.appendleft(i)  # a suspect: its retries run alone too
            ok = True
        finally:
            if not ok:  # Ctrl-C or an error here: stop the workers, keep nothing running
                self._discard_pool(terminate=True)

    @staticmethod
    def _collect(f: Future, i: int, tasks: list[Task], done: Done, failed: Failed) -> bool:
        """Report a finished future; True if its worker died (the task must run again)."""
        try:
            value = f.result()
        except BrokenProcessPool:
            return True
        except Exception as exc:
            failed(i, TaskFailure.from_exception(tasks[i].key, exc))
        else:
            done(i, value)
        return False

    # ------------------------------------------------------------------------- the pool
    def start(self) -> None:
        """Start the worker processes now (nothing for 1 worker). A command line calls this
        before it starts a progress bar, whose refresh thread would otherwise make the pool
        spawn instead of fork (:func:`start_method`)."""
        if self.workers == 1:
            return
        pool = self._get_pool()
        for f in [pool.submit(os.getpid) for _ in range(self.workers)]:
            f.result()

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            method = self.start_method or start_method()
            self._pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context(method))
        return self._pool

    def _discard_pool(self, terminate: bool = False) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if terminate:
            # ProcessPoolExecutor.terminate_workers() exists from Python 3.14 only; before,
            # the processes are reachable through the (stable since 3.2) _processes dict.
            stop = getattr(pool, "terminate_workers", None)
            if stop is not None:
                stop()
                return
            procs = list((getattr(pool, "_processes", None) or {}).values())
            for p in procs:
                if p.is_alive():
                    p.terminate()
            pool.shutdown(wait=True, cancel_futures=True)
            return
        pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        self._discard_pool()
