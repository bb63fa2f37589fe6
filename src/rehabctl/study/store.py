"""Studies in the session database: the protocol snapshot, enrolment, condition runs and
answers (tables in :mod:`rehabctl.study.models`), next to the session records every
repetition is stored as.

Rules:

* a study is created with its protocol's snapshot; the same name with a different protocol
  (another SHA-256 of the normalised protocol) is refused — a changed protocol is a new study;
* a participant id (a patient code) belongs to one study only: enrolling it in another is a
  :class:`~rehabctl.errors.ParameterError` naming both studies, and nothing is written;
* enrolment fixes the participant's number (enrolment order) and condition order;
* a condition run is one attempt at one position of that order, with its own session: it is
  ``running`` while repetitions are recorded, ``recorded`` when they all are, ``answered``
  when its questionnaire is stored (one transaction with all the answers), ``aborted`` when an
  interrupted attempt is given up (its repetitions stay in the database).
"""

from __future__ import annotations

import datetime as dt
import re
from dataclasses import dataclass

from sqlalchemy import func, select

from ..errors import NotFoundError, ParameterError
from ..sessions import models as sm
from ..sessions.exercises import Exercise
from ..sessions.store import _CODE, SessionRecorder, SessionStore, _finite_json
from . import models as m
from .protocol import Protocol, from_snapshot

RUN_STATUS = ("running", "recorded", "answered", "aborted")


@dataclass(frozen=True)
class StudyRecord:
    id: int
    name: str
    title: str
    protocol: Protocol
    sha256: str
    source: str
    created_at: dt.datetime


@dataclass(frozen=True)
class ParticipantRecord:
    id: int
    study_id: int
    code: str
    sequence: int
    order: list[str]
    virtual: bool
    model: dict | None
    enrolled_at: dt.datetime


@dataclass(frozen=True)
class RunRecord:
    id: int
    participant_id: int
    position: int
    condition: str
    attempt: int
    session_id: int
    status: str
    started_at: dt.datetime
    recorded_at: dt.datetime | None
    answered_at: dt.datetime | None
    answers: dict[str, float]
    respondent: str | None


class StudyStore:
    """The study tables of a :class:`~rehabctl.sessions.SessionStore` (which it does not
    own: close the session store yourself)."""

    def __init__(self, store: SessionStore) -> None:
        if not isinstance(store, SessionStore):
            raise ParameterError(f"'store' must be a SessionStore, got {store!r}")
        self.sessions = store

    # ------------------------------------------------------------------ studies
    @staticmethod
    def _study_record(row: m.Study, proto: m.StudyProtocol) -> StudyRecord:
        return StudyRecord(
            row.id,
            row.name,
            row.title,
            from_snapshot(proto.spec),
            proto.sha256,
            proto.source,
            row.created_at,
        )

    def _get_study(self, s, name: str) -> tuple[m.Study, m.StudyProtocol]:
        row = s.scalar(select(m.Study).where(m.Study.name == str(name)))
        if row is None:
            known = list(s.scalars(select(m.Study.name).order_by(m.Study.id)))
            raise NotFoundError(
                f"unknown study {name!r}; "
                + (f"known: {', '.join(known)}" if known else "no studies in this database")
            )
        proto = s.scalar(
            select(m.StudyProtocol)
            .where(m.StudyProtocol.study_id == row.id)
            .order_by(m.StudyProtocol.id)
        )
        return row, proto

    def study(self, name: str) -> StudyRecord:
        """One study.

        Args:
            name: the study's name.

        Returns:
            The study, with its protocol as first stored.

        Raises:
            NotFoundError: no such study (the message lists the known ones).
        """
        with self.sessions.reader() as s:
            return self._study_record(*self._get_study(s, name))

    def studies(self) -> list[StudyRecord]:
        """Every study in the database.

        Returns:
            The studies in creation order.
        """
        with self.sessions.reader() as s:
            names = list(s.scalars(select(m.Study.name).order_by(m.Study.id)))
            return [self._study_record(*self._get_study(s, n)) for n in names]

    def _check_protocol(self, s, protocol: Protocol) -> m.Study | None:
        row = s.scalar(select(m.Study).where(m.Study.name == protocol.study))
        if row is None:
            return None
        shas = set(
            s.scalars(select(m.StudyProtocol.sha256).where(m.StudyProtocol.study_id == row.id))
        )
        if protocol.sha256 not in shas:
            raise ParameterError(
                f"study {protocol.study!r} already exists with a different protocol (stored "
                f"SHA-256 {sorted(shas)[0][:12]}…, this file {protocol.sha256[:12]}…); a changed "
                "protocol is a new study: give it another 'study' name"
            )
        return row

    def _ensure_study(
        self, s, protocol: Protocol, source: str, exercises: dict[str, Exercise]
    ) -> m.Study:
        row = self._check_protocol(s, protocol)
        for ex in exercises.values():
            e = s.scalar(select(sm.Exercise).where(sm.Exercise.name == ex.name))
            if e is None:
                s.add(sm.Exercise(name=ex.name, kind=ex.kind, spec=ex.to_dict()))
            elif Exercise.from_dict(e.spec) != ex:
                raise ParameterError(
                    f"exercise {ex.name!r} exists with other parameters; rename the study"
                )
        if row is None:
            row = m.Study(name=protocol.study, title=protocol.title)
            s.add(row)
            s.flush()
            s.add(
                m.StudyProtocol(
                    study_id=row.id,
                    sha256=protocol.sha256,
                    spec=_finite_json(protocol.to_dict()),
                    source=source,
                )
            )
            s.flush()
        return row

    # ------------------------------------------------------------------ enrolment
    @staticmethod
    def _participant_record(p: m.StudyParticipant, code: str) -> ParticipantRecord:
        return ParticipantRecord(
            p.id,
            p.study_id,
            code,
            p.sequence,
            list(p.condition_order["conditions"]),
            bool(p.virtual),
            p.model,
            p.enrolled_at,
        )

    def enrol(
        self,
        protocol: Protocol,
        code: str,
        exercises: dict[str, Exercise],
        *,
        virtual: bool,
        model: dict | None = None,
        source: str = "",
    ) -> ParticipantRecord:
        """Create the study (with its snapshot and condition exercises) if new, and enrol the
        participant ``code`` if not yet enrolled — all in one transaction; returns the
        enrolment (the existing one when resuming). Refused (nothing written): a different
        protocol under the study's name, a participant of another study, a virtual
        participant resumed as a person or the other way round, a changed virtual model.

        Args:
            protocol: the study's protocol.
            code: the participant's pseudonymous code (1-64 letters, digits or ``_.:/-``).
            exercises: condition id → its exercise (:meth:`Protocol.bind`), stored with a
                new study.
            virtual: a virtual participant (else a person).
            model: the virtual participant's model (stored with the patient).
            source: the protocol's text, stored with a new study.

        Returns:
            The enrolment, with the participant's sequence number and condition order.

        Raises:
            ParameterError: a bad code, or one of the refusals above.
        """
        _check_code(code)
        with self.sessions.transaction() as s:
            study = self._ensure_study(s, protocol, source, exercises)
            patient = s.scalar(select(sm.Patient).where(sm.Patient.code == code))
            enrolled = None
            if patient is not None:
                enrolled = s.scalar(
                    select(m.StudyParticipant).where(m.StudyParticipant.patient_id == patient.id)
                )
            if enrolled is not None:
                _check_resume(s, enrolled, study, protocol, code, virtual, model)
                return self._participant_record(enrolled, code)
            if patient is None:
                patient = _new_patient(s, protocol, code, virtual, model)
            p = _new_enrolment(s, study, patient, protocol, code, virtual, model)
            return self._participant_record(p, code)

    def participants(self, study: str) -> list[ParticipantRecord]:
        """A study's participants.

        Args:
            study: the study's name.

        Returns:
            The enrolments in enrolment order.

        Raises:
            NotFoundError: no such study.
        """
        with self.sessions.reader() as s:
            row, _ = self._get_study(s, study)
            q = (
                select(m.StudyParticipant, sm.Patient.code)
                .join(sm.Patient, sm.Patient.id == m.StudyParticipant.patient_id)
                .where(m.StudyParticipant.study_id == row.id)
                .order_by(m.StudyParticipant.sequence)
            )
            return [self._participant_record(p, code) for p, code in s.execute(q)]

    def participant(self, study: str, code: str) -> ParticipantRecord:
        """One participant's enrolment.

        Args:
            study: the study's name.
            code: the participant's code.

        Returns:
            The enrolment.

        Raises:
            NotFoundError: no such study, or the participant is not enrolled in it.
        """
        for p in self.participants(study):
            if p.code == code:
                return p
        raise NotFoundError(f"participant {code!r} is not enrolled in study {study!r}")

    # ------------------------------------------------------------------ condition runs
    def runs(self, participant_id: int) -> list[RunRecord]:
        """Every attempt of the participant, by position then attempt, with its answers.

        Args:
            participant_id: the enrolment's database id (:attr:`ParticipantRecord.id`).

        Returns:
            The attempts.
        """
        with self.sessions.reader() as s:
            rows = list(
                s.scalars(
                    select(m.ConditionRun)
                    .where(m.ConditionRun.participant_id == int(participant_id))
                    .order_by(m.ConditionRun.position, m.ConditionRun.attempt)
                )
            )
            answers: dict[int, dict[str, float]] = {r.id: {} for r in rows}
            who: dict[int, str] = {}
            if rows:
                for a in s.scalars(select(m.Answer).where(m.Answer.run_id.in_(list(answers)))):
                    answers[a.run_id][a.item] = float(a.value)
                    who[a.run_id] = a.respondent
            return [
                RunRecord(
                    r.id,
                    r.participant_id,
                    r.position,
                    r.condition,
                    r.attempt,
                    r.session_id,
                    r.status,
                    r.started_at,
                    r.recorded_at,
                    r.answered_at,
                    answers[r.id],
                    who.get(r.id),
                )
                for r in rows
            ]

    def start_run(
        self,
        protocol: Protocol,
        participant: ParticipantRecord,
        position: int,
        attempt: int,
        source: str = "cli",
    ) -> tuple[RunRecord, SessionRecorder]:
        """A new attempt at ``position``: its session (committed; ``source`` is the session's:
        ``cli`` or ``live``) and its run row.

        Args:
            protocol: the study's protocol.
            participant: the enrolment.
            position: the 0-based position in the participant's order.
            attempt: the attempt's number at this position, from 1.
            source: the session's source, ``"cli"`` or ``"live"``.

        Returns:
            The run (status ``running``) and the recorder of its session.
        """
        cid = participant.order[position]
        rec = self.sessions.start_session(
            participant.code,
            protocol.exercise_name(cid),
            operator="study",
            assistance="fixed",
            condition=cid,
            source=source,
            extra={
                "study": protocol.study,
                "position": position,
                "attempt": attempt,
                "virtual": participant.virtual,
            },
        )
        try:
            with self.sessions.transaction() as s:
                row = m.ConditionRun(
                    participant_id=participant.id,
                    position=position,
                    condition=cid,
                    attempt=attempt,
                    session_id=rec.id,
                    status="running",
                )
                s.add(row)
                s.flush()
                run = RunRecord(
                    row.id, participant.id, position, cid, attempt, rec.id, "running",
                    row.started_at, None, None, {}, None,
                )  # fmt: skip
        except BaseException:
            rec.end("aborted")
            raise
        return run, rec

    def _set_status(self, run_id: int, status: str, **times) -> None:
        with self.sessions.transaction() as s:
            row = s.get(m.ConditionRun, int(run_id))
            if row is None:
                raise NotFoundError(f"unknown condition run {run_id}")
            row.status = status
            for k, v in times.items():
                setattr(row, k, v)

    def mark_recorded(self, run_id: int) -> None:
        """Mark a run's repetitions all recorded (status ``recorded``) now.

        Args:
            run_id: the run's database id.

        Raises:
            NotFoundError: no such run.
        """
        self._set_status(run_id, "recorded", recorded_at=sm.utcnow())

    def abort_run(self, run: RunRecord) -> None:
        """Give up an interrupted attempt (its session is ended ``aborted`` if still open;
        its repetitions stay).

        Args:
            run: the interrupted attempt.
        """
        if self.sessions.session(run.session_id).status == "open":
            self.sessions.end_session(run.session_id, "aborted")
        self._set_status(run.id, "aborted")

    def store_answers(self, run_id: int, answers: dict[str, float], respondent: str) -> None:
        """All of a run's answers (already validated) and its ``answered`` status, in one
        transaction.

        Args:
            run_id: the run's database id; its status must be ``recorded``.
            answers: item key → rating.
            respondent: the respondent's kind (a short lower-case word: ``terminal``,
                ``virtual``, ``live``, …).

        Raises:
            ParameterError: a bad respondent kind, or the run is not ``recorded``.
            NotFoundError: no such run.
        """
        if not re.match(r"^[a-z]{1,16}$", respondent):
            raise ParameterError(
                f"'respondent' must be a short lower-case word, got {respondent!r}"
            )
        with self.sessions.transaction() as s:
            row = s.get(m.ConditionRun, int(run_id))
            if row is None:
                raise NotFoundError(f"unknown condition run {run_id}")
            if row.status != "recorded":
                raise ParameterError(
                    f"condition run {run_id} is {row.status}; only a recorded run takes answers"
                )
            for k, v in answers.items():
                s.add(m.Answer(run_id=row.id, item=k, value=float(v), respondent=respondent))
            row.status, row.answered_at = "answered", sm.utcnow()


def _check_code(code) -> None:
    """Refuse a participant code that is not 1-64 letters, digits or ``_.:/-``."""
    if not isinstance(code, str) or not _CODE.match(code):
        raise ParameterError(
            f"'--participant' must be a pseudonymous code of 1-64 letters, digits or _.:/-, "
            f"got {code!r}"
        )


def _check_resume(
    s, enrolled: m.StudyParticipant, study: m.Study, protocol: Protocol, code, virtual, model
) -> None:
    """Refuse resuming ``enrolled`` in another study, as a person when it was virtual (or the
    other way round), or with another virtual model."""
    if enrolled.study_id != study.id:
        other = s.get(m.Study, enrolled.study_id)
        raise ParameterError(
            f"participant {code!r} is enrolled in study {other.name!r}; a participant id "
            f"belongs to one study: choose another id for study {protocol.study!r}"
        )
    if bool(enrolled.virtual) != bool(virtual):
        was = "a virtual participant" if enrolled.virtual else "a person"
        flag = "with" if enrolled.virtual else "without"
        raise ParameterError(
            f"participant {code!r} was enrolled as {was}: resume it {flag} --virtual"
        )
    if virtual and model is not None and (enrolled.model or {}) != _finite_json(model):
        raise ParameterError(
            f"participant {code!r} was enrolled with another virtual model (seed "
            f"{(enrolled.model or {}).get('seed')}); resume it with that seed"
        )


def _new_patient(s, protocol: Protocol, code: str, virtual: bool, model) -> sm.Patient:
    """The patient of a new participant ``code`` (with the virtual model, if any), flushed."""
    patient = sm.Patient(
        code=code,
        affected_side="unknown",
        notes=f"participant of study {protocol.study!r}",
        model=_finite_json(model) if virtual and model is not None else None,
    )
    s.add(patient)
    s.flush()
    return patient


def _new_enrolment(
    s, study: m.Study, patient: sm.Patient, protocol: Protocol, code, virtual, model
) -> m.StudyParticipant:
    """Enrol ``patient`` as the study's next participant (sequence number, condition order
    of the protocol's design), flushed."""
    seq = s.scalar(
        select(func.max(m.StudyParticipant.sequence)).where(m.StudyParticipant.study_id == study.id)
    )
    seq = 0 if seq is None else int(seq) + 1
    order = protocol.order_for(seq, code)
    p = m.StudyParticipant(
        study_id=study.id,
        patient_id=patient.id,
        sequence=seq,
        condition_order={"design": protocol.order.design, "conditions": order},
        virtual=bool(virtual),
        model=_finite_json(model) if model is not None else None,
    )
    s.add(p)
    s.flush()
    return p
