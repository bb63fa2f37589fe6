"""The :class:`SessionRecorder`: one session's repetitions (series file, row, measures and
events in one transaction), its session-level events, and its end."""

from __future__ import annotations

import contextlib
import math
import uuid
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from ...errors import ParameterError, StoreError
from .. import measures as _measures
from .. import models as m
from ..exercises import Exercise
from .records import RepetitionRecord
from .values import _check_series, _finite_json

if TYPE_CHECKING:
    from .session_store import SessionStore


class SessionRecorder:
    """Records one session's repetitions (from :meth:`SessionStore.start_session`).

    As a context manager the session is ended ``complete`` on normal exit and ``aborted`` when
    an exception leaves the block (the repetitions already added stay: each was committed).
    """

    def __init__(self, store: SessionStore, session_id: int, patient: str, exercise: Exercise):
        self.store, self.id, self.patient, self.exercise = store, session_id, patient, exercise
        self._index = 0
        self.ended = False

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self.ended:
            with contextlib.suppress(StoreError):
                self.end("complete" if exc_type is None else "aborted")

    def add_repetition(
        self,
        series: Mapping[str, Any],
        params: Mapping[str, Any],
        measures: Mapping[str, Any] | None = None,
        events: Sequence[Mapping[str, Any]] = (),
    ) -> RepetitionRecord:
        """Store one repetition in one transaction (module doc of :mod:`.store`).

        Args:
            series: columns (1-D arrays of one length; ``t`` and ``x_1..3`` required, the rest
                as listed in :mod:`rehabctl.sessions.measures`).
            params: the parameters used (controller, assistance, patient model, …).
            measures: computed from ``series`` with the exercise's path when ``None``.
            events: dicts with ``kind``, ``message`` and optionally ``t`` [s] and ``data``.

        Returns:
            The stored repetition (its index is the next in this session).

        Raises:
            ParameterError: the session has ended, bad series columns, or an event without
                a ``kind``.
        """
        if self.ended:
            raise ParameterError(f"session {self.id} has ended; start a new one")
        cols = _check_series(series)
        ex = self.exercise
        if measures is None:
            measures = _measures.compute(cols, ex.reference, channel=ex.channel, travel=ex.travel)
        evs = []
        for e in events:
            if "kind" not in e:
                raise ParameterError("every event needs a 'kind'")
            t = e.get("t")
            evs.append(
                {
                    "kind": str(e["kind"])[:32],
                    "message": str(e.get("message", "")),
                    "t": None if t is None or not math.isfinite(float(t)) else float(t),
                    "data": _finite_json(e.get("data", {})),
                }
            )
        index = self._index
        rel = f"s{self.id:06d}/r{index:04d}-{uuid.uuid4().hex[:8]}.parquet"
        t = cols["t"]
        duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
        store = self.store
        digest, rows = store._write_series(rel, cols)
        try:
            with store._session(write=True) as s:
                rep = m.Repetition(
                    session_id=self.id,
                    index=index,
                    duration_s=duration,
                    params=_finite_json(params),
                    measures=_finite_json(measures),
                    series_path=rel,
                    series_sha256=digest,
                    series_rows=rows,
                )
                s.add(rep)
                s.flush()
                for e in evs:
                    s.add(m.Event(session_id=self.id, repetition_id=rep.id, **e))
                record = store._rep_record(rep)
        except BaseException:
            with contextlib.suppress(OSError):  # no row: the file must not stay behind
                (store.series_root / rel).unlink()
            raise
        self._index += 1
        return record

    def log_event(self, kind: str, message: str = "", data: dict | None = None) -> None:
        """A session-level event (e.g. an adaptation note), committed at once.

        Args:
            kind: the event's kind (cut to 32 characters).
            message: free text.
            data: more to store (JSON; NaN/inf as null).
        """
        with self.store._session(write=True) as s:
            s.add(
                m.Event(
                    session_id=self.id,
                    kind=str(kind)[:32],
                    message=str(message),
                    data=_finite_json(data or {}),
                )
            )

    def end(self, status: str = "complete") -> None:
        """End the session now; no repetition can be added afterwards.

        Args:
            status: ``"complete"`` or ``"aborted"``.

        Raises:
            ParameterError: another status.
        """
        if status not in ("complete", "aborted"):
            raise ParameterError(f"'status' must be 'complete' or 'aborted', got {status!r}")
        self.store.end_session(self.id, status)
        self.ended = True
