"""The study tables (migration 0002) on SQLite and PostgreSQL: the protocol snapshot, enrolment
(one study per participant id), condition runs and answers — refusals write nothing."""

from __future__ import annotations

import numpy as np
import pytest
from sqlalchemy import func, select

from rehabctl.errors import NotFoundError, ParameterError
from rehabctl.sessions import SessionStore
from rehabctl.sessions.exercises import BUILTIN
from rehabctl.study import models as m
from rehabctl.study.protocol import Protocol
from rehabctl.study.store import StudyStore
from study_helpers import small


@pytest.fixture
def studies(db_url, tmp_path):
    with SessionStore.open(db_url, series_dir=tmp_path / "series") as st:
        yield StudyStore(st)


def _counts(studies: StudyStore) -> dict:
    from rehabctl.sessions import models as sm

    with studies.sessions.reader() as s:
        return {
            t.__tablename__: s.scalar(select(func.count()).select_from(t))
            for t in (m.Study, m.StudyProtocol, m.StudyParticipant, m.ConditionRun, m.Answer,
                      sm.Patient, sm.Exercise, sm.Session)
        }  # fmt: skip


def _bound(spec):
    p = Protocol.from_dict(spec)
    return p, p.bind(BUILTIN[p.exercise])


def _series(n=300):
    t = np.arange(n) * 0.01
    s = 0.05 * t
    return {"t": t, "x_1": 0.4 + s, "x_2": np.zeros(n), "x_3": np.full(n, 0.3), "s": s}


def test_migrations_create_exactly_the_models_schema_with_the_study_tables(studies):
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext

    from rehabctl.sessions.models import Base

    assert {"studies", "study_answers"} <= set(Base.metadata.tables)
    with studies.sessions.engine.connect() as conn:
        ctx = MigrationContext.configure(conn, opts={"compare_type": True})
        assert compare_metadata(ctx, Base.metadata) == []
    assert studies.sessions.schema_revision() == "0002"


def test_enrolment_snapshots_the_protocol_and_fixes_the_order(studies):
    p, ex = _bound(small(order={"design": "latin"}))
    a = studies.enrol(p, "P-01", ex, virtual=False, source="text of the file")
    b = studies.enrol(p, "P-02", ex, virtual=False)
    assert (a.sequence, b.sequence) == (0, 1)
    assert a.order == ["A", "B"] and b.order == ["B", "A"]  # Williams rows 0 and 1
    again = studies.enrol(p, "P-01", ex, virtual=False)  # resuming: the same enrolment
    assert (again.id, again.sequence, again.order) == (a.id, a.sequence, a.order)
    rec = studies.study("small")
    assert rec.protocol == p and rec.sha256 == p.sha256 and rec.source == "text of the file"
    assert [x.code for x in studies.participants("small")] == ["P-01", "P-02"]
    assert {e.name for e in studies.sessions.exercises()} >= {"small.A", "small.B"}


def test_refusals_write_nothing(studies):
    p, ex = _bound(small())
    studies.enrol(p, "P-01", ex, virtual=False)
    before = _counts(studies)
    changed, ex2 = _bound(small(repetitions=2))
    with pytest.raises(ParameterError, match="already exists with a different protocol"):
        studies.enrol(changed, "P-02", ex2, virtual=False)
    other, ex3 = _bound(small(study="other"))
    with pytest.raises(ParameterError, match=r"'P-01' is enrolled in study 'small'.*'other'"):
        studies.enrol(other, "P-01", ex3, virtual=False)
    with pytest.raises(ParameterError, match="enrolled as a person: resume it without --virtual"):
        studies.enrol(p, "P-01", ex, virtual=True, model={"seed": 1})
    with pytest.raises(ParameterError, match="pseudonymous code"):
        studies.enrol(p, "Jane Doe", ex, virtual=False)
    assert _counts(studies) == before
    with pytest.raises(NotFoundError, match="unknown study 'nope'"):
        studies.study("nope")


def test_a_condition_run_records_then_takes_all_its_answers_at_once(studies):
    p, ex = _bound(small())
    part = studies.enrol(p, "P-01", ex, virtual=False)
    run, rec = studies.start_run(p, part, 0, 1)
    with rec:
        rec.add_repetition(_series(), {"chi": 100.0})
    s = studies.sessions.session(run.session_id)
    assert (s.condition, s.exercise, s.extra["study"], s.extra["position"]) == (
        "A", "small.A", "small", 0)  # fmt: skip
    answers = p.questionnaire.validate({k: 3 for k in p.questionnaire.keys})
    with pytest.raises(ParameterError, match="only a recorded run takes answers"):
        studies.store_answers(run.id, answers, "terminal")
    studies.mark_recorded(run.id)
    studies.store_answers(run.id, answers, "terminal")
    (got,) = studies.runs(part.id)
    assert got.status == "answered" and got.answers == answers and got.respondent == "terminal"
    with pytest.raises(ParameterError, match="is answered"):
        studies.store_answers(run.id, answers, "terminal")
    run2, _rec2 = studies.start_run(p, part, 1, 1)
    studies.abort_run(run2)
    assert studies.sessions.session(run2.session_id).status == "aborted"
    assert [r.status for r in studies.runs(part.id)] == ["answered", "aborted"]
