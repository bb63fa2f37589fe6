"""Running participants: every repetition a session record, the questionnaire after each
condition, resuming after an interruption at any point (nothing committed lost), and the
parallel simulation giving the same records as a participant run on its own."""

from __future__ import annotations

import pytest

from rehabctl.sessions import SessionStore
from rehabctl.sessions.exercises import BUILTIN
from rehabctl.study.protocol import Protocol
from rehabctl.study.questionnaire import AnswerError
from rehabctl.study.respondents import VirtualRespondent
from rehabctl.study.runner import (
    SimulatedSource,
    condition_runtimes,
    participant_seed,
    restore_patient,
    run_participant,
    simulate_participants,
)
from rehabctl.study.store import StudyStore
from rehabctl.study.virtual import VirtualParticipant
from study_helpers import small


def _setup(tmp_path, name="s.db", **changes):
    p = Protocol.from_dict(small(**changes))
    ex = p.bind(BUILTIN[p.exercise])
    store = SessionStore.open(f"sqlite:///{tmp_path / name}")
    return p, ex, store, StudyStore(store)


def _participant(studies, p, ex, code="P-01", seed=7):
    vp = VirtualParticipant.sample(seed, p.virtual)
    part = studies.enrol(p, code, ex, virtual=True, model=vp.describe())
    restore_patient(studies.sessions, code, vp.patient)
    return part, vp


class Flaky:
    """A respondent (or source) that fails once at a given condition, then behaves."""

    def __init__(self, inner, condition, exc, index=None):
        self.inner, self.condition, self.exc, self.index = inner, condition, exc, index
        self.kind = getattr(inner, "kind", None)
        self.failed = False

    def answer(self, q, ctx):
        if ctx.condition.id == self.condition and not self.failed:
            self.failed = True
            raise self.exc
        return self.inner.answer(q, ctx)

    def run(self, condition, position, index):
        if condition == self.condition and index == self.index and not self.failed:
            self.failed = True
            raise self.exc
        return self.inner.run(condition, position, index)


def _records(studies, part):
    runs = [r for r in studies.runs(part.id) if r.status == "answered"]
    reps = studies.sessions.all_repetitions([r.session_id for r in runs])
    return [
        (
            r.condition,
            r.answers,
            [(x.params["controller"]["chi"], x.measures) for x in reps[r.session_id]],
        )
        for r in runs
    ]


def test_a_participant_runs_every_condition_with_a_session_record_per_repetition(tmp_path):
    p, ex, store, studies = _setup(tmp_path, repetitions=2)
    with store:
        part, vp = _participant(studies, p, ex)
        source = SimulatedSource(vp.patient, condition_runtimes(ex))
        out = run_participant(studies, p, part, source, VirtualRespondent(vp.answers))
        assert [o["status"] for o in out] == ["answered", "answered"]
        runs = studies.runs(part.id)
        assert [(r.position, r.condition, r.status) for r in runs] == [
            (0, "A", "answered"), (1, "B", "answered")]  # fmt: skip
        for r, chi, delta in zip(runs, (100.0, 2500.0), (0.01, 0.03), strict=True):
            s = store.session(r.session_id)
            assert (s.status, s.condition, s.repetitions) == ("complete", r.condition, 2)
            for rep in store.repetitions(r.session_id):
                c = rep.params["controller"]
                assert (c["chi"], c["delta"], c["f_assist"]) == (chi, delta, 0.0)
                assert rep.measures["peak_guidance_force_N"] > 0
                assert set(p.questionnaire.keys) == set(r.answers)
        # the virtual patient practised over all four repetitions, across both conditions
        assert vp.patient.repetitions_done == 4
        again = run_participant(studies, p, part, source, VirtualRespondent(vp.answers))
        assert [o["status"] for o in again] == ["done before"] * 2
        assert store.check().ok


def test_an_interrupted_questionnaire_is_asked_again_without_new_repetitions(tmp_path):
    p, ex, store, studies = _setup(tmp_path)
    with store:
        part, vp = _participant(studies, p, ex)
        source = SimulatedSource(vp.patient, condition_runtimes(ex))
        flaky = Flaky(VirtualRespondent(vp.answers), "B", AnswerError("answer for 'effort' …"))
        with pytest.raises(AnswerError):
            run_participant(studies, p, part, source, flaky)
        assert [r.status for r in studies.runs(part.id)] == ["answered", "recorded"]
        n_reps = sum(s.repetitions for s in store.sessions("P-01"))
        run_participant(studies, p, part, source, flaky)
        assert [r.status for r in studies.runs(part.id)] == ["answered", "answered"]
        assert sum(s.repetitions for s in store.sessions("P-01")) == n_reps == 2
        resumed = _records(studies, part)
    # the same participant without the interruption: identical records
    p2, ex2, store2, studies2 = _setup(tmp_path, "other.db")
    with store2:
        part2, vp2 = _participant(studies2, p2, ex2)
        src2 = SimulatedSource(vp2.patient, condition_runtimes(ex2))
        run_participant(studies2, p2, part2, src2, VirtualRespondent(vp2.answers))
        assert _records(studies2, part2) == resumed


def test_an_interruption_while_recording_runs_the_condition_again_and_keeps_what_was_recorded(
    tmp_path,
):
    p, ex, store, studies = _setup(tmp_path, repetitions=2)
    with store:
        part, vp = _participant(studies, p, ex)
        inner = SimulatedSource(vp.patient, condition_runtimes(ex))
        flaky = Flaky(inner, "B", KeyboardInterrupt(), index=1)
        with pytest.raises(KeyboardInterrupt):
            run_participant(studies, p, part, flaky, VirtualRespondent(vp.answers))
        runs = studies.runs(part.id)
        assert [(r.condition, r.status) for r in runs] == [("A", "answered"), ("B", "running")]
        assert store.session(runs[1].session_id).status == "aborted"  # the recorder's exit
        assert store.session(runs[1].session_id).repetitions == 1
        # a new process: the virtual patient continues from its last recorded repetition
        part, vp = _participant(studies, p, ex)
        assert vp.patient.repetitions_done == 3
        source = SimulatedSource(vp.patient, condition_runtimes(ex))
        out = run_participant(studies, p, part, source, VirtualRespondent(vp.answers))
        assert [o["status"] for o in out] == ["done before", "answered"]
        runs = studies.runs(part.id)
        assert [(r.condition, r.attempt, r.status) for r in runs] == [
            ("A", 1, "answered"), ("B", 1, "aborted"), ("B", 2, "answered")]  # fmt: skip
        assert sum(s.repetitions for s in store.sessions("P-01")) == 2 + 1 + 2  # none deleted


def test_the_parallel_simulation_writes_what_a_single_run_writes(tmp_path):
    p, ex, store, studies = _setup(tmp_path, order={"design": "latin"})
    with store:
        res = simulate_participants(studies, p, ex, 2, seed=5)  # in this process
        assert res == {"study": "small", "participants": 2, "written": 2, "skipped": 0}
        parts = studies.participants("small")
        assert [x.code for x in parts] == ["small/v01", "small/v02"]
        assert [x.order for x in parts] == [["A", "B"], ["B", "A"]]
        sim = [_records(studies, x) for x in parts]
        again = simulate_participants(studies, p, ex, 2, seed=5)
        assert again["skipped"] == 2 and again["written"] == 0
    p2, ex2, store2, studies2 = _setup(tmp_path, "single.db", order={"design": "latin"})
    with store2:
        part, vp = _participant(studies2, p2, ex2, "small/v01", participant_seed(5, 0))
        src = SimulatedSource(vp.patient, condition_runtimes(ex2))
        run_participant(studies2, p2, part, src, VirtualRespondent(vp.answers))
        assert _records(studies2, part) == sim[0]
