"""The session database's tables (SQLAlchemy 2 ORM). The schema itself is created and
upgraded only by the Alembic migrations in ``migrations/versions`` (a test checks that they
and these classes agree).

* ``patients``: a pseudonymous ``code`` (never a name), the affected side, free notes; for a
  virtual patient its model (seed, impairment, learning) and its cohort.
* ``exercises``: a named exercise: kind (``fixture`` or ``vcac``), path or constraint,
  controller parameters, the therapist's assistance bounds and the adaptation schedule
  (``spec``, JSON, see :class:`rehabctl.sessions.exercises.Exercise`).
* ``sessions``: one sitting: patient, exercise, operator, start/end time, status
  (``open`` until ended: a session left open was interrupted), assistance mode, condition
  (for studies), source (``cli``, ``cohort``, ``live``, ``api``), free ``extra`` JSON.
* ``repetitions``: one movement: parameters used, measures, the time-series file (path
  relative to the series folder) and its SHA-256.
* ``events``: safety events and adaptation notes, per session and optionally repetition.
* ``cohorts``: a simulated cohort's specification.
"""

from __future__ import annotations

import datetime as dt
from typing import Any, ClassVar

from sqlalchemy import JSON, DateTime, Float, ForeignKey, Integer, String, Text, UniqueConstraint
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


def utcnow() -> dt.datetime:
    """The current time.

    Returns:
        Now, timezone-aware in UTC.
    """
    return dt.datetime.now(dt.UTC)


class Base(DeclarativeBase):
    type_annotation_map: ClassVar = {
        dict[str, Any]: JSON,
        dt.datetime: DateTime(timezone=True),
    }


class Cohort(Base):
    __tablename__ = "cohorts"
    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    seed: Mapped[int] = mapped_column(Integer)
    spec: Mapped[dict[str, Any]]
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)


class Patient(Base):
    __tablename__ = "patients"
    id: Mapped[int] = mapped_column(primary_key=True)
    code: Mapped[str] = mapped_column(String(64), unique=True)
    affected_side: Mapped[str] = mapped_column(String(16), default="unknown")
    notes: Mapped[str] = mapped_column(Text, default="")
    cohort_id: Mapped[int | None] = mapped_column(ForeignKey("cohorts.id"), index=True)
    model: Mapped[dict[str, Any] | None]
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    sessions: Mapped[list[Session]] = relationship(back_populates="patient")


class Exercise(Base):
    __tablename__ = "exercises"
    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    kind: Mapped[str] = mapped_column(String(16))
    spec: Mapped[dict[str, Any]]
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)


class Session(Base):
    __tablename__ = "sessions"
    id: Mapped[int] = mapped_column(primary_key=True)
    patient_id: Mapped[int] = mapped_column(ForeignKey("patients.id"), index=True)
    exercise_id: Mapped[int] = mapped_column(ForeignKey("exercises.id"), index=True)
    operator: Mapped[str] = mapped_column(String(64), default="")
    started_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    ended_at: Mapped[dt.datetime | None]
    status: Mapped[str] = mapped_column(String(16), default="open")
    assistance: Mapped[str] = mapped_column(String(16), default="fixed")
    condition: Mapped[str | None] = mapped_column(String(64))
    source: Mapped[str] = mapped_column(String(16), default="api")
    extra: Mapped[dict[str, Any]] = mapped_column(default=dict)
    patient: Mapped[Patient] = relationship(back_populates="sessions")
    exercise: Mapped[Exercise] = relationship()
    repetitions: Mapped[list[Repetition]] = relationship(
        back_populates="session", order_by="Repetition.index"
    )


class Repetition(Base):
    __tablename__ = "repetitions"
    __table_args__ = (UniqueConstraint("session_id", "index", name="uq_repetition_index"),)
    id: Mapped[int] = mapped_column(primary_key=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("sessions.id"), index=True)
    index: Mapped[int] = mapped_column(Integer)
    started_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    duration_s: Mapped[float] = mapped_column(Float)
    params: Mapped[dict[str, Any]]
    measures: Mapped[dict[str, Any]]
    series_path: Mapped[str] = mapped_column(String(255), unique=True)
    series_sha256: Mapped[str] = mapped_column(String(64))
    series_rows: Mapped[int] = mapped_column(Integer)
    session: Mapped[Session] = relationship(back_populates="repetitions")


class Event(Base):
    __tablename__ = "events"
    id: Mapped[int] = mapped_column(primary_key=True)
    session_id: Mapped[int] = mapped_column(ForeignKey("sessions.id"), index=True)
    repetition_id: Mapped[int | None] = mapped_column(ForeignKey("repetitions.id"))
    kind: Mapped[str] = mapped_column(String(32))
    message: Mapped[str] = mapped_column(Text, default="")
    t: Mapped[float | None] = mapped_column(Float)
    data: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
