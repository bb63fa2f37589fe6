"""Every paper claim of the reproductions can fail: on short trials, a deliberately broken
controller (the printed sign of g, γ ignored, a restoring field scaled by γ, Moore–Penrose where
the dynamic inverse is claimed, no barrier, χ ignored, the proxy's m and b ignored, no assist,
negative damping, orientation ignored) makes the claim's criterion false, while the correct
controller passes it on the same trials. The claims are evaluated by the experiments' own
evaluation functions on the trial data (they are apart from running the trials).

The broken controllers live here, in the tests: subclasses that change one term of the law.
They use the interpreted kernel backend where a compiled kernel would cost more than the run.
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from rehabctl.control import GuidingFixture, VirtualConstraintController
from rehabctl.dynamics import MassDamper
from rehabctl.dynamics.models import DynamicsTerms
from rehabctl.errors import NumericalError
from rehabctl.experiments import cobot_fixture as cf
from rehabctl.experiments import cobot_placement as cp
from rehabctl.experiments import vcac_bimanual as vb
from rehabctl.experiments import vcac_ellipse as ve
from rehabctl.experiments import vcac_ellipse_robot as vr
from rehabctl.sim.bimanual import ObjectTask


# ----------------------------------------------------------------------------- broken laws
class _PrintedG(DynamicsTerms):
    """Terms whose M⁻¹ carries the paper's printed sign (g = [0; −M⁻¹]) for the law, while the
    virtual dynamics still integrate M θ̈ + C + G = u."""

    def acceleration(self, u):
        return ca.mtimes(-self.Minv, u - self.bias)


class PrintedSignOfG(MassDamper):
    """A mass–damper whose law sees A = −J M⁻¹ (eq. 4 as printed)."""

    def terms(self, theta, dtheta, p):
        t = super().terms(theta, dtheta, p)
        return _PrintedG(t.M, -t.Minv, t.bias)


class GammaIgnored(VirtualConstraintController):
    """Eq. (12) with γ fixed at ``FIXED`` (1) whatever the strength asked for."""

    FIXED = 1.0

    def _terms(self, s, theta, dtheta, tau, rules=True):
        return super()._terms(replace(s, gamma=ca.SX(self.FIXED)), theta, dtheta, tau, rules)


class ConstraintOff(GammaIgnored):
    """Eq. (12) with γ fixed at 0: the constraint never engages."""

    FIXED = 0.0


class RestoringScaledByGamma(VirtualConstraintController):
    """Eq. (12) with γ·A#(v − L_f²h) instead of sgn(γ)·A#(v − L_f²h)."""

    def _terms(self, s, theta, dtheta, tau, rules=True):
        t = super()._terms(s, theta, dtheta, tau, rules)
        t["u"] = t["u"] - (1.0 - s.gamma) * t["restoring"]
        t["restoring"] = s.gamma * t["restoring"]
        return t


class MoorePenroseClaimingDynamic(VirtualConstraintController):
    """Builds the Moore–Penrose law but reports inverse = "dynamic"."""

    def __init__(self, *args, **kwargs):
        kwargs["inverse"] = "moore-penrose"
        super().__init__(*args, **kwargs)
        self.inverse = "dynamic"


def rebuild(ctrl, cls=VirtualConstraintController, dynamics=None, **kw):
    """The same controller (dynamics, constraint, gains, limits) as class ``cls``."""
    options = {
        "inverse": ctrl.inverse,
        "integrator": ctrl.integrator,
        "max_correction": float(ctrl.params[ctrl.param_slices["limits"]][1]),
        "backend": "interpreted",
        **kw,
    }
    new = cls(dynamics or ctrl.dynamics, ctrl.constraint, ctrl.gains, 0.0, **options)
    new.set_constraint_params(ctrl.constraint_params)
    return new


def printed_g(dyn: MassDamper) -> PrintedSignOfG:
    n = dyn.n
    return PrintedSignOfG(dyn.params[:n], dyn.params[n : 2 * n], bounds=dyn.bounds)


def by_key(claims):
    return {c.key: c for c in claims}


# ----------------------------------------------------------------------------- ellipse
ELLIPSE = replace(ve.EllipseConfig(), duration=8.0, seeds=1)


@pytest.fixture(scope="module")
def ellipse_metrics():
    return ve.evaluate(ELLIPSE, ve.virtual_trials(ELLIPSE))[0]


@pytest.fixture(scope="module")
def ellipse_ok(ellipse_metrics):
    return by_key(ve.claims(ellipse_metrics, ELLIPSE))


def _ellipse_with(ctrl) -> dict:
    return by_key(ve.evaluate(ELLIPSE, ve.virtual_trials(ELLIPSE, ctrl))[1])


def test_ellipse_paper_claims_hold_with_the_correct_law(ellipse_ok):
    paper = [c for c in ellipse_ok.values() if c.source.is_paper]
    assert len(paper) == 5 and all(c.holds for c in paper), paper


def test_ellipse_claims_fail_with_the_printed_sign_of_g(ellipse_ok):
    ctrl = ve.build_controller(ELLIPSE)
    bad = _ellipse_with(rebuild(ctrl, dynamics=printed_g(ctrl.dynamics)))
    # A = −JM⁻¹ turns the restoring field into a repelling one: γ = 1 leaves Ω
    assert not bad["gamma1_on_constraint"].holds
    assert bad["gamma1_on_constraint"].figure > 1e3 * ellipse_ok["gamma1_on_constraint"].figure
    assert not bad["deviation_decreases"].holds


def test_ellipse_claims_fail_when_gamma_is_ignored():
    bad = _ellipse_with(rebuild(ve.build_controller(ELLIPSE), GammaIgnored))
    for key in ("deviation_decreases", "operator_force_grows", "gamma0_follows_target"):
        assert not bad[key].holds, key


def test_restoring_claim_fails_when_the_field_scales_with_gamma(ellipse_ok):
    bad = _ellipse_with(rebuild(ve.build_controller(ELLIPSE), RestoringScaledByGamma))
    c = bad["restoring_state_function"]
    assert not c.holds
    assert c.figure == pytest.approx(0.3 / 0.7, rel=0.15)  # the γ ratio, at equal state
    assert ellipse_ok["restoring_state_function"].holds


def test_robot_grip_point_claim_fails_without_the_constraint():
    cfg = replace(ELLIPSE, gammas=(1.0,), duration=6.0, robot=True)
    ok_traces, ok_logs, _ = vr.robot_trials(cfg)
    ok = by_key(vr.robot_evaluate(cfg, ok_traces, ok_logs)[1])["robot_on_constraint"]
    assert ok.holds and ok.figure < 5e-3
    traces, logs, _ = vr.robot_trials(cfg, rebuild(ve.build_controller(cfg), ConstraintOff))
    bad = by_key(vr.robot_evaluate(cfg, traces, logs)[1])["robot_on_constraint"]
    assert not bad.holds and bad.figure > 10 * ok.figure


# ----------------------------------------------------------------------------- bimanual
def short_bimanual() -> vb.BimanualConfig:
    # the tray's pitch peaks 2.5 s after the grasp: one wrist-limit contact inside the window
    task = replace(ObjectTask(), t_grasp=2.0, t_release=6.5)
    return replace(
        vb.BimanualConfig(), duration=9.0, t_on=2.0, t_off=6.5, task=task, seeds=1, workers=1
    )


def _bimanual_metrics(make) -> dict:
    cfg = short_bimanual()
    robot, con, ctrl, op = vb.build(cfg)
    ctrl = make(ctrl)
    mp = vb.build(replace(cfg, inverse="moore-penrose"))[2]
    tr, _, other = vb.run_virtual(cfg, robot, ctrl, con, op, inverse_ctrl=mp)
    return vb.evaluate(cfg, robot, ctrl, tr, other, mp, op)[0]


def _bimanual_with(make) -> dict:
    return by_key(vb.claims(short_bimanual(), _bimanual_metrics(make)))


@pytest.fixture(scope="module")
def bimanual_metrics():
    return _bimanual_metrics(lambda c: c)


@pytest.fixture(scope="module")
def bimanual_ok(bimanual_metrics):
    return by_key(vb.claims(short_bimanual(), bimanual_metrics))


def test_bimanual_claims_hold_with_the_correct_law(bimanual_ok):
    assert all(c.holds for c in bimanual_ok.values()), list(bimanual_ok.values())


def test_bimanual_claims_fail_with_the_printed_sign_of_g():
    """A = −JM⁻¹ repels the hands from the snapshot pose: either the trial runs and the three
    γ = 1 claims fail, or the state leaves the chart's domain and the loop stops with a typed
    error (never a silent NaN)."""
    try:
        bad = _bimanual_with(lambda c: rebuild(c, dynamics=printed_g(c.dynamics)))
    except NumericalError:
        return
    for key in ("object_rigid", "deviations_at_limits", "motion_on_manifold"):
        assert not bad[key].holds, key


def test_rigid_object_claims_fail_when_u_is_held_over_the_step(bimanual_ok):
    """Holding eq. (12)'s u over the 1 ms step (zero-order hold) lets h drift by O(dt²) per step
    (docs/math.md, "Discrete time decides invariance"): the rigid-object bound catches it."""
    bad = _bimanual_with(lambda c: rebuild(c, integrator="zoh"))
    for key in ("object_rigid", "deviations_at_limits"):
        assert not bad[key].holds, key
    assert bad["object_rigid"].figure > 10 * bimanual_ok["object_rigid"].figure


def test_release_claim_fails_when_gamma_is_ignored(bimanual_ok):
    bad = _bimanual_with(lambda c: rebuild(c, GammaIgnored))
    assert not bad["released_hands_independent"].holds
    assert (
        bad["released_hands_independent"].figure
        < 0.1
        < bimanual_ok["released_hands_independent"].figure
    )


def test_workless_check_fails_with_moore_penrose_claiming_dynamic():
    bad = _bimanual_with(lambda c: rebuild(c, MoorePenroseClaimingDynamic))
    c = bad["dynamic_inverse_workless"]
    assert not c.holds and c.figure > 1e-3  # the "dynamic" run does work along Ω


# ----------------------------------------------------------------------------- cobot fixture
class ChiIgnored(GuidingFixture):
    """A fixture whose barrier stiffness stays at its first value."""

    chi = property(GuidingFixture.chi.fget, lambda self, value: None)


class ProxyIgnored(GuidingFixture):
    """A fixture whose proxy keeps its first mass and damping."""

    mass = property(GuidingFixture.mass.fget, lambda self, value: None)
    damping = property(GuidingFixture.damping.fget, lambda self, value: None)


class NoAssist(GuidingFixture):
    """A fixture that drops the assist/resist force."""

    f_assist = property(GuidingFixture.f_assist.fget, lambda self, v: None)


COBOT = replace(
    cf.CobotConfig(),
    chis=(100.0, 2500.0),
    deltas=(0.01,),
    repetitions=1,
    condition_chi=2500.0,
    condition_delta=0.01,
    laps=0.35,
    workers=1,
    convergence_check=False,
    # the law alone, as the paper states it: in the χ = 100 N/m, δ = 10 mm band the law asks
    # for torque rates above Franka's 1000 N·m/s, and the rate-limited command of the torque
    # safety layer (the reproduction's default) leaves the channel by ~1 mm on these short
    # trials (docs/hardening.md §4) — an actuator limit, not the law under test here
    safety=False,
)


def _cobot_results(fixture_class=None, chi=None, damping=None, cfg=COBOT) -> dict:
    runner = cf.TrialRunner(cfg)
    fx = runner.controller.fixture
    if fixture_class is not None:
        fx.__class__ = fixture_class
    if chi is not None:
        GuidingFixture.chi.fset(fx, chi)
    if damping is not None:  # Cartesian damping K_D, written into the controller's parameters
        runner.controller.impedance._put("K_D", (damping * np.eye(3)).ravel())
    return cf.run_trials(cfg, cf.trial_specs(cfg), runner=runner)[0]


def _cobot_with(fixture_class=None, chi=None, damping=None, cfg=COBOT) -> dict:
    return by_key(cf.evaluate(cfg, _cobot_results(fixture_class, chi, damping, cfg))[1])


@pytest.fixture(scope="module")
def cobot_results():
    return _cobot_results()


@pytest.fixture(scope="module")
def cobot_ok(cobot_results):
    return by_key(cf.evaluate(COBOT, cobot_results)[1])


def test_cobot_claims_with_the_correct_controller(cobot_ok):
    for key in (
        "channel_never_left",
        "deviation_decreases_with_chi",
        "light_proxy_lowers_force",
        "assist_shifts_force",
        "passive_eq20",
        "energy_balance_first_order",
    ):
        assert cobot_ok[key].holds, cobot_ok[key]


def test_channel_claim_fails_without_a_barrier(cobot_ok):
    bad = _cobot_with(ChiIgnored, chi=1e-6)  # χ → 0: the barrier is gone
    assert not bad["channel_never_left"].holds
    assert bad["channel_never_left"].figure > 0 > cobot_ok["channel_never_left"].figure


def test_chi_claim_fails_when_chi_is_ignored():
    bad = _cobot_with(ChiIgnored)  # every trial keeps χ = the first of cfg.chis
    assert not bad["deviation_decreases_with_chi"].holds


def test_light_proxy_claim_fails_when_m_and_b_are_ignored():
    bad = _cobot_with(ProxyIgnored)
    assert not bad["light_proxy_lowers_force"].holds
    assert bad["light_proxy_lowers_force"].figure == pytest.approx(1.0)


def test_assist_claim_fails_without_assist(cobot_ok):
    bad = _cobot_with(NoAssist)
    assert not bad["assist_shifts_force"].holds
    assert bad["assist_shifts_force"].figure == pytest.approx(1.0, abs=0.05)


def test_passivity_claim_fails_with_negative_damping():
    """K_D < 0 injects energy: S(t) − S(0) exceeds the patient's work (eq. 20 fails)."""
    bad = _cobot_with(damping=-8.0)
    assert not bad["passive_eq20"].holds and bad["passive_eq20"].figure > 0


def test_peak_force_claim_evaluates_both_ways():
    """The Fig. 11 claim fails for this patient model (the report says why); its criterion
    holds on condition means ordered as the paper reports them."""
    cfg = replace(COBOT, chis=(100.0, 500.0, 2500.0))

    def per(peaks):
        return {
            cf.condition_name("sweep", c, 0.01, cfg.mass, cfg.damping): {
                "normal_deviation_mean_m": 0.01 / (k + 1),
                "normal_force_peak_mean_N": p,
            }
            for k, (c, p) in enumerate(zip(cfg.chis, peaks, strict=True))
        }

    cfg1 = replace(cfg, repetitions=0)  # only the sweep claims

    def peak_claim(peaks):
        return by_key(cf.claims(cfg1, per(peaks), {}))["peak_force_largest_at_smallest_chi"]

    assert peak_claim([15.0, 12.0, 10.0]).holds
    assert not peak_claim([10.0, 12.0, 15.0]).holds


# ----------------------------------------------------------------------------- placement
def test_orientation_claim_fails_when_orientation_is_ignored(small_maps):
    same = {o: small_maps["down"] for o in small_maps}
    ok = cp._compare(small_maps, cp.PlacementConfig())
    bad = cp._compare(same, cp.PlacementConfig())

    def claim(comp):
        metrics = {
            "orientation_comparison": comp,
            "point_2m_away": {
                "beyond_reach_bound": True,
                "ik_converged": False,
                "ik_position_error_m": 1.0,
            },
            "consistency": {"value_status_mismatches": 0, "eq3_above_downward": 0},
            "unreachable_audit": {},
            "maps": {o: {"points": 75} for o in comp if o != "pairwise"},
        }
        return cp.claims(metrics, _NoPlacement(), _NoPlacement(), {}, cp.PlacementConfig())[0]

    assert claim(ok).key == "payload_varies_with_orientation" and claim(ok).holds
    assert not claim(bad).holds and claim(bad).figure == 0.0


class _NoPlacement:
    per_orientation: dict = {}  # noqa: RUF012
    beats_grid = True  # what PlacementResult says with no orientation: the claims must not trust it


def _placement_metrics(maps: dict, audit: dict) -> dict:
    """The metrics :func:`cp.claims` reads, from real maps and an unreachable audit."""
    return {
        "orientation_comparison": cp._compare(maps, cp.PlacementConfig()),
        "point_2m_away": {
            "beyond_reach_bound": True,
            "ik_converged": False,
            "ik_position_error_m": 1.0,
        },
        "consistency": cp._consistency(maps),
        "unreachable_audit": audit,
        "maps": {o: m.summary() for o, m in maps.items()},
    }


def _placement_claims(metrics, res_p=None, exact=None) -> dict:
    res = res_p or _NoPlacement()
    return by_key(cp.claims(metrics, res, _NoPlacement(), exact or {}, cp.PlacementConfig()))


def _audit(maps: dict) -> dict:
    from rehabctl import placement as pl
    from rehabctl.robots import panda

    arm = pl.Arm.from_robot(panda())
    return {
        o: pl.audit_unreachable(arm, m, samples=10, seeds=5, rng_seed=1) for o, m in maps.items()
    }


def test_unreachable_claim_fails_for_a_map_that_gives_up_on_reachable_points(small_maps):
    """A map whose IK gave up early (12 reached points of each map flagged unreachable, their
    values cleared): the multi-start audit reaches them, so the claim fails; on the correct
    maps the audit reaches none of the points flagged unreachable (1–5 per map)."""
    import copy

    from rehabctl.placement.payload import Status

    ok = _placement_claims(_placement_metrics(small_maps, _audit(small_maps)))
    c = ok["unreachable_flagged"]
    assert c.holds and c.figure == 0.0, c
    broken = {}
    for o, m in small_maps.items():
        b = copy.deepcopy(m)
        reached = np.flatnonzero(b.status.ravel() == Status.OK)[::6][:12]
        for arr in (b.fz_down, b.fz_eq3):
            arr.ravel()[reached] = np.nan
        b.status.ravel()[reached] = Status.UNREACHABLE
        broken[o] = b
    bad = _placement_claims(_placement_metrics(broken, _audit(broken)))["unreachable_flagged"]
    assert bad.evaluated and not bad.holds
    assert bad.figure >= 0.5  # most of the sampled "unreachable" points are reached


def test_unreachable_claim_fails_for_a_number_at_an_unreachable_point(small_maps):
    import copy

    from rehabctl.placement.payload import Status

    broken = {o: copy.deepcopy(m) for o, m in small_maps.items()}
    h = broken["horizontal"]
    h.fz_down[h.status == Status.UNREACHABLE] = 100.0  # a value where the status has none
    metrics = _placement_metrics(broken, _audit(small_maps))
    assert metrics["consistency"]["value_status_mismatches"] == 5
    assert not _placement_claims(metrics)["unreachable_flagged"].holds


def test_unreachable_claim_is_not_evaluated_without_an_unreachable_point(small_maps):
    """Nothing to audit is not a pass: no point flagged unreachable sampled → not evaluated."""
    audit = {
        o: {"unreachable_sampled": 0, "unreachable_recovered": 0, "seeds_per_point": 5}
        for o in small_maps
    }
    c = _placement_claims(_placement_metrics(small_maps, audit))["unreachable_flagged"]
    assert not c.holds and not c.evaluated and "no point flagged unreachable" in c.why_not
    c = _placement_claims(_placement_metrics(small_maps, {}))["unreachable_flagged"]
    assert not c.holds and not c.evaluated


class _Orientation:
    def __init__(self, pi, grid_pi=None):
        self.pi, self.grid_pi, self.grid_evaluated = pi, grid_pi, 10


class _Placement:
    def __init__(self, **per):
        self.per_orientation = per
        self.beats_grid = all(r.grid_pi is None or (r.pi or 0) >= r.grid_pi for r in per.values())


def test_map_estimate_claim_fails_for_an_optimistic_map(small_maps):
    """The optimiser's map estimate against π re-computed by IK: ≥ 95 % holds; a map layer
    10 % optimistic (the estimate 1/0.9 of the truth) fails; a placement without a
    re-computed π fails; no placement at all is not evaluated (never a pass)."""
    metrics = _placement_metrics(small_maps, {})
    res = _Placement(down=_Orientation(110.0, 108.0), up=_Orientation(100.0, 99.0))
    good = {"down": {"pi": 109.0}, "up": {"pi": 99.5}}
    c = _placement_claims(metrics, res, good)["map_estimate_not_optimistic"]
    assert c.holds and c.figure == pytest.approx(109.0 / 110.0)  # the worst orientation
    optimistic = {"down": {"pi": 0.9 * 110.0}, "up": {"pi": 99.5}}
    c = _placement_claims(metrics, res, optimistic)["map_estimate_not_optimistic"]
    assert c.evaluated and not c.holds and c.figure == pytest.approx(0.9)
    c = _placement_claims(metrics, res, {"down": {"pi": 109.0}, "up": None})[
        "map_estimate_not_optimistic"
    ]
    assert c.evaluated and not c.holds and "no re-computed π for up" in c.evidence
    none = _Placement(down=_Orientation(None), up=_Orientation(None))
    c = _placement_claims(metrics, none, {"down": None, "up": None})["map_estimate_not_optimistic"]
    assert not c.holds and not c.evaluated and "no feasible placement" in c.why_not
    # and the optimiser cannot "beat" a grid that found nothing
    beats = _placement_claims(metrics, none)["optimiser_beats_grid_payload"]
    assert not beats.holds and not beats.evaluated


@pytest.fixture(scope="module")
def small_maps():
    from rehabctl import placement as pl
    from rehabctl.robots import panda

    arm = pl.Arm.from_robot(panda())
    grid = pl.WorkspaceGrid((0.2, 0.6, 5), (-0.3, 0.3, 5), (0.1, 0.5, 3))
    return {o: pl.compute_map(arm, grid, o, workers=1) for o in pl.NAMES}


# ----------------------------------------------------------------------------- NaN in the data
# Python's max/min keep the first of (a number, NaN) and every comparison with NaN is False, so
# a NaN among the values a criterion reduces could make the claim hold. Each variant puts one
# NaN where the unguarded reduction skipped it: the claim does not hold and says which value.
NAN = float("nan")


def _not_evaluated_for(c, *names):
    assert not c.holds and not c.evaluated, c
    assert "NaN" in c.why_not and all(n in c.why_not for n in names), c.why_not
    assert c.status.startswith("not evaluated (")


def test_ordered_is_false_with_a_nan_anywhere():
    assert ve.claim_checks._ordered([10.0, 5.0, 1.0], True)[0]
    for values in ([10.0, 5.0, NAN], [NAN, 5.0, 1.0], [10.0, NAN, 1.0]):
        ok, worst = ve.claim_checks._ordered(values, True)
        assert not ok and np.isnan(worst), values
    assert not ve.claim_checks._ordered([1.0, 2.0, NAN], False)[0]


def test_ellipse_order_claims_are_not_evaluated_with_a_nan(ellipse_metrics, ellipse_ok):
    import copy

    assert ellipse_ok["deviation_decreases"].holds and ellipse_ok["operator_force_grows"].holds
    top = f"{max(ELLIPSE.gammas):g}"
    bad = copy.deepcopy(ellipse_metrics)
    bad["per_gamma"][top]["rms_deviation_m"] = NAN  # the largest γ: max() skipped it
    _not_evaluated_for(by_key(ve.claims(bad, ELLIPSE))["deviation_decreases"], f"γ = {top}")
    first = f"{min(ELLIPSE.gammas):g}"
    bad = copy.deepcopy(ellipse_metrics)
    # the smallest γ: its ratio was "a > 0 else inf", and min() over the force ratios kept inf
    bad["per_gamma"][first]["mean_transversal_operator_force_N"] = NAN
    _not_evaluated_for(by_key(ve.claims(bad, ELLIPSE))["operator_force_grows"], f"γ = {first}")


def test_bimanual_claims_are_not_evaluated_with_a_nan(bimanual_metrics, bimanual_ok):
    cfg = short_bimanual()
    assert bimanual_ok["object_rigid"].holds
    bad = {**bimanual_metrics, "left_hand_travel_m": NAN}  # min(right, NaN) was the right's
    _not_evaluated_for(by_key(vb.claims(cfg, bad))["object_rigid"], "left hand")
    bad = {**bimanual_metrics, "tangent_work_moore_penrose_J": NAN}
    _not_evaluated_for(by_key(vb.claims(cfg, bad))["dynamic_inverse_workless"], "Moore–Penrose")


def _cobot_nan(results: dict, metric: str, passivity: bool = False) -> tuple[dict, str]:
    """The trial summaries with ``metric`` NaN in the last trial without an assist force (not
    the first: max() keeps a first NaN), and that trial's label."""
    import copy

    bad = copy.deepcopy(results)
    label = [k for k, r in bad.items() if r["spec"]["f_assist"] == 0][-1]
    (bad[label]["metrics"]["passivity"] if passivity else bad[label]["metrics"])[metric] = NAN
    return bad, label


def test_cobot_trial_claims_are_not_evaluated_with_a_nan(cobot_results, cobot_ok):
    assert cobot_ok["passive_eq20"].holds and cobot_ok["energy_balance_first_order"].holds
    bad, label = _cobot_nan(cobot_results, "normal_deviation_max_m")
    _not_evaluated_for(by_key(cf.evaluate(COBOT, bad)[1])["channel_never_left"], label)
    bad, label = _cobot_nan(cobot_results, "printed_worst_excess_J", passivity=True)
    _not_evaluated_for(by_key(cf.evaluate(COBOT, bad)[1])["passive_eq20"], label)
    bad, label = _cobot_nan(cobot_results, "max_abs_residual_J", passivity=True)
    _not_evaluated_for(by_key(cf.evaluate(COBOT, bad)[1])["energy_balance_first_order"], label)
    conv = {"trial": "the dt-halving trial", "ratio": NAN, "joint_damping_share_J": 0.0}
    c = by_key(cf.evaluate(COBOT, cobot_results, conv)[1])["energy_balance_first_order"]
    _not_evaluated_for(c, "dt-halving ratio")


def test_cobot_condition_claims_are_not_evaluated_with_a_nan(cobot_results):
    per, _ = cf.evaluate(COBOT, cobot_results)
    assist = [
        cf.condition_name(
            "assist", COBOT.condition_chi, COBOT.condition_delta, COBOT.mass, COBOT.damping, fa
        )
        for fa in COBOT.assist
    ]
    assert len(assist) >= 2
    per[assist[-1]] = {**per[assist[-1]], "tangential_force_mean_N": NAN}
    c = by_key(cf.claims(COBOT, per, cobot_results))["assist_shifts_force"]
    _not_evaluated_for(c, f"F_a = {COBOT.assist[-1]:+g} N")


def test_cobot_sweep_claims_are_not_evaluated_with_a_nan():
    cfg = replace(COBOT, chis=(100.0, 500.0, 2500.0), repetitions=0)
    means = {100.0: (0.004, 15.0), 500.0: (0.002, 12.0), 2500.0: (0.001, 10.0)}

    def claims_with(**nan):
        per = {
            cf.condition_name("sweep", c, 0.01, cfg.mass, cfg.damping): {
                "normal_deviation_mean_m": nan.get("deviation", {}).get(c, d),
                "normal_force_peak_mean_N": nan.get("peak", {}).get(c, p),
            }
            for c, (d, p) in means.items()
        }
        return by_key(cf.claims(cfg, per, {}))

    ok = claims_with()
    assert ok["deviation_decreases_with_chi"].holds
    assert ok["peak_force_largest_at_smallest_chi"].holds
    # the largest χ's mean NaN: its ratio NaN, skipped by max() over the ratios
    c = claims_with(deviation={2500.0: NAN})["deviation_decreases_with_chi"]
    _not_evaluated_for(c, "χ = 2500")
    # a larger χ's peak NaN: skipped by max() over the other χ
    c = claims_with(peak={2500.0: NAN})["peak_force_largest_at_smallest_chi"]
    _not_evaluated_for(c, "χ = 2500")


def test_placement_claims_are_not_evaluated_with_a_nan(small_maps):
    metrics = _placement_metrics(small_maps, {})
    pair = metrics["orientation_comparison"]["pairwise"]
    assert _placement_claims(metrics)["payload_varies_with_orientation"].holds
    last = list(pair)[-1]  # a later pair NaN, skipped by max() over the pairs
    pair[last] = {**pair[last], "fraction_over_10pct": NAN}
    _not_evaluated_for(_placement_claims(metrics)["payload_varies_with_orientation"], last)
    res = _Placement(down=_Orientation(110.0, 108.0), up=_Orientation(100.0, 99.0))
    exact = {"down": {"pi": 109.0}, "up": {"pi": NAN}}  # min() over the shares skipped it
    c = _placement_claims(metrics, res, exact)["map_estimate_not_optimistic"]
    _not_evaluated_for(c, "up")


def test_comparison_claims_are_not_evaluated_with_a_nan():
    from rehabctl.experiments.comparison import claims as cc
    from rehabctl.experiments.comparison.config import ComparisonConfig

    fast = {"c_median_ns": 150.0, "c_p99_ns": 180.0}
    slow = {"c_median_ns": 2000.0, "c_p99_ns": 2300.0}
    assert cc.computation({}, {"ellipse/vcac-1": fast, "ellipse/tunnel": slow}).holds
    nan_p99 = {"c_median_ns": 150.0, "c_p99_ns": NAN}  # max() over (median, p99) skipped it
    c = cc.computation({}, {"ellipse/vcac-1": nan_p99, "ellipse/tunnel": slow})
    _not_evaluated_for(c, "ellipse: VCAC vs tunnel")

    cfg = ComparisonConfig()

    def contact(growth):  # one stable cell per VCAC variant and integrator
        return {
            f"contact/{m}/{i}/K=1000": {
                "key": {"task": "contact", "method": m, "integrator": i, "stiffness": 1000.0},
                "seeds": [0],
                "stats": {"unstable_fraction": {"mean": 0.0, "sd": 0.0, "min": 0.0, "max": 0.0}},
                "per_seed": {"energy_growth_per_s": [growth(m, i)], "unstable": [0.0]},
            }
            for m in ("vcac-1", "vcac-1-K")
            for i in cfg.contact.integrators
        }

    assert cc.stiff_contact(contact(lambda m, i: -1.0), cfg).holds
    # a NaN growth rate is "growth > threshold" False: contact_stability called it stable
    bad = contact(lambda m, i: NAN if (m, i) == ("vcac-1-K", "zoh") else -1.0)
    _not_evaluated_for(cc.stiff_contact(bad, cfg), "contact/vcac-1-K/zoh/K=1000 seed 0")
