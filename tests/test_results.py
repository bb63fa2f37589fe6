"""The results pattern: claim sources, paper claims apart from own checks, claims over seeds."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rehabctl.experiments.results import (
    NOT_PRODUCED,
    Claim,
    ClaimSpec,
    ExperimentResult,
    Source,
    markdown_section,
    over_seeds,
    settle,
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
    # the own check c has no seed study: it counts one seed, named
    assert "| [An experiment](x/report.md) | 1/1 | 1/1 | 2 (virtual); 1 (c) |" in md.read_text()
    assert "own checks holding" in html.read_text()


PAPER = Source.paper("000", "§IV-A, Fig. 4")
SPECS = (
    ClaimSpec("a", PAPER, "claim a", "m", "≤ 2 m"),
    ClaimSpec("b", PAPER, "claim b"),
    ClaimSpec("c", Source.own("a check"), "check c"),
)


def test_a_claim_not_evaluated_never_holds_and_says_why():
    c = Claim.not_evaluated("a", "claim a", PAPER, "no γ = 1 trial", "m", "≤ 2 m")
    assert not c.holds and not c.evaluated and c.figure is None
    assert c.status == "not evaluated (no γ = 1 trial)"
    d = c.as_dict()
    assert d["evaluated"] is False and d["not_evaluated_why"] == "no γ = 1 trial"
    assert d["holds"] is False and d["criterion"] == "≤ 2 m"
    with pytest.raises(ValueError, match="why"):
        Claim.not_evaluated("a", "claim a", PAPER, "")
    # a reason given to an otherwise holding claim overrides holds
    assert not Claim("a", "t", True, "e", PAPER, 1.0, why_not="no data").holds


def test_a_nan_figure_fails_whatever_holds_says():
    c = Claim("a", "t", True, "e", PAPER, float("nan"))
    assert not c.holds and c.figure is None and c.why_not == "its figure is NaN"
    assert Claim("a", "t", True, "e", PAPER, float("inf")).holds  # ∞ is a number, not NaN
    assert claim(figure=0.0).evaluated and claim(figure=0.0).status == "holds"
    assert claim(holds=False).status == "fails"


def test_settle_keeps_every_declared_claim_in_order():
    got = settle(SPECS, [claim("c", paper=False), claim("a")])
    assert [c.key for c in got] == ["a", "b", "c"]
    assert got[0].holds and got[2].holds
    b = got[1]
    assert not b.holds and b.why_not == NOT_PRODUCED and b.text == "claim b"
    with pytest.raises(ValueError, match="'z' is not declared"):
        settle(SPECS, [claim("z")])
    with pytest.raises(ValueError, match="twice"):
        settle(SPECS, [claim("a"), claim("a")])
    with pytest.raises(ValueError, match="source kind"):
        settle(SPECS, [claim("a", paper=False)])
    with pytest.raises(ValueError, match="twice"):
        settle((*SPECS, SPECS[0]), [])


def test_a_declared_claim_not_evaluated_counts_in_m_and_is_reported(tmp_path):
    """M never shrinks: claim b is declared, not evaluated, and counts as not holding."""
    r = ExperimentResult("x", "An experiment", "What ran.", {}, {}, [claim("a")], declared=SPECS)
    assert r.paper_claims_holding == (1, 2)
    assert [c.key for c in r.not_evaluated] == ["b", "c"]
    assert not r.all_hold
    write(r, tmp_path / "x")
    data = json.loads((tmp_path / "x" / "metrics.json").read_text())
    assert data["paper_claims_hold"] == "1/2" and data["all_paper_claims_hold"] is False
    assert data["not_evaluated"] == {"b": NOT_PRODUCED, "c": NOT_PRODUCED}
    b = data["claims"][1]
    assert b["key"] == "b" and b["evaluated"] is False and b["holds"] is False
    md = (tmp_path / "x" / "report.md").read_text()
    assert "# Claims of the papers (1/2 hold; 1 not evaluated)" in md
    assert f"| **not evaluated ({NOT_PRODUCED})** |" in md
    md_index, html_index = write_index([r], tmp_path)
    assert "| 1/2, 1 not evaluated | 0/1, 1 not evaluated |" in md_index.read_text()
    assert f"not evaluated ({NOT_PRODUCED})" in html_index.read_text()


def test_the_command_line_names_the_claims_not_evaluated():
    """The line ``reproduce`` prints per experiment: N/M, the own checks, and how many claims
    were not evaluated (they fail; the count says why M is not reached)."""
    from rehabctl.cli import _claims_line

    partial = ExperimentResult("x", "An experiment", "", {}, {}, [claim("a")], declared=SPECS)
    assert _claims_line(partial) == (
        "[red]x: 1/2 paper claims hold[/], 0/1 own checks [red](2 not evaluated)[/]"
    )
    whole = result([claim("a"), claim("c", paper=False)])
    assert _claims_line(whole) == "[green]x: 1/1 paper claims hold[/], 1/1 own checks"


def test_a_seed_without_the_claim_or_not_evaluated_there_is_counted():
    per = {
        0: [claim("a", figure=1.0)],
        1: [Claim.not_evaluated("a", "claim a", PAPER, "no data")],
        2: [],
    }
    a = over_seeds(per, "virtual", ["a"])["a"]
    assert (a.k, a.n, a.not_evaluated) == (1, 3, 2)
    assert a.as_dict()["not_evaluated"] == 2 and a.median == 1.0
