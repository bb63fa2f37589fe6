"""The schema's versions: the packaged Alembic migrations, their head revision, and the upgrade
on open that refuses a newer schema (a mixin of :class:`SessionStore`)."""

from __future__ import annotations

from importlib import resources

from sqlalchemy import inspect

from ...errors import NotFoundError, SchemaVersionError, StoreError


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


class _Schema:
    """:class:`SessionStore`'s schema migration and revision (needs ``engine`` and ``url``)."""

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
