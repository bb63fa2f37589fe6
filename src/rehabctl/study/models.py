"""The study tables (SQLAlchemy 2 ORM), on the session database's declarative base so one
Alembic history (``rehabctl/sessions/migrations``, revision 0002) creates them beside the
session tables; a test checks that the migrations and these classes agree.

* ``studies``: a study's name (unique) and title.
* ``study_protocols``: the protocol snapshot a study runs under — its normalised JSON, the
  original text and its SHA-256 (a study never changes protocol: a different file under the
  same name is refused).
* ``study_participants``: enrolment — the participant (a row of ``patients``, in at most one
  study), their number in enrolment order, the condition order they follow, whether they are
  a virtual participant (and its model).
* ``study_condition_runs``: one attempt at one condition: order position, condition id,
  attempt number, its session (whose repetitions are the condition's), status (``running``
  until its repetitions are recorded, ``recorded`` until answered, ``answered``, or
  ``aborted``) and times.
* ``study_answers``: one questionnaire rating per item and condition run.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from sqlalchemy import Boolean, Float, ForeignKey, Integer, String, Text, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from ..sessions.models import Base, utcnow


class Study(Base):
    __tablename__ = "studies"
    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    title: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)


class StudyProtocol(Base):
    __tablename__ = "study_protocols"
    __table_args__ = (UniqueConstraint("study_id", "sha256", name="uq_study_protocol"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id"), index=True)
    sha256: Mapped[str] = mapped_column(String(64))
    spec: Mapped[dict[str, Any]]
    source: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)


class StudyParticipant(Base):
    __tablename__ = "study_participants"
    __table_args__ = (UniqueConstraint("study_id", "sequence", name="uq_participant_sequence"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id"), index=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patients.id"), unique=True)
    sequence: Mapped[int] = mapped_column(Integer)
    condition_order: Mapped[dict[str, Any]]  # {"conditions": [ids], "design": …}
    virtual: Mapped[bool] = mapped_column(Boolean, default=False)
    model: Mapped[dict[str, Any] | None]
    enrolled_at: Mapped[dt.datetime] = mapped_column(default=utcnow)


class ConditionRun(Base):
    __tablename__ = "study_condition_runs"
    __table_args__ = (
        UniqueConstraint("participant_id", "position", "attempt", name="uq_condition_attempt"),
    )
    id: Mapped[int] = mapped_column(primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("study_participants.id"), index=True)
    position: Mapped[int] = mapped_column(Integer)
    condition: Mapped[str] = mapped_column(String(64))
    attempt: Mapped[int] = mapped_column(Integer, default=1)
    session_id: Mapped[int] = mapped_column(ForeignKey("sessions.id"), unique=True)
    status: Mapped[str] = mapped_column(String(16), default="running")
    started_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    recorded_at: Mapped[dt.datetime | None]
    answered_at: Mapped[dt.datetime | None]


class Answer(Base):
    __tablename__ = "study_answers"
    __table_args__ = (UniqueConstraint("run_id", "item", name="uq_answer_item"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("study_condition_runs.id"), index=True)
    item: Mapped[str] = mapped_column(String(64))
    value: Mapped[float] = mapped_column(Float)
    respondent: Mapped[str] = mapped_column(String(16), default="terminal")
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
