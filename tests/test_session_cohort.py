"""Virtual-patient cohorts end to end into SQLite and PostgreSQL; seeds from the task; resume;
the process pool gives the same records; the Panda in the loop."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from rehabctl.engine import LocalExecutor
from rehabctl.sessions import cohort as co
from rehabctl.sessions.exercises import BUILTIN
from rehabctl.sessions.reports import cohort_report
from rehabctl.sessions.store import SessionStore

FIG8 = BUILTIN["figure-eight"]
ELLIPSE = BUILTIN["ellipse"]


def test_a_cohort_runs_end_to_end_into_the_database_and_the_report(db_url, tmp_path):
    with SessionStore.open(db_url, series_dir=tmp_path / "series") as st:
        res = co.simulate_cohort(st, "c1", ELLIPSE, patients=2, sessions=2, repetitions=2, seed=3)
        assert res == {
            "cohort": "c1",
            "cohort_id": res["cohort_id"],
            "tasks": 4,
            "skipped": 0,
            "written": 4,
            "repetitions": 16,
        }
        sessions = st.sessions(cohort_id=res["cohort_id"])
        assert len(sessions) == 8 and all(s.status == "complete" for s in sessions)
        assert {s.condition for s in sessions} == {"fixed", "adaptive"}
        assert st.check().ok
        # fixed keeps γ at the exercise's start; adaptive moves it within [0, 1]
        reps = st.all_repetitions([s.id for s in sessions])
        for s in sessions:
            g = [r.params["assistance"]["gamma"] for r in reps[s.id]]
            if s.condition == "fixed":
                assert g == [1.0, 1.0]
            else:
                assert all(0.0 <= v <= 1.0 for v in g)
        adaptive_later = [
            r.params["assistance"]["gamma"]
            for s in sessions
            if s.condition == "adaptive" and s.extra["session_index"] == 1
            for r in reps[s.id]
        ]
        assert max(adaptive_later) < 1.0  # small errors under γ = 1 lowered it
        # resuming finds every course complete
        again = co.simulate_cohort(st, "c1", ELLIPSE, patients=2, sessions=2, repetitions=2, seed=3)
        assert (again["written"], again["skipped"]) == (0, 4)
        page = cohort_report(st, "c1", tmp_path / "report")
    html = page.read_text()
    assert "adaptive − fixed" in html and "95 %" in html
    assert "<dd>2, each in both conditions (fixed, adaptive)</dd>" in html  # not a raw dict
    body = html.split("<body>", 1)[1]
    assert "{" not in body and "docs/" not in body  # words, not a repository path
    assert "page “Therapy sessions”" in html
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    mean, lo, hi, n = summary["table"]["rms_deviation_m"]["fixed_last"]
    assert n == 2 and lo <= mean <= hi
    for key in ("participation", "assistance_level", "time_in_channel", "deficit", "effort"):
        for col, (m_, lo, hi, _) in summary["table"][key].items():
            if lo is not None and not col.startswith("diff"):  # an interval inside [0, 1]
                assert 0.0 <= lo <= m_ <= hi <= 1.0, (key, col, lo, m_, hi)
    assert (tmp_path / "report" / "cohort.png").stat().st_size > 20_000


def test_intervals_are_cut_at_the_range_a_quantity_can_take():
    """Effort of three patients 0.99, 1, 1: the t interval 0.99667 ± 4.3027 · 0.0057735 / √3
    = [0.98232, 1.01101] crosses the model's ceiling 1; cut there, the mean unchanged."""
    from rehabctl.sessions.reports import clipped, patients_words, t_interval

    raw = t_interval([0.99, 1.0, 1.0])
    assert raw[0] == pytest.approx(0.996667, abs=1e-6)
    assert raw[1:3] == pytest.approx((0.982324, 1.011009), abs=1e-6)
    assert clipped(raw, "effort") == (raw[0], raw[1], 1.0, 3)
    assert clipped((-0.5, -1.5, 0.5, 4), "participation", diff=True) == (-0.5, -1.0, 0.5, 4)
    assert clipped((2.0, -1.0, 5.0, 3), "rms_deviation_m", 1e3) == (2.0, 0.0, 5.0, 3)
    assert clipped((-3.0, -3.5, -2.5, 3), "sparc") == (-3.0, -3.5, -2.5, 3)  # no range: as is
    data = {"fixed": {0: {}, 1: {}, 2: {}}, "adaptive": {0: {}, 1: {}, 2: {}}}
    assert (
        patients_words(data, ["fixed", "adaptive"])
        == "3, each in both conditions (fixed, adaptive)"
    )
    data["adaptive"].pop(2)
    assert patients_words(data, ["fixed", "adaptive"]) == (
        "fixed: 3, adaptive: 2 (with complete sessions)"
    )
    assert patients_words({"fixed": {0: {}}}, ["fixed"]) == "1 (fixed assistance)"


def test_seeds_come_from_the_task_not_the_order():
    tasks = co.cohort_tasks("s", 5, ELLIPSE, 3, 1, 1, ["fixed"])
    assert len({t.seed for t in tasks}) == 3
    assert [t.seed for t in tasks] == [co.patient_seed(5, i) for i in range(3)]
    forward = {r.task.code: r for r in map(co.patient_course, tasks)}
    backward = {r.task.code: r for r in map(co.patient_course, tasks[::-1])}
    for code, a in forward.items():
        ma = a.sessions[0].repetitions[0].measures
        mb = backward[code].sessions[0].repetitions[0].measures
        assert ma == mb
    # the same patient under both conditions: identical first repetition (common random numbers)
    fixed, adaptive = (replace(tasks[0], condition=c) for c in ("fixed", "adaptive"))
    a = co.patient_course(fixed).sessions[0].repetitions[0].series
    b = co.patient_course(adaptive).sessions[0].repetitions[0].series
    np.testing.assert_array_equal(a["x_1"], b["x_1"])


def test_the_process_pool_gives_the_same_courses_as_one_process():
    tasks = co.cohort_tasks("p", 1, ELLIPSE, 2, 1, 1, ["adaptive"])
    serial = {r.task.code: r for r in co.run_tasks(co.patient_course, tasks)}
    with LocalExecutor(2) as ex:
        pooled = {r.task.code: r for r in co.run_tasks(co.patient_course, tasks, ex)}
    assert serial.keys() == pooled.keys()
    for code, s in serial.items():
        rs, rp = s.sessions[0].repetitions[0], pooled[code].sessions[0].repetitions[0]
        assert rs.measures == rp.measures
        np.testing.assert_array_equal(rs.series["x_2"], rp.series["x_2"])


def test_a_fixture_cohort_with_the_panda_in_the_loop(tmp_path):
    with SessionStore.open(tmp_path / "robot.db") as st:
        res = co.simulate_cohort(
            st,
            "r",
            FIG8,
            patients=1,
            sessions=1,
            repetitions=1,
            conditions=["fixed"],
            robot=True,
        )
        (sess,) = st.sessions(cohort_id=res["cohort_id"])
        (rep,) = st.repetitions(sess.id)
    m = rep.measures
    assert rep.params["mode"] == "robot"
    assert "Panda" in rep.params["controller"]["loop"]
    # the Panda keeps the grip inside the fixture's 2 cm channel at χ = 2500 N/m and the lap
    # completes (patient and assist push the proxy round)
    assert m["max_deviation_m"] < FIG8.controller["delta"]
    assert m["completed"] and math.isfinite(m["sparc"])
    assert 0.0 < m["participation"] < 1.0  # F_a = 1 N does part of the work


def test_cohort_settings_are_validated(tmp_path):
    with SessionStore.open(tmp_path / "v.db") as st:
        with pytest.raises(ValueError, match="'assistance'"):
            co.simulate_cohort(
                st, "x", ELLIPSE, patients=1, sessions=1, repetitions=1, conditions=["sometimes"]
            )
        with pytest.raises(ValueError, match="'patients'"):
            co.simulate_cohort(st, "x", ELLIPSE, patients=0, sessions=1, repetitions=1)
        co.simulate_cohort(
            st, "y", ELLIPSE, patients=1, sessions=1, repetitions=1, conditions=["fixed"]
        )
        with pytest.raises(ValueError, match="exists with other settings"):
            co.simulate_cohort(
                st, "y", ELLIPSE, patients=1, sessions=2, repetitions=1, conditions=["fixed"]
            )
