"""A task of a sweep, its seed, its fingerprint, and per-worker state.

* :class:`Task` — one unit of work: a key (unique in its sweep, names it in progress, errors
  and checkpoints), a top-level function and its arguments. Functions travel to worker
  processes by reference (module + name), so they must be importable there: no lambdas, no
  closures, no functions defined inside other functions.
* :func:`task_seed` — the seed of a task, derived from a root seed and the task's key only, so
  it never depends on which worker picks the task up, or when.
* :func:`task_digest` — a hash of a task's key, function, arguments and the code that runs it
  (:func:`code_fingerprint`): the name of its checkpoint.
* :func:`per_worker` — an object built once per worker process (e.g. a simulator with its
  compiled kernels) and reused by the tasks that run there.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import pickle
import platform
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError

#: pickle protocol of digests and checkpoints (fixed: the bytes hashed must not change)
PROTOCOL = 5
#: packages whose versions are part of :func:`code_fingerprint` (results depend on them)
_LIBRARIES = ("numpy", "scipy", "casadi", "mujoco", "pyarrow")


def _qualified_name(fn: Callable) -> str:
    """``module:qualname`` of a top-level callable, or a ParameterError."""
    module = getattr(fn, "__module__", None)
    qual = getattr(fn, "__qualname__", None)
    if not callable(fn) or module is None or qual is None:
        raise ParameterError(f"'fn' must be a top-level function or class, got {fn!r}")
    if "<" in qual:  # <lambda>, <locals>: not importable in another process
        raise ParameterError(
            f"'fn' must be importable by name in a worker process (a top-level function of a "
            f"module), got {module}.{qual}"
        )
    return f"{module}:{qual}"


@dataclass(frozen=True)
class Task:
    """One unit of a sweep: ``fn(*args, **kwargs)`` under a unique ``key``.

    ``fn`` must be a module-level function (or class) and the arguments picklable; the result
    must be picklable too (it travels back to the parent and into the checkpoint).
    """

    key: str
    fn: Callable[..., Any]
    args: tuple = ()
    kwargs: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.key, str) or not self.key:
            raise ParameterError(f"'key' must be a non-empty string, got {self.key!r}")
        _qualified_name(self.fn)
        if not isinstance(self.args, tuple):
            object.__setattr__(self, "args", tuple(self.args))
        object.__setattr__(self, "kwargs", dict(self.kwargs))

    @property
    def function_name(self) -> str:
        return _qualified_name(self.fn)

    def run(self) -> Any:
        """Call the task's function on its arguments.

        Returns:
            Whatever the function returns.
        """
        return self.fn(*self.args, **self.kwargs)


def run_task(task: Task) -> Any:
    """What a worker process executes (a module-level function, picklable by reference).

    Args:
        task: The task.

    Returns:
        Its result.
    """
    return task.run()


def task_seed(root_seed: int, key: str) -> int:
    """The seed of the task ``key`` in a sweep seeded with ``root_seed``.

    An integer in [0, 2⁶⁴) from :class:`numpy.random.SeedSequence` with ``root_seed`` as
    entropy and the SHA-256 of the key as spawn key. Independent of task order, worker and
    engine; distinct keys give independent streams (SeedSequence's mixing). Use it as
    ``np.random.default_rng(task_seed(seed, key))``.

    Args:
        root_seed: The sweep's seed.
        key: The task's key.

    Returns:
        The task's seed.
    """
    if isinstance(root_seed, bool) or not isinstance(root_seed, int | np.integer):
        raise ParameterError(f"'root_seed' must be an integer, got {root_seed!r}")
    if root_seed < 0:
        raise ParameterError(f"'root_seed' must be >= 0, got {root_seed}")
    if not isinstance(key, str) or not key:
        raise ParameterError(f"'key' must be a non-empty string, got {key!r}")
    words = np.frombuffer(hashlib.sha256(key.encode()).digest(), dtype="<u4")
    seq = np.random.SeedSequence(int(root_seed), spawn_key=tuple(int(w) for w in words))
    return int(seq.generate_state(1, np.uint64)[0])


@cache
def code_fingerprint() -> str:
    """SHA-256 of the rehabctl sources and of what the results depend on.

    Every ``.py`` and ``.c`` file of the package, the Python version and the versions of the
    numerical libraries. Any edit of the code changes it, so a checkpoint is never reused by
    different code.

    Returns:
        The hex digest.
    """
    h = hashlib.sha256()
    root = Path(__file__).resolve().parents[1]
    files = sorted(p for ext in ("*.py", "*.c") for p in root.rglob(ext))
    for p in files:
        h.update(p.relative_to(root).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    h.update(platform.python_version().encode() + b"\0")
    for lib in _LIBRARIES:
        try:
            version = importlib.metadata.version(lib)
        except importlib.metadata.PackageNotFoundError:
            version = "-"
        h.update(f"{lib}={version}\0".encode())
    return h.hexdigest()


def _args_bytes(args: tuple, kwargs: Mapping[str, Any]) -> bytes:
    try:
        return pickle.dumps((args, sorted(kwargs.items())), protocol=PROTOCOL)
    except Exception as exc:  # pickling raises many types (TypeError, PicklingError, ...)
        raise ParameterError(f"task arguments must be picklable: {exc}") from exc


def task_digest(task: Task) -> str:
    """SHA-256 (hex) of the task's key, function, pickled arguments and the code fingerprint.

    Equal digests mean the same computation by the same code; the checkpoint of a task is
    stored under it (a changed argument or code is a different task).

    Args:
        task: The task.

    Returns:
        The hex digest.
    """
    h = hashlib.sha256(b"rehabctl.engine.task/1\0")
    h.update(task.key.encode() + b"\0")
    h.update(task.function_name.encode() + b"\0")
    h.update(_args_bytes(task.args, task.kwargs))
    h.update(code_fingerprint().encode())
    return h.hexdigest()


# ----------------------------------------------------------------------------- worker state
_STATE: OrderedDict[tuple[str, str], Any] = OrderedDict()
#: objects kept per worker process (least recently used dropped first)
STATE_SIZE = 4


def per_worker(factory: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """``factory(*args, **kwargs)``, built once per process and reused while the arguments are
    equal.

    Keyed by the factory's name and the hash of the pickled arguments; at most
    :data:`STATE_SIZE` objects are kept per process. For per-worker set-up that is expensive and
    independent of the task (a robot model, a simulation loop, compiled kernels): a task calls
    ``per_worker(Runner, cfg).run(spec)``. The object must give the same results whatever ran on
    it before (reset per task).

    Args:
        factory: Builds the object.
        *args: Its positional arguments.
        **kwargs: Its keyword arguments.

    Returns:
        The object (shared by the tasks of this process).
    """
    key = (_qualified_name(factory), hashlib.sha256(_args_bytes(args, kwargs)).hexdigest())
    if key in _STATE:
        _STATE.move_to_end(key)
        return _STATE[key]
    obj = factory(*args, **kwargs)
    _STATE[key] = obj
    while len(_STATE) > STATE_SIZE:
        _STATE.popitem(last=False)
    return obj


def clear_worker_state() -> None:
    """Drop this process's :func:`per_worker` objects (benchmarks: time the set-up too)."""
    _STATE.clear()
