"""``rehabctl patient|exercise|session|cohort …``: the sessions layer on the command line.

Every command takes ``--db URL`` (default ``$REHABCTL_DB`` or SQLite in the user data
directory) and ``--series-dir`` (where the Parquet series live for a non-SQLite database).

Databases are created on purpose: a command that reads (``list``, ``report``, ``check``,
``export``) refuses a database that does not exist, and creates nothing; a command that
records creates the default location's database on first use, but a database named by
``--db`` or ``$REHABCTL_DB`` must exist — ``rehabctl db init URL`` creates it (its folder must
exist; a PostgreSQL database is created on its server, and gets the tables on first use).
Bad input — an unknown patient or exercise, a corrupted, locked or too new database, a missing
series file — is one line on stderr and exit code 2, before any work and with nothing written.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import math
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from .. import cli_checks as check
from ..errors import NotFoundError, ParameterError, RehabctlError
from .text import counted

console = Console()
err_console = Console(stderr=True)

DbOpt = Annotated[
    str | None,
    typer.Option(
        "--db",
        help="Database URL or SQLite file (default: $REHABCTL_DB or the user "
        "data directory's rehabctl.db). It must exist: `rehabctl db init URL` creates one "
        "(only the default location is created on first use).",
        show_default=False,
    ),
]
SeriesOpt = Annotated[
    Path | None,
    typer.Option(
        "--series-dir",
        help="Folder of the Parquet series (default: beside a SQLite "
        "file, else $REHABCTL_SERIES_DIR or the user data directory).",
        show_default=False,
        callback=check.not_a_file,
    ),
]

patient_app = typer.Typer(help="Patients (pseudonymous codes only).", no_args_is_help=True)
exercise_app = typer.Typer(
    help="Exercises: path, controller, assistance bounds.", no_args_is_help=True
)
session_app = typer.Typer(help="Therapy sessions: run, list, report, check.", no_args_is_help=True)
cohort_app = typer.Typer(
    help="Virtual-patient cohorts: simulate and compare.", no_args_is_help=True
)
db_app = typer.Typer(help="Session databases: create one on purpose.", no_args_is_help=True)


def _sides() -> tuple[str, ...]:
    from .store import SIDES

    return SIDES


def register(app: typer.Typer) -> None:
    """Add the five command groups to the main ``rehabctl`` app.

    Args:
        app: the main app.
    """
    app.add_typer(patient_app, name="patient")
    app.add_typer(exercise_app, name="exercise")
    app.add_typer(session_app, name="session")
    app.add_typer(cohort_app, name="cohort")
    app.add_typer(db_app, name="db")


def _fail(msg: str) -> None:
    err_console.print(f"error: {msg}", markup=False, highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def clean_errors(fn):
    """Any rehabctl error becomes one line on stderr and exit code 2 (no traceback).

    Args:
        fn: the command function to wrap.

    Returns:
        The wrapped function.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except RehabctlError as exc:
            _fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)

    return wrapper


def _missing(exc: NotFoundError, db: str | None) -> NotFoundError:
    """The store's "no such database" with what to do about it, as the user gave it."""
    import shlex

    from .store import describe_url, is_default_location

    if is_default_location(db):
        return NotFoundError(
            f"no database yet at the default location {describe_url(None)}: `rehabctl db "
            "init` creates it, as does the first command that records (e.g. `rehabctl patient "
            "add`); or give --db for another database"
        )
    given = "$REHABCTL_DB" if db is None else "--db"
    arg = "" if db is None else " " + shlex.quote(db)
    return NotFoundError(f"{exc}: check {given}, or create it with `rehabctl db init{arg}`")


def open_store(db: str | None, series_dir: Path | None = None, write: bool = False):
    """The command's store: a command that reads (``write=False``) needs an existing database
    with the rehabctl tables; one that records creates the default location's on first use
    and needs any other to exist (``rehabctl db init``). Nothing is created when refused.

    Args:
        db: the ``--db`` option (URL or file path); None: ``$REHABCTL_DB`` or the default
            location.
        series_dir: folder of the Parquet series; None: beside a SQLite file.
        write: the command records (see above).

    Returns:
        The open :class:`~rehabctl.sessions.store.SessionStore`.

    Raises:
        NotFoundError: no such database, with what to do about it.
    """
    from .store import SessionStore, is_default_location

    mode = "read" if not write else "create" if is_default_location(db) else "write"
    try:
        return SessionStore.open(db, series_dir=series_dir, mode=mode)
    except NotFoundError as exc:
        raise _missing(exc, db) from None


@contextlib.contextmanager
def _open(db: str | None, series_dir: Path | None, warn: bool = True, write: bool = False):
    """The store for one command (:func:`open_store`); on success, one warning line if series
    files are orphaned, partially written or missing (an interrupted session)."""
    store = open_store(db, series_dir, write)
    try:
        rep = store.consistency() if warn else None
        yield store
    finally:
        store.close()
    if rep is not None and (rep.orphans or rep.partial or rep.missing):
        found = ", ".join(
            f"{len(items)} {name}"
            for name, items in (
                ("orphan series files", rep.orphans),
                ("partial writes", rep.partial),
                ("missing series files", rep.missing),
            )
            if items
        )
        err_console.print(
            f"warning: {found} (see `rehabctl session check`)",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )


# ----------------------------------------------------------------------------- patients
@patient_app.command("add")
@clean_errors
def patient_add(
    code: Annotated[str, typer.Argument(help="Pseudonymous code, e.g. P-017 (never a name).")],
    side: Annotated[
        str,
        typer.Option(
            "--side",
            help="left, right, both, none, unknown.",
            callback=check.one_of(_sides, "side"),
        ),
    ] = "unknown",
    notes: Annotated[str, typer.Option(help="Free notes (no identifying data).")] = "",
    virtual_seed: Annotated[
        int | None,
        typer.Option(
            "--virtual-seed",
            help="Make it a seeded virtual patient (for `session run`).",
            callback=check.non_negative,
        ),
    ] = None,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Add a patient."""
    model = None
    if virtual_seed is not None:
        from ..sim.patient import VirtualPatient

        model = {"virtual": True, **VirtualPatient.sample(virtual_seed).describe()}
    with _open(db, series_dir, write=True) as store:
        p = store.add_patient(code, affected_side=side, notes=notes, model=model)
    console.print(f"patient [bold]{p.code}[/] added (id {p.id})")


@patient_app.command("list")
@clean_errors
def patient_list(db: DbOpt = None, series_dir: SeriesOpt = None) -> None:
    """List patients."""
    with _open(db, series_dir) as store:
        pats = store.patients()
        sessions = store.sessions()
    per = {}
    for s in sessions:
        per[s.patient] = per.get(s.patient, 0) + 1
    t = Table(title=counted(len(pats), "patient"))
    for c in ("id", "code", "side", "virtual", "sessions", "notes"):
        t.add_column(c)
    for p in pats:
        t.add_row(
            str(p.id),
            p.code,
            p.affected_side,
            "yes" if p.model else "",
            str(per.get(p.code, 0)),
            p.notes[:40],
        )
    console.print(t)


@patient_app.command("export")
@clean_errors
def patient_export(
    code: Annotated[str, typer.Argument(help="The patient's code.")],
    out: Annotated[
        Path, typer.Option("--out", help="Output folder.", callback=check.output_folder)
    ] = Path("export"),
    fmt: Annotated[
        str,
        typer.Option(
            "--format",
            help="csv, parquet or both.",
            callback=check.one_of(("csv", "parquet", "both"), "format"),
        ),
    ] = "both",
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Export a patient's repetitions (parameters, measures) and time series as CSV/Parquet."""
    from .reports import export_patient

    formats = ("csv", "parquet") if fmt == "both" else (fmt,)
    with _open(db, series_dir) as store:
        files = export_patient(store, code, out, formats)
    console.print("wrote " + ", ".join(str(f) for f in files))


# ----------------------------------------------------------------------------- exercises
def _pairs(items: list[str] | None, what: str) -> dict[str, str]:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ParameterError(f"'{what}' entries must be NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def _exercise_path_spec(kind: str, path: Path | None, ellipse: str | None) -> dict:
    """The exercise's path spec from '--path'/'--ellipse' (a fixture with neither gets the
    built-in figure-eight)."""
    import json

    if kind == "fixture" and path is None and ellipse is None:
        return {"builtin": "figure-eight"}
    if path is not None and ellipse is not None:
        raise ParameterError("give either '--path' or '--ellipse', not both")
    if path is not None:
        try:
            return {"path": json.loads(path.read_text())}
        except (OSError, ValueError) as exc:
            raise ParameterError(f"'--path' {path}: {exc}") from exc
    if ellipse is not None:
        return {"ellipse": _ellipse_spec(ellipse)}
    raise ParameterError("a vcac exercise needs '--ellipse cx,cy,a,b'")


def _ellipse_spec(ellipse: str) -> dict:
    """'cx,cy,a,b[,height]' as the ellipse part of a path spec."""
    try:
        v = [float(x) for x in ellipse.split(",")]
    except ValueError as exc:
        raise ParameterError(f"'--ellipse' must be cx,cy,a,b[,height], got {ellipse!r}") from exc
    if len(v) not in (4, 5):
        raise ParameterError(f"'--ellipse' must be cx,cy,a,b[,height], got {ellipse!r}")
    return {"center": v[:2], "semi_axes": v[2:4], "height": v[4] if len(v) == 5 else 0.0}


def _controller_params(param: list[str] | None) -> dict[str, float]:
    """'--param NAME=VALUE' entries as numbers."""
    ctrl = {}
    for k, v in _pairs(param, "--param").items():
        try:
            ctrl[k] = float(v)
        except ValueError as exc:
            raise ParameterError(f"'--param {k}' must be a number, got {v!r}") from exc
    return ctrl


def _assistance_bounds(bounds: list[str] | None) -> dict[str, tuple[float, float]]:
    """'--bounds NAME=LOW:HIGH' entries as (low, high) pairs."""
    bnds = {}
    for k, v in _pairs(bounds, "--bounds").items():
        try:
            lo, hi = (float(x) for x in v.split(":"))
        except ValueError as exc:
            raise ParameterError(f"'--bounds {k}' must be LOW:HIGH, got {v!r}") from exc
        bnds[k] = (lo, hi)
    return bnds


@exercise_app.command("add")
@clean_errors
def exercise_add(
    name: Annotated[str, typer.Argument(help="Exercise name.")],
    kind: Annotated[
        str,
        typer.Option(
            help="fixture (guiding fixture) or vcac.",
            callback=check.one_of(("fixture", "vcac"), "kind"),
        ),
    ] = "fixture",
    path: Annotated[
        Path | None,
        typer.Option(
            "--path",
            help="A rehabctl path file (.json) for a fixture.",
            callback=check.input_file,
        ),
    ] = None,
    ellipse: Annotated[
        str | None, typer.Option(help="cx,cy,a,b[,height] in metres (vcac, or a fixture path).")
    ] = None,
    param: Annotated[
        list[str] | None, typer.Option("--param", help="Controller parameter NAME=VALUE.")
    ] = None,
    bounds: Annotated[
        list[str] | None, typer.Option("--bounds", help="Assistance bounds NAME=LOW:HIGH.")
    ] = None,
    repetitions: Annotated[
        int, typer.Option(help="Repetitions per session.", callback=check.positive)
    ] = 5,
    speed: Annotated[
        float, typer.Option(help="Target speed along the path [m/s].", callback=check.positive)
    ] = 0.1,
    channel: Annotated[
        float | None, typer.Option(help="Channel radius [m] (vcac).", callback=check.positive)
    ] = None,
    description: Annotated[str, typer.Option(help="Free text.")] = "",
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Add an exercise (a taught path with the fixture, or an ellipse with VCAC)."""
    from .exercises import Exercise

    spec_path = _exercise_path_spec(kind, path, ellipse)
    ctrl = _controller_params(param)
    bnds = _assistance_bounds(bounds)
    ex = Exercise(
        name=name,
        kind=kind,
        path=spec_path,
        controller=ctrl,
        bounds=bnds,
        repetitions=repetitions,
        speed=speed,
        channel=channel,
        description=description,
    )
    with _open(db, series_dir, write=True) as store:
        store.add_exercise(ex)
    console.print(
        f"exercise [bold]{name}[/] added ({kind}, adaptable: {', '.join(ex.bounds) or 'none'})"
    )


@exercise_app.command("list")
@clean_errors
def exercise_list(db: DbOpt = None, series_dir: SeriesOpt = None) -> None:
    """List exercises (the built-in ones and those added)."""
    with _open(db, series_dir) as store:
        exs = store.exercises()
    t = Table(title="exercises")
    for c in ("name", "kind", "assistance bounds (start)", "reps", "description"):
        t.add_column(c)
    for e in exs:
        b = ", ".join(
            f"{k} ∈ [{lo:g}, {hi:g}] ({e.controller[k]:g})" for k, (lo, hi) in e.bounds.items()
        )
        t.add_row(e.name, e.kind, b, str(e.repetitions), e.description[:60])
    console.print(t)


# ----------------------------------------------------------------------------- sessions
def _virtual_patient(store, code: str):
    """The patient as a virtual patient: its stored model's seed (or one derived from the code),
    with the state after its last recorded repetition."""
    from ..sim.patient import VirtualPatient

    p = store.patient(code)
    seed = (p.model or {}).get("seed")
    if seed is None:
        seed = int.from_bytes(hashlib.sha256(p.code.encode()).digest()[:4], "little")
    vp = VirtualPatient.sample(int(seed))
    sessions = store.sessions(p.code)
    if sessions:
        reps = store.all_repetitions([s.id for s in sessions])
        for s in reversed(sessions):
            if reps[s.id]:
                state = (reps[s.id][-1].params.get("patient") or {}).get("state_after")
                if state:
                    vp.set_state(state)
                break
    return vp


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

    if device is not None and not robot and check.given(ctx, "robot"):
        raise ParameterError(
            f"'--virtual' (the virtual loop, no device) contradicts '--device {device}': "
            "leave one out"
        )
    url = _device_url(device, robot, franka_sim)
    with _open(db, series_dir, write=True) as store:
        ex = store.exercise(exercise)
        vp = _virtual_patient(store, patient)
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
    t = Table(title=counted(len(sessions), "session") + (f" of {patient}" if patient else ""))
    for c in (
        "id",
        "patient",
        "exercise",
        "started (UTC)",
        "status",
        "assistance",
        "reps",
        "source",
    ):
        t.add_column(c)
    for s in sessions[-limit:]:
        t.add_row(
            str(s.id),
            s.patient,
            s.exercise,
            f"{s.started_at:%Y-%m-%d %H:%M}",
            s.status,
            s.assistance,
            str(s.repetitions),
            s.source,
        )
    console.print(t)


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

    with _open(db, series_dir) as store:
        page = session_report(store, session_id, out or Path(f"session-{session_id}"))
    console.print(f"report: {page}")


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


# ----------------------------------------------------------------------------- databases
@db_app.command("init")
@clean_errors
def db_init(
    url: Annotated[
        str | None,
        typer.Argument(
            help="SQLite file or URL, or postgresql://… (default: $REHABCTL_DB or the user "
            "data directory's rehabctl.db).",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Create a session database (a SQLite file whose folder exists, or the tables in an
    existing PostgreSQL database). One that exists already is left as it is."""
    from .store import SessionStore, describe_url

    where = describe_url(url)
    try:
        store = SessionStore.open(url, mode="read")
        verb = "exists already"
    except NotFoundError:
        store = SessionStore.open(url, mode="create")
        verb = "created"
    with store:
        rev = store.schema_revision()
        series = store.series_root
    console.print(
        f"database {where} {verb} (schema revision {rev}; series files in {series})",
        markup=False,
        highlight=False,
        soft_wrap=True,
    )


# ----------------------------------------------------------------------------- cohorts
@cohort_app.command("simulate")
@clean_errors
def cohort_simulate(
    patients: Annotated[
        int, typer.Option("--patients", help="Virtual patients.", callback=check.positive)
    ] = 20,
    sessions: Annotated[
        int, typer.Option("--sessions", help="Sessions per patient.", callback=check.positive)
    ] = 10,
    repetitions: Annotated[
        int | None,
        typer.Option(help="Per session (default: exercise's).", callback=check.positive),
    ] = None,
    assistance: Annotated[
        str,
        typer.Option(
            help="fixed, adaptive or both.",
            callback=check.one_of(("fixed", "adaptive", "both"), "assistance"),
        ),
    ] = "both",
    exercise: Annotated[str, typer.Option(help="Exercise name.")] = "figure-eight",
    robot: Annotated[bool, typer.Option("--robot/--virtual", help="Panda in the loop.")] = False,
    cohort: Annotated[
        str, typer.Option("--cohort", help="Cohort name (resumes if it exists).")
    ] = "default",
    seed: Annotated[
        int, typer.Option(help="Root seed of the patients.", callback=check.non_negative)
    ] = 0,
    engine: Annotated[str, typer.Option(help="Executor: local or ray.")] = "local",
    address: Annotated[
        str | None, typer.Option(help="Ray cluster address (with --engine ray).")
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(help="Parallel tasks (default: the cores available)."),
    ] = None,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Simulate a cohort of virtual patients through sessions into the database."""
    from ..cli_engine import executor_or_exit
    from .cohort import CONDITIONS, simulate_cohort

    conds = list(CONDITIONS) if assistance == "both" else [assistance]
    executor = executor_or_exit(engine, address, workers)  # started before the progress bar
    with executor, _open(db, series_dir, write=True) as store:
        ex = store.exercise(exercise)
        if robot and ex.kind != "fixture":
            raise ParameterError(f"'--robot' needs a fixture exercise; {ex.name!r} is {ex.kind}")
        reps = repetitions or ex.repetitions
        with check.progress_bar(console, "courses") as bar:
            # one course = one patient's sessions in one condition
            task = bar.add_task(
                f"cohort {cohort}: {counted(patients, 'patient')} × "
                f"{counted(len(conds), 'condition')}",
                total=patients * len(conds),
            )
            res = simulate_cohort(
                store,
                cohort,
                ex,
                patients=patients,
                sessions=sessions,
                repetitions=reps,
                conditions=conds,
                seed=seed,
                robot=robot,
                executor=executor,
                progress=lambda t: bar.update(
                    task, advance=1, description=f"cohort {cohort}: {t.code}"
                ),
            )
    console.print(
        f"cohort [bold]{cohort}[/]: {res['written']} courses written ({res['repetitions']} "
        f"repetitions), {res['skipped']} already complete → `rehabctl cohort report --cohort {cohort}`"
    )


@cohort_app.command("report")
@clean_errors
def cohort_report_cmd(
    cohort: Annotated[str, typer.Option("--cohort", help="Cohort name.")] = "default",
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Folder (default cohort-NAME).", callback=check.output_folder),
    ] = None,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Fixed vs adaptive: figures over sessions and a table with 95 % confidence intervals."""
    from .reports import cohort_report

    with _open(db, series_dir) as store:
        page = cohort_report(store, cohort, out or Path(f"cohort-{cohort}"))
    console.print(f"report: {page}")


@cohort_app.command("list")
@clean_errors
def cohort_list(db: DbOpt = None, series_dir: SeriesOpt = None) -> None:
    """List cohorts."""
    with _open(db, series_dir) as store:
        cs = store.cohorts()
    if not cs:
        raise NotFoundError("no cohorts in this database (run `rehabctl cohort simulate`)")
    for c in cs:
        console.print(
            f"{c['id']}: {c['name']} (seed {c['seed']}, {c['created_at']:%Y-%m-%d %H:%M})"
        )
