"""Where a database is: the default location, URL parsing (bare paths → SQLite, PostgreSQL via
psycopg 3), the open modes' rules for a SQLite file, and database failures as one-line
:class:`~rehabctl.errors.StoreError` messages."""

from __future__ import annotations

import os
import re
from pathlib import Path

from sqlalchemy import exc as sa_exc
from sqlalchemy.engine import URL, make_url

from ...errors import NotFoundError, ParameterError, StoreError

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
