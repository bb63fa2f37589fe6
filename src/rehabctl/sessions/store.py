"""The session store: patients, exercises, sessions and repetitions in a database, time series
as Parquet files beside it.

Public API (what the CLI, the cohort runner and the live app use)::

    store = SessionStore.open("sqlite:///therapy.db")      # or None: $REHABCTL_DB / default
    patient = store.add_patient("P-017", affected_side="left")
    with store.start_session("P-017", "figure-eight", operator="th-02") as session:
        rep = session.add_repetition(series, params, events=[...])  # one transaction
    store.check()                                            # integrity, orphans, missing

Storage rules:

* URL: ``sqlite:///PATH`` (the default is ``rehabctl.db`` in the user data directory of
  :mod:`platformdirs`), ``postgresql://…`` (driven by psycopg 3), or ``$REHABCTL_DB``. A bare
  file path means SQLite.
* Databases are created on purpose (``mode`` of :meth:`SessionStore.open`): ``"read"`` refuses
  a database that does not exist or holds no rehabctl tables, ``"write"`` refuses one that does
  not exist (an empty PostgreSQL database or SQLite file gets the schema), ``"create"`` creates
  a missing SQLite file. No folder is ever created for a database, except the default
  location's; a PostgreSQL database is never created (the server's owner creates it).
* The schema is versioned by the Alembic migrations shipped in this package and upgraded on
  open; a database whose revision this code does not know (written by a newer rehabctl) is
  refused with :class:`~rehabctl.errors.SchemaVersionError` before anything is written.
* SQLite runs in WAL mode with foreign keys on and ``synchronous=FULL``; a busy database waits
  ``timeout`` seconds (URL query ``?timeout=…``, default 5) and then fails with
  :class:`~rehabctl.errors.StoreError`.
* Series live under the series folder: ``<db stem>-series/`` beside a SQLite file, else
  ``series_dir`` / ``$REHABCTL_SERIES_DIR`` / the user data directory. Rows reference them by
  relative path and SHA-256.
* One repetition = one transaction: the Parquet file is written under a temporary name,
  fsynced, renamed into place (and the folder fsynced), then its row (with measures and
  events) is committed. A crash loses at most the repetition in progress; its file, if
  already renamed, is an *orphan* that :meth:`SessionStore.consistency` reports.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import hashlib
import math
import os
import re
import uuid
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from sqlalchemy import create_engine, event, func, inspect, select, text
from sqlalchemy import exc as sa_exc
from sqlalchemy.engine import URL, Engine, make_url
from sqlalchemy.orm import Session as OrmSession

from .._json import jsonable
from ..errors import NotFoundError, ParameterError, SchemaVersionError, StoreError
from . import measures as _measures
from . import models as m
from .exercises import BUILTIN, Exercise

SIDES = ("left", "right", "both", "none", "unknown")
SOURCES = ("cli", "cohort", "live", "api")
ASSISTANCE = ("fixed", "adaptive")
_CODE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.:/-]{0,63}$")


# ----------------------------------------------------------------------------- records
@dataclass(frozen=True)
class PatientRecord:
    id: int
    code: str
    affected_side: str
    notes: str
    model: dict | None
    cohort_id: int | None
    created_at: dt.datetime


@dataclass(frozen=True)
class SessionRecord:
    id: int
    patient: str  # the patient's code
    exercise: str  # the exercise's name
    operator: str
    started_at: dt.datetime
    ended_at: dt.datetime | None
    status: str
    assistance: str
    condition: str | None
    source: str
    repetitions: int
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class RepetitionRecord:
    id: int
    session_id: int
    index: int
    started_at: dt.datetime
    duration_s: float
    params: dict
    measures: dict
    series_path: str
    series_sha256: str
    series_rows: int


@dataclass(frozen=True)
class EventRecord:
    id: int
    session_id: int
    repetition_id: int | None
    kind: str
    message: str
    t: float | None
    data: dict


@dataclass
class ConsistencyReport:
    """What :meth:`SessionStore.check` and :meth:`SessionStore.consistency` find."""

    integrity: str  # "ok", "not applicable (…)", or the database's own messages
    orphans: list[str] = field(default_factory=list)  # files (relative) with no row
    partial: list[str] = field(default_factory=list)  # temporary files of unfinished writes
    missing: list[tuple[int, str]] = field(default_factory=list)  # (repetition id, file)
    mismatched: list[tuple[int, str]] = field(default_factory=list)  # hash differs
    open_sessions: list[int] = field(default_factory=list)  # never ended (interrupted?)
    hashes_checked: bool = False

    @property
    def ok(self) -> bool:
        return (self.integrity in ("ok",) or self.integrity.startswith("not applicable")) and not (
            self.missing or self.mismatched
        )

    def summary(self) -> str:
        """The report in one line, for a message.

        Returns:
            ``"integrity: …"`` followed by a count of each non-empty finding, ``;``-separated.
        """
        parts = [f"integrity: {self.integrity}"]
        for name, items in (
            ("orphan series files", self.orphans),
            ("partial writes", self.partial),
            ("missing series files", self.missing),
            ("series files changed since written", self.mismatched),
            ("sessions never ended", self.open_sessions),
        ):
            if items:
                parts.append(f"{len(items)} {name}")
        return "; ".join(parts)


# ----------------------------------------------------------------------------- helpers
OPEN_MODES = ("read", "write", "create")


def default_url() -> str:
    """``$REHABCTL_DB`` or SQLite ``rehabctl.db`` in the user data directory.

    Returns:
        The database URL (``$REHABCTL_DB`` as it is set, else a ``sqlite:///`` URL).
    """
    env = os.environ.get("REHABCTL_DB")
    if env:
        return env
    import platformdirs

    return f"sqlite:///{Path(platformdirs.user_data_dir('rehabctl')) / 'rehabctl.db'}"


def is_default_location(url: str | None) -> bool:
    """Whether ``url`` means the default location: no URL given and no ``$REHABCTL_DB``.

    Args:
        url: the URL or path the user gave, or None.

    Returns:
        True if ``url`` is None and ``$REHABCTL_DB`` is unset or empty.
    """
    return url is None and not os.environ.get("REHABCTL_DB")


def describe_url(url: str | None) -> str:
    """The database as a user should read it in a message.

    Args:
        url: a database URL or file path; None: :func:`default_url`.

    Returns:
        A SQLite file's absolute path, else the URL without its password.
    """
    u = normalise_url(url)
    if u.get_backend_name() == "sqlite":
        return str(Path(u.database).expanduser().absolute())
    return u.render_as_string(hide_password=True)


def _sqlite_file_ready(db_file: Path, mode: str, default: bool) -> None:
    """Refuse (nothing created) what ``mode`` does not allow for a SQLite file; create the
    default location's folder when creating there."""
    if db_file.is_dir():
        raise StoreError(f"database {db_file} is a folder, not a SQLite file")
    if db_file.exists():
        if mode == "read" and db_file.stat().st_size == 0:
            raise NotFoundError(f"database {db_file} is empty (no rehabctl tables yet)")
        return
    if mode != "create":
        raise NotFoundError(f"database {db_file} does not exist")
    parent = db_file.parent
    if parent.is_dir():
        return
    if default:
        parent.mkdir(parents=True, exist_ok=True)
        return
    if parent.exists():
        raise StoreError(f"cannot create database {db_file}: {parent} is not a folder")
    raise StoreError(
        f"cannot create database {db_file}: folder {parent} does not exist (rehabctl creates "
        "no folder for a database: create it first, or check the path)"
    )


def normalise_url(url: str | None) -> URL:
    """A SQLAlchemy URL: bare paths → SQLite, ``postgresql://`` → the psycopg 3 driver.

    Args:
        url: a SQLite or PostgreSQL URL, or a file path (made absolute); None:
            :func:`default_url`.

    Returns:
        The parsed URL.

    Raises:
        ParameterError: not a URL, not SQLite or PostgreSQL, or a SQLite URL without a file
            (in-memory).
    """
    raw = default_url() if url is None else str(url)
    if "://" not in raw:
        raw = f"sqlite:///{Path(raw).expanduser().absolute()}"
    try:
        u = make_url(raw)
    except sa_exc.ArgumentError as exc:
        raise ParameterError(f"'--db' must be a database URL or a file path, got {raw!r}") from exc
    if u.drivername in ("postgresql", "postgres"):
        u = u.set(drivername="postgresql+psycopg")
    if u.get_backend_name() not in ("sqlite", "postgresql"):
        raise ParameterError(
            f"'--db' must be a SQLite or PostgreSQL URL, got {u.render_as_string(hide_password=True)!r}"
        )
    if u.get_backend_name() == "sqlite" and u.database in (None, "", ":memory:"):
        raise ParameterError("'--db' must name a SQLite file (series files live beside it)")
    return u


def _migrations_dir() -> str:
    return str(resources.files("rehabctl.sessions") / "migrations")


def _alembic_config(connection=None):
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", _migrations_dir())
    cfg.attributes["connection"] = connection
    return cfg


def head_revision() -> str:
    """The newest revision of the packaged Alembic migrations.

    Returns:
        The head revision id.
    """
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(_alembic_config()).get_current_head()


def _finite_json(d: Mapping[str, Any]) -> dict:
    """JSON-ready copy (numpy → Python) with NaN/±inf as None (JSON has no NaN; PostgreSQL
    refuses it)."""

    def conv(x):
        if isinstance(x, np.ndarray):
            x = x.tolist()
        elif isinstance(x, np.generic):
            x = x.item()
        if isinstance(x, dict):
            return {str(k): conv(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [conv(v) for v in x]
        if isinstance(x, float) and not math.isfinite(x):
            return None
        return jsonable(x)

    return conv(dict(d))


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system lets a directory be fsynced
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def sha256_file(path: Path) -> str:
    """The SHA-256 of a file's bytes, read in 1 MiB chunks.

    Args:
        path: the file.

    Returns:
        The digest as 64 hex digits.
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _check_series(series: Mapping[str, Any]) -> dict[str, np.ndarray]:
    if not isinstance(series, Mapping) or not series:
        raise ParameterError("'series' must be a non-empty mapping of column name -> 1-D array")
    cols, n = {}, None
    for name, values in series.items():
        arr = np.asarray(values)
        if arr.ndim != 1 or arr.dtype.kind not in "fiub":
            raise ParameterError(f"series column {name!r} must be a 1-D numeric array")
        if n is None:
            n = len(arr)
        if len(arr) != n:
            raise ParameterError(f"series column {name!r} has {len(arr)} rows, expected {n}")
        cols[str(name)] = arr
    for need in ("t", "x_1", "x_2", "x_3"):
        if need not in cols:
            raise ParameterError(f"the series needs a {need!r} column")
    return cols


def _db_error(exc: Exception, url: URL) -> StoreError:
    """One line for a database failure (the driver's first line, no traceback)."""
    orig = getattr(exc, "orig", None) or exc
    msg = str(orig).strip().splitlines()[0] if str(orig).strip() else type(orig).__name__
    where = url.render_as_string(hide_password=True)
    if url.get_backend_name() == "postgresql":
        if re.search(r'database ".*" does not exist', msg):
            return StoreError(
                f"database {where} does not exist on its server ({msg.split('FATAL:')[-1].strip()}):"
                " check the URL, or have it created there (createdb, CREATE DATABASE)"
            )
        if "connection failed" in msg or "resolve host" in msg or "timeout" in msg:
            return StoreError(f"database {where} cannot be reached ({msg}): is the server running?")
    if "locked" in msg or "busy" in msg:
        return StoreError(f"database {where} is locked by another process ({msg}); try again")
    if "not a database" in msg or "malformed" in msg or "corrupt" in msg:
        return StoreError(f"database {where} is corrupted ({msg})")
    return StoreError(f"database {where}: {msg}")


# ----------------------------------------------------------------------------- the store
class SessionStore:
    """Open with :meth:`open`; close with :meth:`close` (or use as a context manager)."""

    def __init__(self, engine: Engine, url: URL, series_root: Path) -> None:
        self.engine, self.url, self.series_root = engine, url, series_root

    # ------------------------------------------------------------------ opening
    @classmethod
    def open(
        cls,
        url: str | None = None,
        *,
        series_dir: str | os.PathLike | None = None,
        mode: str = "create",
    ) -> SessionStore:
        """Connect, migrate to the current schema (refusing a newer one) and return the store.

        Args:
            url: SQLite or PostgreSQL URL, or a file path; ``None``: ``$REHABCTL_DB`` or the
                default location.
            series_dir: folder of the Parquet series (default: beside a SQLite file).
            mode: ``"read"`` — the database must exist and hold the rehabctl tables;
                ``"write"`` — it must exist (a SQLite file, a PostgreSQL database), an empty
                one gets the schema; ``"create"`` — a missing SQLite file is created too. A
                folder is never created, except the default location's.

        Returns:
            The open store.

        Raises:
            NotFoundError: no such database, or no rehabctl tables in ``"read"`` mode.
            StoreError: unreachable, locked, corrupted, a missing folder.
            SchemaVersionError: the database's schema is newer than this rehabctl's.

        Nothing is created or written in any of these cases.
        """
        if mode not in OPEN_MODES:
            raise ParameterError(f"'mode' must be one of {', '.join(OPEN_MODES)}, got {mode!r}")
        default = is_default_location(url)
        u = normalise_url(url)
        sqlite = u.get_backend_name() == "sqlite"
        if sqlite:
            db_file = Path(u.database).expanduser().absolute()
            _sqlite_file_ready(db_file, mode, default)
            root = Path(series_dir) if series_dir else db_file.parent / f"{db_file.stem}-series"
            engine = create_engine(u)

            @event.listens_for(engine, "connect")
            def _pragmas(dbapi_conn, _record) -> None:
                cur = dbapi_conn.cursor()
                cur.execute("PRAGMA foreign_keys=ON")
                cur.execute("PRAGMA journal_mode=WAL")
                cur.execute("PRAGMA synchronous=FULL")
                cur.close()

        else:
            env = os.environ.get("REHABCTL_SERIES_DIR")
            if series_dir or env:
                root = Path(series_dir or env)
            else:
                import platformdirs

                tag = re.sub(r"[^A-Za-z0-9_.-]", "_", f"{u.host}_{u.port}_{u.database}")
                root = Path(platformdirs.user_data_dir("rehabctl")) / "series" / tag
            engine = create_engine(u, pool_pre_ping=True)
        store = cls(engine, u, root.expanduser().absolute())
        try:
            store._migrate(create_schema=mode != "read")
        except (StoreError, SchemaVersionError, NotFoundError):
            engine.dispose()
            raise
        except sa_exc.SQLAlchemyError as exc:
            engine.dispose()
            raise _db_error(exc, u) from exc
        return store

    def _migrate(self, create_schema: bool = True) -> None:
        from alembic import command
        from alembic.runtime.migration import MigrationContext
        from alembic.script import ScriptDirectory

        script = ScriptDirectory.from_config(_alembic_config())
        known = {r.revision for r in script.walk_revisions()}
        head = script.get_current_head()
        with self.engine.connect() as conn:
            current = set(MigrationContext.configure(conn).get_current_heads())
            tables = set(inspect(conn).get_table_names())
        where = self.url.render_as_string(hide_password=True)
        unknown = current - known
        if unknown:
            raise SchemaVersionError(
                f"database {where} has schema revision {', '.join(sorted(unknown))}, newer than "
                f"this rehabctl knows (head {head}): upgrade rehabctl to use it"
            )
        if not current and tables & {"patients", "sessions", "repetitions"}:
            raise StoreError(f"database {where} has session tables but no schema version")
        if not current and not create_schema:
            raise NotFoundError(f"database {where} holds no rehabctl tables yet")
        if current == {head}:
            return
        with self.engine.begin() as conn:
            command.upgrade(_alembic_config(conn), "head")

    def schema_revision(self) -> str | None:
        """The Alembic revision the database is at.

        Returns:
            The revision id, or None if the database has no Alembic version.
        """
        from alembic.runtime.migration import MigrationContext

        with self.engine.connect() as conn:
            return MigrationContext.configure(conn).get_current_revision()

    def close(self) -> None:
        self.engine.dispose()

    def __enter__(self) -> SessionStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def is_sqlite(self) -> bool:
        return self.url.get_backend_name() == "sqlite"

    def __repr__(self) -> str:
        return f"SessionStore({self.url.render_as_string(hide_password=True)!r})"

    # ------------------------------------------------------------------ transactions
    @contextlib.contextmanager
    def _session(self, write: bool = False) -> Iterator[OrmSession]:
        """An ORM session; with ``write`` one transaction committed at the end (rolled back on
        any error). Database errors become :class:`StoreError`."""
        s = OrmSession(self.engine, expire_on_commit=False)
        try:
            if write and self.is_sqlite:
                s.execute(text("BEGIN IMMEDIATE"))  # take the write lock now, not mid-way
            yield s
            if write:
                s.commit()
        except sa_exc.SQLAlchemyError as exc:
            s.rollback()
            raise _db_error(exc, self.url) from exc
        except BaseException:
            s.rollback()
            raise
        finally:
            s.close()

    def transaction(self):
        """One write transaction as an ORM session, committed at the end and rolled back on any
        error (database errors become StoreError) — for the layers above that keep their own
        tables in this database (:mod:`rehabctl.study`)."""
        return self._session(write=True)

    def reader(self):
        """A read-only ORM session (database errors become StoreError)."""
        return self._session()

    def check_writable(self) -> None:
        """Fail now (StoreError) if the database cannot take a write (locked, read-only)."""
        with self._session(write=True):
            pass

    # ------------------------------------------------------------------ patients
    def add_patient(
        self,
        code: str,
        *,
        affected_side: str = "unknown",
        notes: str = "",
        model: dict | None = None,
        cohort_id: int | None = None,
    ) -> PatientRecord:
        """A new patient under a pseudonymous ``code`` (never a name).

        Args:
            code: 1-64 letters, digits or ``_.:/-``, starting with a letter or digit; unique.
            affected_side: one of ``left``, ``right``, ``both``, ``none``, ``unknown``.
            notes: free text.
            model: a virtual patient's model parameters (stored as JSON; NaN/inf as null).
            cohort_id: the cohort the patient belongs to (from :meth:`add_cohort`).

        Returns:
            The stored patient.

        Raises:
            ParameterError: a bad code or side, or a patient with this code exists.
        """
        if not isinstance(code, str) or not _CODE.match(code):
            raise ParameterError(
                f"'patient' must be a pseudonymous code of 1-64 letters, digits or _.:/-, got "
                f"{code!r}"
            )
        if affected_side not in SIDES:
            raise ParameterError(f"'affected_side' must be one of {SIDES}, got {affected_side!r}")
        with self._session(write=True) as s:
            if s.scalar(select(m.Patient).where(m.Patient.code == code)) is not None:
                raise ParameterError(f"patient {code!r} already exists")
            p = m.Patient(
                code=code,
                affected_side=affected_side,
                notes=str(notes),
                model=_finite_json(model) if model is not None else None,
                cohort_id=cohort_id,
            )
            s.add(p)
            s.flush()
            return self._patient_record(p)

    @staticmethod
    def _patient_record(p: m.Patient) -> PatientRecord:
        return PatientRecord(
            p.id, p.code, p.affected_side, p.notes, p.model, p.cohort_id, p.created_at
        )

    def _get_patient(self, s: OrmSession, patient: str | int) -> m.Patient:
        q = select(m.Patient)
        q = (
            q.where(m.Patient.id == patient)
            if isinstance(patient, int)
            else q.where(m.Patient.code == str(patient))
        )
        p = s.scalar(q)
        if p is None:
            raise NotFoundError(f"unknown patient {patient!r} (see `rehabctl patient list`)")
        return p

    def patient(self, patient: str | int) -> PatientRecord:
        """One patient.

        Args:
            patient: the patient's code (str) or database id (int).

        Returns:
            The patient.

        Raises:
            NotFoundError: no such patient.
        """
        with self._session() as s:
            return self._patient_record(self._get_patient(s, patient))

    def patients(self, cohort_id: int | None = None) -> list[PatientRecord]:
        """The patients in id order.

        Args:
            cohort_id: only this cohort's patients; None: all.

        Returns:
            The patients.
        """
        with self._session() as s:
            q = select(m.Patient).order_by(m.Patient.id)
            if cohort_id is not None:
                q = q.where(m.Patient.cohort_id == cohort_id)
            return [self._patient_record(p) for p in s.scalars(q)]

    # ------------------------------------------------------------------ exercises
    def add_exercise(self, exercise: Exercise) -> Exercise:
        """Store an exercise under its name.

        Args:
            exercise: the exercise; its name must not be stored yet.

        Returns:
            ``exercise``.

        Raises:
            ParameterError: not an Exercise, or an exercise of this name is stored.
        """
        if not isinstance(exercise, Exercise):
            raise ParameterError(f"'exercise' must be an Exercise, got {exercise!r}")
        with self._session(write=True) as s:
            if s.scalar(select(m.Exercise).where(m.Exercise.name == exercise.name)):
                raise ParameterError(f"exercise {exercise.name!r} already exists")
            s.add(m.Exercise(name=exercise.name, kind=exercise.kind, spec=exercise.to_dict()))
        return exercise

    @staticmethod
    def _unknown_exercise(s: OrmSession, name: str) -> NotFoundError:
        known = sorted(set(BUILTIN) | set(s.scalars(select(m.Exercise.name))))
        return NotFoundError(f"unknown exercise {name!r}; known: {', '.join(known)}")

    def _get_exercise(self, s: OrmSession, name: str) -> m.Exercise:
        """The stored exercise; a built-in one is stored on first use."""
        e = s.scalar(select(m.Exercise).where(m.Exercise.name == str(name)))
        if e is None and name in BUILTIN:
            b = BUILTIN[name]
            e = m.Exercise(name=b.name, kind=b.kind, spec=b.to_dict())
            s.add(e)
            s.flush()
        if e is None:
            raise self._unknown_exercise(s, name)
        return e

    def exercise(self, name: str) -> Exercise:
        """The stored exercise (a built-in one if it was never stored).

        Args:
            name: the exercise's name.

        Returns:
            The exercise.

        Raises:
            NotFoundError: neither stored nor built in (the message lists the known names).
        """
        with self._session() as s:
            e = s.scalar(select(m.Exercise).where(m.Exercise.name == str(name)))
            if e is not None:
                return Exercise.from_dict(e.spec)
            if name in BUILTIN:
                return BUILTIN[name]
            raise self._unknown_exercise(s, name)

    def exercises(self) -> list[Exercise]:
        """All exercises: the built-in ones (a stored version replacing each), then the other
        stored ones by name.

        Returns:
            The exercises.
        """
        with self._session() as s:
            stored = {e.name: Exercise.from_dict(e.spec) for e in s.scalars(select(m.Exercise))}
        return [stored.get(n, b) for n, b in BUILTIN.items()] + [
            e for n, e in sorted(stored.items()) if n not in BUILTIN
        ]

    # ------------------------------------------------------------------ cohorts
    def add_cohort(self, name: str, seed: int, spec: dict) -> int:
        """Store a cohort of virtual patients.

        Args:
            name: the cohort's name; unique.
            seed: the root seed its patients are drawn from.
            spec: what the cohort was made with (stored as JSON; NaN/inf as null).

        Returns:
            The cohort's database id.

        Raises:
            ParameterError: a cohort of this name exists.
        """
        with self._session(write=True) as s:
            if s.scalar(select(m.Cohort).where(m.Cohort.name == name)) is not None:
                raise ParameterError(f"cohort {name!r} already exists")
            c = m.Cohort(name=name, seed=int(seed), spec=_finite_json(spec))
            s.add(c)
            s.flush()
            return c.id

    def cohort(self, name: str) -> dict | None:
        """One cohort.

        Args:
            name: the cohort's name.

        Returns:
            ``id``, ``name``, ``seed`` and the keys of its spec; None if there is no such
            cohort.
        """
        with self._session() as s:
            c = s.scalar(select(m.Cohort).where(m.Cohort.name == name))
            return None if c is None else {"id": c.id, "name": c.name, "seed": c.seed, **c.spec}

    def cohorts(self) -> list[dict]:
        """All cohorts in id order.

        Returns:
            One dict per cohort: ``id``, ``name``, ``seed``, ``created_at``.
        """
        with self._session() as s:
            return [
                {"id": c.id, "name": c.name, "seed": c.seed, "created_at": c.created_at}
                for c in s.scalars(select(m.Cohort).order_by(m.Cohort.id))
            ]

    # ------------------------------------------------------------------ sessions
    def start_session(
        self,
        patient: str | int,
        exercise: str,
        operator: str = "",
        *,
        assistance: str = "fixed",
        condition: str | None = None,
        source: str = "api",
        extra: dict | None = None,
        started_at: dt.datetime | None = None,
    ) -> SessionRecorder:
        """Open a session (committed at once) and return its recorder.

        Args:
            patient: the patient's code (str) or database id (int).
            exercise: the exercise's name (a built-in one is stored on first use).
            operator: who runs the session (e.g. a therapist's code).
            assistance: ``"fixed"`` or ``"adaptive"``.
            condition: a study condition's name, or None outside a study.
            source: what recorded it: ``"cli"``, ``"cohort"``, ``"live"`` or ``"api"``.
            extra: more to store with the session (JSON; NaN/inf as null).
            started_at: the start time; None: now (UTC).

        Returns:
            The recorder of the new session.

        Raises:
            ParameterError: a bad ``assistance`` or ``source``.
            NotFoundError: unknown patient or exercise.
        """
        if assistance not in ASSISTANCE:
            raise ParameterError(f"'assistance' must be one of {ASSISTANCE}, got {assistance!r}")
        if source not in SOURCES:
            raise ParameterError(f"'source' must be one of {SOURCES}, got {source!r}")
        with self._session(write=True) as s:
            p = self._get_patient(s, patient)
            e = self._get_exercise(s, exercise)
            row = m.Session(
                patient_id=p.id,
                exercise_id=e.id,
                operator=str(operator),
                assistance=assistance,
                condition=condition,
                source=source,
                extra=_finite_json(extra or {}),
                started_at=started_at or m.utcnow(),
            )
            s.add(row)
            s.flush()
            sid, code, ex = row.id, p.code, Exercise.from_dict(e.spec)
        return SessionRecorder(self, sid, code, ex)

    def _session_record(self, s: OrmSession, row: m.Session) -> SessionRecord:
        n = s.scalar(select(func.count(m.Repetition.id)).where(m.Repetition.session_id == row.id))
        return SessionRecord(
            row.id,
            row.patient.code,
            row.exercise.name,
            row.operator,
            row.started_at,
            row.ended_at,
            row.status,
            row.assistance,
            row.condition,
            row.source,
            int(n or 0),
            dict(row.extra or {}),
        )

    def session(self, session_id: int) -> SessionRecord:
        """One session.

        Args:
            session_id: the session's database id.

        Returns:
            The session, with its number of repetitions.

        Raises:
            NotFoundError: no such session.
        """
        with self._session() as s:
            row = s.get(m.Session, int(session_id))
            if row is None:
                raise NotFoundError(f"unknown session {session_id} (see `rehabctl session list`)")
            return self._session_record(s, row)

    def sessions(
        self,
        patient: str | int | None = None,
        exercise: str | None = None,
        *,
        condition: str | None = None,
        cohort_id: int | None = None,
    ) -> list[SessionRecord]:
        """Sessions in start order, optionally of one patient / exercise / condition / cohort.

        Args:
            patient: only this patient's (code or database id); None: any.
            exercise: only this exercise's (name); None: any.
            condition: only this study condition's; None: any.
            cohort_id: only sessions of this cohort's patients; None: any.

        Returns:
            The sessions.

        Raises:
            NotFoundError: unknown patient.
        """
        with self._session() as s:
            q = select(m.Session).order_by(m.Session.started_at, m.Session.id)
            if patient is not None:
                q = q.where(m.Session.patient_id == self._get_patient(s, patient).id)
            if exercise is not None:
                q = q.join(m.Exercise).where(m.Exercise.name == exercise)
            if condition is not None:
                q = q.where(m.Session.condition == condition)
            if cohort_id is not None:
                q = q.join(m.Patient).where(m.Patient.cohort_id == cohort_id)
            return [self._session_record(s, row) for row in s.scalars(q)]

    def end_session(self, session_id: int, status: str) -> None:
        """Mark a session ended (``complete`` or ``aborted``) now.

        Args:
            session_id: the session's database id.
            status: ``"complete"`` or ``"aborted"`` (not checked here: see
                :meth:`SessionRecorder.end`).
        """
        with self._session(write=True) as s:
            row = s.get(m.Session, session_id)
            row.status, row.ended_at = status, m.utcnow()

    # ------------------------------------------------------------------ repetitions
    @staticmethod
    def _rep_record(r: m.Repetition) -> RepetitionRecord:
        return RepetitionRecord(
            r.id,
            r.session_id,
            r.index,
            r.started_at,
            r.duration_s,
            dict(r.params),
            dict(r.measures),
            r.series_path,
            r.series_sha256,
            r.series_rows,
        )

    def repetitions(self, session_id: int) -> list[RepetitionRecord]:
        """One session's repetitions.

        Args:
            session_id: the session's database id.

        Returns:
            The repetitions in index order.

        Raises:
            NotFoundError: no such session.
        """
        with self._session() as s:
            if s.get(m.Session, int(session_id)) is None:
                raise NotFoundError(f"unknown session {session_id} (see `rehabctl session list`)")
            q = select(m.Repetition).where(m.Repetition.session_id == int(session_id))
            return [self._rep_record(r) for r in s.scalars(q.order_by(m.Repetition.index))]

    def all_repetitions(self, session_ids: Sequence[int]) -> dict[int, list[RepetitionRecord]]:
        """Repetitions of many sessions in one query.

        Args:
            session_ids: the sessions' database ids.

        Returns:
            Session id → its repetitions in index order (empty for a session with none or
            an unknown id).
        """
        out: dict[int, list[RepetitionRecord]] = {int(i): [] for i in session_ids}
        with self._session() as s:
            q = (
                select(m.Repetition)
                .where(m.Repetition.session_id.in_(list(out)))
                .order_by(m.Repetition.session_id, m.Repetition.index)
            )
            for r in s.scalars(q):
                out[r.session_id].append(self._rep_record(r))
        return out

    def events(self, session_id: int) -> list[EventRecord]:
        """One session's events (session-level and per repetition).

        Args:
            session_id: the session's database id.

        Returns:
            The events in the order they were stored.
        """
        with self._session() as s:
            q = select(m.Event).where(m.Event.session_id == int(session_id)).order_by(m.Event.id)
            return [
                EventRecord(e.id, e.session_id, e.repetition_id, e.kind, e.message, e.t, e.data)
                for e in s.scalars(q)
            ]

    def series_file(self, rep: RepetitionRecord) -> Path:
        """Where a repetition's series file is.

        Args:
            rep: the repetition.

        Returns:
            Its Parquet file under the store's series folder (the file need not exist).
        """
        return self.series_root / rep.series_path

    def load_series(self, rep: RepetitionRecord, verify: bool = True) -> dict[str, np.ndarray]:
        """The repetition's columns.

        Args:
            rep: the repetition.
            verify: check the file's SHA-256 against the recorded one first.

        Returns:
            Column name → values.

        Raises:
            StoreError: the file is missing, cannot be read, or (``verify``) its SHA-256
                differs from the recorded one.
        """
        path = self.series_file(rep)
        if not path.is_file():
            raise StoreError(
                f"series file {path} of repetition {rep.index} (session {rep.session_id}) "
                "is missing"
            )
        if verify and sha256_file(path) != rep.series_sha256:
            raise StoreError(
                f"series file {path} of repetition {rep.index} (session {rep.session_id}) was "
                "changed after it was recorded (SHA-256 differs)"
            )
        try:
            table = pq.read_table(path)
        except (OSError, pa.ArrowException) as exc:
            raise StoreError(f"series file {path} cannot be read: {exc}") from exc
        return {name: table.column(name).to_numpy() for name in table.column_names}

    def _write_series(self, rel: str, cols: dict[str, np.ndarray]) -> tuple[str, int]:
        """Atomic write: temp name → fsync → rename → fsync the folder. Returns the SHA-256
        and the number of rows."""
        final = self.series_root / rel
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(f"{final.name}.tmp-{os.getpid()}")
        try:
            pq.write_table(pa.table(cols), tmp, compression="zstd")
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
            digest = sha256_file(tmp)
            os.replace(tmp, final)
        except BaseException:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise
        _fsync_dir(final.parent)
        return digest, len(next(iter(cols.values())))

    # ------------------------------------------------------------------ checks
    def consistency(self, verify_hashes: bool = False) -> ConsistencyReport:
        """Series files against rows (orphans, partial writes, missing files; with
        ``verify_hashes`` also changed files) and sessions never ended. Fast without hashes.

        Args:
            verify_hashes: also hash every series file and compare with its row.

        Returns:
            The findings; ``integrity`` is ``"not checked"`` (see :meth:`check`).
        """
        with self._session() as s:
            rows = list(
                s.execute(
                    select(m.Repetition.id, m.Repetition.series_path, m.Repetition.series_sha256)
                )
            )
            open_ids = list(s.scalars(select(m.Session.id).where(m.Session.status == "open")))
        known = {p: (rid, sha) for rid, p, sha in rows}
        report = ConsistencyReport("not checked", open_sessions=open_ids)
        if self.series_root.is_dir():
            for f in sorted(self.series_root.rglob("*")):
                if not f.is_file():
                    continue
                rel = f.relative_to(self.series_root).as_posix()
                if ".parquet.tmp-" in f.name:
                    report.partial.append(rel)
                elif f.suffix == ".parquet" and rel not in known:
                    report.orphans.append(rel)
        for rel, (rid, sha) in sorted(known.items()):
            path = self.series_root / rel
            if not path.is_file():
                report.missing.append((rid, rel))
            elif verify_hashes and sha256_file(path) != sha:
                report.mismatched.append((rid, rel))
        report.hashes_checked = verify_hashes
        return report

    def integrity(self) -> str:
        """SQLite's ``PRAGMA integrity_check`` and foreign-key check; PostgreSQL maintains its
        own pages (not applicable).

        Returns:
            ``"ok"``, else the check's messages (and a count of foreign-key violations)
            ``;``-separated; ``"not applicable (PostgreSQL)"`` for PostgreSQL.
        """
        if not self.is_sqlite:
            return "not applicable (PostgreSQL)"
        try:
            with self.engine.connect() as conn:
                msgs = [r[0] for r in conn.execute(text("PRAGMA integrity_check"))]
                fks = list(conn.execute(text("PRAGMA foreign_key_check")))
        except sa_exc.SQLAlchemyError as exc:
            raise _db_error(exc, self.url) from exc
        if fks:
            msgs = [m_ for m_ in msgs if m_ != "ok"] + [f"{len(fks)} foreign-key violations"]
        return "; ".join(msgs) if msgs else "ok"

    def check(self, verify_hashes: bool = True) -> ConsistencyReport:
        """Integrity check plus :meth:`consistency` (with hashes by default).

        Args:
            verify_hashes: also hash every series file and compare with its row.

        Returns:
            The findings, with :meth:`integrity`'s result.
        """
        report = self.consistency(verify_hashes)
        report.integrity = self.integrity()
        return report


class SessionRecorder:
    """Records one session's repetitions (from :meth:`SessionStore.start_session`).

    As a context manager the session is ended ``complete`` on normal exit and ``aborted`` when
    an exception leaves the block (the repetitions already added stay: each was committed).
    """

    def __init__(self, store: SessionStore, session_id: int, patient: str, exercise: Exercise):
        self.store, self.id, self.patient, self.exercise = store, session_id, patient, exercise
        self._index = 0
        self.ended = False

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self.ended:
            with contextlib.suppress(StoreError):
                self.end("complete" if exc_type is None else "aborted")

    def add_repetition(
        self,
        series: Mapping[str, Any],
        params: Mapping[str, Any],
        measures: Mapping[str, Any] | None = None,
        events: Sequence[Mapping[str, Any]] = (),
    ) -> RepetitionRecord:
        """Store one repetition in one transaction (module doc of :mod:`.store`).

        Args:
            series: columns (1-D arrays of one length; ``t`` and ``x_1..3`` required, the rest
                as listed in :mod:`rehabctl.sessions.measures`).
            params: the parameters used (controller, assistance, patient model, …).
            measures: computed from ``series`` with the exercise's path when ``None``.
            events: dicts with ``kind``, ``message`` and optionally ``t`` [s] and ``data``.

        Returns:
            The stored repetition (its index is the next in this session).

        Raises:
            ParameterError: the session has ended, bad series columns, or an event without
                a ``kind``.
        """
        if self.ended:
            raise ParameterError(f"session {self.id} has ended; start a new one")
        cols = _check_series(series)
        ex = self.exercise
        if measures is None:
            measures = _measures.compute(cols, ex.reference, channel=ex.channel, travel=ex.travel)
        evs = []
        for e in events:
            if "kind" not in e:
                raise ParameterError("every event needs a 'kind'")
            t = e.get("t")
            evs.append(
                {
                    "kind": str(e["kind"])[:32],
                    "message": str(e.get("message", "")),
                    "t": None if t is None or not math.isfinite(float(t)) else float(t),
                    "data": _finite_json(e.get("data", {})),
                }
            )
        index = self._index
        rel = f"s{self.id:06d}/r{index:04d}-{uuid.uuid4().hex[:8]}.parquet"
        t = cols["t"]
        duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
        store = self.store
        digest, rows = store._write_series(rel, cols)
        try:
            with store._session(write=True) as s:
                rep = m.Repetition(
                    session_id=self.id,
                    index=index,
                    duration_s=duration,
                    params=_finite_json(params),
                    measures=_finite_json(measures),
                    series_path=rel,
                    series_sha256=digest,
                    series_rows=rows,
                )
                s.add(rep)
                s.flush()
                for e in evs:
                    s.add(m.Event(session_id=self.id, repetition_id=rep.id, **e))
                record = SessionStore._rep_record(rep)
        except BaseException:
            with contextlib.suppress(OSError):  # no row: the file must not stay behind
                (store.series_root / rel).unlink()
            raise
        self._index += 1
        return record

    def log_event(self, kind: str, message: str = "", data: dict | None = None) -> None:
        """A session-level event (e.g. an adaptation note), committed at once.

        Args:
            kind: the event's kind (cut to 32 characters).
            message: free text.
            data: more to store (JSON; NaN/inf as null).
        """
        with self.store._session(write=True) as s:
            s.add(
                m.Event(
                    session_id=self.id,
                    kind=str(kind)[:32],
                    message=str(message),
                    data=_finite_json(data or {}),
                )
            )

    def end(self, status: str = "complete") -> None:
        """End the session now; no repetition can be added afterwards.

        Args:
            status: ``"complete"`` or ``"aborted"``.

        Raises:
            ParameterError: another status.
        """
        if status not in ("complete", "aborted"):
            raise ParameterError(f"'status' must be 'complete' or 'aborted', got {status!r}")
        self.store.end_session(self.id, status)
        self.ended = True
