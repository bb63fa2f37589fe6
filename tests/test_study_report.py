"""A whole study end to end: paper 002's preset with 10 virtual participants simulated in
parallel (two workers), then its report — figures, tables and CSV checked against each other
and recomputed from the exported CSV with SciPy."""

from __future__ import annotations

import csv

import matplotlib.image as mpimg
import numpy as np
import pytest
from scipy import stats
from typer.testing import CliRunner

from rehabctl.cli import app
from rehabctl.study.protocol import load

runner = CliRunner()


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("study")
    url = f"sqlite:///{tmp / 'study.db'}"
    assert runner.invoke(app, ["db", "init", url]).exit_code == 0
    r = runner.invoke(
        app,
        ["study", "simulate", "paper002", "--participants", "10", "--workers", "2", "--db", url],
    )
    assert r.exit_code == 0, r.stderr
    assert "10 virtual participants run, 0 already complete" in r.stdout
    again = runner.invoke(app, ["study", "simulate", "paper002", "--participants", "10",
                                "--workers", "2", "--db", url])  # fmt: skip
    assert (
        again.exit_code == 0 and "0 virtual participants run, 10 already complete" in again.stdout
    )
    out = tmp / "report"
    r = runner.invoke(app, ["study", "report", "paper002", "--out", out, "--db", url])
    assert r.exit_code == 0, r.stderr
    return out


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_the_report_folder_has_every_file_and_says_the_participants_are_virtual(report):
    for name in ("report.md", "index.html", "questionnaire.png", "objective.png",
                 "answers.csv", "repetitions.csv", "participant_conditions.csv",
                 "summary.csv", "tests.csv", "summary.json"):  # fmt: skip
        assert (report / name).is_file(), name
    md = (report / "report.md").read_text()
    assert "**Virtual participants.**" in md and "not data about people" in md
    assert (
        "questionnaire `paper002` (4 items — Physical Demand, Performance, Effort, "
        "Frustration — on a 1–6 scale). 10 participants enrolled, 10 complete." in md
    )
    assert "1, 2, 3, 4, 5, 6" not in md and "docs/" not in md
    assert "| Physical Demand |" in md and "Friedman" in md and "Holm" in md
    html = (report / "index.html").read_text()
    assert "<table>" in html and "questionnaire.png" in html and "http" not in html
    img = mpimg.imread(report / "questionnaire.png")
    assert img.shape[0] > 500 and img.shape[1] > 700  # four readable panels
    assert len(_rows(report / "answers.csv")) == 10 * 6 * 4
    reps = _rows(report / "repetitions.csv")
    assert len(reps) == 10 * 6 * 3
    assert {r["condition"] for r in reps} == {f"C{i}" for i in range(1, 7)}


def test_summaries_and_tests_agree_with_the_exported_values(report):
    values = _rows(report / "participant_conditions.csv")
    conds = [c.id for c in load("paper002").conditions]
    summary = {(r["variable"], r["condition"]): r for r in _rows(report / "summary.csv")}
    tests = {(r["variable"], r["pair"]): r for r in _rows(report / "tests.csv")}
    for var in ("physical_demand", "performance", "effort", "frustration", "rms_deviation_m"):
        mat = np.array(
            [[float(next(v[var] for v in values if v["participant"] == p and v["condition"] == c))
              for c in conds] for p in sorted({v["participant"] for v in values})]
        )  # fmt: skip
        assert mat.shape == (10, 6)
        for j, c in enumerate(conds):
            s = summary[(var, c)]
            assert float(s["median"]) == pytest.approx(np.median(mat[:, j]), rel=1e-12)
            assert float(s["iqr"]) == pytest.approx(
                np.subtract(*np.percentile(mat[:, j], [75, 25])), rel=1e-12, abs=1e-15
            )
        f = stats.friedmanchisquare(*mat.T)
        assert float(tests[(var, "all")]["p"]) == pytest.approx(f.pvalue, rel=1e-9)
        w = stats.wilcoxon(mat[:, 2], mat[:, 0])
        assert float(tests[(var, "C1-C3")]["p"]) == pytest.approx(w.pvalue, rel=1e-9)
        assert float(tests[(var, "C1-C3")]["p_holm"]) >= float(tests[(var, "C1-C3")]["p"])


def test_higher_stiffness_gives_less_deviation_in_every_channel(report):
    """Paper 002 §V (Fig. 9): "as χ increases, the precision of the execution improves" —
    here the participants' medians over their repetitions, for both channel widths."""
    s = {(r["variable"], r["condition"]): float(r["median"]) for r in _rows(report / "summary.csv")}
    dev = [s[("rms_deviation_m", f"C{i}")] for i in range(1, 7)]
    assert dev[0] > dev[1] > dev[2] and dev[3] > dev[4] > dev[5]
