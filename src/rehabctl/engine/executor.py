"""The executor interface: run a list of tasks, return their results in task order.

:meth:`Executor.map` is the same for every engine; an engine implements only
:meth:`Executor._execute` (start the tasks, report each as done or failed). The parent process
(the one calling ``map``) does all the bookkeeping: it loads checkpointed results, stores new
ones, calls the progress callback once per task, and lists failed tasks at the end instead of
dropping the others.
"""

from __future__ import annotations

import traceback as _tb
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ParameterError, SweepError
from .checkpoint import MISSING, Checkpoint
from .task import Task

#: default number of re-runs of a task whose worker process died
MAX_RETRIES = 3


@dataclass(frozen=True)
class TaskFailure:
    """A task that raised, or whose worker died more often than allowed."""

    key: str
    error: str  #: ``"ExceptionType: message"``
    traceback: str = ""
    attempts: int = 1

    @classmethod
    def from_exception(cls, key: str, exc: BaseException, attempts: int = 1) -> TaskFailure:
        """The failure of the task ``key`` that raised ``exc``.

        Args:
            key: the task's key.
            exc: the exception the task raised; a worker's traceback that
                :mod:`concurrent.futures` attached as its cause is put first.
            attempts: how many times the task ran.

        Returns:
            The failure, with ``"ExceptionType: message"`` and the formatted traceback.
        """
        tb = "".join(_tb.format_exception(type(exc), exc, exc.__traceback__))
        cause = exc.__cause__  # concurrent.futures attaches the worker's traceback here
        if cause is not None and type(cause).__name__ == "_RemoteTraceback":
            tb = str(cause) + tb
        return cls(key, f"{type(exc).__name__}: {exc}", tb, attempts)


Done = Callable[[int, Any], None]
Failed = Callable[[int, TaskFailure], None]


def positive_workers(workers: Any) -> int | None:
    """``workers`` as an int >= 1 (None stays None: the engine's default).

    Args:
        workers: the requested number of workers, or None.

    Returns:
        ``workers`` as an int, or None.

    Raises:
        ParameterError: ``workers`` is not an integer (a bool is not one) or is < 1.
    """
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int):
        raise ParameterError(f"'workers' must be an integer >= 1, got {workers!r}")
    if workers < 1:
        raise ParameterError(f"'workers' must be an integer >= 1, got {workers}")
    return int(workers)


class Executor(ABC):
    """Runs :class:`~.task.Task` lists on some engine. Use as a context manager (or call
    :meth:`close`): worker processes live as long as the executor, so several ``map`` calls
    share them (and their :func:`~.task.per_worker` state)."""

    #: engine name (``"local"``, ``"ray"``)
    name: str = ""

    def __init__(self, workers: int | None = None, max_retries: int = MAX_RETRIES) -> None:
        self._workers = positive_workers(workers)
        if isinstance(max_retries, bool) or not isinstance(max_retries, int) or max_retries < 0:
            raise ParameterError(f"'max_retries' must be an integer >= 0, got {max_retries!r}")
        self.max_retries = max_retries

    @property
    @abstractmethod
    def workers(self) -> int:
        """Tasks run at the same time."""

    def describe(self) -> dict[str, Any]:
        """Engine name and workers, for a results file.

        Returns:
            ``{"engine": name, "workers": workers}``.
        """
        return {"engine": self.name, "workers": self.workers}

    def map(
        self,
        tasks: Iterable[Task],
        *,
        progress: Callable[[str], None] | None = None,
        checkpoint: str | Path | None = None,
    ) -> list[Any]:
        """Run ``tasks``; return their results in the order of ``tasks``.

        Args:
            tasks: the tasks; keys must be unique.
            progress: called in this process as ``progress(key)`` once per task, when it
                finishes, fails, or is found in the checkpoint.
            checkpoint: a folder; finished tasks' results are stored there as they arrive, and
                tasks already stored (same key, arguments and code) are not run again.

        Returns:
            One result per task, in the order of ``tasks`` (checkpointed ones loaded).

        Raises:
            SweepError: some tasks failed (after the others finished); it lists each failed
                task's key and error and holds the finished results.
        """
        tasks = list(tasks)
        for t in tasks:
            if not isinstance(t, Task):
                raise ParameterError(f"'tasks' must hold Task objects, got {t!r}")
        seen: set[str] = set()
        for t in tasks:
            if t.key in seen:
                raise ParameterError(f"task keys must be unique in a sweep; {t.key!r} repeats")
            seen.add(t.key)
        store = Checkpoint(checkpoint) if checkpoint is not None else None
        paths = [store.path(t) for t in tasks] if store else []
        results: list[Any] = [MISSING] * len(tasks)
        failures: dict[int, TaskFailure] = {}
        todo = []
        for i, t in enumerate(tasks):
            value = store.load(paths[i]) if store else MISSING
            if value is MISSING:
                todo.append(i)
                continue
            results[i] = value
            if progress:
                progress(t.key)

        def done(i: int, value: Any) -> None:
            results[i] = value
            if store:
                store.save(paths[i], value)
            if progress:
                progress(tasks[i].key)

        def failed(i: int, failure: TaskFailure) -> None:
            failures[i] = failure
            if progress:
                progress(tasks[i].key)

        if todo:
            self._execute(tasks, todo, done, failed)
        if failures:
            finished = {t.key: r for t, r in zip(tasks, results, strict=True) if r is not MISSING}
            raise SweepError([failures[i] for i in sorted(failures)], finished, len(tasks))
        return results

    @abstractmethod
    def _execute(self, tasks: list[Task], todo: list[int], done: Done, failed: Failed) -> None:
        """Run ``tasks[i]`` for i in ``todo``; call ``done(i, result)`` or ``failed(i, f)``
        exactly once per task, in this process."""

    @abstractmethod
    def start(self) -> None:
        """Start the workers (or connect to the cluster) now; ``map`` does it on first use."""

    @abstractmethod
    def close(self) -> None:
        """Stop the worker processes (or the Ray session) this executor started."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(workers={self.workers})"
