"""``rehabctl live``: the browser app (registered in :mod:`rehabctl.cli`)."""

from __future__ import annotations

import signal
import threading
from pathlib import Path
from typing import Annotated

import typer

from .. import cli_checks as check


def _robots() -> tuple[str, ...]:
    from ..devices import ROBOTS

    return ROBOTS


def live(
    robot: Annotated[
        str, typer.Option(help="panda, ur10 or point.", callback=check.one_of(_robots, "robot"))
    ] = "panda",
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
            callback=check.positive,
        ),
    ] = None,
) -> None:
    """A simulated rehabilitation robot in the browser: drag the handle, teach a path, exercise.

    Prints the URL; Ctrl-C brings the robot to a controlled stop, closes the recordings
    (series/live.parquet, metrics.json) and exits.
    """
    # the option values are checked while the command line is parsed (cli_checks callbacks)
    if bench is not None:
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
