"""User errors on the command line (issue 11 item 5): every bad option value is found before
any work and reported as ONE line on stderr, ``error: …``, exit code 2, no traceback.

Each case runs in-process (typer's CliRunner) and also checks that no work began: no output
folder was created, and the answer comes back at once (the commands would take seconds to
minutes). One case runs ``python -m rehabctl`` in a subprocess to check the real stderr.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rehabctl.cli import app
from rehabctl.errors import ParameterError


def run(args):
    return CliRunner().invoke(app, [str(a) for a in args])


def assert_one_line_error(res, *words):
    assert res.exit_code == 2, (res.exit_code, res.output, res.stderr)
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), res.stderr
    assert "Traceback" not in res.output + res.stderr
    for w in words:
        assert w in err[0], (w, err[0])


@pytest.fixture
def a_file(tmp_path) -> Path:
    f = tmp_path / "a_file"
    f.write_text("not a folder")
    return f


CASES = {
    "negative seed": (["reproduce", "vcac-ellipse", "--seed", "-1"], ["--seed", ">= 0"]),
    "unknown experiment": (["reproduce", "nosuch"], ["experiment", "nosuch"]),
    "unknown bench case": (["bench", "--case", "nosuch"], ["--case", "nosuch"]),
    "unknown soak target": (["soak", "--target", "nosuch"], ["--target", "nosuch"]),
    "soak steps 0": (["soak", "--steps", "0"], ["--steps", "> 0"]),
    "soak steps negative": (["soak", "--steps", "-5"], ["--steps", "> 0"]),
    "soak steps not a number": (["soak", "--steps", "many"], ["--steps"]),
    "soak negative seed": (["soak", "--seed", "-3"], ["--seed"]),
    "bad prefix (space)": (["export", "ellipse", "--prefix", "bad prefix"], ["--prefix", "C"]),
    "bad prefix (digit)": (["export", "ellipse", "--prefix", "9lives"], ["--prefix"]),
    "bad prefix (keyword)": (["export", "ellipse", "--prefix", "int"], ["--prefix"]),
    "unknown controller": (["export", "nosuch"], ["controller", "nosuch"]),
    "unloadable controller": (["export", "os:nothing"], ["controller", "os:nothing"]),
    "missing path file": (["placement", "optimise", "/nonexistent/path.csv"], ["does not exist"]),
    "missing maps folder": (
        ["placement", "optimise", __file__, "--maps", "/nonexistent"],
        ["--maps", "does not exist"],
    ),
    "unknown orientation": (["placement", "map", "-o", "sideways"], ["orientation"]),
    "empty grid": (["placement", "map", "--grid", "0", "4", "4"], ["--grid"]),
    "reversed range": (["placement", "map", "--x", "1", "0"], ["--x", "LOW ≤ HIGH"]),
    "no workers": (["placement", "map", "--workers", "0"], ["'workers'", ">= 1"]),
    "unknown redundancy": (["placement", "map", "--redundancy", "best"], ["--redundancy"]),
    "unknown index": (["placement", "optimise", __file__, "--index", "x"], ["--index"]),
    "non-positive step": (["placement", "optimise", __file__, "--step", "0"], ["--step"]),
    "placement negative seed": (["placement", "reproduce", "--seed", "-2"], ["--seed"]),
    "unknown option": (["soak", "--nope"], ["--nope"]),
}


@pytest.mark.parametrize("args, words", CASES.values(), ids=CASES.keys())
def test_bad_values_are_one_line_exit_2(args, words):
    assert_one_line_error(run(args), *words)


# The use layers' commands (live, patient, exercise, session, cohort, study): "{db}" is a
# SQLite database that must not be created (nothing is written before the checks), "{file}"
# a file where a folder is expected.
USE_CASES = {
    "live: unknown robot": (["live", "--robot", "kuka"], ["--robot", "kuka"]),
    "live: port out of range": (["live", "--port", "70000"], ["--port", "65535"]),
    "live: out is a file": (["live", "--out", "{file}"], ["--out", "is a file"]),
    "live: out not writable": (["live", "--out", "/proc/rehabctl-live"], ["--out", "writable"]),
    "live: bench 0 s": (["live", "--bench", "0"], ["--bench", "> 0"]),
    "patient add: unknown side": (["patient", "add", "P-1", "--side", "up"], ["--side", "up"]),
    "patient add: negative seed": (
        ["patient", "add", "P-1", "--virtual-seed", "-1"],
        ["--virtual-seed", ">= 0"],
    ),
    "patient export: out is a file": (
        ["patient", "export", "P-1", "--out", "{file}"],
        ["--out", "is a file"],
    ),
    "patient export: unknown format": (
        ["patient", "export", "P-1", "--format", "xml"],
        ["--format", "xml"],
    ),
    "exercise add: unknown kind": (["exercise", "add", "e", "--kind", "yoga"], ["--kind"]),
    "exercise add: missing path file": (
        ["exercise", "add", "e", "--path", "/nonexistent/path.json"],
        ["--path", "does not exist"],
    ),
    "exercise add: repetitions 0": (["exercise", "add", "e", "--repetitions", "0"], ["> 0"]),
    "exercise add: speed < 0": (["exercise", "add", "e", "--speed", "-0.1"], ["--speed"]),
    "exercise add: channel 0": (["exercise", "add", "e", "--channel", "0"], ["--channel"]),
    "session run: repetitions 0": (
        ["session", "run", "--patient", "P-1", "--exercise", "ellipse", "--repetitions", "0"],
        ["--repetitions", "> 0"],
    ),
    "session run: unknown assistance": (
        ["session", "run", "--patient", "P-1", "--exercise", "ellipse", "--assistance", "max"],
        ["--assistance", "max"],
    ),
    "session list: limit 0": (["session", "list", "--limit", "0"], ["--limit", "> 0"]),
    "session report: id 0": (["session", "report", "0"], ["> 0"]),
    "session report: out is a file": (
        ["session", "report", "1", "--out", "{file}"],
        ["--out", "is a file"],
    ),
    "series dir is a file": (["patient", "list", "--series-dir", "{file}"], ["--series-dir"]),
    "cohort simulate: patients 0": (["cohort", "simulate", "--patients", "0"], ["--patients"]),
    "cohort simulate: sessions < 0": (["cohort", "simulate", "--sessions", "-1"], ["--sessions"]),
    "cohort simulate: repetitions 0": (
        ["cohort", "simulate", "--repetitions", "0"],
        ["--repetitions"],
    ),
    "cohort simulate: negative seed": (["cohort", "simulate", "--seed", "-1"], ["--seed"]),
    "cohort simulate: unknown engine": (
        ["cohort", "simulate", "--engine", "spark"],
        ["'engine'", "spark"],
    ),
    "cohort simulate: workers 0": (["cohort", "simulate", "--workers", "0"], ["'workers'"]),
    "cohort simulate: unknown assistance": (
        ["cohort", "simulate", "--assistance", "some"],
        ["--assistance"],
    ),
    "cohort report: out is a file": (
        ["cohort", "report", "--out", "{file}"],
        ["--out", "is a file"],
    ),
    "study check: missing protocol file": (
        ["study", "check", "/nonexistent/protocol.yaml"],
        ["cannot be read"],
    ),
    "study check: unknown preset": (["study", "check", "nosuch"], ["nosuch", "preset"]),
    "study check: participants 0": (
        ["study", "check", "paper002", "--participants", "0"],
        ["--participants"],
    ),
    "study run: negative seed": (
        ["study", "run", "paper002", "--participant", "p1", "--virtual", "--seed", "-1"],
        ["--seed", ">= 0"],
    ),
    "study run --live: port out of range": (
        ["study", "run", "paper002", "--participant", "p1", "--live", "--port", "-1"],
        ["--port"],
    ),
    "study run --live: out not writable": (
        ["study", "run", "paper002", "--participant", "p1", "--live", "--out", "/proc/x"],
        ["--out", "writable"],
    ),
    "study simulate: participants 0": (
        ["study", "simulate", "paper002", "--participants", "0"],
        ["--participants"],
    ),
    "study simulate: negative seed": (
        ["study", "simulate", "paper002", "--seed", "-4"],
        ["--seed"],
    ),
    "study simulate: unknown engine": (
        ["study", "simulate", "paper002", "--engine", "x"],
        ["'engine'"],
    ),
    "study simulate: workers 0": (
        ["study", "simulate", "paper002", "--workers", "0"],
        ["'workers'"],
    ),
    "study report: out is a file": (
        ["study", "report", "s", "--out", "{file}"],
        ["--out", "is a file"],
    ),
}


@pytest.mark.parametrize("args, words", USE_CASES.values(), ids=USE_CASES.keys())
def test_use_layer_commands_check_values_first(args, words, a_file, tmp_path):
    db = tmp_path / "therapy.db"
    args = [a.format(file=a_file) for a in args]
    if args[0] != "live":
        args += ["--db", f"sqlite:///{db}"]
    assert_one_line_error(run(args), *words)
    assert not db.exists()  # nothing was written: the store was not even opened


@pytest.mark.parametrize("command", [["reproduce", "vcac-ellipse"], ["export", "ellipse"]])
def test_out_that_is_a_file(command, a_file):
    assert_one_line_error(run([*command, "--out", a_file]), "--out", "is a file")
    assert_one_line_error(run([*command, "--out", a_file / "sub"]), "--out", "is a file")


@pytest.mark.parametrize(
    "command",
    [["reproduce", "vcac-ellipse"], ["export", "ellipse"], ["placement", "map"]],
)
def test_out_that_is_not_writable(command):
    """/proc takes no new files, whoever we are (permission bits do not stop root)."""
    assert_one_line_error(run([*command, "--out", "/proc/rehabctl-out"]), "--out", "not writable")


def test_no_work_is_done_before_the_checks(tmp_path):
    out = tmp_path / "results"
    assert_one_line_error(run(["reproduce", "vcac-ellipse", "--out", out, "--seed", "-1"]))
    assert not out.exists()


def test_rehabctl_errors_from_a_command_are_one_line(monkeypatch):
    """A ParameterError (or any RehabctlError) escaping a command: one line, exit code 2."""
    from rehabctl import cli

    def boom(*a, **k):
        raise ParameterError("'mass' must be > 0 element-wise, got [-1.]\nsecond line")

    monkeypatch.setattr(cli, "_load_controller", boom)
    res = run(["export", "ellipse"])
    assert_one_line_error(res, "'mass' must be > 0")


def test_help_and_good_values_still_work(tmp_path):
    assert run(["--help"]).exit_code == 0
    assert run(["reproduce", "list"]).exit_code == 0
    res = run(["export", "ellipse", "--out", tmp_path / "new" / "folder", "--prefix", "ok_1"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "new" / "folder" / "ok_1.h").exists()


def test_the_real_stderr_of_python_m_rehabctl():
    proc = subprocess.run(
        [sys.executable, "-m", "rehabctl", "soak", "--steps", "0"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "error: Invalid value for '--steps': must be > 0, got 0"
    ]
    assert proc.stdout == ""


# ----------------------------------------------------------------------------- a taken port
@pytest.fixture
def taken_port():
    """A port another program serves on: a socket bound and listening on loopback."""
    import socket

    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind(("127.0.0.1", 0))
    sock.listen(1)
    try:
        yield sock.getsockname()[1]
    finally:
        sock.close()


def test_live_on_a_taken_port_is_one_line_before_anything_starts(taken_port, tmp_path):
    out = tmp_path / "run"
    res = run(["live", "--robot", "point", "--port", taken_port, "--out", out])
    assert_one_line_error(res, f"'--port' {taken_port} is in use on 127.0.0.1", "--port 0")
    assert "starting the" not in res.output  # no loop started, no page served
    assert not out.exists()


def test_study_run_live_on_a_taken_port_is_one_line_before_anything_starts(taken_port, tmp_path):
    db = tmp_path / "study.db"
    assert run(["db", "init", db]).exit_code == 0
    before = db.read_bytes()
    args = ["study", "run", "paper002", "--participant", "P-1", "--live", "--db", db]
    res = run([*args, "--port", taken_port, "--out", tmp_path / "run"])
    assert_one_line_error(res, f"'--port' {taken_port} is in use on 127.0.0.1")
    assert "starting the" not in res.output
    assert db.read_bytes() == before and not (tmp_path / "run").exists()


def test_a_free_port_and_port_0_pass_the_check(taken_port):
    """The check binds as the server will, and lets go: the port is free again after it."""
    import socket

    from rehabctl.errors import ParameterError
    from rehabctl.live.cli import check_port

    check_port("127.0.0.1", 0)  # any free port: nothing to check
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        free = s.getsockname()[1]
    check_port("127.0.0.1", free)
    check_port("127.0.0.1", free)  # a second time: the first check left nothing bound
    with pytest.raises(ParameterError, match=f"'--port' {taken_port} is in use"):
        check_port("localhost", taken_port)
    with pytest.raises(ParameterError, match=r"'--host' 'no-such-host\.invalid' does not resolve"):
        check_port("no-such-host.invalid", free)


def test_live_recording_into_a_database_that_does_not_exist_is_refused_first(tmp_path):
    missing = tmp_path / "typo.db"
    res = run(["live", "--port", "0", "--db", missing, "--patient", "P-1", "--out", tmp_path / "o"])
    assert_one_line_error(res, "'--db'", f"database {missing} does not exist", "rehabctl db init")
    assert "starting the" not in res.output
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- ignored options
# An option the other options would make the command ignore is refused, naming both, before
# anything starts: "{db}" a database and "{out}" a folder that must not be created.
IGNORED = {
    "live: --sensor without --hand sensor": (
        ["live", "--sensor", "10.0.0.2", "--port", "0", "--out", "{out}"],
        ["'--sensor'", "'--hand sensor'", "'--hand simulated'"],
    ),
    "live: --sensor with --hand estimate": (
        ["live", "--device", "franka://127.0.0.1", "--hand", "estimate", "--sensor", "10.0.0.2"],
        ["'--sensor'", "'--hand estimate'"],
    ),
    "live: --db without --patient": (
        ["live", "--port", "0", "--db", "{db}", "--out", "{out}"],
        ["'--patient'", "'--db'"],
    ),
    "live --bench: --port": (["live", "--bench", "1", "--port", "8090"], ["'--port'", "'--bench'"]),
    "live --bench: --host": (["live", "--bench", "1", "--host", "::1"], ["'--host'", "'--bench'"]),
    "live --bench: --no-realtime": (
        ["live", "--bench", "1", "--no-realtime", "--out", "{out}"],
        ["'--no-realtime'", "'--bench'"],
    ),
    "live --bench: --patient": (
        ["live", "--bench", "1", "--patient", "P-1", "--out", "{out}"],
        ["'--patient'", "'--bench'"],
    ),
    "live --bench: --db": (
        ["live", "--bench", "1", "--db", "{db}", "--patient", "P-1"],
        ["'--db'", "'--bench'"],
    ),
    "bench: --device with --case": (
        ["bench", "--device", "sim:panda", "--case", "ellipse"],
        ["'--case'", "'--device'"],
    ),
    "bench: --device with --comparison": (
        ["bench", "--device", "sim:panda", "--comparison"],
        ["'--comparison'", "'--device'"],
    ),
    "bench: --device with --no-comparison": (
        ["bench", "--no-comparison", "--device", "sim:panda"],
        ["'--no-comparison'", "'--device'"],
    ),
    "bench: --case with --no-comparison": (
        ["bench", "--case", "engine", "--no-comparison"],
        ["'--no-comparison'", "'--case'"],
    ),
    "session run: --virtual with --device": (
        [
            "session",
            "run",
            "--patient",
            "P-1",
            "--exercise",
            "ellipse",
            "--virtual",
            "--device",
            "sim:panda",
            "--db",
            "{db}",
        ],
        ["'--virtual'", "'--device sim:panda'"],
    ),
    **{
        f"study run: {opt} without --live": (
            ["study", "run", "paper002", "--participant", "p1", opt, value, "--db", "{db}"],
            [f"'{opt}'", "'--live'"],
        )
        for opt, value in [
            ("--hand", "estimate"),
            ("--sensor", "10.0.0.2"),
            ("--host", "0.0.0.0"),
            ("--port", "8090"),
            ("--out", "{out}"),
        ]
    },
    "study run --live: --seed": (
        [
            "study",
            "run",
            "paper002",
            "--participant",
            "p1",
            "--live",
            "--seed",
            "3",
            "--db",
            "{db}",
        ],
        ["'--seed'", "'--live'"],
    ),
    "study run --live: --sensor without --hand sensor": (
        [
            "study",
            "run",
            "paper002",
            "--participant",
            "p1",
            "--live",
            "--sensor",
            "10.0.0.2",
            "--db",
            "{db}",
        ],
        ["'--sensor'", "'--hand sensor'"],
    ),
}


@pytest.mark.parametrize("args, words", IGNORED.values(), ids=IGNORED.keys())
def test_an_option_that_would_be_ignored_is_refused(args, words, tmp_path):
    db, out = tmp_path / "therapy.db", tmp_path / "out"
    res = run([a.format(db=db, out=out) for a in args])
    assert_one_line_error(res, *words)
    assert "starting the" not in res.stdout and "benchmark:" not in res.stdout  # nothing ran
    assert list(tmp_path.iterdir()) == []  # no database, no results folder


def test_live_patient_without_db_records_in_the_default_database(tmp_path, monkeypatch):
    """`live --patient` alone is not ignored: its session goes to the default database
    ($REHABCTL_DB here), which must exist as for every named database."""
    from rehabctl.live.cli import _recorders

    missing = tmp_path / "typo.db"
    monkeypatch.setenv("REHABCTL_DB", f"sqlite:///{missing}")
    res = run(["live", "--port", "0", "--patient", "P-1", "--out", tmp_path / "o"])
    assert_one_line_error(res, f"database {missing} does not exist", "$REHABCTL_DB")
    assert "starting the" not in res.output
    assert list(tmp_path.iterdir()) == []
    db = tmp_path / "therapy.db"
    assert run(["db", "init", db]).exit_code == 0
    monkeypatch.setenv("REHABCTL_DB", f"sqlite:///{db}")
    (rec,) = _recorders(None, "P-1")
    try:
        assert rec.store.url.database == str(db) and rec.store.patient("P-1").code == "P-1"
    finally:
        rec.store.close()


def test_live_loop_that_does_not_start_is_the_usual_one_line_error(tmp_path, monkeypatch):
    """LoopProcess raises RehabctlError when the loop process reports a failure (here: the
    robot does not answer); it was printed as `rehabctl live: …`."""
    from rehabctl.errors import RehabctlError
    from rehabctl.live import loop

    def unreachable(*a, **k):
        raise RehabctlError("the loop process failed: no robot answers at 10.0.0.9")

    monkeypatch.setattr(loop, "LoopProcess", unreachable)
    res = run(["live", "--device", "franka://10.0.0.9", "--port", "0", "--out", tmp_path / "o"])
    assert_one_line_error(res, "the loop process failed: no robot answers at 10.0.0.9")
    assert "rehabctl live:" not in res.stderr
    assert not (tmp_path / "o").exists()
