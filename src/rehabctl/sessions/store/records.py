"""What the store returns: frozen records of patients, sessions, repetitions and events, and the
findings of a consistency check."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field


@dataclass(frozen=True)
class PatientRecord:
    id: int
    code: str
    affected_side: str
    notes: str
    model: dict | None
    cohort_id: int | None
    created_at: dt.datetime


@dataclass(frozen=True)
class SessionRecord:
    id: int
    patient: str  # the patient's code
    exercise: str  # the exercise's name
    operator: str
    started_at: dt.datetime
    ended_at: dt.datetime | None
    status: str
    assistance: str
    condition: str | None
    source: str
    repetitions: int
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class RepetitionRecord:
    id: int
    session_id: int
    index: int
    started_at: dt.datetime
    duration_s: float
    params: dict
    measures: dict
    series_path: str
    series_sha256: str
    series_rows: int


@dataclass(frozen=True)
class EventRecord:
    id: int
    session_id: int
    repetition_id: int | None
    kind: str
    message: str
    t: float | None
    data: dict


@dataclass
class ConsistencyReport:
    """What :meth:`SessionStore.check` and :meth:`SessionStore.consistency` find."""

    integrity: str  # "ok", "not applicable (…)", or the database's own messages
    orphans: list[str] = field(default_factory=list)  # files (relative) with no row
    partial: list[str] = field(default_factory=list)  # temporary files of unfinished writes
    missing: list[tuple[int, str]] = field(default_factory=list)  # (repetition id, file)
    mismatched: list[tuple[int, str]] = field(default_factory=list)  # hash differs
    open_sessions: list[int] = field(default_factory=list)  # never ended (interrupted?)
    hashes_checked: bool = False

    @property
    def ok(self) -> bool:
        return (self.integrity in ("ok",) or self.integrity.startswith("not applicable")) and not (
            self.missing or self.mismatched
        )

    def summary(self) -> str:
        """The report in one line, for a message.

        Returns:
            ``"integrity: …"`` followed by a count of each non-empty finding, ``;``-separated.
        """
        parts = [f"integrity: {self.integrity}"]
        for name, items in (
            ("orphan series files", self.orphans),
            ("partial writes", self.partial),
            ("missing series files", self.missing),
            ("series files changed since written", self.mismatched),
            ("sessions never ended", self.open_sessions),
        ):
            if items:
                parts.append(f"{len(items)} {name}")
        return "; ".join(parts)
