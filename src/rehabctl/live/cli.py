"""``rehabctl live``: the browser app (registered in :mod:`rehabctl.cli`)."""

from __future__ import annotations

import signal
import threading
from pathlib import Path
from typing import Annotated

import typer


def live(
    robot: Annotated[str, typer.Option(help="panda, ur10 or point.")] = "panda",
    host: Annotated[
        str, typer.Option(help="Address to serve on (keep 127.0.0.1 unless you mean it).")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="Port (0: any free port).")] = 8080,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", help="Results folder of this run (default results/live/<time>-<robot>)."
        ),
    ] = None,
    realtime: Annotated[
        bool,
        typer.Option("--realtime/--no-realtime", help="Ask for SCHED_FIFO for the 1 kHz loop."),
    ] = True,
    db: Annotated[
        str | None,
        typer.Option("--db", help="Also record the run as a therapy session in this database URL."),
    ] = None,
    patient: Annotated[
        str | None, typer.Option(help="Patient code of the session (with --db).")
    ] = None,
    bench: Annotated[
        float | None,
        typer.Option(
            "--bench",
            help="Benchmark instead of serving: SECONDS of loop timing with a headless browser "
            "attached, plus drag-to-display latency (writes bench.json).",
        ),
    ] = None,
) -> None:
    """A simulated rehabilitation robot in the browser: drag the handle, teach a path, exercise.

    Prints the URL; Ctrl-C brings the robot to a controlled stop, closes the recordings
    (series/live.parquet, metrics.json) and exits.
    """
    from ..devices import ROBOTS

    if robot not in ROBOTS:
        raise typer.BadParameter(f"'--robot' must be one of {', '.join(ROBOTS)}, got {robot!r}")
    if not 0 <= port <= 65535:
        raise typer.BadParameter(f"'--port' must be in [0, 65535], got {port}")
    if out is not None and out.exists() and not out.is_dir():
        raise typer.BadParameter(f"'--out' {str(out)!r} is a file, expected a folder")
    if bench is not None:
        if not bench > 0:
            raise typer.BadParameter(f"'--bench' must be > 0 seconds, got {bench}")
        from .bench import run as run_bench
        from .bench import summary

        typer.echo(
            f"benchmark: 10 drags, then {bench:g} s of loop timing with a browser attached "
            "(and the platform floor beside it)…"
        )
        res = run_bench(robot, bench, out=out)
        typer.echo(summary(res))
        return
    from .app import LiveApp, default_out
    from .loop import LoopProcess

    recorders = ()
    if db is not None:
        from ..errors import RehabctlError
        from .recording import SessionsRecorder

        if not patient:
            raise typer.BadParameter("'--patient' is needed with '--db'")
        try:
            recorders = (SessionsRecorder(db, patient),)
        except RehabctlError as exc:
            raise typer.BadParameter(f"'--db': {exc}") from exc
    typer.echo(f"starting the {robot} loop (building kernels on first use)…")
    loop = LoopProcess(robot, realtime=realtime)
    app = LiveApp(loop, host, port, out or default_out(robot), recorders)
    typer.echo(f"rehabctl live: open {app.url}  (Ctrl-C to stop)")
    done = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: done.set())
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    done.wait()
    typer.echo("stopping: controlled stop, closing the recordings…")
    path = app.close()
    typer.echo(f"recorded → {path}")
