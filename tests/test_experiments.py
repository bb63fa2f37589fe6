"""Reproductions on short runs: the claims machinery, outputs and the CLI."""

from __future__ import annotations

import json
from dataclasses import replace

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from rehabctl.cli import app
from rehabctl.errors import ParameterError
from rehabctl.experiments import REGISTRY, vcac_ellipse, write, write_index
from rehabctl.experiments.seeds import run_seeds


def short_ellipse(**kw):
    return replace(
        vcac_ellipse.EllipseConfig(), **{"duration": 8.0, "seeds": 3, "workers": 1, **kw}
    )


ELLIPSE_TICKS: list[str] = []


@pytest.fixture(scope="module")
def ellipse_result():
    return vcac_ellipse.run(short_ellipse(), ELLIPSE_TICKS.append)


def test_progress_ticks_once_for_the_trials_and_once_per_other_seed(ellipse_result):
    assert ELLIPSE_TICKS == ["γ ∈ [0.0, 0.3, 0.7, 1.0]", "seed 1", "seed 2"]
    assert len(ELLIPSE_TICKS) == vcac_ellipse.n_trials(short_ellipse())  # the bar's total


def test_ellipse_claims_hold_on_a_short_run(ellipse_result, tmp_path):
    res = ellipse_result
    bad = [c for c in res.claims if not c.holds]
    assert not bad, bad
    per = res.metrics["per_gamma"]
    assert per["1"]["max_distance_converged_m"] < 1e-6
    assert per["0"]["max_correction_gamma0_N"] == 0.0
    report = write(res, tmp_path / res.name)
    assert report.exists()
    data = json.loads((tmp_path / res.name / "metrics.json").read_text())
    assert data["all_paper_claims_hold"] is True and data["paper_claims_hold"] == "5/5"
    assert data["not_evaluated"] == {} and all(c["evaluated"] for c in data["claims"])
    assert [c["key"] for c in data["own_checks"]] == ["gamma0_u_equals_tau"]
    assert all(c["source"]["kind"] == "paper" for c in data["claims"])
    assert data["claims"][0]["source"] == {
        "kind": "paper",
        "paper": "000",
        "where": "§IV-A, Fig. 4 (right)",
    }
    assert data["seeds"]["claims"]["gamma1_on_constraint"]["n"] == 3
    assert data["parameters"]["operator_model"]["stiffness_N_per_m"] == 300.0
    table = pq.read_table(tmp_path / res.name / "series" / "gamma_0.7.parquet")
    assert table.num_rows == 8000 and "h_1" in table.column_names
    assert (tmp_path / res.name / "fig5_trajectories.png").stat().st_size > 10_000
    md = report.read_text()
    assert "## Claims of the papers (5/5 hold)" in md and "## Own checks" in md
    assert "| 3/3 (virtual) |" in md
    _md, html = write_index([res], tmp_path)
    text = html.read_text()
    assert "vcac-ellipse/fig4_transversal.png" in text and "Own checks" in text


def test_every_experiment_declares_its_claims_up_front():
    """Each registered experiment has a fixed list of claim keys (per mode): its result is
    settled against it, so a claim it cannot evaluate is reported, never left out."""
    from rehabctl.experiments import cobot_fixture, cobot_placement, vcac_bimanual_exo
    from rehabctl.experiments import vcac_ellipse_robot as vr
    from rehabctl.experiments.comparison import claims as cc

    declared = {
        "vcac-ellipse": (vcac_ellipse.CLAIMS, vr.CLAIMS_ROBOT),
        "vcac-bimanual": (vcac_bimanual_exo.vcac_bimanual.CLAIMS, vcac_bimanual_exo.CLAIMS_EXO),
        "cobot-fixture": (cobot_fixture.CLAIMS,),
        "cobot-placement": (cobot_placement.CLAIMS,),
        "comparison": (
            cc.claim_specs(replace(cc.ComparisonConfig(), robot=False)),
            cc.claim_specs(replace(cc.ComparisonConfig(), robot=True)),
        ),
    }
    assert set(declared) == set(REGISTRY)
    counts = {n: [sum(s.source.is_paper for s in d) for d in ds] for n, ds in declared.items()}
    assert counts == {
        "vcac-ellipse": [5, 6],
        "vcac-bimanual": [4, 4],
        "cobot-fixture": [6],
        "cobot-placement": [1],
        "comparison": [6, 8],
    }
    for ds in declared.values():
        for d in ds:
            assert len({s.key for s in d}) == len(d)


def test_a_claim_without_its_trial_is_not_evaluated_and_m_stays(tmp_path):
    """Without a γ = 1 trial the two γ = 1 claims cannot be evaluated: they are reported as
    'not evaluated (no γ = 1 trial)' and count as not holding (4 of 5 hold, not 4 of 4); the
    γ = 1 claim is also not evaluated when the trial ends before t = 5 s, where it starts."""
    cfg = short_ellipse(duration=3.0, gammas=(0.0, 0.3, 0.7), seeds=1)
    res = vcac_ellipse.run(cfg)
    by = {c.key: c for c in res.claims}
    assert [c.key for c in res.claims] == [s.key for s in vcac_ellipse.CLAIMS]
    c = by["gamma1_on_constraint"]
    assert not c.holds and c.why_not == "no γ = 1 trial"
    assert res.paper_claims_holding[1] == 5
    write(res, tmp_path / "e")
    data = json.loads((tmp_path / "e" / "metrics.json").read_text())
    assert data["not_evaluated"]["gamma1_on_constraint"] == "no γ = 1 trial"
    assert data["paper_claims_hold"].endswith("/5") and not data["all_paper_claims_hold"]
    assert "**not evaluated (no γ = 1 trial)**" in (tmp_path / "e" / "report.md").read_text()
    short = vcac_ellipse.claims(
        vcac_ellipse.analyse(cfg, vcac_ellipse.virtual_trials(replace(cfg, gammas=(1.0,)))),
        replace(cfg, gammas=(1.0,)),
    )
    c = {x.key: x for x in short}["gamma1_on_constraint"]
    assert not c.holds and "ends before t = 5 s" in c.why_not
    # one γ: no order to test
    assert "an order needs two" in {x.key: x for x in short}["deviation_decreases"].why_not


def test_seed_study_reuses_the_main_seed_and_evaluates_the_others(ellipse_result):
    st = ellipse_result.seed_study
    assert set(st) == {c.key for c in ellipse_result.claims}
    for key, s in st.items():
        assert s.seeds == (0, 1, 2) and s.k == 3, key
    main = {c.key: c.figure for c in ellipse_result.claims}
    assert st["deviation_decreases"].figures[0] == main["deviation_decreases"]
    # different noise: seed 1's figure is not seed 0's
    assert st["deviation_decreases"].figures[1] != st["deviation_decreases"].figures[0]


def test_seeds_in_worker_processes_equal_seeds_in_process():
    cfg = short_ellipse(duration=3.0, gammas=(0.0, 1.0))
    here = run_seeds(vcac_ellipse.seed_claims, cfg, [4, 5], workers=1)
    pool = run_seeds(vcac_ellipse.seed_claims, cfg, [4, 5], workers=2)
    for s in (4, 5):
        assert [c.figure for c in here[s]] == [c.figure for c in pool[s]]


def test_virtual_modules_refuse_the_robot_mode():
    with pytest.raises(ParameterError, match="vcac_ellipse_robot"):
        vcac_ellipse.run(short_ellipse(robot=True))
    assert REGISTRY["vcac-ellipse"].__name__.endswith("vcac_ellipse_robot")


def test_cli_reproduce_list_and_unknown():
    r = CliRunner().invoke(app, ["reproduce", "list"])
    assert r.exit_code == 0 and "vcac-ellipse" in r.output
    r = CliRunner().invoke(app, ["reproduce", "nope"])
    assert r.exit_code != 0
