"""The report of one session in the context of the patient's progress (:func:`session_report`)."""

from __future__ import annotations

import html
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..store import RepetitionRecord, SessionRecord, SessionStore
from ..text import counted, fmt
from .common import (
    DOCS_WORDS,
    MEASURE_WORDS,
    RANGES,
    _dl,
    _html_table,
    _mean_sd,
    _publish,
    _savefig,
    _ticks,
    _value,
)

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
SESSION_BOUNDS_NOTE = (
    "Bars are cut at the range a measure can take (participation, assistance level and time in "
    "the channel within [0, 1]; deviations, times and forces ≥ 0)."
)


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
