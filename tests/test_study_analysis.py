"""The statistics of a study report: Holm's adjustment, the Friedman test and Kendall's W, the
Wilcoxon signed-rank pairs, summaries — against hand computations and their definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

from rehabctl.study.analysis import describe, friedman, holm, wilcoxon_pairs


def test_holm_matches_a_hand_computation():
    # sorted: 0.005·4 = 0.02, 0.01·3 = 0.03, 0.03·2 = 0.06, 0.04·1 → max(0.06, 0.04) = 0.06
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    out = holm([0.5, math.nan, 0.01])  # NaN is not a test: m = 2
    assert out[0] == pytest.approx(0.5) and math.isnan(out[1]) and out[2] == pytest.approx(0.02)
    assert holm([0.6, 0.7]) == [1.0, 1.0]


@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20))
def test_holm_lies_between_the_raw_p_and_bonferroni_and_keeps_their_order(p):
    adj = np.array(holm(p))
    raw = np.array(p)
    assert np.all(adj >= raw - 1e-15)
    assert np.all(adj <= np.minimum(1.0, len(p) * raw) + 1e-12)
    order = np.argsort(raw, kind="stable")
    assert np.all(np.diff(adj[order]) >= -1e-15)


def test_friedman_statistic_and_kendalls_w_against_the_formula():
    # 4 participants × 3 conditions, no ties: χ² = 12/(n k (k+1)) Σ R_j² − 3 n (k+1)
    m = np.array([[1.0, 2.0, 3.0], [2.0, 3.0, 1.0], [1.0, 3.0, 2.0], [1.0, 2.0, 3.0]])
    ranks = np.apply_along_axis(stats.rankdata, 1, m)
    n, k = m.shape
    chi2 = 12.0 / (n * k * (k + 1)) * np.sum(ranks.sum(0) ** 2) - 3 * n * (k + 1)
    r = friedman(m)
    assert r["statistic"] == pytest.approx(chi2) and r["n"] == 4 and r["df"] == 2
    assert r["p"] == pytest.approx(stats.chi2.sf(chi2, 2))
    assert r["kendall_w"] == pytest.approx(chi2 / (n * (k - 1)))
    same = friedman(np.tile([1.0, 2.0, 3.0, 4.0], (5, 1)))  # identical rankings: W = 1
    assert same["kendall_w"] == pytest.approx(1.0)


def test_friedman_uses_complete_participants_and_says_when_it_cannot_test():
    m = np.array([[1.0, 2.0, 3.0], [1.0, np.nan, 3.0], [2.0, 3.0, 4.0]])
    assert friedman(m)["n"] == 2
    assert "needs" in friedman(m[:, :2])["note"] and math.isnan(friedman(m[:, :2])["p"])
    flat = friedman(np.full((4, 3), 3.0))
    assert flat["note"] == "no variation within any participant" and math.isnan(flat["p"])


def test_wilcoxon_pairs_are_scipys_tests_with_holm_over_the_pairs():
    rng = np.random.default_rng(0)
    base = rng.normal(0, 1, 10)
    m = np.column_stack([base, base + 1.0 + rng.normal(0, 0.3, 10), base])
    rows = wilcoxon_pairs(m, ["A", "B", "C"])
    assert [(r["a"], r["b"]) for r in rows] == [("A", "B"), ("A", "C"), ("B", "C")]
    ab = stats.wilcoxon(m[:, 1], m[:, 0])
    assert rows[0]["p"] == pytest.approx(ab.pvalue) and rows[0]["p"] == pytest.approx(2 / 2**10)
    assert rows[1]["p"] == 1.0 and rows[1]["note"] == "all differences zero"
    assert [r["p_holm"] for r in rows] == pytest.approx(holm([r["p"] for r in rows]))
    assert rows[0]["significant"] and not rows[1]["significant"]
    assert rows[0]["median_difference"] == pytest.approx(np.median(m[:, 1] - m[:, 0]))


def test_describe_gives_median_and_quartiles():
    d = describe([1, 2, 3, 4, np.nan, 5])
    assert d == {"n": 5, "median": 3.0, "q1": 2.0, "q3": 4.0, "iqr": 2.0}
    assert describe([])["n"] == 0


@pytest.mark.parametrize(("seed", "n"), [(0, 6), (1, 8), (2, 10), (3, 13)])
def test_the_fast_signed_rank_path_gives_scipys_wilcoxon_result(seed, n):
    rng = np.random.default_rng(seed)  # n pairs of 6-point ratings: ties and zeros
    x, y = rng.integers(1, 7, n).astype(float), rng.integers(1, 7, n).astype(float)
    if np.all(x == y):
        y[0] += 1
    from rehabctl.study.analysis import signed_rank

    ref = stats.wilcoxon(x, y)
    stat, p = signed_rank(x, y)
    assert p == pytest.approx(ref.pvalue, rel=1e-12) and stat == pytest.approx(ref.statistic)
    # no ties or zeros: SciPy's exact distribution itself
    a = rng.normal(size=12)
    b = a + rng.normal(0.3, 1.0, 12)
    assert signed_rank(b, a)[1] == pytest.approx(stats.wilcoxon(b, a).pvalue, rel=1e-12)


def test_a_single_nonzero_difference_is_scipys_answer():
    from rehabctl.study.analysis import signed_rank

    x, y = np.array([1.0, 3.0, 3.0]), np.array([0.0, 3.0, 3.0])
    assert signed_rank(x, y)[1] == pytest.approx(stats.wilcoxon(x, y).pvalue)
