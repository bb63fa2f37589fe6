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
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from .. import cli_checks as check
from ..errors import NotFoundError, RehabctlError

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

db_app = typer.Typer(help="Session databases: create one on purpose.", no_args_is_help=True)


def register(app: typer.Typer) -> None:
    """Add the five command groups to the main ``rehabctl`` app.

    Args:
        app: the main app.
    """
    from .cli_cohorts import cohort_app
    from .cli_patients import exercise_app, patient_app
    from .cli_sessions import session_app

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


def print_table(title: str, columns: Iterable[str], rows: Iterable[Sequence[str]]) -> None:
    """Print a table of the records a command lists (``patient list``, ``study status``, …).

    Args:
        title: the table's title.
        columns: the column headings.
        rows: the rows, one string per column.
    """
    t = Table(title=title)
    for c in columns:
        t.add_column(c)
    for row in rows:
        t.add_row(*row)
    console.print(t)


def write_report(
    report: Callable, key, folder: Path, db: str | None, series_dir: Path | None, note: str = ""
) -> None:
    """The ``report`` commands: ``report(store, key, folder)`` on the database, then its page.

    Args:
        report: writes the report, e.g. :func:`rehabctl.sessions.reports.session_report`, and
            returns its page.
        key: what the report is of (a session id, a cohort or study name).
        folder: the folder to write.
        db, series_dir: the ``--db`` and ``--series-dir`` options (:func:`open_store`).
        note: said after the page's path.
    """
    with _open(db, series_dir) as store:
        page = report(store, key, folder)
    console.print(f"report: {page}{note}")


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
