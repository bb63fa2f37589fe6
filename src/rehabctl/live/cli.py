"""``rehabctl live``: the browser app (registered in :mod:`rehabctl.cli`)."""

from __future__ import annotations

import errno
import signal
import socket
import threading
from pathlib import Path
from typing import Annotated

import typer

from .. import cli_checks as check


def check_port(host: str, port: int) -> None:
    """Refuse, before anything starts, a port the page cannot be served on.

    viser moves to the next free port when the one asked for is taken, so a taken port would
    change the page's address silently; it is an error instead. Port 0 asks for any free port
    (the one chosen is printed). The check binds a socket as the server will (SO_REUSEADDR on
    every address of ``host``) and closes it at once.

    Args:
        host: the address to serve on (a name or an IP address).
        port: the TCP port, 0 for any free port.

    Raises:
        ParameterError: the port is in use or cannot be bound (permission, an address that is
            not this machine's), or ``host`` does not resolve.
    """
    from ..errors import ParameterError

    if port == 0:
        return
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise ParameterError(f"'--host' {host!r} does not resolve ({exc.strerror})") from None
    for family, kind, proto, _, addr in infos:
        with socket.socket(family, kind, proto) as sock:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if family == socket.AF_INET6:
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
            try:
                sock.bind(addr)
            except OSError as exc:
                if exc.errno == errno.EADDRINUSE:
                    raise ParameterError(
                        f"'--port' {port} is in use on {host} (another program serves there): "
                        "stop it, choose another port, or give --port 0 for any free port"
                    ) from None
                raise ParameterError(
                    f"'--port' {port} cannot be served on {host} ({exc.strerror})"
                ) from None


def served_url(app, host: str, port: int) -> str:
    """The page's URL, checked: the port asked for, or for ``--port 0`` the one chosen (said
    after the URL).

    Args:
        app: the started :class:`~rehabctl.live.app.LiveApp`.
        host: the address served on.
        port: the port asked for (0: any free port).

    Returns:
        ``http://HOST:PORT`` (followed by ``(--port 0: PORT chosen)`` for port 0).

    Raises:
        ParameterError: the server ended up on another port (taken between the check and the
            start); the caller closes the app.
    """
    from ..errors import ParameterError

    got = app.server.get_port()
    if port == 0:
        return f"{app.url}  (--port 0: {got} chosen)"
    if got != port:
        raise ParameterError(
            f"'--port' {port} was taken on {host} while the app started: choose another port, "
            "or give --port 0 for any free port"
        )
    return app.url


def _robots() -> tuple[str, ...]:
    from ..devices import ROBOTS

    return ROBOTS


def wrench_sources() -> tuple[str, ...]:
    """The values of ``--hand`` (:data:`rehabctl.live.loop.WRENCH_SOURCES`), loaded on use.

    Returns:
        The wrench source names.
    """
    from .loop import WRENCH_SOURCES

    return WRENCH_SOURCES


def is_loopback(host: str) -> bool:
    """Whether every address ``host`` resolves to is a loopback address (127.0.0.0/8, ::1).

    Args:
        host: a name or an IP address.

    Returns:
        True for loopback only (an unresolvable name is not loopback).
    """
    import ipaddress

    try:
        infos = socket.getaddrinfo(host, None)
    except socket.gaierror:
        return False
    return bool(infos) and all(ipaddress.ip_address(i[4][0]).is_loopback for i in infos)


def _device_option(url: str | None) -> str | None:
    if url is None:
        return None
    from ..errors import ParameterError
    from .loop import device_url

    try:
        return device_url(url)
    except ParameterError as exc:
        raise typer.BadParameter(str(exc)) from None


def live(
    ctx: typer.Context,
    device: Annotated[
        str | None,
        typer.Option(
            "--device",
            help="The robot, a device URL: sim:panda (default), sim:ur10, sim:point or "
            "franka://HOST (a Franka through libfranka; franka-sim on 127.0.0.1).",
            callback=_device_option,
        ),
    ] = None,
    robot: Annotated[
        str | None,
        typer.Option(
            help="Alias: --robot NAME is --device sim:NAME (panda, ur10 or point).",
            callback=check.one_of(_robots, "robot"),
        ),
    ] = None,
    hand: Annotated[
        str,
        typer.Option(
            help="On a robot, where the handle's wrench comes from: simulated (the simulated "
            "hand, for franka-sim), estimate (the robot's estimated external wrench) or "
            "sensor (an ATI Net F/T sensor, --sensor). sim: devices have the simulated hand.",
            callback=check.one_of(wrench_sources, "hand"),
        ),
    ] = "simulated",
    sensor: Annotated[
        str | None, typer.Option(help="The F/T sensor's address (with --hand sensor).")
    ] = None,
    host: Annotated[
        str, typer.Option(help="Address to serve on (keep 127.0.0.1 unless you mean it).")
    ] = "127.0.0.1",
    port: Annotated[
        int, typer.Option(help="Port (0: any free port).", callback=check.within(0, 65535))
    ] = 8080,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Results folder of this run (default results/live/<time>-<robot>).",
            callback=check.output_folder,
        ),
    ] = None,
    realtime: Annotated[
        bool,
        typer.Option("--realtime/--no-realtime", help="Ask for SCHED_FIFO for the 1 kHz loop."),
    ] = True,
    db: Annotated[
        str | None,
        typer.Option(
            "--db",
            help="The database of --patient's session (default: $REHABCTL_DB or the user data "
            "directory's rehabctl.db, as for `rehabctl session`).",
            show_default=False,
        ),
    ] = None,
    patient: Annotated[
        str | None,
        typer.Option(help="Also record the run as a therapy session of this patient (code)."),
    ] = None,
    bench: Annotated[
        float | None,
        typer.Option(
            "--bench",
            help="Benchmark instead of serving: SECONDS of loop timing with a headless browser "
            "attached, plus drag-to-display latency (writes bench.json).",
            callback=check.positive,
        ),
    ] = None,
) -> None:
    """A rehabilitation robot in the browser: drag the handle, teach a path, exercise.

    Prints the URL, with this run's secret key (the page refuses requests without it);
    Ctrl-C brings the robot to a controlled stop, closes the recordings
    (series/live.parquet, metrics.json) and exits.
    """
    # the option values are checked while the command line is parsed (cli_checks callbacks)
    url, robot = _device_and_robot(device, robot)
    from .loop import check_hand

    check_hand(url, hand, sensor)
    if bench is not None:
        _run_bench(ctx, url, robot, bench, realtime, out)
        return
    check_port(host, port)
    _warn_unless_loopback(host)
    from .app import default_out

    recorders = _recorders(db, patient)
    _serve(url, hand, sensor, host, port, out or default_out(robot), realtime, recorders)


def _device_and_robot(device: str | None, robot: str | None) -> tuple[str, str]:
    """The device URL of ``--device``/``--robot`` (default sim:panda) and the robot's name
    (``franka`` for a franka:// device); the two options must agree when both are given."""
    if device is not None and robot is not None and device != f"sim:{robot}":
        raise typer.BadParameter(f"'--robot' {robot} contradicts '--device' {device}")
    url = device or f"sim:{robot or 'panda'}"
    return url, (url[4:] if url.startswith("sim:") else "franka")


def _run_bench(ctx: typer.Context, url: str, robot: str, bench: float, realtime: bool, out):
    """``--bench``: refuse the options the benchmark does not use, run it, print its summary."""
    from ..errors import ParameterError
    from .latency import run as run_bench
    from .latency import summary

    if not url.startswith("sim:"):
        raise typer.BadParameter("'--bench' runs on sim: devices (rehabctl bench --device)")
    ignored = check.given(ctx, "host", "port", "db", "patient")
    if not realtime:
        ignored.append("'--no-realtime'")
    if ignored:
        raise ParameterError(
            f"{ignored[0]} is not used with '--bench' (the benchmark serves its own page on "
            "127.0.0.1 on any free port, asks for real-time priority and records no "
            "session): leave it out, or run without --bench"
        )
    typer.echo(
        f"benchmark: 10 drags, then {bench:g} s of loop timing with a browser attached "
        "(and the platform floor beside it)…"
    )
    res = run_bench(robot, bench, out=out)
    typer.echo(summary(res))


def _warn_unless_loopback(host: str) -> None:
    """Warn (on stderr) that a page served on a non-loopback address can be reached by others."""
    if not is_loopback(host):
        typer.echo(
            f"warning: serving on {host}, not a loopback address: anyone who reaches this "
            "port and has the key can drive the robot; prefer 127.0.0.1 with an SSH tunnel "
            "or TLS behind a reverse proxy (docs/live.md)",
            err=True,
        )


def _recorders(db: str | None, patient: str | None) -> tuple:
    """The session recorder of ``--patient``, in ``--db`` or else the default database
    ($REHABCTL_DB or the default location, created there on first use: as ``rehabctl session
    run`` records); none without ``--patient``."""
    from ..errors import ParameterError, RehabctlError

    if not patient:
        if db is not None:  # a database and no patient: nothing would be recorded in it
            raise ParameterError("'--patient' is needed with '--db'")
        return ()
    from ..sessions.cli import open_store
    from .recording import SessionsRecorder

    try:
        open_store(db, write=True).close()  # a named database must exist (`db init`)
        return (SessionsRecorder(db, patient),)
    except RehabctlError as exc:  # the store's message names --db or $REHABCTL_DB
        raise ParameterError(f"'--db': {exc}" if db is not None else str(exc)) from exc


def _serve(url, hand, sensor, host, port, out, realtime: bool, recorders: tuple) -> None:
    """Start the loop and the page, print the URL with its key, wait for Ctrl-C, close."""
    from .app import LiveApp
    from .loop import LoopProcess

    typer.echo(f"starting the {url} loop (building kernels on first use)…")
    # A loop that does not start raises a RehabctlError: the app's one-line `error: …`, exit
    # 2. It is the user's to fix, not a bug: what fails here is the device the options name
    # (a robot or F/T sensor that does not answer, the franka extra not installed, a robot
    # that refuses to start), as `device check` and `study run --live` report it.
    loop = LoopProcess(url, realtime=realtime, hand=hand, sensor=sensor)
    app = LiveApp(loop, host, port, out, recorders)
    try:
        page = served_url(app, host, port)
    except Exception:
        app.close()
        raise
    typer.echo(f"rehabctl live: open {page}; Ctrl-C to stop")
    done = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: done.set())
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    done.wait()
    typer.echo("stopping: controlled stop, closing the recordings…")
    path = app.close()
    typer.echo(f"recorded → {path}")
