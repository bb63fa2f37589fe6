"""The results pattern: claim sources, paper claims apart from own checks, claims over seeds."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rehabctl.experiments.results import (
    Claim,
    ExperimentResult,
    Source,
    markdown_section,
    over_seeds,
    write,
    write_index,
)


def claim(key="a", holds=True, figure=1.0, paper=True):
    src = Source.paper("000", "§IV-A, Fig. 4") if paper else Source.own("a check")
    return Claim(key, f"claim {key}", holds, "evidence | with a bar", src, figure, "m", "≤ 2 m")


def result(claims, study=None):
    return ExperimentResult(
        "x", "An experiment", "What ran.", {}, {}, claims, seed_study=study or {}
    )


def test_source_is_structured_and_validated():
    s = Source.paper("002", "§IV-C, Fig. 9")
    assert s.is_paper and str(s) == "paper 002 §IV-C, Fig. 9"
    assert s.as_dict() == {"kind": "paper", "paper": "002", "where": "§IV-C, Fig. 9"}
    o = Source.own("the safety layer")
    assert not o.is_paper and o.as_dict()["kind"] == "own"
    with pytest.raises(ValueError, match="paper_id"):
        Source.paper("001", "§I")
    with pytest.raises(ValueError, match="where"):
        Source.paper("000", "")
    with pytest.raises(TypeError, match="Source"):
        Claim("k", "t", True, "e", "paper 000")  # a string is not a source


def test_only_paper_claims_count():
    r = result([claim("a"), claim("b", holds=False), claim("c", paper=False, holds=False)])
    assert r.paper_claims_holding == (1, 2)
    assert [c.key for c in r.own_checks] == ["c"]
    md = markdown_section(r, level=1)
    paper_part, own_part = md.split("# Own checks")
    assert "(1/2 hold)" in paper_part and "claim c" not in paper_part
    assert "claim c" in own_part and "claim a" not in own_part
    assert "evidence \\| with a bar" in md  # the bar does not split the table cell


def test_over_seeds_counts_and_spreads():
    per = {s: [claim("a", holds=s != 3, figure=float(s)), claim("b")] for s in range(10)}
    per[7] = [claim("b")]  # claim a missing for seed 7: counts as not holding
    st = over_seeds(per, "virtual")
    a = st["a"]
    assert (a.k, a.n) == (8, 10)
    vals = [s for s in range(10) if s != 7]
    assert a.median == pytest.approx(np.median(vals))
    assert a.p5 == pytest.approx(np.percentile(vals, 5))
    assert a.p95 == pytest.approx(np.percentile(vals, 95))
    assert a.spread().endswith(" m") and st["b"].k == 10


def test_written_outputs_separate_paper_claims_and_own_checks(tmp_path):
    st = over_seeds({0: [claim("a")], 1: [claim("a", figure=3.0)]}, "virtual")
    r = result([claim("a"), claim("c", paper=False)], st)
    write(r, tmp_path / "x")
    data = json.loads((tmp_path / "x" / "metrics.json").read_text())
    assert [c["key"] for c in data["claims"]] == ["a"]
    assert [c["key"] for c in data["own_checks"]] == ["c"]
    assert data["seeds"]["claims"]["a"]["holds_count"] == 2
    assert data["paper_claims_hold"] == "1/1"
    md, html = write_index([r], tmp_path)
    assert "| [An experiment](x/report.md) | 1/1 | 1/1 | 2 (virtual) |" in md.read_text()
    assert "own checks holding" in html.read_text()
