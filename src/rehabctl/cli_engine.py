"""The engine options of the sweep commands: ``--engine local|ray [--address ADDR] [--workers N]``.

Every command that runs a sweep takes the three options (:data:`EngineOpt`,
:data:`AddressOpt`, :data:`WorkersOpt`) and turns them into an executor with
:func:`executor_or_exit` before doing any work: a bad engine name, ``--workers`` ≤ 0, an
address without ``--engine ray``, Ray not installed or a cluster that cannot be reached print
one line and exit with code 2. :func:`sweep_failed` prints the failed tasks of a sweep (one line
each) and exits with code 1.
"""

from __future__ import annotations

from typing import Annotated

import typer

from .cli_checks import call_on_exit

EngineOpt = Annotated[
    str,
    typer.Option(
        "--engine",
        help="Where the sweep's tasks run: 'local' (processes on this machine) or 'ray' "
        "(a Ray cluster; a local one without --address).",
    ),
]
AddressOpt = Annotated[
    str | None,
    typer.Option(
        "--address",
        help="Ray cluster address (e.g. 'auto', 'HEAD:6379', 'ray://HEAD:10001'); --engine ray.",
    ),
]
WorkersOpt = Annotated[
    int | None,
    typer.Option(
        "--workers",
        help="Tasks at a time (default: the cores this process may use, or the Ray "
        "cluster's CPUs).",
    ),
]


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print ``error: message`` on one line (stderr) and return the Exit to raise.

    Args:
        message: The error.
        code: The exit code.

    Returns:
        ``typer.Exit`` with ``code``, to be raised by the caller.
    """
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


def executor_or_exit(engine: str, address: str | None, workers: int | None):
    """The executor for the options, checked and started now, closed when the command ends.

    The local pool's processes start before any progress bar; Ray is connected. Default: local
    processes on all the cores this process may use.

    Args:
        engine: ``"local"`` or ``"ray"``.
        address: The Ray cluster's address (None: start or join a local one).
        workers: Local processes (None: every core this process may use).

    Returns:
        The started executor.
    """
    from .engine import executor_from_options
    from .errors import ParameterError

    try:
        ex = executor_from_options(engine, address, workers)
    except ParameterError as exc:
        raise fail(str(exc)) from None
    try:
        ex.start()
    except Exception as exc:  # Ray raises ConnectionError, RuntimeError, ValueError, ...
        if engine != "ray":
            raise
        line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        where = address or "a local cluster"
        raise fail(f"cannot start or reach Ray at {where}: {line}") from None
    call_on_exit(ex.close)
    return ex


def sweep_failed(err) -> typer.Exit:
    """Print a :class:`~rehabctl.errors.SweepError` (one line per failed task).

    Args:
        err: The sweep's error.

    Returns:
        ``typer.Exit`` with code 1, to be raised by the caller.
    """
    for line in str(err).splitlines():
        typer.echo(line, err=True)
    return typer.Exit(1)
