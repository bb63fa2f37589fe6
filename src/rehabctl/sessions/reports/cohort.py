"""The report of a simulated cohort, fixed vs adaptive assistance (:func:`cohort_report`)."""

from __future__ import annotations

import html
import json
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
from matplotlib.ticker import MaxNLocator

from ..._json import jsonable
from ...errors import ParameterError
from ..store import SessionStore
from ..text import fmt
from .common import (
    DOCS_WORDS,
    _dl,
    _html_table,
    _mean_sd,
    _publish,
    _savefig,
    _value,
    clipped,
    t_interval,
)

#: the measures over sessions in the cohort's figure (measure key, label, scale to the plotted
#: unit)
COHORT_FIGURES = (
    ("rms_deviation_m", "error: RMS deviation from the path [mm]", 1e3),
    ("sparc", "smoothness: SPARC [-] (higher is smoother)", 1.0),
    ("participation", "active participation [-]", 1.0),
    ("assistance_level", "assistance level [-] (0 = least, 1 = most)", 1.0),
)
#: the quantities of the cohort's table of the first and last session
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
COHORT_BOUNDS_NOTE = (
    "Bands and intervals are cut at the range a quantity can take (participation, assistance "
    "level, time in the channel, deficit and effort within [0, 1]; deviations and times ≥ 0)."
)
COLORS = {"fixed": "C0", "adaptive": "C3"}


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
