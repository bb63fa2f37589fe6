"""What the session reports share: the range each quantity can take and the words for the
measures, the Student t interval, and the HTML page and figure helpers.
"""

from __future__ import annotations

import html
import math
import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy import stats

from ..store import RepetitionRecord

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
