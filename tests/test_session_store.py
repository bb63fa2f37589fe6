"""The session store on SQLite and on a real PostgreSQL server (same tests, parametrised)."""

from __future__ import annotations

import math
import sqlite3

import numpy as np
import pytest
from sqlalchemy import create_engine, inspect, text

from rehabctl.errors import NotFoundError, ParameterError, SchemaVersionError, StoreError
from rehabctl.sessions.store import SessionStore, head_revision, normalise_url


@pytest.fixture
def store(db_url, tmp_path):
    st = SessionStore.open(db_url, series_dir=tmp_path / "series")
    yield st
    st.close()


def lap_series(exercise, n=600, rate=100.0, wobble=0.003):
    """A synthetic repetition on the exercise's path: one lap at 0.1 m/s with a wobble."""
    path = exercise.arc_path
    t = np.arange(n) / rate
    s = np.minimum(0.1 * t, path.length)
    x = path.position(s)
    x[:, 2] += wobble * np.sin(2 * np.pi * t / 2.0)
    return {
        "t": t,
        **{f"x_{i + 1}": x[:, i] for i in range(3)},
        "s": s,
        "s_dot": np.gradient(s, t),
        "f_patient_path": np.full(n, 1.5),
    }


def test_open_migrates_to_head_and_reopening_is_a_no_op(db_url, tmp_path):
    with SessionStore.open(db_url, series_dir=tmp_path) as st:
        assert st.schema_revision() == head_revision() != "0001"  # 0002 added the study tables
    with SessionStore.open(db_url, series_dir=tmp_path) as st:
        assert st.schema_revision() == head_revision()
        assert st.patients() == []


def test_reading_refuses_a_database_without_tables_and_writes_none(db_url, tmp_path):
    """mode="read" on an empty database (a PostgreSQL database just created, or an empty
    SQLite file): NotFoundError, and no table — not even Alembic's — is created."""
    if db_url.startswith("sqlite"):
        (tmp_path / "sessions.db").write_bytes(b"")
    with pytest.raises(NotFoundError, match="no rehabctl tables"):
        SessionStore.open(db_url, series_dir=tmp_path, mode="read")
    engine = create_engine(normalise_url(db_url))
    with engine.connect() as conn:
        assert inspect(conn).get_table_names() == []
    engine.dispose()
    with SessionStore.open(db_url, series_dir=tmp_path, mode="write") as st:  # gets the schema
        assert st.schema_revision() == head_revision()
    with SessionStore.open(db_url, series_dir=tmp_path, mode="read") as st:
        assert st.patients() == []


def test_migrations_create_exactly_the_models_schema(store):
    """Alembic's autogenerate comparison finds no difference between the migrated database and
    the ORM models (so the migrations, not create_all, are the schema's one source)."""
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    from rehabctl.sessions.models import Base

    with store.engine.connect() as conn:  # the session tables (the study tables: test_study_store)
        ctx = MigrationContext.configure(
            conn,
            opts={
                "compare_type": True,
                "include_name": lambda name, type_, _p: (
                    type_ != "table" or name in Base.metadata.tables
                ),
            },
        )
        diff = compare_metadata(ctx, Base.metadata)
    assert diff == []


def test_a_newer_schema_is_refused_before_anything_is_written(db_url, tmp_path):
    with SessionStore.open(db_url, series_dir=tmp_path) as st:
        with st.engine.begin() as conn:
            conn.execute(text("UPDATE alembic_version SET version_num = '9999'"))
    with pytest.raises(SchemaVersionError, match=r"9999.*newer"):
        SessionStore.open(db_url, series_dir=tmp_path)
    engine = create_engine(normalise_url(db_url))
    with engine.connect() as conn:  # nothing was migrated or stamped back
        assert conn.execute(text("SELECT version_num FROM alembic_version")).scalar() == "9999"
    engine.dispose()


def test_patients_are_pseudonymous_and_unique(store):
    p = store.add_patient("P-001", affected_side="left", notes="mild spasticity")
    assert (p.code, p.affected_side) == ("P-001", "left")
    with pytest.raises(ParameterError, match="already exists"):
        store.add_patient("P-001")
    with pytest.raises(ParameterError, match="pseudonymous code"):
        store.add_patient("Jane Doe")  # a space: not a code
    with pytest.raises(ParameterError, match="affected_side"):
        store.add_patient("P-002", affected_side="up")
    with pytest.raises(NotFoundError, match="unknown patient 'P-404'"):
        store.patient("P-404")
    assert [q.code for q in store.patients()] == ["P-001"]


def test_a_session_records_repetitions_with_series_hashes_and_measures(store):
    store.add_patient("P-001")
    with pytest.raises(NotFoundError, match="unknown exercise 'nope'; known: ellipse"):
        store.start_session("P-001", "nope")
    with store.start_session("P-001", "ellipse", operator="th-1", source="cli") as rec:
        series = lap_series(rec.exercise)
        r0 = rec.add_repetition(series, {"gamma": 1.0}, events=[{"kind": "note", "t": 1.0}])
        r1 = rec.add_repetition(series, {"gamma": 0.8}, measures={"x": math.nan, "y": 1.0})
    assert (r0.index, r1.index) == (0, 1)
    sess = store.sessions("P-001")
    assert len(sess) == 1 and sess[0].status == "complete" and sess[0].repetitions == 2
    reps = store.repetitions(sess[0].id)
    assert reps[0].params == {"gamma": 1.0}
    # measures computed from the series: the 3 mm wobble out of the plane
    assert reps[0].measures["max_deviation_m"] == pytest.approx(0.003, abs=1e-5)
    assert reps[1].measures == {"x": None, "y": 1.0}  # NaN is stored as null
    back = store.load_series(reps[0])
    np.testing.assert_array_equal(back["x_2"], series["x_2"])
    assert [e.kind for e in store.events(sess[0].id)] == ["note"]
    report = store.check()
    assert report.ok and report.orphans == [] and report.missing == []


def test_a_failed_commit_leaves_no_file_behind(store, monkeypatch):
    store.add_patient("P-001")
    rec = store.start_session("P-001", "ellipse")
    series = lap_series(rec.exercise)
    real = store._session

    def failing(write=False):
        if write:
            raise StoreError("simulated failure")
        return real(write)

    monkeypatch.setattr(store, "_session", failing)
    with pytest.raises(StoreError, match="simulated"):
        rec.add_repetition(series, {})
    monkeypatch.setattr(store, "_session", real)
    assert store.repetitions(rec.id) == []
    rep = store.consistency()
    assert rep.orphans == [] and rep.partial == []
    assert rec.add_repetition(series, {}).index == 0  # the index was not used up


def test_orphans_missing_and_changed_files_are_reported(store):
    store.add_patient("P-001")
    with store.start_session("P-001", "ellipse") as rec:
        a = rec.add_repetition(lap_series(rec.exercise), {})
        b = rec.add_repetition(lap_series(rec.exercise), {})
        c = rec.add_repetition(lap_series(rec.exercise), {})
    orphan = store.series_root / "s999999" / "r0000-deadbeef.parquet"
    orphan.parent.mkdir()
    orphan.write_bytes(store.series_file(a).read_bytes())
    (store.series_root / "s999999" / "r0001-cafe.parquet.tmp-123").write_bytes(b"part")
    store.series_file(b).unlink()
    with open(store.series_file(c), "ab") as f:
        f.write(b"x")
    quick = store.consistency()
    assert quick.orphans == ["s999999/r0000-deadbeef.parquet"]
    assert quick.partial == ["s999999/r0001-cafe.parquet.tmp-123"]
    assert quick.missing == [(b.id, b.series_path)] and quick.mismatched == []
    full = store.check()
    assert full.mismatched == [(c.id, c.series_path)] and not full.ok
    with pytest.raises(StoreError, match="is missing"):
        store.load_series(b)
    with pytest.raises(StoreError, match="changed after it was recorded"):
        store.load_series(c)


# ----------------------------------------------------------------------------- SQLite only
def test_sqlite_runs_in_wal_mode_with_foreign_keys(tmp_path):
    with SessionStore.open(tmp_path / "a.db") as st:
        with st.engine.connect() as conn:
            assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
            assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1
        assert st.integrity() == "ok"
        assert st.series_root == tmp_path / "a-series"


def test_a_missing_sqlite_file_is_created_only_in_create_mode(tmp_path):
    db = tmp_path / "new.db"
    for mode in ("read", "write"):
        with pytest.raises(NotFoundError, match=f"database {db} does not exist"):
            SessionStore.open(db, mode=mode)
        assert not db.exists()
    with pytest.raises(ParameterError, match="'mode' must be one of read, write, create"):
        SessionStore.open(db, mode="append")
    nested = tmp_path / "a" / "b" / "new.db"
    with pytest.raises(StoreError, match=f"folder {tmp_path / 'a' / 'b'} does not exist"):
        SessionStore.open(nested, mode="create")
    assert not (tmp_path / "a").exists()  # no folder is ever created for a named database
    with SessionStore.open(db, mode="create") as st:
        assert st.schema_revision() == head_revision()
    assert db.is_file()
    with pytest.raises(StoreError, match="is a folder"):
        SessionStore.open(tmp_path, mode="read")


def test_a_corrupted_sqlite_file_is_one_clear_error(tmp_path):
    db = tmp_path / "bad.db"
    db.write_bytes(b"this is not a database" * 200)
    with pytest.raises(StoreError, match="corrupted"):
        SessionStore.open(f"sqlite:///{db}")
    assert db.read_bytes() == b"this is not a database" * 200  # untouched


def test_a_locked_sqlite_database_fails_fast_and_writes_nothing(tmp_path):
    url = f"sqlite:///{tmp_path / 'l.db'}?timeout=0.2"
    with SessionStore.open(url) as st:
        st.add_patient("P-001")
        rec = st.start_session("P-001", "ellipse")
        other = sqlite3.connect(tmp_path / "l.db", isolation_level=None)
        other.execute("BEGIN EXCLUSIVE")
        try:
            with pytest.raises(StoreError, match="locked"):
                rec.add_repetition(lap_series(rec.exercise), {})
            with pytest.raises(StoreError, match="locked"):
                st.check_writable()
        finally:
            other.execute("ROLLBACK")
            other.close()
        assert st.repetitions(rec.id) == []
        assert st.consistency().orphans == []
