"""The session commands: a normal run, and every kind of bad input → one line, exit code 2,
nothing written (plus `kill -9` during a session, for real)."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rehabctl.cli import app
from rehabctl.sessions.store import SessionStore

runner = CliRunner()
SRC = Path(__file__).parents[1] / "src"


def cli(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def one_line_error(result, pattern: str) -> None:
    assert result.exit_code == 2, (result.exit_code, result.stdout, result.stderr)
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ") and pattern in lines[0], lines[0]
    assert "Traceback" not in result.stdout + result.stderr


@pytest.fixture
def db(tmp_path):
    url = f"sqlite:///{tmp_path / 'cli.db'}"
    assert cli("db", "init", url).exit_code == 0
    assert cli("patient", "add", "P-001", "--side", "right", "--db", url).exit_code == 0
    return url


def counts(url: str) -> tuple[int, int]:
    with SessionStore.open(url) as st:
        sessions = st.sessions()
        return len(sessions), sum(s.repetitions for s in sessions)


def test_run_list_report_export_check(db, tmp_path):
    r = cli(
        "session",
        "run",
        "--patient",
        "P-001",
        "--exercise",
        "ellipse",
        "--repetitions",
        "2",
        "--db",
        db,
    )
    assert r.exit_code == 0, r.stdout + r.stderr
    assert counts(db) == (1, 2)
    r = cli("session", "list", "--db", db)
    assert r.exit_code == 0 and "P-001" in r.stdout and "ellipse" in r.stdout
    assert "1 session" in r.stdout and "1 sessions" not in r.stdout
    r = cli("session", "report", "1", "--db", db, "--out", tmp_path / "rep")
    assert r.exit_code == 0, r.stderr
    page = (tmp_path / "rep" / "index.html").read_text()
    assert "progress.png" in page and "P-001" in page
    assert "docs/" not in page and "<dt>SPARC</dt>" in page  # the measures said in words
    assert (tmp_path / "rep" / "progress.png").stat().st_size > 10_000
    r = cli("patient", "export", "P-001", "--db", db, "--out", tmp_path / "exp")
    assert r.exit_code == 0, r.stderr
    names = sorted(p.name for p in (tmp_path / "exp").iterdir())
    assert names == ["repetitions.csv", "repetitions.parquet", "series.csv", "series.parquet"]
    header = (tmp_path / "exp" / "repetitions.csv").read_text().splitlines()[0]
    assert "measures.sparc" in header and "params.assistance.gamma" in header
    r = cli("session", "check", "--db", db)
    assert r.exit_code == 0 and "integrity: ok" in r.stdout
    r = cli("exercise", "list", "--db", db)
    assert r.exit_code == 0 and "figure-eight" in r.stdout


def test_unknown_patient(db):
    one_line_error(
        cli("session", "run", "--patient", "P-404", "--exercise", "ellipse", "--db", db),
        "unknown patient 'P-404'",
    )
    assert counts(db) == (0, 0)


def test_unknown_exercise(db):
    one_line_error(
        cli("session", "run", "--patient", "P-001", "--exercise", "zumba", "--db", db),
        "unknown exercise 'zumba'",
    )
    assert counts(db) == (0, 0)


def test_bad_option_values(db):
    one_line_error(
        cli(
            "session",
            "run",
            "--patient",
            "P-001",
            "--exercise",
            "ellipse",
            "--assistance",
            "lots",
            "--db",
            db,
        ),
        "'--assistance'",
    )
    run = ("session", "run", "--patient", "P-001", "--exercise", "ellipse", "--db", db)
    one_line_error(
        cli(*run, "--robot", "--device", "franka://127.0.0.1", "--franka-sim"),
        "'--robot' means --device sim:panda",
    )
    # session run simulates the patient: never on a real arm
    one_line_error(cli(*run, "--device", "franka://127.0.0.1"), "add --franka-sim")
    one_line_error(cli(*run, "--franka-sim"), "'--franka-sim' needs --device franka://HOST")
    one_line_error(cli(*run, "--device", "sim:ur10"), "a session runs on sim:panda or franka://")
    one_line_error(cli(*run, "--device", "ftp://x"), "'--device': 'url' must be one of")
    # an unreachable robot: one line before any session is recorded
    one_line_error(
        cli(*run, "--device", "franka://robot.invalid", "--franka-sim"),
        "franka://robot.invalid: unreachable",
    )
    one_line_error(cli("patient", "add", "Jane Doe", "--db", db), "pseudonymous code")
    one_line_error(cli("session", "report", "77", "--db", db), "unknown session 77")
    one_line_error(cli("session", "list", "--db", "mysql://x/y"), "SQLite or PostgreSQL")
    # a PostgreSQL server that is not there (port 9 on loopback: nothing listens)
    one_line_error(cli("session", "list", "--db", "postgresql://u@127.0.0.1:9/x"), "127.0.0.1")
    assert counts(db) == (0, 0)


def test_corrupted_database(tmp_path):
    bad = tmp_path / "bad.db"
    bad.write_bytes(b"\x00garbage" * 500)
    one_line_error(cli("session", "list", "--db", f"sqlite:///{bad}"), "corrupted")
    assert bad.read_bytes() == b"\x00garbage" * 500


def test_locked_database(db):
    path = db.removeprefix("sqlite:///")
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        r = cli(
            "session",
            "run",
            "--patient",
            "P-001",
            "--exercise",
            "ellipse",
            "--db",
            f"{db}?timeout=0.2",
        )
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    one_line_error(r, "locked")
    assert counts(db) == (0, 0)


def test_schema_too_new(db):
    con = sqlite3.connect(db.removeprefix("sqlite:///"))
    con.execute("UPDATE alembic_version SET version_num = 'ffff'")
    con.commit()
    con.close()
    one_line_error(cli("session", "list", "--db", db), "newer than this rehabctl knows")
    con = sqlite3.connect(db.removeprefix("sqlite:///"))
    assert con.execute("SELECT version_num FROM alembic_version").fetchone() == ("ffff",)
    con.close()


def test_missing_series_file(db, tmp_path):
    cli(
        "session",
        "run",
        "--patient",
        "P-001",
        "--exercise",
        "ellipse",
        "--repetitions",
        "2",
        "--db",
        db,
    )
    with SessionStore.open(db) as st:
        rep = st.repetitions(1)[1]
        st.series_file(rep).unlink()
    one_line_error(cli("session", "report", "1", "--db", db, "--out", tmp_path / "r"), "is missing")
    assert not (tmp_path / "r").exists()
    one_line_error(
        cli("patient", "export", "P-001", "--db", db, "--out", tmp_path / "e"), "is missing"
    )
    assert not (tmp_path / "e").exists() or not any((tmp_path / "e").iterdir())
    r = cli("session", "check", "--db", db)
    assert r.exit_code == 2 and "1 missing series files" in r.stdout


def test_kill_9_mid_session_loses_at_most_the_repetition_in_progress(tmp_path):
    """A real process runs a long session; it is killed with SIGKILL once at least two
    repetitions are committed (the test polls the database). On reopening: every committed
    repetition is there with its file and hash, the integrity check passes, and whatever the
    kill interrupted is reported (an orphan file or a partial write), not half-stored."""
    url = f"sqlite:///{tmp_path / 'k.db'}"
    assert cli("db", "init", url).exit_code == 0
    assert cli("patient", "add", "P-009", "--db", url).exit_code == 0
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rehabctl",
            "session",
            "run",
            "--patient",
            "P-009",
            "--exercise",
            "ellipse",
            "--repetitions",
            "400",
            "--db",
            url,
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    db_file = tmp_path / "k.db"
    deadline = time.monotonic() + 240
    committed = 0
    try:
        while committed < 2:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no repetition committed in time"
            time.sleep(0.05)
            con = sqlite3.connect(f"file:{db_file}?mode=ro", uri=True, timeout=5)
            try:
                committed = con.execute("SELECT COUNT(*) FROM repetitions").fetchone()[0]
            except sqlite3.OperationalError:  # the table may not exist yet
                committed = 0
            finally:
                con.close()
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    with SessionStore.open(url) as st:
        report = st.check(verify_hashes=True)
        assert report.integrity == "ok"
        assert report.missing == [] and report.mismatched == []
        (sess,) = st.sessions("P-009")
        assert sess.status == "open" and report.open_sessions == [sess.id]
        reps = st.repetitions(sess.id)
        assert len(reps) >= committed >= 2
        assert [r.index for r in reps] == list(range(len(reps)))
        for r in reps:
            assert len(st.load_series(r)["t"]) == r.series_rows  # hash verified on load
        # at most the one repetition in progress left a file behind
        assert len(report.orphans) + len(report.partial) <= 1
    r = cli("session", "list", "--db", url)  # reopening through the CLI warns about it
    assert r.exit_code == 0


def test_exercise_and_cohort_commands(db, tmp_path):
    r = cli(
        "exercise",
        "add",
        "small-ellipse",
        "--kind",
        "vcac",
        "--ellipse",
        "0,-0.45,0.1,0.12",
        "--bounds",
        "gamma=0.2:0.9",
        "--param",
        "gamma=0.9",
        "--repetitions",
        "2",
        "--db",
        db,
    )
    assert r.exit_code == 0, r.stderr
    one_line_error(
        cli(
            "exercise",
            "add",
            "bad",
            "--kind",
            "vcac",
            "--ellipse",
            "0,-0.45,0.1,0.12",
            "--bounds",
            "chi=1:2",
            "--db",
            db,
        ),
        "not adaptable",
    )
    one_line_error(
        cli(
            "exercise", "add", "small-ellipse", "--kind", "vcac", "--ellipse", "0,0,1,1", "--db", db
        ),
        "already exists",
    )
    r = cli(
        "cohort",
        "simulate",
        "--patients",
        "1",
        "--sessions",
        "2",
        "--exercise",
        "small-ellipse",
        "--cohort",
        "tiny",
        "--workers",
        "1",
        "--db",
        db,
    )
    assert r.exit_code == 0, r.stderr
    assert "2 courses written (8 repetitions)" in r.stdout
    r = cli("cohort", "report", "--cohort", "tiny", "--db", db, "--out", tmp_path / "c")
    assert r.exit_code == 0, r.stderr
    assert (tmp_path / "c" / "table.csv").read_text().startswith('"measure"')
    one_line_error(cli("cohort", "report", "--cohort", "nope", "--db", db), "unknown cohort")


# ----------------------------------------------------------------------------- created on purpose
READS = [
    ("patient", "list"),
    ("patient", "export", "P-001", "--out", "{tmp}/exp"),
    ("exercise", "list"),
    ("session", "list"),
    ("session", "report", "1", "--out", "{tmp}/rep"),
    ("session", "check"),
    ("cohort", "report", "--out", "{tmp}/coh"),
    ("cohort", "list"),
    ("study", "status", "s"),
    ("study", "list"),
    ("study", "report", "s", "--out", "{tmp}/st"),
]
WRITES = [
    ("patient", "add", "P-002"),
    ("exercise", "add", "e2", "--kind", "vcac", "--ellipse", "0,-0.45,0.1,0.12"),
    ("session", "run", "--patient", "P-001", "--exercise", "ellipse", "--repetitions", "1"),
    ("cohort", "simulate", "--patients", "1", "--sessions", "1", "--workers", "1"),
    ("study", "simulate", "paper002", "--participants", "1", "--workers", "1"),
    ("study", "run", "paper002", "--participant", "V-1", "--virtual"),
]


@pytest.mark.parametrize("args", READS, ids=[" ".join(a[:2]) for a in READS])
def test_a_command_that_reads_refuses_a_missing_database_and_creates_nothing(args, tmp_path):
    missing = tmp_path / "missing.db"
    r = cli(*[a.format(tmp=tmp_path) for a in args], "--db", missing)
    one_line_error(r, f"database {missing} does not exist")
    assert f"`rehabctl db init {missing}`" in r.stderr
    assert list(tmp_path.iterdir()) == []  # no database, no series folder, no output folder


@pytest.mark.parametrize("args", WRITES, ids=[" ".join(a[:2]) for a in WRITES])
def test_a_command_that_writes_to_a_named_database_needs_it_to_exist(args, tmp_path):
    missing = tmp_path / "typo.db"
    one_line_error(cli(*args, "--db", missing), f"database {missing} does not exist")
    assert list(tmp_path.iterdir()) == []


def test_db_init_creates_a_database_once_and_never_a_folder(tmp_path):
    url = f"sqlite:///{tmp_path / 'new.db'}"
    r = cli("db", "init", url)
    assert r.exit_code == 0 and f"database {tmp_path / 'new.db'} created" in r.stdout
    with SessionStore.open(url, mode="read") as st:
        assert st.schema_revision() is not None and st.patients() == []
    assert cli("patient", "add", "P-1", "--db", url).exit_code == 0
    r = cli("db", "init", url)  # a second time: left as it is
    assert r.exit_code == 0 and "exists already" in r.stdout
    assert counts(url) == (0, 0)
    with SessionStore.open(url, mode="read") as st:
        assert [p.code for p in st.patients()] == ["P-1"]
    nested = tmp_path / "no-such-dir" / "s.db"
    one_line_error(
        cli("db", "init", f"sqlite:///{nested}"), f"folder {nested.parent} does not exist"
    )
    one_line_error(
        cli("patient", "add", "P-1", "--db", nested), f"database {nested} does not exist"
    )
    assert not nested.parent.exists()


def test_the_default_location_is_created_by_the_first_command_that_records(tmp_path, monkeypatch):
    """No --db and no $REHABCTL_DB: the platformdirs location (here under $XDG_DATA_HOME),
    folder and file, appears with the first write and not before."""
    monkeypatch.delenv("REHABCTL_DB", raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    default = tmp_path / "xdg" / "rehabctl" / "rehabctl.db"
    one_line_error(cli("session", "list"), f"no database yet at the default location {default}")
    assert not (tmp_path / "xdg").exists()
    r = cli("patient", "add", "P-1")
    assert r.exit_code == 0, r.stderr
    assert default.is_file()
    r = cli("patient", "list")
    assert r.exit_code == 0 and "1 patient" in r.stdout and "P-1" in r.stdout


def test_a_database_named_by_the_environment_must_exist(tmp_path, monkeypatch):
    monkeypatch.setenv("REHABCTL_DB", str(tmp_path / "env.db"))
    one_line_error(cli("patient", "add", "P-1"), "check $REHABCTL_DB")
    assert not (tmp_path / "env.db").exists()
    assert cli("db", "init").exit_code == 0
    assert cli("patient", "add", "P-1").exit_code == 0
    assert (tmp_path / "env.db").is_file()


def test_postgresql_a_missing_database_is_one_line_and_an_empty_one_is_initialised(postgres):
    base = postgres.url.rsplit("/", 1)[0]
    one_line_error(cli("session", "list", "--db", f"{base}/nosuch"), "does not exist on its server")
    one_line_error(cli("patient", "add", "P-1", "--db", f"{base}/nosuch"), "does not exist")
    one_line_error(cli("db", "init", f"{base}/nosuch"), "does not exist on its server")
    url = postgres.create_database("empty_for_cli")
    one_line_error(cli("session", "list", "--db", url), "holds no rehabctl tables yet")
    from sqlalchemy import create_engine, inspect

    engine = create_engine(url)
    with engine.connect() as conn:
        assert inspect(conn).get_table_names() == []  # the refused read wrote nothing
    engine.dispose()
    r = cli("db", "init", url)
    assert r.exit_code == 0 and "created" in r.stdout, r.stderr
    r = cli("session", "list", "--db", url)
    assert r.exit_code == 0 and "0 sessions" in r.stdout
    one_line_error(
        cli("session", "list", "--db", "postgresql://u@127.0.0.1:9/x"), "cannot be reached"
    )
