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

Modules: :mod:`.records` (what the store returns), :mod:`.values` (what it accepts),
:mod:`.location` (URLs, open modes, database errors), :mod:`.schema` (migrations),
:mod:`.series` (Parquet files, SHA-256), :mod:`.catalog` (patients, exercises, cohorts),
:mod:`.checks` (consistency, integrity), :mod:`.session_store` (:class:`SessionStore`: opening,
transactions, sessions, repetitions, events), :mod:`.recorder` (:class:`SessionRecorder`).
"""

from .location import OPEN_MODES, default_url, describe_url, is_default_location, normalise_url
from .recorder import SessionRecorder
from .records import (
    ConsistencyReport,
    EventRecord,
    PatientRecord,
    RepetitionRecord,
    SessionRecord,
)
from .schema import head_revision
from .series import sha256_file
from .session_store import SessionStore

# _CODE and _finite_json are not public: rehabctl.study.store shares them with this store
from .values import _CODE, ASSISTANCE, SIDES, SOURCES, _finite_json  # noqa: F401

__all__ = [
    "ASSISTANCE",
    "OPEN_MODES",
    "SIDES",
    "SOURCES",
    "ConsistencyReport",
    "EventRecord",
    "PatientRecord",
    "RepetitionRecord",
    "SessionRecord",
    "SessionRecorder",
    "SessionStore",
    "default_url",
    "describe_url",
    "head_revision",
    "is_default_location",
    "normalise_url",
    "sha256_file",
]
