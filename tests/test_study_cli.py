"""`rehabctl study …`: a person answering on the terminal (stdin), resuming, and every kind
of bad input → one line on stderr, exit code 2, nothing lost."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from rehabctl.cli import app
from rehabctl.sessions import SessionStore
from rehabctl.study.store import StudyStore
from study_helpers import small, write

runner = CliRunner()


def cli(*args, input=None):
    return runner.invoke(app, [str(a) for a in args], input=input)


def one_line_error(result, pattern: str) -> None:
    assert result.exit_code == 2, (result.exit_code, result.stdout, result.stderr)
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ") and pattern in lines[0], lines[0]
    assert "Traceback" not in result.stdout + result.stderr


def state(url):
    """(studies, participants, runs by status, repetitions) in the database."""
    with SessionStore.open(url) as st:
        ss = StudyStore(st)
        studies = ss.studies()
        parts = [p for s in studies for p in ss.participants(s.name)]
        runs = [r.status for p in parts for r in ss.runs(p.id)]
        reps = sum(s.repetitions for s in st.sessions())
    return len(studies), len(parts), runs, reps


def new_db(tmp_path) -> str:
    url = f"sqlite:///{tmp_path / 'study.db'}"
    assert cli("db", "init", url).exit_code == 0
    return url


@pytest.fixture
def setup(tmp_path):
    return new_db(tmp_path), write(tmp_path, small())


ANSWERS = "2\n5\n3\n1\n"  # physical demand, performance, effort, frustration


def test_a_person_answers_on_the_terminal_and_a_bad_answer_loses_nothing(setup):
    url, proto = setup
    r = cli("study", "run", proto, "--participant", "P-01", "--db", url, input=ANSWERS + "7\n")
    one_line_error(r, "answer for 'physical_demand' must be within 1..6")
    assert "Questionnaire" in r.stdout and "Physical Demand" in r.stdout
    assert state(url) == (1, 1, ["answered", "recorded"], 2)  # A answered, B recorded
    r = cli("study", "run", proto, "--participant", "P-01", "--db", url, input="4\n4\n")
    one_line_error(r, "no answer for 'effort' (end of input)")
    assert state(url) == (1, 1, ["answered", "recorded"], 2)
    r = cli("study", "run", proto, "--participant", "P-01", "--db", url, input="3\n3\n3\n3\n")
    assert r.exit_code == 0, r.stderr
    assert state(url) == (1, 1, ["answered", "answered"], 2)  # no repetition run twice
    with SessionStore.open(url) as st:
        ss = StudyStore(st)
        (part,) = ss.participants("small")
        runs = ss.runs(part.id)
    assert runs[0].answers == {"physical_demand": 2, "performance": 5, "effort": 3,
                               "frustration": 1}  # fmt: skip
    assert {r.respondent for r in runs} == {"terminal"}
    status = cli("study", "status", "small", "--db", url)
    assert status.exit_code == 0 and "A ✓" in status.stdout and "B ✓" in status.stdout
    listed = cli("study", "list", "--db", url)
    assert "small: two fixture conditions — 1 participant, protocol" in listed.stdout


def test_bad_protocols_stop_before_any_work(setup, tmp_path):
    url, _ = setup
    spec = small()
    spec["conditions"][1]["params"] = {"stiffness": 2500}
    r = cli("study", "run", write(tmp_path, spec, "p1.yaml"), "--participant", "P-01", "--db", url)
    one_line_error(r, "condition 'B': unknown fixture parameter 'stiffness'")
    r = cli(
        "study", "run", write(tmp_path, small(order={"sequence": ["A"]}), "p2.yaml"),
        "--participant", "P-01", "--db", url,
    )  # fmt: skip
    one_line_error(r, "order 'sequence' lacks condition 'B'")
    r = cli("study", "run", tmp_path / "nothing.yaml", "--participant", "P-01", "--db", url)
    one_line_error(r, "cannot be read")
    r = cli("study", "check", "paper-two", "--db", url)
    one_line_error(r, "neither a .yaml/.yml/.json file nor a preset")
    assert state(url) == (0, 0, [], 0)


def test_a_participant_id_belongs_to_one_study_and_a_study_to_one_protocol(setup, tmp_path):
    url, proto = setup
    r = cli("study", "run", proto, "--participant", "P-01", "--virtual", "--db", url)
    assert r.exit_code == 0, r.stderr
    before = state(url)
    other = write(tmp_path, small(study="other"), "other.yaml")
    r = cli("study", "run", other, "--participant", "P-01", "--virtual", "--db", url)
    one_line_error(r, "participant 'P-01' is enrolled in study 'small'")
    edited = write(tmp_path, small(repetitions=3), "edited.yaml")
    r = cli("study", "run", edited, "--participant", "P-02", "--virtual", "--db", url)
    one_line_error(r, "study 'small' already exists with a different protocol")
    r = cli("study", "run", proto, "--participant", "P-01", "--person", "--db", url)
    one_line_error(r, "enrolled as a virtual participant: resume it with --virtual")
    assert state(url) == before
    r = cli("study", "report", "nope", "--db", url)
    one_line_error(r, "unknown study 'nope'")


def test_check_and_presets(setup):
    url, _ = setup
    r = cli("study", "presets")
    assert r.exit_code == 0 and "paper002" in r.stdout and "vcac-gamma" in r.stdout
    r = cli("study", "check", "paper002-latin", "--participants", "6", "--db", url)
    assert r.exit_code == 0, r.stderr
    assert "participant 1: C1 → C2 → C6 → C3 → C5 → C4" in r.stdout
    assert "positions balanced True, carry-over balanced True" in r.stdout


def test_live_bad_input_is_refused_before_the_app_starts(tmp_path):
    """`study run --live`: options and protocols the live app cannot run → one line, exit
    2, nothing written, before any loop or page is started."""
    url, proto = new_db(tmp_path), write(tmp_path, small())
    run = ("study", "run", proto, "--participant", "P-40", "--db", url)
    one_line_error(cli(*run, "--live", "--virtual"), "'--live' records a person")
    one_line_error(cli(*run, "--live", "--robot", "kuka"), "'--robot' must be one of")
    one_line_error(cli(*run, "--live", "--port", "70000"), "'--port': must be in [0, 65535]")
    one_line_error(cli(*run, "--robot", "point"), "'--robot' without --live must be 'panda'")
    one_line_error(cli(*run, "--live", "--device", "sim:kuka"), "'--device': 'url' must be")
    one_line_error(
        cli(*run, "--live", "--robot", "ur10", "--device", "sim:panda"),
        "'--robot' ur10 contradicts '--device' sim:panda",
    )
    one_line_error(
        cli(*run, "--live", "--device", "sim:panda", "--hand", "estimate"),
        "a sim: device has the simulated hand only",
    )
    one_line_error(
        cli(*run, "--live", "--device", "franka://127.0.0.1", "--hand", "sensor"),
        "'--sensor' is needed",
    )
    one_line_error(cli(*run, "--device", "sim:panda"), "'--device' needs --live")
    fast = small()
    fast["conditions"][1]["params"]["chi"] = 6000  # beyond the live app's χ range
    p = write(tmp_path, fast, "fast.yaml")
    r = cli("study", "run", p, "--participant", "P-40", "--db", url, "--live")
    one_line_error(r, "condition 'B': 'chi' (barrier stiffness χ) must be in [10, 5000] N/m")
    r = cli("study", "run", "vcac-gamma", "--participant", "P-40", "--db", url, "--live")
    one_line_error(r, "the live app runs fixture exercises")
    assert "starting the" not in r.stdout  # refused before the loop was started
    assert state(url) == (0, 0, [], 0)


def test_check_needs_no_database_for_a_built_in_exercise_and_creates_none(tmp_path):
    missing = tmp_path / "none.db"
    r = cli("study", "check", "paper002-latin", "--db", missing)
    assert r.exit_code == 0, r.stderr
    assert f"no database at {missing} (none was created)" in r.stdout
    assert "participant 1: C1 → C2 → C6 → C3 → C5 → C4" in r.stdout
    spec = small()
    spec["exercise"] = "my-path"  # an exercise that only a database can hold
    r = cli("study", "check", write(tmp_path, spec, "mine.yaml"), "--db", missing)
    one_line_error(r, f"database {missing} does not exist")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.yaml"]
