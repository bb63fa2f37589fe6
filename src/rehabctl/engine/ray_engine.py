"""Ray: the same tasks on a Ray cluster, or on a local one started on demand.

Ray is optional (``pip install "rehabctl[ray]"``) and imported only when a
:class:`RayExecutor` first runs tasks (or :meth:`RayExecutor.start` is called). With an
``address`` (``"auto"``, ``"HOST:6379"``, ``"ray://HOST:10001"``) it joins that cluster;
without one it starts a local cluster of ``workers`` CPUs (default: the cores available) and
stops it on :meth:`~RayExecutor.close`. If Ray is already initialised in this process (a
script or a test called ``ray.init``), that session is used as it is and left running.

Each task is one Ray task (``num_cpus=1``) with ``max_retries``: Ray re-runs a task whose
worker process or node died. Exceptions raised by the task itself are not retried: they are
listed as failures, with the task's own exception and traceback. At most ``workers`` tasks are
submitted at a time (default: the cluster's CPUs), so a large sweep does not fill the object
store with pending arguments and Ctrl-C cancels only what is running.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from ..errors import ParameterError
from .executor import Done, Executor, Failed, TaskFailure
from .local import available_cores
from .task import Task, run_task

_REMOTE: dict[int, Any] = {}


def _remote(ray: Any, max_retries: int) -> Any:
    """``run_task`` as a Ray remote function with this retry budget (made once per budget)."""
    if max_retries not in _REMOTE:
        _REMOTE[max_retries] = ray.remote(num_cpus=1, max_retries=max_retries)(run_task)
    return _REMOTE[max_retries]


def import_ray() -> Any:
    """Import Ray.

    Returns:
        The ``ray`` module.

    Raises:
        ParameterError: Ray is not installed.
    """
    try:
        import ray
    except ImportError as exc:
        raise ParameterError(
            "engine 'ray' needs the Ray package: pip install 'rehabctl[ray]'"
        ) from exc
    return ray


class RayExecutor(Executor):
    """Tasks as Ray tasks on the cluster at ``address`` (None: a local cluster)."""

    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        workers: int | None = None,
        max_retries: int = 3,
        runtime_env: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(workers, max_retries)
        if address is not None and (not isinstance(address, str) or not address):
            raise ParameterError(f"'address' must be a Ray address string, got {address!r}")
        self.address = address
        self.runtime_env = runtime_env
        self._owns_session = False
        self._ray: Any = None

    def start(self) -> None:
        """Connect to (or start) the cluster now; ``map`` does it on first use otherwise."""
        if self._ray is not None:
            return
        ray = import_ray()
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {
                "include_dashboard": False,
                "logging_level": "warning",
                "runtime_env": self.runtime_env,
            }
            if self.address is None:
                kwargs["num_cpus"] = self._workers or available_cores()
            ray.init(address=self.address, **kwargs)
            self._owns_session = True
        self._ray = ray

    @property
    def workers(self) -> int:
        if self._workers is not None:
            return self._workers
        if self._ray is None:
            self.start()
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def describe(self) -> dict[str, Any]:
        """Engine name, workers and cluster address, for a results file.

        Returns:
            ``{"engine": "ray", "workers": workers, "address": address}``.
        """
        return {**super().describe(), "address": self.address}

    def _execute(self, tasks: list[Task], todo: list[int], done: Done, failed: Failed) -> None:
        self.start()
        ray = self._ray
        from ray.exceptions import RayError, RayTaskError

        remote = _remote(ray, self.max_retries)
        pending = deque(todo)
        inflight: dict[Any, int] = {}
        limit = self.workers
        try:
            while pending or inflight:
                while pending and len(inflight) < limit:
                    i = pending.popleft()
                    inflight[remote.remote(tasks[i])] = i
                ready, _ = ray.wait(list(inflight), num_returns=1)
                for ref in ready:
                    i = inflight.pop(ref)
                    key = tasks[i].key
                    try:
                        value = ray.get(ref)
                    except RayTaskError as exc:  # the task raised: report its own exception
                        cause = exc.cause if isinstance(exc.cause, BaseException) else exc
                        f = TaskFailure.from_exception(key, cause)
                        failed(i, TaskFailure(key, f.error, str(exc), 1))
                    except RayError as exc:  # worker or node died beyond max_retries, ...
                        failed(
                            i,
                            TaskFailure(
                                key,
                                f"{type(exc).__name__}: {str(exc).splitlines()[0]}",
                                str(exc),
                                self.max_retries + 1,
                            ),
                        )
                    else:
                        done(i, value)
        finally:
            for ref in inflight:  # interrupted: stop what still runs
                ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._ray is not None and self._owns_session:
            self._ray.shutdown()
        self._ray = None
        self._owns_session = False

    def __repr__(self) -> str:
        return f"RayExecutor(address={self.address!r}, workers={self._workers})"


def ray_available() -> bool:
    """Whether Ray can be imported (without importing it).

    Returns:
        True if the ``ray`` package is installed.
    """
    import importlib.util

    return importlib.util.find_spec("ray") is not None
