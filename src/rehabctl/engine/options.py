"""One entry point from user options to an executor (used by the CLI and by scripts)."""

from __future__ import annotations

from ..errors import ParameterError
from .executor import Executor, positive_workers
from .local import LocalExecutor
from .ray_engine import RayExecutor, ray_available

#: engine names accepted by :func:`executor_from_options` and ``--engine``
ENGINES = ("local", "ray")


def executor_from_options(
    engine: str = "local",
    address: str | None = None,
    workers: int | None = None,
    *,
    max_retries: int = 3,
) -> Executor:
    """An executor for ``engine``, checked before any work. Nothing is started yet (Ray
    connects on first use, or on :meth:`RayExecutor.start`).

    Args:
        engine: ``"local"`` or ``"ray"`` (:data:`ENGINES`).
        address: the Ray cluster's address (``"auto"``, ``"HOST:6379"``,
            ``"ray://HOST:10001"``); None starts a local cluster. Ray engine only.
        workers: tasks run at the same time, >= 1; None: the engine's default.
        max_retries: re-runs of a task whose worker process died.

    Returns:
        A :class:`LocalExecutor` or a :class:`RayExecutor`.

    Raises:
        ParameterError: a bad engine name, ``workers`` < 1, an address for the local engine
            or a missing Ray installation (the message names the option).
    """
    if engine not in ENGINES:
        raise ParameterError(f"'engine' must be one of {', '.join(ENGINES)}; got {engine!r}")
    workers = positive_workers(workers)
    if engine == "local":
        if address is not None:
            raise ParameterError("'address' is an option of the ray engine (use --engine ray)")
        return LocalExecutor(workers, max_retries=max_retries)
    if not ray_available():
        raise ParameterError("engine 'ray' needs the Ray package: pip install 'rehabctl[ray]'")
    return RayExecutor(address, workers, max_retries=max_retries)
