"""The analysis of a study: per participant and condition one value per variable (the
questionnaire's ratings; each objective measure as the median over that condition's
repetitions), summaries per condition and non-parametric paired tests between conditions.

Statistics (from SciPy; the reasons are in docs/study.md):

* summaries: n, median and the quartiles Q1, Q3 (``numpy.percentile``, linear
  interpolation), IQR = Q3 − Q1, over the participants who have a value;
* omnibus: the Friedman test across all conditions (``scipy.stats.friedmanchisquare``,
  χ² approximation with the tie correction) on the participants with a value in every
  condition (complete blocks), with Kendall's W = χ²/(n(k − 1)) as its effect size;
* pairs: the Wilcoxon signed-rank test (``scipy.stats.wilcoxon``, two-sided, zero
  differences discarded; exact null distribution for n ≤ 50 without ties or zeros, else an
  exhaustive permutation distribution for n ≤ 13 and the normal approximation above) for
  every pair of conditions, on the same complete blocks; the p-values of a variable's
  k(k − 1)/2 pairs are adjusted by Holm's step-down method (Holm, *A simple sequentially
  rejective multiple test procedure*, Scand. J. Stat. 6, 1979), which controls the
  family-wise error rate at α without assuming independence. The pairs are reported whatever
  the Friedman result; reading them only after a significant omnibus test is a choice left to
  the reader (and stated in the report).
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from .measures import OBJECTIVE
from .protocol import Protocol
from .store import StudyStore

ALPHA = 0.05


@dataclass(frozen=True)
class Variable:
    key: str
    label: str
    kind: str  # "answer", "score" or "measure"
    scale: float = 1.0  # to the unit shown


@dataclass
class StudyData:
    """Everything a report needs, read from the database."""

    protocol: Protocol
    participants: list[str]
    virtual: dict[str, bool]
    orders: dict[str, list[str]]
    #: (participant, condition) → value per variable key (answers, score, measure medians)
    values: dict[tuple[str, str], dict[str, float]]
    #: one row per recorded repetition of an answered run
    repetitions: list[dict]
    answers: list[dict]  # one row per answer (long format)
    incomplete: dict[str, list[str]] = field(default_factory=dict)  # participant → not done

    @property
    def conditions(self) -> list[str]:
        return self.protocol.condition_ids

    def variables(self) -> list[Variable]:
        """What the analysis covers.

        Returns:
            The questionnaire's items, the raw TLX score (for a ``raw-tlx`` questionnaire)
            and the objective measures, in that order.
        """
        q = self.protocol.questionnaire
        out = [Variable(i.key, i.label, "answer") for i in q.items]
        if q.score == "raw-tlx":
            out.append(Variable("raw_tlx", "raw TLX (mean of the subscales)", "score"))
        out += [Variable(k, label, "measure", sc) for k, label, sc in OBJECTIVE]
        return out

    def matrix(self, key: str) -> np.ndarray:
        """participants × conditions (NaN where missing), in the units stored.

        Args:
            key: a variable's key (:meth:`variables`).

        Returns:
            The matrix, rows in enrolment order, columns in the protocol's condition order.
        """
        out = np.full((len(self.participants), len(self.conditions)), np.nan)
        for i, p in enumerate(self.participants):
            for j, c in enumerate(self.conditions):
                v = self.values.get((p, c), {}).get(key)
                if v is not None and math.isfinite(v):
                    out[i, j] = v
        return out

    def all_virtual(self) -> bool:
        """Whether every participant is virtual.

        Returns:
            True if there are participants and all are virtual.
        """
        return bool(self.virtual) and all(self.virtual.values())

    def any_virtual(self) -> bool:
        """Whether some participant is virtual.

        Returns:
            True if at least one participant is virtual.
        """
        return any(self.virtual.values())


def _median(values: Sequence) -> float:
    a = np.array([float(v) for v in values if v is not None], dtype=float)
    a = a[np.isfinite(a)]
    return float(np.median(a)) if len(a) else math.nan


def collect(studies: StudyStore, name: str) -> StudyData:
    """Read a study: for each participant and condition the latest answered attempt.

    Args:
        studies: the study tables.
        name: the study's name.

    Returns:
        The study's answers, scores, per-condition medians of the measures and long-format
        rows, with the conditions each participant has not yet done.

    Raises:
        NotFoundError: no such study.
    """
    study = studies.study(name)
    protocol = study.protocol
    parts = studies.participants(name)
    chosen, incomplete = _latest_answered(studies, parts)
    sessions = studies.sessions.all_repetitions([r.session_id for r in chosen.values()])
    values: dict[tuple[str, str], dict[str, float]] = {}
    reps_rows, answer_rows = [], []
    for (code, cid), r in chosen.items():
        reps = sessions[r.session_id]
        values[(code, cid)] = _condition_values(protocol.questionnaire, r, reps)
        for item, val in r.answers.items():
            answer_rows.append(
                {
                    "participant": code,
                    "condition": cid,
                    "position": r.position + 1,
                    "attempt": r.attempt,
                    "item": item,
                    "value": val,
                    "respondent": r.respondent,
                }
            )
        for rep in reps:
            row = {
                "participant": code,
                "condition": cid,
                "position": r.position + 1,
                "attempt": r.attempt,
                "session": r.session_id,
                "repetition": rep.index + 1,
            }
            for k, val in sorted(rep.measures.items()):
                row[k] = val
            reps_rows.append(row)
    order_key = {p.code: i for i, p in enumerate(parts)}
    reps_rows.sort(key=lambda d: (order_key[d["participant"]], d["position"], d["repetition"]))
    answer_rows.sort(key=lambda d: (order_key[d["participant"]], d["position"]))
    return StudyData(
        protocol,
        [p.code for p in parts],
        {p.code: p.virtual for p in parts},
        {p.code: p.order for p in parts},
        values,
        reps_rows,
        answer_rows,
        incomplete,
    )


def _latest_answered(studies: StudyStore, parts: list) -> tuple[dict, dict[str, list[str]]]:
    """Each participant's latest answered attempt of each position in their order, by
    (participant code, condition id) in position order, and the conditions each participant
    has not answered yet (participants with all answered left out)."""
    chosen = {}
    incomplete = {}
    for p in parts:
        runs = studies.runs(p.id)
        done = {}
        for r in runs:
            if r.status == "answered":
                done[r.position] = r  # the latest answered attempt of each position
        missing = [c for pos, c in enumerate(p.order) if pos not in done]
        if missing:
            incomplete[p.code] = missing
        for _pos, r in sorted(done.items()):
            chosen[(p.code, r.condition)] = r
    return chosen, incomplete


def _condition_values(q, r, reps: list) -> dict[str, float]:
    """One participant's values of one condition: the ratings of the answered run ``r``, the
    questionnaire ``q``'s score if every item is rated, and each measure's median over the
    condition's repetitions ``reps``."""
    v = dict(r.answers)
    score = q.overall(r.answers) if set(r.answers) == set(q.keys) else None
    if score is not None:
        v["raw_tlx"] = score
    measure_keys = [k for k, _, _ in OBJECTIVE]
    for k in {*measure_keys, *(k for rep in reps for k in rep.measures)}:
        v[k] = _median([rep.measures.get(k) for rep in reps])
    return v


# ----------------------------------------------------------------------------- statistics
def describe(values: Sequence[float]) -> dict:
    """n, median, Q1, Q3, IQR of the finite values.

    Args:
        values: the values; non-finite ones are left out.

    Returns:
        ``n``, ``median``, ``q1``, ``q3`` and ``iqr`` (NaN, n = 0, for no finite value).
    """
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    if len(a) == 0:
        return {"n": 0, "median": math.nan, "q1": math.nan, "q3": math.nan, "iqr": math.nan}
    q1, med, q3 = np.percentile(a, [25, 50, 75])
    return {"n": len(a), "median": float(med), "q1": float(q1), "q3": float(q3),
            "iqr": float(q3 - q1)}  # fmt: skip


def holm(p: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (NaN stays NaN and is not counted).

    Written here because SciPy offers only the false-discovery-rate adjustments
    (``scipy.stats.false_discovery_control``), and the procedure is four lines:
    p̃_(i) = max_{j ≤ i} min(1, (m − j + 1) p_(j)) for the ascending p_(1) ≤ … ≤ p_(m).

    Args:
        p: the p-values.

    Returns:
        The adjusted p-values, in the order of ``p``.
    """
    arr = np.asarray(p, dtype=float)
    ok = np.flatnonzero(np.isfinite(arr))
    out = np.full(len(arr), np.nan)
    m = len(ok)
    order = ok[np.argsort(arr[ok], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * arr[i]))
        out[i] = running
    return out.tolist()


def complete_blocks(matrix: np.ndarray) -> np.ndarray:
    """The rows without a missing value.

    Args:
        matrix: participants × conditions, NaN where missing.

    Returns:
        The rows that are finite in every column.
    """
    return matrix[np.all(np.isfinite(matrix), axis=1)]


def friedman(matrix: np.ndarray) -> dict:
    """Friedman test on the complete blocks (rows) of participants × conditions; NaN when
    fewer than 2 blocks or 3 conditions, or when nothing varies within any block.

    Args:
        matrix: participants × conditions, NaN where missing.

    Returns:
        ``test``, ``n`` (complete blocks), ``k`` (conditions), ``df``, ``statistic``, ``p``
        and ``kendall_w``; a ``note`` says why when the test was not run.
    """
    blocks = complete_blocks(matrix)
    n, k = blocks.shape
    res = {"test": "Friedman", "n": int(n), "k": int(k), "df": k - 1,
           "statistic": math.nan, "p": math.nan, "kendall_w": math.nan}  # fmt: skip
    if n < 2 or k < 3:
        res["note"] = "needs >= 2 complete participants and >= 3 conditions"
        return res
    if np.all(np.ptp(blocks, axis=1) == 0):
        res["note"] = "no variation within any participant"
        return res
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        r = stats.friedmanchisquare(*blocks.T)
    res["statistic"], res["p"] = float(r.statistic), float(r.pvalue)
    res["kendall_w"] = float(r.statistic / (n * (k - 1)))
    return res


def _t_plus(d: np.ndarray, axis: int = -1) -> np.ndarray:
    """Signed-rank statistic T⁺: the sum of the ranks of |d| (average ranks for ties) where
    d > 0 (vectorised over ``axis``)."""
    r = stats.rankdata(np.abs(d), axis=axis)
    return np.sum(np.where(d > 0, r, 0.0), axis=axis)


def signed_rank(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(statistic, two-sided p) of the Wilcoxon signed-rank test of x − y, zero differences
    discarded: ``scipy.stats.wilcoxon``'s result.

    With ties or zeros and at most 13 non-zero differences SciPy's ``wilcoxon`` takes the
    exact permutation distribution (every sign vector) through ``scipy.stats.permutation_test``
    with a statistic called once per sign vector (≈ 0.3 s a test; a report runs dozens). The
    same ``permutation_test`` with the vectorised statistic :func:`_t_plus` gives the same
    p-value (a test checks it against ``wilcoxon``) in milliseconds; otherwise ``wilcoxon``
    itself is called.

    Args:
        x: one condition's values, per participant.
        y: the other condition's values, for the same participants.

    Returns:
        ``(statistic, p)``: the smaller of T⁺ and T⁻, and the two-sided p-value.
    """
    d = np.asarray(x, float) - np.asarray(y, float)
    dz = d[d != 0]
    n = len(dz)
    ties = len(np.unique(np.abs(dz))) < n
    if 1 < n <= 13 and (ties or n < len(d)):
        res = stats.permutation_test(
            (dz,), _t_plus, permutation_type="samples", n_resamples=np.inf, vectorized=True,
            alternative="two-sided",
        )  # fmt: skip
        t = float(res.statistic)
        return min(t, n * (n + 1) / 2 - t), float(res.pvalue)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        r = stats.wilcoxon(x, y)
    return float(r.statistic), float(r.pvalue)


def wilcoxon_pairs(matrix: np.ndarray, conditions: Sequence[str]) -> list[dict]:
    """Wilcoxon signed-rank test for every pair of conditions on the complete blocks, with
    Holm's adjustment over the pairs (module doc).

    Args:
        matrix: participants × conditions, NaN where missing.
        conditions: the conditions' ids, one per column.

    Returns:
        One row per pair (a, b): ``n``, ``nonzero``, ``median_difference`` (b − a),
        ``statistic``, ``p``, ``p_holm`` and ``significant`` (p_holm < :data:`ALPHA`).
    """
    blocks = complete_blocks(matrix)
    rows = []
    for a, b in itertools.combinations(range(len(conditions)), 2):
        d = blocks[:, b] - blocks[:, a]
        row = {"test": "Wilcoxon signed-rank", "a": conditions[a], "b": conditions[b],
               "n": len(d), "nonzero": int(np.count_nonzero(d)),
               "median_difference": float(np.median(d)) if len(d) else math.nan,
               "statistic": math.nan, "p": math.nan}  # fmt: skip
        if len(d) and np.count_nonzero(d) == 0:
            row["p"] = 1.0  # every difference is zero: no evidence of any difference
            row["note"] = "all differences zero"
        elif np.count_nonzero(d) >= 1:
            row["statistic"], row["p"] = signed_rank(blocks[:, b], blocks[:, a])
        rows.append(row)
    for row, ph in zip(rows, holm([r["p"] for r in rows]), strict=True):
        row["p_holm"] = ph
        row["significant"] = bool(math.isfinite(ph) and ph < ALPHA)
    return rows


@dataclass
class Analysis:
    data: StudyData
    summaries: dict[str, dict[str, dict]]  # variable → condition → describe()
    omnibus: dict[str, dict]  # variable → friedman()
    pairs: dict[str, list[dict]]  # variable → wilcoxon_pairs()


def analyse(data: StudyData) -> Analysis:
    """Summaries and tests of every variable (:meth:`StudyData.variables`).

    Args:
        data: the study (:func:`collect`).

    Returns:
        Per variable: :func:`describe` per condition, :func:`friedman` and
        :func:`wilcoxon_pairs`.
    """
    conds = data.conditions
    summaries, omnibus, pairs = {}, {}, {}
    for v in data.variables():
        mat = data.matrix(v.key)
        summaries[v.key] = {c: describe(mat[:, j]) for j, c in enumerate(conds)}
        omnibus[v.key] = friedman(mat)
        pairs[v.key] = wilcoxon_pairs(mat, conds)
    return Analysis(data, summaries, omnibus, pairs)
