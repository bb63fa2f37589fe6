"""The comparison study on a tiny configuration, and its claims failing for broken variants.

The tiny study (two seeds, two tasks, three methods, short trials) checks the outputs and
the pipeline; the claims' thresholds are those of the full study (docs/comparison.md). The
broken variants are the study's own controllers with one thing deliberately wrong: VCAC with
transversal gains beyond what RK4 at 1 kHz can integrate (ωₙΔt = 4 > 2.8), and a tunnel whose
profile jumps by 5 N at its wall; each must make the claim about that property fail.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pyarrow.parquet as pq
import pytest

from rehabctl.experiments import REGISTRY, comparison, write
from rehabctl.experiments.comparison import aggregate, claims, grid, measures, methods
from rehabctl.experiments.comparison.config import ContactConfig, tiny_config

CFG = tiny_config(
    tasks=("ellipse", "contact"),
    methods=("tunnel", "penalty", "vcac-1"),
    contact=ContactConfig(stiffnesses=(1e4, 1e6), integrators=("zoh",), duration=2.5),
    ellipse_duration=3.0,
)


@pytest.fixture(scope="module")
def study():
    return comparison.run(CFG)


def test_registered_for_reproduce_all():
    assert REGISTRY["comparison"] is comparison
    assert comparison.n_trials(CFG) == len(grid.chunks(grid.trial_keys(CFG)))


def test_outputs(study, tmp_path):
    report = write(study, tmp_path)
    text = report.read_text()
    assert "Table II, quantitative" in text and "±" in text
    for m in CFG.methods:
        assert f"| {m} |" in text
    csv = (tmp_path / "table2.csv").read_text().splitlines()
    assert csv[0].startswith("method,") and len(csv) == 1 + len(CFG.methods)
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert data["experiment"] == "comparison"
    cells = data["metrics"]["cells"]
    assert cells["ellipse/vcac-1"]["seeds"] == [0, 1]
    assert "contact/penalty/zoh/K=1e+06" in cells
    for stem in ("trajectories_ellipse", "deviation_effort", "contact_stability"):
        assert (tmp_path / f"{stem}.png").stat().st_size > 10_000
    table = pq.read_table(tmp_path / "series" / "ellipse__tunnel.parquet")
    assert {"t", "theta_1", "deviation_m", "info_s"} <= set(table.column_names)


def test_vcac_holds_the_ellipse_and_the_penalty_deviates(study):
    cells = study.metrics["cells"]
    # γ = 1 after the start transient (5 cm off; (1 + ωₙt)e^{−ωₙt} · 5 cm at 1 s ≈ 2 mm)
    assert cells["ellipse/vcac-1"]["stats"]["deviation_rms_m"]["mean"] < 2e-3
    # the penalty spring yields to the operator: F/K with F ≈ 5 N, K = 250 N/m → ~2 cm
    assert cells["ellipse/penalty"]["stats"]["deviation_rms_m"]["mean"] > 5e-3


def test_sampled_penalty_wall_is_unstable_at_1e6_and_vcac_is_not(study):
    cells = study.metrics["cells"]
    assert cells["contact/penalty/zoh/K=1e+06"]["stats"]["unstable_fraction"]["mean"] == 1.0
    assert cells["contact/penalty/zoh/K=10000"]["stats"]["unstable_fraction"]["mean"] == 0.0
    for m in ("vcac-1", "vcac-1-K"):
        for K in ("10000", "1e+06"):
            assert cells[f"contact/{m}/zoh/K={K}"]["stats"]["unstable_fraction"]["mean"] == 0.0
    by_text = {c.text.split(" (")[0].split(":")[0]: c for c in study.claims}
    assert by_text["Stiff contact"].holds
    pred = measures.penalty_zoh_threshold(10.0, 15.0, 100.0, (300.0, 30.0), 1e-3)
    assert 1e4 < pred < 1e6  # the linear prediction lies between the measured stable/unstable K


def test_every_claim_names_its_source(study):
    assert len(study.claims) >= 4
    for c in study.claims:
        assert c.source and c.evidence


def test_trials_are_deterministic_and_use_common_random_numbers():
    task = methods.task("ellipse", CFG)
    a, b = task.data(7, CFG.dt), task.data(7, CFG.dt)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, task.data(8, CFG.dt))
    k = grid.TrialKey("ellipse", "penalty", 7)
    assert grid.run_trial(k, CFG)["metrics"] == grid.run_trial(k, CFG)["metrics"]


def test_parallel_grid_gives_the_serial_results():
    keys = [grid.TrialKey("ellipse", "penalty", s) for s in (3, 4)]
    jobs = [(f"seed-{k.seed}", grid.run_chunk, ([k], CFG, -1)) for k in keys]
    serial = grid.run_grid(jobs, workers=1)
    parallel = grid.run_grid(jobs, workers=2)
    for a, b in zip(serial, parallel, strict=True):
        for r in (a[0], b[0]):
            r.pop("describe", None)
            r.pop("timing", None)
        assert a == b


# ----------------------------------------------------------------------------- broken variants
def _contact_cells(cfg) -> dict:
    # both VCAC variants (default gains and K-matched): the claim is about both
    keys = [k for k in grid.trial_keys(cfg) if k.task == "contact" and k.method.startswith("vcac")]
    return aggregate.aggregate([grid.run_trial(k, cfg) for k in keys])


def test_stiff_contact_claim_fails_for_a_vcac_with_unintegrable_gains(monkeypatch):
    cfg = replace(CFG, tasks=("contact",), methods=("vcac-1",))
    good = claims.stiff_contact(_contact_cells(cfg), cfg)
    assert good.holds
    original = methods.build

    def broken(method, task, cfg_, integrator="rk4"):
        ctrl = original(method, task, cfg_, integrator)
        if method == "vcac-1":
            w = 4000.0  # ωₙΔt = 4: beyond RK4's (2.8) and ZOH's stability bounds at 1 kHz
            ctrl.controller.gains = (w * w, 2.0 * w)
        return ctrl

    monkeypatch.setattr(methods, "build", broken)
    monkeypatch.setattr(methods, "_LOOPS", {})
    bad_cells = _contact_cells(cfg)
    bad = claims.stiff_contact(bad_cells, cfg)
    assert not bad.holds and bad.evaluated and bad.figure > 0
    assert "unstable" in bad.evidence and "Fails" in bad.evidence
    # a sweep without the K-matched variant cannot decide the claim: not evaluated, not passed
    only = {k: v for k, v in bad_cells.items() if "/vcac-1-K/" not in k}
    c = claims.stiff_contact(only, cfg)
    assert not c.holds and "vcac-1-K" in c.why_not


def test_tunnel_continuity_claim_fails_for_a_jump_profile(monkeypatch):
    from rehabctl.control.baselines import TunnelFixture

    # 8 s: the hand, started 5 cm off the ellipse, reaches the tube and crosses its wall
    cfg = replace(CFG, tasks=("ellipse",), methods=("tunnel",), seeds=(0,), ellipse_duration=8.0)
    key = grid.TrialKey("ellipse", "tunnel", 0)

    def cells():
        r = grid.run_trial(key, cfg)
        return aggregate.aggregate([r])

    assert claims.tunnel_continuity(cells()).holds

    def jump(self, d, p):  # 5 N more outside the tube: a discontinuous profile
        import casadi as ca

        return TunnelFixture.profile(self, d, p) + ca.if_else(d > p["radius"], 5.0, 0.0)

    class JumpTunnel(TunnelFixture):
        profile = jump

    original = methods.build

    def broken(method, task, cfg_, integrator="rk4"):
        c = original(method, task, cfg_, integrator)
        if method != "tunnel":
            return c
        return JumpTunnel(c.dynamics, c.path, c.radius, c.stiffness, c.damping, samples=c.samples)

    monkeypatch.setattr(methods, "build", broken)
    monkeypatch.setattr(methods, "_LOOPS", {})
    bad = claims.tunnel_continuity(cells())
    assert not bad.holds


def test_computation_claim_compares_median_and_p99_not_the_worst_tick():
    cells = {}
    fast = {"c_median_ns": 150.0, "c_p99_ns": 180.0, "c_worst_ns": 200.0, "instructions": 700}
    slow = {"c_median_ns": 2000.0, "c_p99_ns": 2300.0, "c_worst_ns": 2600.0, "instructions": 900}
    ok = claims.computation(cells, {"ellipse/vcac-1": fast, "ellipse/nearest-point": slow})
    assert ok.holds and ok.figure == pytest.approx(180.0 / 2300.0)
    bad = claims.computation(cells, {"ellipse/vcac-1": slow, "ellipse/nearest-point": fast})
    assert not bad.holds and bad.evaluated and "Fails" in bad.evidence
    # one cold-cache tick does not decide it: a faster median and p99 with a slower worst
    # tick holds, and the worst tick is still reported
    cold = {"c_median_ns": 100.0, "c_p99_ns": 120.0, "c_worst_ns": 3000.0}
    c = claims.computation(cells, {"ellipse/vcac-1": cold, "ellipse/tunnel": slow})
    assert c.holds and "worst tick 3000 vs 2600" in c.evidence
    # a slower tail (p99) fails, whatever the median
    tail = {"c_median_ns": 100.0, "c_p99_ns": 2400.0, "c_worst_ns": 2500.0}
    c = claims.computation(cells, {"ellipse/vcac-1": tail, "ellipse/tunnel": slow})
    assert not c.holds and c.figure == pytest.approx(2400.0 / 2300.0)
    # without C timing (instruction counts only) the claim is not evaluated, never dropped
    counts = {"c_median_ns": None, "c_p99_ns": None, "c_worst_ns": None, "instructions": 700}
    c = claims.computation(cells, {"ellipse/vcac-1": counts, "ellipse/tunnel": counts})
    assert not c.holds and "no C timing" in c.why_not and "instructions VCAC 700" in c.evidence
    assert "no VCAC" in claims.computation(cells, {}).why_not


def _cell(**stats) -> dict:
    return {"stats": {m: {"mean": v, "sd": 0.0, "min": v, "max": v} for m, v in stats.items()}}


def test_generalizability_fails_when_one_task_has_no_number():
    """A task whose metric is NaN is not dropped: the claim is not evaluated (not holding) and
    names the task; with every task finite the worst one decides."""
    cfg = tiny_config(tasks=("ellipse", "bimanual"))
    good = {
        "ellipse/vcac-1": _cell(deviation_max_m=2e-4),
        "bimanual/vcac-1": _cell(deviation_free_max_m=5e-4),
    }
    ok = claims.generalizability(good, cfg, ["ellipse", "bimanual"])
    assert ok.holds and ok.figure == 5e-4 and ok.unit == "m"
    nan = {**good, "bimanual/vcac-1": _cell(deviation_free_max_m=float("nan"))}
    bad = claims.generalizability(nan, cfg, ["ellipse", "bimanual"])
    assert not bad.holds and not bad.evaluated and "bimanual" in bad.why_not
    missing = {"ellipse/vcac-1": good["ellipse/vcac-1"]}  # the bimanual cell did not run
    assert "bimanual" in claims.generalizability(missing, cfg, ["ellipse", "bimanual"]).why_not
    over = {**good, "bimanual/vcac-1": _cell(deviation_free_max_m=3e-3)}
    bad = claims.generalizability(over, cfg, ["ellipse", "bimanual"])
    assert bad.evaluated and not bad.holds and "Fails on bimanual" in bad.evidence
    assert not claims.generalizability({}, cfg, []).holds


def test_a_failing_switching_claim_says_why():
    cells = {
        "ellipse/vcac-1": _cell(regime_changes=0.0),
        "bimanual/vcac-1": _cell(
            regime_changes=6.0,
            regime_changes_masked_rows=4.0,
            regime_changes_saturated=2.0,
            bound_ticks=350.0,
        ),
    }
    c = claims.switching(cells, ["ellipse", "bimanual"])
    assert not c.holds and c.figure == 6.0
    assert "Fails: VCAC changes regime on bimanual" in c.evidence
    assert "rows of h masked (eq. 26–27: a virtual joint bound reached) ×4" in c.evidence
    assert "the force bound ‖u − τ‖ reached ×2" in c.evidence
    assert "350 ticks at a virtual bound" in c.evidence
    cells["bimanual/vcac-1"] = _cell(regime_changes=0.0)
    assert claims.switching(cells, ["ellipse", "bimanual"]).holds


def test_every_declared_claim_is_reported_and_evaluated_per_seed(study, tmp_path):
    from rehabctl.experiments import write_index

    keys = [c.key for c in claims.claim_specs(CFG)]
    assert [c.key for c in study.claims] == keys  # M fixed: 9 claims, whatever the tasks
    by = {c.key: c for c in study.claims}
    # the tiny study has no transparency probe, no figure-eight and no C timing
    assert "not in the configuration" in by["transparency"].why_not
    assert "figure-eight" in by["crossing"].why_not
    assert "no C timing" in by["computation"].why_not
    # every other claim on each seed alone: both seeds, the figure's spread reported
    assert set(study.seed_study) == set(keys) - {"computation"}
    st = study.seed_study["stiff_contact"]
    assert st.seeds == (0, 1) and st.k == 2 and st.figures == (0.0, 0.0)
    assert study.seed_study["transparency"].not_evaluated == 2
    md, _ = write_index([study], tmp_path)
    row = next(line for line in md.read_text().splitlines() if "(comparison/report.md)" in line)
    assert "2 (each seed alone); 1 (computation)" in row


def test_stability_limit_reads_the_sweep():
    def cell(K, frac):
        return {
            "key": {"task": "contact", "method": "m", "integrator": "zoh", "stiffness": K},
            "stats": {"unstable_fraction": {"mean": frac}},
        }

    cells = {str(K): cell(K, f) for K, f in ((1e4, 0.0), (1e5, 0.0), (1e6, 0.5))}
    lim = aggregate.stability_limit(cells, "m", "zoh")
    assert lim["largest_stable_N_per_m"] == 1e5 and lim["first_unstable_N_per_m"] == 1e6
    cells["1e4"] = cell(1e3, 0.5)
    lim = aggregate.stability_limit(cells, "m", "zoh")
    assert lim["largest_stable_N_per_m"] is None and lim["first_unstable_N_per_m"] == 1e3


def test_curve_distance_is_the_exact_distance_to_the_ellipse():
    """The polyline distance (5000 points, nearest vertex + its two segments) against the
    closest point from the ellipse's own 2-D equation (scipy on the angle): 1e-7 m [~4e-8]
    (chord error κΔs²/8 ≤ 1e-7 m with κ ≤ 8.9 /m, Δs ≈ 0.22 mm)."""
    from scipy.optimize import minimize_scalar

    from rehabctl.experiments.comparison import tasks as T

    geo = T.make_task("ellipse", CFG).geometry
    rng = np.random.default_rng(3)
    x = np.column_stack(
        [rng.uniform(-0.25, 0.25, 40), rng.uniform(-0.7, -0.2, 40), rng.uniform(-0.02, 0.02, 40)]
    )
    (cx, cy), (a, b) = T.ELLIPSE_CENTER, T.ELLIPSE_AXES

    def exact(p):
        ang = np.arctan2((p[1] - cy) / b, (p[0] - cx) / a)

        def d2(t):
            return (cx + a * np.cos(t) - p[0]) ** 2 + (cy + b * np.sin(t) - p[1]) ** 2 + p[2] ** 2

        best = min(
            (
                minimize_scalar(
                    d2, bounds=(c - 0.6, c + 0.6), method="bounded", options={"xatol": 1e-12}
                )
                for c in (ang, ang + np.pi / 2, ang - np.pi / 2)
            ),
            key=lambda r: r.fun,
        )
        return np.sqrt(best.fun)

    np.testing.assert_allclose(geo.deviation(x), [exact(p) for p in x], atol=1e-7)
