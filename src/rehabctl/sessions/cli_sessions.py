"""``rehabctl session run|list|report|check``: therapy sessions on the command line (the options
and the store as in :mod:`rehabctl.sessions.cli`)."""

from __future__ import annotations

import contextlib
import math
from pathlib import Path
from typing import Annotated

import typer

from .. import cli_checks as check
from ..errors import ParameterError
from .cli import (
    DbOpt,
    SeriesOpt,
    _open,
    clean_errors,
    console,
    err_console,
    print_table,
    write_report,
)
from .text import counted

session_app = typer.Typer(help="Therapy sessions: run, list, report, check.", no_args_is_help=True)


@session_app.command("run")
@clean_errors
def session_run(
    ctx: typer.Context,
    patient: Annotated[str, typer.Option("--patient", help="Patient code.")],
    exercise: Annotated[str, typer.Option("--exercise", help="Exercise name.")],
    repetitions: Annotated[
        int | None, typer.Option(help="Default: the exercise's.", callback=check.positive)
    ] = None,
    assistance: Annotated[
        str,
        typer.Option(
            help="fixed or adaptive.", callback=check.one_of(("fixed", "adaptive"), "assistance")
        ),
    ] = "adaptive",
    robot: Annotated[
        bool,
        typer.Option(
            "--robot/--virtual", help="The Panda in the loop: an alias of --device sim:panda."
        ),
    ] = False,
    device: Annotated[
        str | None,
        typer.Option(
            "--device",
            help="Run through a device: sim:panda, or franka://HOST with --franka-sim.",
            show_default=False,
        ),
    ] = None,
    franka_sim: Annotated[
        bool,
        typer.Option(
            "--franka-sim",
            help="The franka:// robot is franka-sim (its O_T_EE corrected; the patient is "
            "simulated, its force added as joint torques).",
        ),
    ] = False,
    operator: Annotated[str, typer.Option(help="Who runs it (a code).")] = "",
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Run one session with the patient as a virtual patient (simulated), recording every
    repetition as it finishes (one transaction each). With --device (or --robot) the exercise
    runs through the device; a device fault stops the arm, and the session is marked aborted
    with the repetitions recorded so far kept (exit code 1)."""
    from .adaptation import AssistAsNeeded
    from .patients import virtual_patient

    if device is not None and not robot and check.given(ctx, "robot"):
        raise ParameterError(
            f"'--virtual' (the virtual loop, no device) contradicts '--device {device}': "
            "leave one out"
        )
    url = _device_url(device, robot, franka_sim)
    with _open(db, series_dir, write=True) as store:
        ex = store.exercise(exercise)
        vp = virtual_patient(store, patient)
        store.check_writable()
        aan = AssistAsNeeded(ex)
        assist = _starting_assistance(store, patient, ex, assistance)
        n = repetitions or ex.repetitions
        runtime = _session_runtime(ex, url, franka_sim)
        rec = store.start_session(patient, ex.name, operator, assistance=assistance, source="cli")
        aborted, kept = _record_repetitions(rec, runtime, url, vp, aan, assist, assistance, n)
    if aborted is not None:
        err_console.print(
            f"session {rec.id} aborted: {aborted}; {counted(kept, 'repetition')} kept",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
        raise typer.Exit(1)
    console.print(f"session [bold]{rec.id}[/] complete: {n} repetitions of {ex.name} for {patient}")


def _starting_assistance(store, patient: str, ex, assistance: str) -> dict:
    """The session's first assistance: the exercise's, or with adaptive assistance where the
    last session of this exercise ended."""
    assist = ex.assistance()
    if assistance == "adaptive":  # continue where the last session of this exercise ended
        prev = store.sessions(patient, ex.name)
        reps = store.all_repetitions([s.id for s in prev])
        for s in reversed(prev):
            if reps[s.id]:
                last = reps[s.id][-1].params
                assist = dict(last.get("assistance_next") or last.get("assistance") or assist)
                break
    return assist


def _session_runtime(ex, url: str | None, franka_sim: bool):
    """The session's runtime: the virtual loop, or the device at ``url`` opened (and a robot
    connected: an unreachable one is one line, exit 2, no session)."""
    from .simulate import DeviceRuntime, ExerciseRuntime

    if url is None:
        return ExerciseRuntime.create(ex, False)
    opts = {}
    if franka_sim:
        from ..devices.franka_sim import FrankaSim

        opts = FrankaSim.device_options()
    runtime = DeviceRuntime(ex, url, opts)
    dev = runtime.open()
    if hasattr(dev, "connect"):
        dev.connect()  # an unreachable robot: one line, exit 2, no session
    return runtime


def _record_repetitions(rec, runtime, url, vp, aan, assist, assistance: str, n: int):
    """The session's ``n`` repetitions, each recorded as it finishes, under a progress bar; a
    device fault logs it, ends the session aborted and stops. Returns (the fault or None, the
    repetitions kept)."""
    from .simulate import DeviceFaulted, practice

    aborted, kept = None, 0
    with (
        rec,
        contextlib.closing(runtime) if url else contextlib.nullcontext(),
        check.progress_bar(console) as bar,
    ):
        task = bar.add_task(f"session {rec.id}", total=n)
        for _ in range(n):
            try:
                res = runtime.run(vp, assist)
            except DeviceFaulted as exc:
                aborted = exc
                rec.log_event("fault", str(exc), exc.info)
                rec.end("aborted")
                break
            practice(vp, res)
            res.params["assistance_level"] = aan.level(assist)
            if assistance == "adaptive":
                up = aan.update(assist, res.measures)
                assist = up.assistance
                res.params["assistance_next"] = dict(assist)
                res.events.extend(up.events)
            r = rec.add_repetition(res.series, res.params, res.measures, res.events)
            kept += 1
            m = r.measures
            bar.update(
                task,
                advance=1,
                description=(
                    f"session {rec.id}: rep {r.index + 1} RMS {m['rms_deviation_m'] * 1e3:.1f} mm, "
                    f"SPARC {m['sparc'] if m['sparc'] is not None else math.nan:.2f}"
                ),
            )
    return aborted, kept


def _device_url(device: str | None, robot: bool, franka_sim: bool) -> str | None:
    """The device of ``session run``: ``--robot`` is ``--device sim:panda``; a franka:// robot
    must be franka-sim (the patient is simulated: its force would push a real arm)."""
    from ..devices import parse_device_url

    if robot and device not in (None, "sim:panda"):
        raise ParameterError(f"'--robot' means --device sim:panda; got --device {device}")
    url = "sim:panda" if robot and device is None else device
    if url is None:
        if franka_sim:
            raise ParameterError("'--franka-sim' needs --device franka://HOST")
        return None
    try:
        scheme, target = parse_device_url(url)
    except ParameterError as exc:
        raise ParameterError(f"'--device': {exc}") from exc
    if scheme == "sim" and target != "panda":
        raise ParameterError(
            f"'--device': a session runs on sim:panda or franka://HOST, got {url!r}"
        )
    if scheme == "franka" and not franka_sim:
        raise ParameterError(
            f"'--device {url}': session run simulates the patient, whose force the robot would "
            "apply to itself; on a real arm the person exercises through `rehabctl live "
            "--device`. For franka-sim add --franka-sim"
        )
    if scheme != "franka" and franka_sim:
        raise ParameterError(f"'--franka-sim' needs a franka:// device, got {url!r}")
    return url


@session_app.command("list")
@clean_errors
def session_list(
    patient: Annotated[str | None, typer.Option("--patient", help="Only this patient.")] = None,
    limit: Annotated[
        int, typer.Option(help="Show at most the last N.", callback=check.positive)
    ] = 50,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """List sessions (newest last)."""
    with _open(db, series_dir) as store:
        sessions = store.sessions(patient)
    print_table(
        counted(len(sessions), "session") + (f" of {patient}" if patient else ""),
        ("id", "patient", "exercise", "started (UTC)", "status", "assistance", "reps", "source"),
        [
            (
                str(s.id),
                s.patient,
                s.exercise,
                f"{s.started_at:%Y-%m-%d %H:%M}",
                s.status,
                s.assistance,
                str(s.repetitions),
                s.source,
            )
            for s in sessions[-limit:]
        ],
    )


@session_app.command("report")
@clean_errors
def session_report_cmd(
    session_id: Annotated[
        int, typer.Argument(help="Session id (see `session list`).", callback=check.positive)
    ],
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Folder (default session-ID).", callback=check.output_folder),
    ] = None,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """An HTML page with the patient's progress over sessions and this session's details."""
    from .reports import session_report

    write_report(session_report, session_id, out or Path(f"session-{session_id}"), db, series_dir)


@session_app.command("check")
@clean_errors
def session_check(
    hashes: Annotated[bool, typer.Option("--hashes/--no-hashes", help="Verify SHA-256.")] = True,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Database integrity (SQLite: PRAGMA integrity_check), orphan series files, missing or
    changed series files, sessions never ended. Exit code 2 if the data is damaged."""
    with _open(db, series_dir, warn=False) as store:
        rep = store.check(verify_hashes=hashes)
    console.print(rep.summary(), markup=False)
    for label, items in (("orphan", rep.orphans), ("partial", rep.partial)):
        for f in items[:20]:
            console.print(f"  {label}: {f}", markup=False)
    for rid, f in rep.missing[:20]:
        console.print(f"  missing: {f} (repetition id {rid})", markup=False)
    for rid, f in rep.mismatched[:20]:
        console.print(f"  changed: {f} (repetition id {rid})", markup=False)
    if not rep.ok:
        raise typer.Exit(2)
