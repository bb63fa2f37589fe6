"""Reports and exports from the session database.

* :func:`session_report` — one session in the context of the patient's progress: figures of
  every measure over the patient's sessions of that exercise (mean ± SD over repetitions), the
  session's hand paths over the reference, per-repetition measures, events; an HTML page with
  PNG figures beside it.
* :func:`cohort_report` — a simulated cohort, fixed vs adaptive assistance: error, smoothness,
  participation and assistance over sessions (mean over patients with its 95 % confidence
  interval: Student t over the patients' session means), and a table of the first and last
  session with the paired difference adaptive − fixed (patients are the same seeded virtual
  patients in both conditions: paired t interval). HTML, PNG, CSV and JSON.
* :func:`export_patient` — a patient's repetitions (parameters and measures, one row each) and
  all their time series, as CSV and/or Parquet; files appear only once all are written.
"""

from __future__ import annotations

import contextlib
import html
import json
import math
import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
from matplotlib.ticker import MaxNLocator
from scipy import stats

from .._json import jsonable
from ..errors import ParameterError
from .store import RepetitionRecord, SessionRecord, SessionStore
from .text import counted, fmt

#: (measure key, label, scale to the plotted unit)
PROGRESS = (
    ("rms_deviation_m", "RMS deviation [mm]", 1e3),
    ("sparc", "SPARC [-]", 1.0),
    ("ldlj", "LDLJ [-]", 1.0),
    ("participation", "active participation [-]", 1.0),
    ("assistance_level", "assistance level [-] (0 = least, 1 = most)", 1.0),
    ("completion_time_s", "completion time [s]", 1.0),
    ("time_in_channel", "time in the channel [-]", 1.0),
    ("assist_force_mean_N", "mean guidance force [N]", 1.0),
)
#: the measures per repetition in the session's figure
SESSION_FIGURES = (
    ("rms_deviation_m", "RMS deviation [mm]", 1e3),
    ("sparc", "SPARC [-]", 1.0),
    ("participation", "participation [-]", 1.0),
    ("assistance_level", "assistance level [-]", 1.0),
)
#: the measures of the session's table of repetitions
SESSION_TABLE = (
    ("rms_deviation_m", "RMS dev. [mm]", 1e3),
    ("max_deviation_m", "max dev. [mm]", 1e3),
    ("completion_time_s", "completion [s]", 1.0),
    ("mean_speed_m_per_s", "speed [m/s]", 1.0),
    ("sparc", "SPARC", 1.0),
    ("ldlj", "LDLJ", 1.0),
    ("participation", "participation", 1.0),
    ("assist_force_mean_N", "guidance [N]", 1.0),
    ("time_in_channel", "in channel", 1.0),
    ("safety_events", "safety events", 1.0),
)
COHORT_FIGURES = (
    ("rms_deviation_m", "error: RMS deviation from the path [mm]", 1e3),
    ("sparc", "smoothness: SPARC [-] (higher is smoother)", 1.0),
    ("participation", "active participation [-]", 1.0),
    ("assistance_level", "assistance level [-] (0 = least, 1 = most)", 1.0),
)
COHORT_TABLE = (
    ("rms_deviation_m", "RMS deviation [mm]", 1e3),
    ("max_deviation_m", "max deviation [mm]", 1e3),
    ("sparc", "SPARC", 1.0),
    ("ldlj", "LDLJ", 1.0),
    ("participation", "participation", 1.0),
    ("assistance_level", "assistance level", 1.0),
    ("completion_time_s", "completion time [s]", 1.0),
    ("time_in_channel", "time in channel", 1.0),
    ("deficit", "deficit D (model state)", 1.0),
    ("effort", "effort ε (model state)", 1.0),
)
#: the virtual patients' latent state in the cohort's second figure
MODEL_STATE_FIGURES = (
    ("deficit", "deficit D at session start (model state)"),
    ("effort", "effort ε at session start (model state)"),
)
#: the range each quantity can take (in SI units, before any plotting scale): intervals and
#: ± SD bars are cut at these bounds, where a symmetric interval about a mean near a bound
#: would cross it (participation 1.0025, effort 1.01)
RANGES = {
    "rms_deviation_m": (0.0, math.inf),
    "max_deviation_m": (0.0, math.inf),
    "completion_time_s": (0.0, math.inf),
    "mean_speed_m_per_s": (0.0, math.inf),
    "assist_force_mean_N": (0.0, math.inf),
    "participation": (0.0, 1.0),
    "assistance_level": (0.0, 1.0),
    "time_in_channel": (0.0, 1.0),
    "deficit": (0.0, 1.0),
    "effort": (0.0, 1.0),
}
SESSION_BOUNDS_NOTE = (
    "Bars are cut at the range a measure can take (participation, assistance level and time in "
    "the channel within [0, 1]; deviations, times and forces ≥ 0)."
)
COHORT_BOUNDS_NOTE = (
    "Bands and intervals are cut at the range a quantity can take (participation, assistance "
    "level, time in the channel, deficit and effort within [0, 1]; deviations and times ≥ 0)."
)
#: what each measure is, in words (the rehabctl documentation's "Therapy sessions" page gives
#: the formulas and references)
MEASURE_WORDS = (
    ("RMS dev., max dev.", "distance of the hand from the exercise's path: root mean square and "
     "maximum over the repetition"),
    ("completion", "time to complete one lap (— if the lap was not completed)"),
    ("speed", "mean hand speed up to completion"),
    ("SPARC", "spectral arc length of the speed profile (Balasubramanian et al., J. NeuroEng. "
     "Rehabil. 2015); closer to 0 is smoother"),
    ("LDLJ", "log dimensionless jerk (same authors); closer to 0 is smoother"),
    ("participation", "the patient's share of the positive work that carries the exercise "
     "forward (1 = all of it their own)"),
    ("guidance", "mean magnitude of the guidance force on the hand"),
    ("in channel", "fraction of the time within the channel around the path"),
    ("safety events", "episodes the controller flagged (barrier saturated or breached, force "
     "clipped, torque or correction saturated)"),
    ("assistance level", "0 = every adaptable parameter at its least assistive bound, 1 = at "
     "its most"),
)  # fmt: skip
DOCS_WORDS = (
    "the rehabctl documentation, page “Therapy sessions” (its measures, virtual patients and "
    "cohorts sections)"
)
COLORS = {"fixed": "C0", "adaptive": "C3"}
_STYLE = (
    "body{font-family:sans-serif;max-width:1150px;margin:auto;padding:1em;color:#222}"
    "table{border-collapse:collapse;margin:1em 0;font-size:90%}"
    "td,th{border:1px solid #ccc;padding:3px 7px;text-align:right}th{background:#f3f3f3}"
    "td:first-child,th:first-child{text-align:left}img{max-width:100%}"
    "figcaption{font-style:italic;color:#444;margin-bottom:1.5em}.warn{color:#b00}"
    "dl{display:grid;grid-template-columns:max-content auto;gap:2px 12px}dt{font-weight:bold}"
)


def _value(rep: RepetitionRecord, key: str) -> float:
    """A measure (or the assistance level / virtual-patient state from the parameters); NaN
    when absent or null."""
    if key == "assistance_level":
        v = rep.params.get("assistance_level")
    elif key in ("deficit", "effort"):
        v = (rep.params.get("patient") or {}).get("state_before", {}).get(key)
    else:
        v = rep.measures.get(key)
    try:
        return math.nan if v is None else float(v)
    except (TypeError, ValueError):
        return math.nan


def _mean_sd(values: Sequence[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    if len(a) == 0:
        return math.nan, math.nan
    return float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else 0.0


def t_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float, int]:
    """(mean, low, high, n) of the Student t interval over the finite values.

    Args:
        values: the values; non-finite ones are left out.
        level: confidence level of the interval, in (0, 1).

    Returns:
        ``(mean, low, high, n)``, n the number of finite values; low and high NaN for
        n = 1, everything NaN (n = 0) for none.
    """
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    n = len(a)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = float(a.mean())
    if n == 1:
        return mean, math.nan, math.nan, 1
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * a.std(ddof=1) / math.sqrt(n))
    return mean, mean - half, mean + half, n


def clipped(
    t: tuple[float, float, float, int], key: str, scale: float = 1.0, diff: bool = False
) -> tuple[float, float, float, int]:
    """An interval ``(mean, low, high, n)`` cut at the range the quantity ``key`` can take
    (:data:`RANGES`, times ``scale``); for a difference of two such quantities (``diff``) at
    ±(high − low). Quantities without a known range are returned unchanged.

    Args:
        t: the interval ``(mean, low, high, n)`` (:func:`t_interval`).
        key: the measure's name.
        scale: the factor the values were multiplied by (e.g. 1000 for m → mm).
        diff: the interval is of a difference of two such quantities.

    Returns:
        The interval with low and high cut to the range (mean and n unchanged).
    """
    if key not in RANGES:
        return t
    r0, r1 = (v * scale for v in RANGES[key])
    if diff:
        r0, r1 = r0 - r1, r1 - r0
    mean, lo, hi, n = t
    return (
        mean,
        (max(lo, r0) if math.isfinite(lo) else lo),
        (min(hi, r1) if math.isfinite(hi) else hi),
        n,
    )


def _write_page(path: Path, title: str, body: str) -> None:
    page = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{_STYLE}</style></head><body>{body}</body></html>"
    )
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(page)
    os.replace(tmp, path)


def _savefig(fig, path: Path) -> None:
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _dl(items: Sequence[tuple[str, str]]) -> str:
    """An HTML definition list.

    Args:
        items: (term, description) pairs; the terms are escaped, the descriptions are HTML.

    Returns:
        The ``<dl>`` element.
    """
    return "<dl>" + "".join(f"<dt>{html.escape(k)}</dt><dd>{v}</dd>" for k, v in items) + "</dl>"


def _html_table(first: str, heads: Sequence[str], rows: str) -> str:
    """An HTML table of a first column ``first``, the columns ``heads`` and rows ``rows``.

    Args:
        first: the first column's heading.
        heads: the other headings (escaped here).
        rows: the ``<tr>`` rows, HTML.

    Returns:
        The ``<table>`` element.
    """
    ths = "".join(f"<th>{html.escape(h)}</th>" for h in heads)
    return f"<table><tr><th>{first}</th>{ths}</tr>{rows}</table>"


def _publish(out: Path, title: str, body: str) -> Path:
    """Write the report's page ``out/index.html``.

    Args:
        out: the report's folder.
        title: the page's title.
        body: the page's body, HTML.

    Returns:
        The page's path.
    """
    page = out / "index.html"
    _write_page(page, title, body)
    return page


def _ticks(x: np.ndarray) -> np.ndarray:
    """Every index up to 12 of them, else about 10."""
    return x if len(x) <= 12 else x[:: max(1, len(x) // 10)]


# ----------------------------------------------------------------------------- session report
def _progress_figure(
    sess: SessionRecord, history: list[SessionRecord], reps_by: dict, path: Path
) -> None:
    """Every measure per session of the patient and exercise (mean ± SD over repetitions).

    Args:
        sess: the session reported.
        history: the patient's sessions of that exercise up to this one.
        reps_by: session id → its repetitions.
        path: the PNG to write.
    """
    fig, axes = plt.subplots(2, 4, figsize=(16, 6.5), squeeze=False)
    x = np.arange(1, len(history) + 1)
    for ax, (key, label, scale) in zip(axes.ravel(), PROGRESS, strict=True):
        ms = [_mean_sd([_value(r, key) * scale for r in reps_by[s.id]]) for s in history]
        mean = np.array([a for a, _ in ms])
        sd = np.array([b for _, b in ms])
        r0, r1 = (v * scale for v in RANGES.get(key, (-math.inf, math.inf)))
        yerr = np.vstack([mean - np.maximum(mean - sd, r0), np.minimum(mean + sd, r1) - mean])
        ax.errorbar(x, mean, yerr=yerr, fmt="o-", color="C0", capsize=3, ms=4)
        ax.axvline(len(history), color="C3", lw=0.8, ls=":")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("session")
        ax.grid(alpha=0.3)
        ax.set_xticks(_ticks(x))
    fig.suptitle(
        f"Patient {sess.patient}, exercise {sess.exercise}: progress over "
        f"{counted(len(history), 'session')} (mean ± SD over repetitions; dotted: this session)",
        fontsize=11,
    )
    fig.tight_layout()
    _savefig(fig, path)


def _session_figure(exercise, reps: list[RepetitionRecord], series: list, path: Path) -> None:
    """The session's hand paths over the exercise's path, and measures per repetition.

    Args:
        exercise: the session's exercise.
        reps: the session's repetitions.
        series: their time series (columns by name).
        path: the PNG to write.
    """
    fig = plt.figure(figsize=(15, 5.5))
    grid = fig.add_gridspec(2, 4)
    ax0 = fig.add_subplot(grid[:, :2])
    ref = exercise.reference.points
    closed = np.vstack([ref, ref[:1]])
    ax0.plot(closed[:, 0], closed[:, 1], color="k", lw=1.2, label="path")
    cmap = plt.get_cmap("viridis")
    for i, cols in enumerate(series):
        ax0.plot(
            cols["x_1"],
            cols["x_2"],
            lw=0.8,
            color=cmap(i / max(1, len(series) - 1)),
            label=f"rep {i + 1}" if i in (0, len(series) - 1) else None,
        )
    ax0.set_aspect("equal")
    ax0.set_xlabel("x [m]")
    ax0.set_ylabel("y [m]")
    ax0.legend(fontsize=8)
    ax0.set_title("hand paths of this session (viridis: first → last)", fontsize=10)
    ax0.grid(alpha=0.3)
    idx = np.arange(1, len(reps) + 1)
    for k, (key, label, scale) in enumerate(SESSION_FIGURES):
        ax = fig.add_subplot(grid[k // 2, 2 + k % 2])
        ax.plot(idx, [_value(r, key) * scale for r in reps], "o-", ms=4)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("repetition", fontsize=8)
        ax.set_xticks(_ticks(idx))
        ax.grid(alpha=0.3)
    fig.tight_layout()
    _savefig(fig, path)


def _session_head(sess: SessionRecord, exercise, n_reps: int) -> str:
    """The page's heading and the session's particulars.

    Args:
        sess: the session.
        exercise: its exercise.
        n_reps: its number of repetitions.

    Returns:
        HTML.
    """
    e = html.escape
    return f"<h1>Session {sess.id}: patient {e(sess.patient)}, {e(sess.exercise)}</h1>" + _dl(
        [
            ("started", f"{sess.started_at:%Y-%m-%d %H:%M:%S} UTC"),
            ("status", e(sess.status)),
            ("operator", e(sess.operator or "—")),
            ("assistance", e(sess.assistance)),
            ("source", e(sess.source)),
            ("repetitions", str(n_reps)),
            ("exercise", f"{e(exercise.kind)}: {e(exercise.description)}"),
        ]
    )


def _repetition_table(exercise, reps: list[RepetitionRecord]) -> str:
    """One row per repetition: its assistance parameters and its measures.

    Args:
        exercise: the session's exercise (its adaptable parameters).
        reps: the session's repetitions.

    Returns:
        The HTML table.
    """
    assist_keys = sorted(exercise.bounds)
    rows = "".join(
        f"<tr><td>{r.index + 1}</td>"
        + "".join(
            f"<td>{fmt(float(r.params.get('assistance', {}).get(k, math.nan)), 4)}</td>"
            for k in assist_keys
        )
        + "".join(f"<td>{fmt(_value(r, k) * s)}</td>" for k, _, s in SESSION_TABLE)
        + "</tr>"
        for r in reps
    )
    return _html_table("rep", [*assist_keys, *(lbl for _, lbl, _ in SESSION_TABLE)], rows)


def _events_html(events: list, reps: list[RepetitionRecord]) -> str:
    """The session's events (the first 200), with the repetition each belongs to.

    Args:
        events: the session's events.
        reps: the session's repetitions.

    Returns:
        HTML.
    """
    if not events:
        return "<p>No events.</p>"
    e = html.escape
    return (
        "<ul>"
        + "".join(
            f"<li>[{e(x.kind)}] rep {next((r.index + 1 for r in reps if r.id == x.repetition_id), '–')}:"
            f" {e(x.message)}</li>"
            for x in events[:200]
        )
        + "</ul>"
    )


def session_report(store: SessionStore, session_id: int, out: Path) -> Path:
    """Write ``out/index.html`` (and its figures) for one session.

    Args:
        store: the database.
        session_id: the session's database id.
        out: the folder to write into (created if needed).

    Returns:
        The page's path, ``out/index.html``.

    Raises:
        StoreError: a series file of the session is missing or changed.
    """
    sess = store.session(session_id)
    exercise = store.exercise(sess.exercise)
    history = [s for s in store.sessions(sess.patient, sess.exercise) if s.id <= sess.id]
    reps_by = store.all_repetitions([s.id for s in history])
    reps = reps_by[sess.id]
    series = [store.load_series(r) for r in reps]  # verifies every file first
    out.mkdir(parents=True, exist_ok=True)
    _progress_figure(sess, history, reps_by, out / "progress.png")
    _session_figure(exercise, reps, series, out / "session.png")
    e = html.escape
    body = (
        _session_head(sess, exercise, len(reps))
        + "<h2>Progress over sessions</h2><figure><img src='progress.png' alt='progress'>"
        "<figcaption>Every measure per session of this patient and exercise (mean ± SD over the "
        "session's repetitions); the assistance level is the mean normalised assistance "
        "(0 = each adaptable parameter at its least assistive bound, 1 = at its most). "
        f"{SESSION_BOUNDS_NOTE}</figcaption>"
        "</figure><h2>This session</h2><figure><img src='session.png' alt='session'>"
        "<figcaption>Hand paths over the exercise's path, and measures per repetition."
        "</figcaption></figure>"
        f"<h2>Repetitions</h2>{_repetition_table(exercise, reps)}"
        f"<h2>Events</h2>{_events_html(store.events(sess.id), reps)}"
        "<h2>Measures</h2>"
        + _dl([(k, e(v)) for k, v in MEASURE_WORDS])
        + f"<p>Formulas and references: {e(DOCS_WORDS)}. Every series file was checked "
        "against its SHA-256 before this page was written.</p>"
    )
    return _publish(out, f"rehabctl session {sess.id}", body)


# ----------------------------------------------------------------------------- cohort report
def cohort_data(store: SessionStore, cohort: str) -> dict:
    """Per condition: patient index → session index → list of repetitions.

    Args:
        store: the database.
        cohort: the cohort's name.

    Returns:
        ``{"cohort": the cohort (:meth:`SessionStore.cohort`), "data": condition → patient
        index → session index → repetitions}``, of complete sessions only.

    Raises:
        ParameterError: no such cohort.
    """
    found = store.cohort(cohort)
    if found is None:
        known = ", ".join(c["name"] for c in store.cohorts()) or "none"
        raise ParameterError(f"unknown cohort {cohort!r}; known: {known}")
    sessions = store.sessions(cohort_id=found["id"])
    complete = [s for s in sessions if s.status == "complete"]
    reps = store.all_repetitions([s.id for s in complete])
    data: dict[str, dict[int, dict[int, list]]] = {}
    for s in complete:
        cond = s.condition or "?"
        pidx = int(s.patient.split("/")[1]) if s.patient.count("/") >= 2 else s.patient
        data.setdefault(cond, {}).setdefault(pidx, {})[int(s.extra.get("session_index", 0))] = reps[
            s.id
        ]
    return {"cohort": found, "data": data}


def _session_means(data: dict, key: str, scale: float) -> dict[str, np.ndarray]:
    """condition → array (patients, sessions) of per-session means (NaN where missing)."""
    out = {}
    for cond, by_patient in data.items():
        pats = sorted(by_patient)
        n_s = max((max(v) + 1 for v in by_patient.values()), default=0)
        arr = np.full((len(pats), n_s), np.nan)
        for i, p in enumerate(pats):
            for k, reps in by_patient[p].items():
                arr[i, k] = _mean_sd([_value(r, key) * scale for r in reps])[0]
        out[cond] = (pats, arr)
    return out


def patients_words(data: dict, conds: Sequence[str]) -> str:
    """How many virtual patients a cohort report covers, in words: ``"3, each in both
    conditions (fixed, adaptive)"`` when every condition has the same patients, else the count
    per condition.

    Args:
        data: condition → patient → … (``cohort_data(...)["data"]``).
        conds: the conditions the report shows.

    Returns:
        The sentence fragment.
    """
    per = {c: set(data[c]) for c in conds}
    sets = list(per.values())
    if len(conds) > 1 and all(x == sets[0] for x in sets):
        both = "both" if len(conds) == 2 else f"all {len(conds)}"
        return f"{len(sets[0])}, each in {both} conditions ({', '.join(conds)})"
    if len(conds) == 1:
        return f"{len(sets[0])} ({conds[0]} assistance)"
    return ", ".join(f"{c}: {len(per[c])}" for c in conds) + " (with complete sessions)"


def _conditions(data: dict) -> list[str]:
    """The cohort's conditions: fixed, adaptive, then any other."""
    return [c for c in ("fixed", "adaptive") if c in data] + [
        c for c in data if c not in ("fixed", "adaptive")
    ]


def _bands(ax, data: dict, conds: Sequence[str], key: str, label: str, scale: float, n: bool):
    """One quantity over sessions per condition: the mean over patients and its 95 % band.

    Args:
        ax: the axes to draw on.
        data: condition → patient → session → repetitions.
        conds: the conditions to draw.
        key: the quantity.
        label: the axes' title.
        scale: the factor to the plotted unit.
        n: say the number of patients in the legend.
    """
    means = _session_means(data, key, scale)
    for c in conds:
        _, arr = means[c]
        x = np.arange(1, arr.shape[1] + 1)
        ci = [clipped(t_interval(arr[:, k]), key, scale) for k in range(arr.shape[1])]
        col = COLORS.get(c)
        name = f"{c} (n = {arr.shape[0]})" if n else c
        ax.plot(x, np.array([a[0] for a in ci]), "o-", color=col, ms=4, label=name)
        lo = np.array([a[1] for a in ci])
        hi = np.array([a[2] for a in ci])
        ax.fill_between(x, lo, hi, color=col, alpha=0.2, lw=0)
    ax.set_title(label, fontsize=10)
    ax.set_xlabel("session")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def _cohort_figures(data: dict, conds: Sequence[str], cohort: str, spec: dict, out: Path) -> None:
    """Write ``cohort.png`` (the measures over sessions) and ``model_state.png`` (the virtual
    patients' latent state).

    Args:
        data: condition → patient → session → repetitions.
        conds: the conditions to draw.
        cohort: the cohort's name.
        spec: the cohort (:meth:`SessionStore.cohort`).
        out: the report's folder.
    """
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), squeeze=False)
    for ax, (key, label, scale) in zip(axes.ravel(), COHORT_FIGURES, strict=True):
        _bands(ax, data, conds, key, label, scale, n=True)
    fig.suptitle(
        f"Cohort {cohort!r}: {spec.get('exercise')}, fixed vs adaptive assistance "
        "(mean over patients of each session's mean; band: 95 % t interval)",
        fontsize=11,
    )
    fig.tight_layout()
    _savefig(fig, out / "cohort.png")
    # latent state of the virtual patients (what the measures try to see)
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), squeeze=False)
    for ax, (key, label) in zip(axes.ravel(), MODEL_STATE_FIGURES, strict=True):
        _bands(ax, data, conds, key, label, 1.0, n=False)
    fig.tight_layout()
    _savefig(fig, out / "model_state.png")


def _cohort_table(data: dict, conds: Sequence[str]) -> list[tuple[str, str, dict]]:
    """Per quantity of :data:`COHORT_TABLE`: the first and last session's interval per
    condition and the paired difference adaptive − fixed.

    Args:
        data: condition → patient → session → repetitions.
        conds: the conditions of the table.

    Returns:
        ``(key, label, entry)`` per quantity, entry ``"<condition>_first"``,
        ``"<condition>_last"``, ``"diff_first"``, ``"diff_last"`` → ``(mean, low, high, n)``.
    """
    rows = []
    for key, label, scale in COHORT_TABLE:
        means = _session_means(data, key, scale)
        entry = {}
        for which, col in (("first", 0), ("last", -1)):
            for c in conds:
                _, arr = means[c]
                entry[f"{c}_{which}"] = clipped(t_interval(arr[:, col]), key, scale)
            if "fixed" in means and "adaptive" in means:
                pf, af = means["fixed"]
                pa_, aa = means["adaptive"]
                common = sorted(set(pf) & set(pa_))
                d = [aa[pa_.index(p), col] - af[pf.index(p), col] for p in common]
                entry[f"diff_{which}"] = clipped(t_interval(d), key, scale, diff=True)
        rows.append((key, label, entry))
    return rows


def _cell(t: tuple[float, float, float, int]) -> str:
    """An interval as ``mean [low, high]``."""
    m_, lo, hi, _ = t
    return f"{fmt(m_)} [{fmt(lo)}, {fmt(hi)}]"


def _cohort_table_files(rows: list, conds: Sequence[str], with_diff: bool, out: Path) -> str:
    """Write ``table.csv`` and return the same table in HTML.

    Args:
        rows: :func:`_cohort_table`'s rows.
        conds: the conditions of the table.
        with_diff: add the column of the paired difference in the last session.
        out: the report's folder.

    Returns:
        The HTML table.
    """
    heads = [f"{c}, session 1" for c in conds] + [f"{c}, last session" for c in conds]
    if with_diff:
        heads += ["adaptive − fixed, last (paired)"]
    trs = ""
    csv_rows = []
    for _, label, entry in rows:
        vals = [entry[f"{c}_first"] for c in conds] + [entry[f"{c}_last"] for c in conds]
        if with_diff:
            vals.append(entry["diff_last"])
        trs += (
            f"<tr><td>{html.escape(label)}</td>"
            + "".join(f"<td>{_cell(v)}</td>" for v in vals)
            + "</tr>"
        )
        csv_rows.append([label] + [_cell(v) for v in vals])
    pacsv.write_csv(
        pa.table({name: [r[i] for r in csv_rows] for i, name in enumerate(["measure", *heads])}),
        out / "table.csv",
    )
    return _html_table("measure", heads, trs)


def cohort_report(store: SessionStore, cohort: str, out: Path) -> Path:
    """Write ``out/index.html``, figures, ``table.csv`` and ``summary.json`` (module doc).

    Args:
        store: the database.
        cohort: the cohort's name.
        out: the folder to write into (created if needed).

    Returns:
        The page's path, ``out/index.html``.

    Raises:
        ParameterError: no such cohort, or it has no complete sessions yet.
    """
    cd = cohort_data(store, cohort)
    data = cd["data"]
    if not data:
        raise ParameterError(f"cohort {cohort!r} has no complete sessions yet")
    out.mkdir(parents=True, exist_ok=True)
    conds = _conditions(data)
    spec = cd["cohort"]
    _cohort_figures(data, conds, cohort, spec, out)
    # table: first and last session per condition, paired difference adaptive − fixed
    rows = _cohort_table(data, conds)
    table = _cohort_table_files(rows, conds, "fixed" in data and "adaptive" in data, out)
    summary = {key: entry for key, _, entry in rows}
    (out / "summary.json").write_text(
        json.dumps(
            jsonable({"cohort": spec, "ci": "95 % Student t over patients", "table": summary}),
            indent=2,
            default=str,
        )
        + "\n"
    )
    e = html.escape
    loop = "Franka Panda in MuJoCo" if spec.get("robot") else "virtual dynamics"
    body = (
        f"<h1>Cohort {e(cohort)}</h1>"
        + _dl(
            [
                ("exercise", e(str(spec.get("exercise")))),
                ("patients", e(patients_words(data, conds))),
                ("sessions × repetitions", f"{spec.get('sessions')} × {spec.get('repetitions')}"),
                ("loop", loop),
                ("root seed", f"{spec.get('seed')}"),
            ]
        )
        + "<figure><img src='cohort.png' alt='cohort'><figcaption>Fixed vs adaptive assistance over "
        "sessions: each patient's session mean over its repetitions, then the mean over patients "
        f"with a 95 % Student t confidence interval (band). {COHORT_BOUNDS_NOTE}</figcaption></figure>"
        "<figure><img src='model_state.png' alt='model state'><figcaption>The virtual patients' "
        "latent state (deficit and effort of the motor-learning model), which the measures above "
        "observe only indirectly.</figcaption></figure>"
        f"<h2>First and last session</h2>{table}"
        "<p>Cells: mean [95 % CI], Student t over patients, cut at the quantity's range; the "
        "last column is the paired difference (the same seeded virtual patient in both "
        "conditions). The virtual patients are a model of impairment, effort and learning, "
        f"described in {e(DOCS_WORDS)}: these numbers show what the model implies, not "
        "clinical evidence.</p><p>Files: table.csv, summary.json.</p>"
    )
    return _publish(out, f"rehabctl cohort {cohort}", body)


# ----------------------------------------------------------------------------- export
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
