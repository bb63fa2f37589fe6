"""Reports and exports from the session database.

* :func:`~rehabctl.sessions.reports.session.session_report` — one session in the context of the patient's progress: figures of
  every measure over the patient's sessions of that exercise (mean ± SD over repetitions), the
  session's hand paths over the reference, per-repetition measures, events; an HTML page with
  PNG figures beside it.
* :func:`~rehabctl.sessions.reports.cohort.cohort_report` — a simulated cohort, fixed vs adaptive assistance: error, smoothness,
  participation and assistance over sessions (mean over patients with its 95 % confidence
  interval: Student t over the patients' session means), and a table of the first and last
  session with the paired difference adaptive − fixed (patients are the same seeded virtual
  patients in both conditions: paired t interval). HTML, PNG, CSV and JSON.
* :func:`~rehabctl.sessions.reports.export.export_patient` — a patient's repetitions (parameters and measures, one row each) and
  all their time series, as CSV and/or Parquet; files appear only once all are written.

The reports' pieces: :mod:`~rehabctl.sessions.reports.common` (ranges, words, intervals, page
helpers), :mod:`~rehabctl.sessions.reports.session`, :mod:`~rehabctl.sessions.reports.cohort`,
:mod:`~rehabctl.sessions.reports.export`.
"""

from __future__ import annotations

from .cohort import (
    COHORT_BOUNDS_NOTE,
    COHORT_FIGURES,
    COHORT_TABLE,
    COLORS,
    MODEL_STATE_FIGURES,
    cohort_data,
    cohort_report,
    patients_words,
)
from .common import DOCS_WORDS, MEASURE_WORDS, RANGES, clipped, t_interval
from .export import export_patient
from .session import PROGRESS, SESSION_BOUNDS_NOTE, SESSION_FIGURES, SESSION_TABLE, session_report

__all__ = [
    "COHORT_BOUNDS_NOTE",
    "COHORT_FIGURES",
    "COHORT_TABLE",
    "COLORS",
    "DOCS_WORDS",
    "MEASURE_WORDS",
    "MODEL_STATE_FIGURES",
    "PROGRESS",
    "RANGES",
    "SESSION_BOUNDS_NOTE",
    "SESSION_FIGURES",
    "SESSION_TABLE",
    "clipped",
    "cohort_data",
    "cohort_report",
    "export_patient",
    "patients_words",
    "session_report",
    "t_interval",
]
