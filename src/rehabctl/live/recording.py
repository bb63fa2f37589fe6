"""Recording a live run: the same Parquet time series and metrics.json as the reproductions.

A :class:`Recorder` receives the loop's per-cycle records (:data:`rehabctl.live.loop.RECORD`,
every 1 ms cycle, nothing dropped — a lost row would be counted in ``lost_rows``) and, at the
end, the run's metrics. :class:`ResultsRecorder` writes them as a reproduction does
(:mod:`rehabctl.experiments.results`): ``series/live.parquet`` (zstd, written in row groups
while the run goes on, so memory stays bounded) and ``metrics.json`` (metrics, parameters,
notes, provenance). The sessions layer can add its own :class:`Recorder` (a session record
per run) without touching the loop: :class:`MultiRecorder` feeds several.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from .._json import jsonable


class Recorder(Protocol):
    """Where a live run goes (module doc)."""

    def begin(self, parameters: dict[str, Any]) -> None:
        """The run starts.

        Args:
            parameters: the run's parameters (robot, live parameters, configuration).
        """

    def append(self, rows: NDArray) -> None:
        """More of the loop's records.

        Args:
            rows: record rows (:data:`rehabctl.live.loop.RECORD`), shape (n, RECORD.size).
        """

    def finish(self, metrics: dict[str, Any], notes: list[str]) -> Path | None:
        """The run ended: write what is left.

        Args:
            metrics: the run's metrics (timing, aborted, per mode, …).
            notes: free-text notes on the run.

        Returns:
            The file written, or None.
        """


class ResultsRecorder:
    """``folder/series/live.parquet`` + ``folder/metrics.json`` (module doc).

    Args:
        folder: the run's results folder (created).
        columns: the Parquet column names of a record row.
        flush_rows: rows per Parquet row group.
    """

    def __init__(self, folder: Path, columns: list[str], flush_rows: int = 10_000) -> None:
        self.folder = Path(folder)
        self.columns = list(columns)
        self.flush_rows = int(flush_rows)
        self._buf: list[NDArray] = []
        self._n_buf = 0
        self.rows = 0
        self._writer: pq.ParquetWriter | None = None
        self.parameters: dict[str, Any] = {}

    def begin(self, parameters: dict[str, Any]) -> None:
        """Open ``series/live.parquet``.

        Args:
            parameters: the run's parameters (kept for metrics.json).
        """
        (self.folder / "series").mkdir(parents=True, exist_ok=True)
        self.parameters = parameters
        schema = pa.schema([(c, pa.float64()) for c in self.columns])
        self._writer = pq.ParquetWriter(
            self.folder / "series" / "live.parquet", schema, compression="zstd"
        )

    def append(self, rows: NDArray) -> None:
        """Buffer record rows; a full row group is written.

        Args:
            rows: record rows, shape (n, len(columns)).
        """
        if len(rows) == 0:
            return
        self._buf.append(rows)
        self._n_buf += len(rows)
        self.rows += len(rows)
        if self._n_buf >= self.flush_rows:
            self._flush()

    def _flush(self) -> None:
        if not self._buf or self._writer is None:
            return
        block = np.concatenate(self._buf)
        self._buf, self._n_buf = [], 0
        table = pa.table({c: block[:, i] for i, c in enumerate(self.columns)})
        self._writer.write_table(table)

    def close_series(self) -> dict[str, NDArray] | None:
        """Write what is buffered and close the Parquet file.

        Returns:
            The file's columns by name, or None if no row was recorded.
        """
        self._flush()
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        f = self.folder / "series" / "live.parquet"
        if not f.is_file() or self.rows == 0:
            return None
        return {k: np.asarray(v) for k, v in pq.read_table(f).to_pydict().items()}

    def finish(self, metrics: dict[str, Any], notes: list[str]) -> Path:
        """Close the series and write metrics.json (metrics, parameters, notes, provenance).

        Args:
            metrics: the run's metrics (``rows`` is added).
            notes: free-text notes on the run.

        Returns:
            The path of metrics.json.
        """
        from ..experiments.results import _provenance

        self.close_series()
        payload = {
            "experiment": "live",
            "title": "rehabctl live run",
            "metrics": {**metrics, "rows": self.rows},
            "parameters": self.parameters,
            "notes": notes,
            "provenance": _provenance(),
        }
        path = self.folder / "metrics.json"
        path.write_text(json.dumps(jsonable(payload), indent=2) + "\n")
        return path


class MultiRecorder:
    """Feeds every recorder given (e.g. the results folder and a session store)."""

    def __init__(self, *recorders: Recorder) -> None:
        self.recorders = recorders

    def begin(self, parameters: dict[str, Any]) -> None:
        """:meth:`Recorder.begin` of every recorder.

        Args:
            parameters: the run's parameters.
        """
        for r in self.recorders:
            r.begin(parameters)

    def append(self, rows: NDArray) -> None:
        """:meth:`Recorder.append` of every recorder.

        Args:
            rows: record rows.
        """
        for r in self.recorders:
            r.append(rows)

    def finish(self, metrics: dict[str, Any], notes: list[str]) -> Path | None:
        """:meth:`Recorder.finish` of every recorder.

        Args:
            metrics: the run's metrics.
            notes: free-text notes on the run.

        Returns:
            The first file written, or None.
        """
        out = None
        for r in self.recorders:
            p = r.finish(metrics, notes)
            out = out or p
        return out


def run_metrics(table: dict[str, NDArray]) -> dict[str, Any]:
    """Per-mode summary of a run's records (columns as in the Parquet file).

    Args:
        table: the run's columns by name (:meth:`ResultsRecorder.close_series`).

    Returns:
        Per mode run in (``free``, ``vcac``, ``exercise``; running cycles only): ``seconds``,
        the deviation's RMS and maximum [m] and the mean normal and tangential forces [N].
    """
    out: dict[str, Any] = {}
    mode = table["mode"]
    names = {0: "free", 1: "vcac", 2: "exercise"}
    running = table["safety_mode"] == 0
    for code, name in names.items():
        sel = (mode == code) & running
        if not np.any(sel):
            continue
        dev = table["deviation"][sel]
        out[name] = {
            "seconds": float(np.sum(sel) * 1e-3),
            "deviation_rms_m": float(np.sqrt(np.mean(dev**2))),
            "deviation_max_m": float(np.max(dev)),
            "force_normal_mean_N": float(np.mean(table["force_normal"][sel])),
            "force_tangential_mean_N": float(np.mean(table["force_tangential"][sel])),
        }
    return out


def one_loop(points: NDArray, leave: float = 0.03) -> NDArray:
    """The samples of a demonstration up to its return to the start (for a closed path).

    A person's loop does not end exactly where it began: it stops short or runs on. The
    smoothing fit of a closed path (:func:`rehabctl.paths.path_from_demonstration`) needs one
    loop, so the recording is cut at the sample closest to the start after the hand has gone
    at least ``leave`` [m] away from it (and past the recording's first third).

    Args:
        points: the demonstration's samples [m], shape (n, 3).
        leave: how far the hand must have gone from the start [m].

    Returns:
        The samples of one loop (all of them if too few, or if the hand never left).
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 8:
        return p
    d = np.linalg.norm(p - p[0], axis=1)
    away = np.flatnonzero(d > leave)
    if len(away) == 0:
        return p
    k0 = max(int(away[0]), len(p) // 3)
    k = k0 + int(np.argmin(d[k0:]))
    return p[:k] if k > 4 else p


def drop_pauses(points: NDArray, min_step: float = 5e-4) -> NDArray:
    """The samples with pauses removed: a sample closer than ``min_step`` [m] to the last kept
    one is dropped. A hand at rest makes the recorded curve stop (zero speed), and a stopped
    curve has no arc-length parameterisation (the fit then fails or needs tens of thousands of
    segments); the kept samples keep their order and their time spacing is taken as uniform.

    Args:
        points: the samples [m], shape (n, 3).
        min_step: the smallest distance to the last kept sample [m].

    Returns:
        The kept samples.
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) == 0:
        return p
    keep = [0]
    last = p[0]
    for i in range(1, len(p)):
        if np.linalg.norm(p[i] - last) >= min_step:
            keep.append(i)
            last = p[i]
    return p[keep]


class SessionsRecorder:
    """A live run as a therapy session (:mod:`rehabctl.sessions`): one session per run, one
    repetition holding the run's series at 100 Hz in the sessions' column names.

    The live app's constraints and paths sit where the robot is, not where the built-in
    exercises of :mod:`rehabctl.sessions.exercises` put theirs, so the measures stored are the
    run's own (:func:`run_metrics`: deviation from the live constraint or path, forces), not
    ones recomputed against a built-in reference.

    Args:
        url: the database URL (SQLite or PostgreSQL), as for ``rehabctl session``.
        patient: the patient's pseudonymous code (added if new).
        operator: who ran it.
    """

    def __init__(self, url: str, patient: str, operator: str = "") -> None:
        from ..sessions import SessionStore

        self.store = SessionStore.open(url)
        self.patient, self.operator = patient, operator
        self._rows: list[NDArray] = []
        self.parameters: dict[str, Any] = {}
        from ..errors import NotFoundError

        try:
            self.store.patient(patient)
        except NotFoundError:
            self.store.add_patient(patient)

    def begin(self, parameters: dict[str, Any]) -> None:
        """The run starts.

        Args:
            parameters: the run's parameters (stored with the repetition).
        """
        self.parameters = parameters

    def append(self, rows: NDArray) -> None:
        """Keep every 10th record row (100 Hz, as the sessions' series).

        Args:
            rows: record rows (:data:`rehabctl.live.loop.RECORD`).
        """
        if len(rows):
            self._rows.append(rows[::10])  # 100 Hz, as the sessions' series

    def finish(self, metrics: dict[str, Any], notes: list[str]) -> Path | None:
        """Store the run as a session with one repetition (aborted after a robot fault), and
        close the store.

        Args:
            metrics: the run's metrics (``timing``, ``per_mode``, ``rows``, ``aborted``).
            notes: free-text notes on the run.

        Returns:
            None (the session is in the database, not a file).
        """
        from .loop import RECORD

        try:
            if not self._rows:
                return None
            rows = np.concatenate(self._rows)
            R = RECORD.slices
            col = lambda name, i=0: rows[:, R[name]][:, i]  # noqa: E731
            series = {"t": col("t"), "s": col("s"), "s_dot": col("s_dot")}
            for i in range(3):
                series[f"x_{i + 1}"] = col("x", i)
                series[f"x_dot_{i + 1}"] = col("x_dot", i)
                series[f"f_h_{i + 1}"] = col("hand_force", i)
            series["deviation"] = col("deviation")
            series["mode"] = col("mode")
            exercise = "figure-eight" if np.mean(series["mode"] == 2) > 0.5 else "ellipse"
            per_mode = metrics.get("per_mode", {})
            with self.store.start_session(
                self.patient,
                exercise,
                self.operator,
                source="live",
                extra={"live": self.parameters.get("robot"), "notes": notes},
            ) as rec:
                rec.add_repetition(
                    series,
                    {"live": self.parameters, "timing": metrics.get("timing", {})},
                    measures={"live_per_mode": per_mode, "rows_1khz": int(metrics.get("rows", 0))},
                )
                if metrics.get("aborted"):  # a robot fault: kept, marked aborted
                    rec.end("aborted")
            return None
        finally:
            self.store.close()
