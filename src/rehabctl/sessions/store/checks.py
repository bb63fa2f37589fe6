"""Checks of a store: series files against rows (orphans, partial writes, missing or changed
files), sessions never ended, and SQLite's own integrity check (a mixin of
:class:`SessionStore`)."""

from __future__ import annotations

from sqlalchemy import exc as sa_exc
from sqlalchemy import select, text

from .. import models as m
from .location import _db_error
from .records import ConsistencyReport
from .series import sha256_file


class _Checks:
    """:class:`SessionStore`'s checks (needs ``_session``, ``series_root``, ``engine``, ``url``)."""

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
