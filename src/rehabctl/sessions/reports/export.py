"""A patient's repetitions and time series as CSV and/or Parquet (:func:`export_patient`)."""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from ..._json import jsonable
from ...errors import ParameterError
from ..store import RepetitionRecord, SessionRecord, SessionStore


def _flatten(prefix: str, d, out: dict) -> None:
    if isinstance(d, dict):
        for k, v in d.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    elif isinstance(d, list | tuple):
        out[prefix] = json.dumps(jsonable(list(d)))
    else:
        out[prefix] = d


def _repetition_row(code: str, s: SessionRecord, number: int, r: RepetitionRecord) -> dict:
    """Repetition ``r`` of session ``s`` (patient ``code``'s ``number``-th) as one flat row."""
    flat: dict = {
        "patient": code,
        "session_id": s.id,
        "session_number": number,
        "exercise": s.exercise,
        "assistance_mode": s.assistance,
        "condition": s.condition or "",
        "repetition": r.index + 1,
        "started_at": str(r.started_at),
        "duration_s": r.duration_s,
        "series_file": r.series_path,
        "series_sha256": r.series_sha256,
    }
    _flatten("measures", r.measures, flat)
    _flatten("params", {k2: v for k2, v in r.params.items() if k2 != "patient"}, flat)
    return flat


def _series_part(store: SessionStore, s: SessionRecord, r: RepetitionRecord) -> pa.Table:
    """Repetition ``r``'s verified series, each sample tagged with its session and repetition."""
    cols = store.load_series(r)
    n = len(cols["t"])
    return pa.table(
        {
            "session_id": np.full(n, s.id),
            "repetition": np.full(n, r.index + 1),
            **cols,
        }
    )


def _repetitions_table(rows: list[dict]) -> pa.Table:
    """The rows as one table: every key a column (first-seen order), non-finite floats null."""
    keys = list(dict.fromkeys(k for r in rows for k in r))
    return pa.table(
        {
            k: [
                None if (isinstance(r.get(k), float) and not math.isfinite(r[k])) else r.get(k)
                for r in rows
            ]
            for k in keys
        }
    )


def _write_all(
    out: Path, formats: Sequence[str], tables: Sequence[tuple[str, pa.Table]]
) -> list[Path]:
    """Write ``tables`` in every format to a temporary folder in ``out``, then move them into
    ``out`` (sorted by name); the temporary folder is removed whatever happens."""
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".export-", dir=out))
    written = []
    try:
        for f in formats:
            for name, table in tables:
                target = tmp / f"{name}.{f}"
                if f == "csv":
                    pacsv.write_csv(table, target)
                else:
                    pq.write_table(table, target, compression="zstd")
        for f in sorted(tmp.iterdir()):
            dest = out / f.name
            os.replace(f, dest)
            written.append(dest)
    finally:
        with contextlib.suppress(OSError):
            shutil.rmtree(tmp)
    return written


def export_patient(
    store: SessionStore, patient: str, out: Path, formats: Sequence[str] = ("csv", "parquet")
) -> list[Path]:
    """``repetitions.{csv,parquet}`` and ``series.{csv,parquet}`` of a patient in ``out``.
    Every series file is verified first; the outputs are written to a temporary folder and
    moved into ``out`` only when all succeeded (nothing half-written).

    Args:
        store: the database.
        patient: the patient's code.
        out: the folder to write into (created if needed).
        formats: ``"csv"`` and/or ``"parquet"``.

    Returns:
        The files written, in ``out``.

    Raises:
        ParameterError: an unknown format, or the patient has no repetitions.
        NotFoundError: no such patient.
        StoreError: a series file is missing or changed.
    """
    for f in formats:
        if f not in ("csv", "parquet"):
            raise ParameterError(f"'format' must be 'csv', 'parquet' or 'both', got {f!r}")
    p = store.patient(patient)
    sessions: list[SessionRecord] = store.sessions(p.code)
    reps = store.all_repetitions([s.id for s in sessions])
    rows, series_parts = [], []
    for k, s in enumerate(sessions):
        for r in reps[s.id]:
            rows.append(_repetition_row(p.code, s, k + 1, r))
            series_parts.append(_series_part(store, s, r))
    if not rows:
        raise ParameterError(f"patient {p.code!r} has no repetitions to export")
    rep_table = _repetitions_table(rows)
    series = pa.concat_tables(series_parts, promote_options="default")
    return _write_all(out, formats, (("repetitions", rep_table), ("series", series)))
