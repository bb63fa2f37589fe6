"""Reproductions on short runs: the claims machinery, outputs and the CLI."""

from __future__ import annotations

import json
from dataclasses import replace

import pyarrow.parquet as pq
from typer.testing import CliRunner

from rehabctl.cli import app
from rehabctl.experiments import vcac_ellipse, write, write_index


def short_ellipse():
    return replace(vcac_ellipse.EllipseConfig(), duration=8.0)


def test_ellipse_claims_hold_on_a_short_run(tmp_path):
    res = vcac_ellipse.run(short_ellipse())
    bad = [c for c in res.claims if not c.holds]
    assert not bad, bad
    per = res.metrics["per_gamma"]
    assert per["1"]["max_abs_h_converged"] < 1e-6
    assert per["0"]["mean_restoring_force_N"] == 0.0
    report = write(res, tmp_path / res.name)
    assert report.exists()
    data = json.loads((tmp_path / res.name / "metrics.json").read_text())
    assert data["all_claims_hold"] is True
    assert data["parameters"]["operator_model"]["stiffness_N_per_m"] == 300.0
    table = pq.read_table(tmp_path / res.name / "series" / "gamma_0.7.parquet")
    assert table.num_rows == 8000 and "h_1" in table.column_names
    assert (tmp_path / res.name / "fig5_trajectories.png").stat().st_size > 10_000
    _md, html = write_index([res], tmp_path)
    assert "vcac-ellipse/fig4_transversal.png" in html.read_text()


def test_claims_can_fail():
    """The checks are real: a run where γ does not order the deviation fails that claim."""
    cfg = replace(short_ellipse(), gammas=(0.7, 0.3))
    res = vcac_ellipse.run(cfg)
    by_text = {c.text.split(" ")[0] + c.text.split(" ")[1]: c for c in res.claims}
    assert not by_text["RMSdeviation"].holds


def test_cli_reproduce_list_and_unknown():
    r = CliRunner().invoke(app, ["reproduce", "list"])
    assert r.exit_code == 0 and "vcac-ellipse" in r.output
    r = CliRunner().invoke(app, ["reproduce", "nope"])
    assert r.exit_code != 0
