"""The :class:`SessionStore`: opening a database (modes, SQLite pragmas, the series folder),
its transactions, and the sessions, repetitions and events in it; patients, exercises, cohorts,
series files, checks and migrations come from the mixins of the modules beside this one."""

from __future__ import annotations

import contextlib
import datetime as dt
import os
import re
from collections.abc import Iterator, Sequence
from pathlib import Path

from sqlalchemy import create_engine, event, func, select, text
from sqlalchemy import exc as sa_exc
from sqlalchemy.engine import URL, Engine
from sqlalchemy.orm import Session as OrmSession

from ...errors import NotFoundError, ParameterError, SchemaVersionError, StoreError
from .. import models as m
from ..exercises import Exercise
from .catalog import _Catalog
from .checks import _Checks
from .location import OPEN_MODES, _db_error, _sqlite_file_ready, is_default_location, normalise_url
from .recorder import SessionRecorder
from .records import EventRecord, RepetitionRecord, SessionRecord
from .schema import _Schema
from .series import _SeriesFiles
from .values import ASSISTANCE, SOURCES, _finite_json


class SessionStore(_Schema, _Catalog, _SeriesFiles, _Checks):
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
