"""Finished tasks' results on disk, so that an interrupted sweep resumes where it stopped.

A :class:`Checkpoint` is a folder with one file per finished task,
``<key>.<digest>.pkl`` (the key made file-name safe, the first 20 hex digits of
:func:`~.task.task_digest`: key, function, arguments and code). A file is written to a
temporary name in the same folder and renamed into place (``os.replace`` is atomic on POSIX
file systems), so a crash or Ctrl-C leaves either the whole result or no file — never a torn
one. A restarted sweep with the same tasks finds the files and does not run those tasks again;
a task whose arguments or code changed has another digest and runs again. Results are pickled
(protocol 5): a checkpoint folder is trusted data, like a Python module — do not load folders
from people you do not trust.
"""

from __future__ import annotations

import os
import pickle
import re
import tempfile
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from .task import PROTOCOL, Task, task_digest

_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]")
#: sentinel of :meth:`Checkpoint.load` for "no checkpoint of this task"
MISSING = object()


class Checkpoint:
    """The checkpoint folder of a sweep (created on first write)."""

    def __init__(self, folder: str | os.PathLike) -> None:
        try:
            self.folder = Path(folder)
        except TypeError as exc:
            raise ParameterError(f"'checkpoint' must be a folder path, got {folder!r}") from exc
        if self.folder.exists() and not self.folder.is_dir():
            raise ParameterError(f"'checkpoint' must be a folder, got the file {self.folder}")

    def path(self, task: Task) -> Path:
        """Where the result of ``task`` is (or will be) stored.

        Args:
            task: the task; its key (made file-name safe, at most 120 characters) and the
                first 20 hex digits of its :func:`~.task.task_digest` name the file.

        Returns:
            ``<folder>/<key>.<digest>.pkl`` (the file need not exist).
        """
        stem = _UNSAFE.sub("_", task.key)[:120]
        return self.folder / f"{stem}.{task_digest(task)[:20]}.pkl"

    def load(self, p: Path) -> Any:
        """The result stored at ``p`` (from :meth:`path`), or :data:`MISSING`.

        Args:
            p: the result's file, as :meth:`path` gives it.

        Returns:
            The unpickled result, or :data:`MISSING` when the file does not exist or cannot
            be unpickled (e.g. written by other code: the task then runs again).
        """
        try:
            with p.open("rb") as fh:
                return pickle.load(fh)
        except FileNotFoundError:
            return MISSING
        except (pickle.UnpicklingError, EOFError, AttributeError, ImportError):
            return MISSING  # unreadable (e.g. written by other code): run the task again

    def save(self, p: Path, result: Any) -> Path:
        """Store ``result`` at ``p`` (from :meth:`path`) atomically: temporary file + rename.

        Args:
            p: the result's file, as :meth:`path` gives it.
            result: the task's result; any picklable object.

        Returns:
            ``p``, once the file is in place.
        """
        self.folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=".tmp-", suffix=".pkl")
        try:
            with os.fdopen(fd, "wb") as fh:
                pickle.dump(result, fh, protocol=PROTOCOL)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, p)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return p

    def __repr__(self) -> str:
        return f"Checkpoint({os.fspath(self.folder)!r})"
