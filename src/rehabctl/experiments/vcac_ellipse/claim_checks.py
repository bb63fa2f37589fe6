"""The vcac-ellipse claims: paper 000's statements on the ellipse, checked on the trials' metrics, per seed and over seeds."""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import replace

from ...engine import Executor
from ...sim.virtual import Trace
from ..claims import nan_why
from ..results import Claim, ClaimOverSeeds, ClaimSpec, Source, over_seeds, settle
from ..seeds import run_seeds
from .config import EllipseConfig
from .measures import RESTORING_BAND, RESTORING_CELL, RESTORING_MIN_SAMPLES, analyse
from .trials import virtual_trials


def seed_study(
    cfg: EllipseConfig,
    main_claims: list[Claim],
    progress=None,
    task=None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> tuple[dict[str, ClaimOverSeeds], str]:
    """The claims on seeds cfg.seed, …, cfg.seed + cfg.seeds − 1 (the main run's claims are
    reused for cfg.seed); the other seeds run ``task(cfg, seed)`` (default
    :func:`seed_claims`, virtual) as tasks on ``executor`` (default: ``cfg.workers`` local
    processes), keyed ``seed-<s>`` (virtual) or ``seed_robot-<s>``, ticking ``progress`` once
    per seed.

    Args:
        cfg: The configuration (its seed, seeds and workers).
        main_claims: The main run's claims (reused for ``cfg.seed``).
        progress: Called once per finished seed.
        task: The per-seed task ``task(cfg, seed) -> claims`` (default :func:`seed_claims`).
        executor: Where the seeds run (default: ``cfg.workers`` local processes).
        checkpoint: The folder finished seeds are kept in (or None).

    Returns:
        (claim key → its verdict over the seeds, a note describing the study).
    """
    seeds = list(range(cfg.seed, cfg.seed + max(cfg.seeds, 1)))
    mode = "robot" if cfg.robot else "virtual"
    per = run_seeds(
        task or seed_claims,
        cfg,
        seeds[1:],
        cfg.workers,
        executor,
        progress=progress,
        checkpoint=checkpoint,
        key="seed_robot" if cfg.robot else "seed",
        label=" (robot)" if cfg.robot else "",
    )
    per[cfg.seed] = main_claims
    note = (
        f"every claim on {len(seeds)} operator-noise seeds ({seeds[0]}–{seeds[-1]}), "
        f"{'UR10 in the loop' if cfg.robot else 'virtual (perfect tracking)'}, each seed all "
        f"{len(cfg.gammas)} γ trials of {cfg.duration:g} s."
    )
    return over_seeds(per, mode, [c.key for c in main_claims]), note


def evaluate(cfg: EllipseConfig, traces: dict[float, Trace]) -> tuple[dict, list[Claim]]:
    """(metrics, claims) of given virtual trials — apart from running them, so the claims can
    be evaluated on any trial data (the tests feed trials of deliberately broken controllers).

    Args:
        cfg: The configuration of the trials.
        traces: γ → the trial's trace.

    Returns:
        (metrics of :func:`~.measures.analyse`, claims of :func:`claims`).
    """
    metrics = analyse(cfg, traces)
    return metrics, claims(metrics, cfg)


#: γ = 1: bound on the exact distance to Ω from ``converged`` on [m]. The linear error system
#: (ωₙ = 5 rad/s, ζ = 1) predicts (1 + ωₙt)e^{−ωₙt}·0.78 < 1e-8 of h₁ (< 1e-9 m) from t = 5 s and
#: the RK4 law-in-the-loop step keeps h to ~1e-11: 1 µm is 1000× above both and far below any
#: physical effect (the robot's tracking error is millimetres).
ON_CONSTRAINT_M = 1e-6


#: robot in the loop, γ = 1: bound on the grip point's exact distance to Ω [m] — a tenth of the
#: 50 mm between the constraint and the target ellipses and below the γ = 0.7 trial's RMS
#: deviation (≈ 9 mm), so it separates "on the path" from "pulled towards the target".
ROBOT_ON_CONSTRAINT_M = 5e-3


#: each step up in γ must change the RMS deviation / the transversal force by ≥ 10 %. Paper
#: 000 states the order (Fig. 5), not a size: the margin is our choice, so that an order decided
#: by a few percent (two γ that the law treats alike, with the operator's noise ordering them)
#: is not counted as the paper's order. The same operator noise drives every γ trial of a
#: seed, so that noise cannot invent a 10 % step on its own. The measured steps are far from it
#: (8 s trials: worst ratios 0.58 and 1.30). It fails when two successive γ give values within
#: 10 %, as with γ ignored (ratio ≈ 1; tests/test_claims_can_fail.py).
ORDER_MARGIN = 0.10


#: γ = 0 follows the target: RMS distance to the target ≤ this fraction of that to Ω. The
#: paper shows the γ = 0 path on the target (Fig. 5) without a number: a factor 2 is our choice.
#: It separates "nearer the target" from "between the two ellipses" (ratio ≈ 1) and from
#: "held on Ω" (ratio ≫ 1, as with γ ignored); the operator's noise and the admittance's lag
#: keep a following trial off the target by millimetres (8 s trial: 9 mm, against 31 mm from Ω,
#: ratio 0.29).
FOLLOW_RATIO = 0.5


def _ordered(values: list[float], decreasing: bool) -> tuple[bool, float | None]:
    """Strict order with :data:`ORDER_MARGIN`; returns (holds, worst successive ratio). A NaN
    among the values gives (False, NaN): ``max``/``min`` would skip it."""
    if any(math.isnan(v) for v in values):
        return False, math.nan
    ratios = [b / a if a > 0 else math.inf for a, b in itertools.pairwise(values)]
    if not ratios:
        return False, None
    if decreasing:
        worst = max(ratios)
        return worst <= 1.0 - ORDER_MARGIN, worst
    worst = min(ratios)
    return worst >= 1.0 + ORDER_MARGIN, worst


#: the experiment's claims, declared up front: every report lists each of them, evaluated or
#: "not evaluated (why)" (e.g. no γ = 1 trial in the configuration)
CLAIMS = (
    ClaimSpec(
        "gamma1_on_constraint",
        Source.paper("000", "§IV-A, Fig. 4 (right)"),
        "γ = 1 keeps the state on the constraint whatever the operator does",
        "m",
        f"≤ {ON_CONSTRAINT_M:g} m",
    ),
    ClaimSpec(
        "deviation_decreases",
        Source.paper("000", "§IV-A, Fig. 5"),
        "the RMS (exact) distance to the constraint decreases as γ grows",
        "",
        f"largest ratio of successive RMS distances ≤ {1 - ORDER_MARGIN:g}",
    ),
    ClaimSpec(
        "operator_force_grows",
        Source.paper("000", "§IV-A, Fig. 5 caption"),
        "the operator's mean transversal force grows with γ for the same intent",
        "",
        f"smallest ratio of successive forces ≥ {1 + ORDER_MARGIN:g}",
    ),
    ClaimSpec(
        "restoring_state_function",
        Source.paper("000", "§IV-A, Fig. 5 (restoring forces independent of γ > 0)"),
        "the restoring force depends on the state only, not on γ",
        "",
        f"{RESTORING_BAND[0]:g} ≤ median ratio ≤ {RESTORING_BAND[1]:g}",
    ),
    ClaimSpec(
        "gamma0_follows_target",
        Source.paper("000", "§IV-A, Fig. 5 (γ = 0)"),
        "γ = 0: the operator follows the target ellipse",
        "",
        f"≤ {FOLLOW_RATIO:g}",
    ),
    ClaimSpec(
        "gamma0_u_equals_tau",
        Source.own("eq. (12) at γ = 0 (identity of the law)"),
        "γ = 0 leaves the operator's force unchanged, u = τ",
        "N",
        "= 0",
    ),
)


def converged_missing(spec: ClaimSpec, per: dict, key: str, cfg: EllipseConfig) -> Claim | None:
    """The "not evaluated" verdict of a claim on the converged γ = 1 trial, if it cannot be
    evaluated.

    Args:
        spec: The claim's declaration.
        per: The metrics per γ (keys ``f"{γ:g}"``).
        key: The γ = 1 metric the claim needs (None when the trial ends before convergence).
        cfg: The configuration (its duration and convergence time name the reason).

    Returns:
        The verdict when the γ = 1 trial is missing or ends before ``cfg.converged``, else None.
    """
    if "1" not in per:
        return spec.not_evaluated("no γ = 1 trial")
    if per["1"][key] is None:
        return spec.not_evaluated(
            f"the γ = 1 trial ({cfg.duration:g} s) ends before t = {cfg.converged:g} s, "
            "where the claim starts"
        )
    return None


def _gamma1_claim(per: dict, cfg: EllipseConfig, spec: dict) -> Claim:
    missing = converged_missing(spec["gamma1_on_constraint"], per, "max_distance_converged_m", cfg)
    if missing is not None:
        return missing
    v = per["1"]["max_distance_converged_m"]
    return Claim(
        "gamma1_on_constraint",
        "γ = 1 keeps the state on the constraint whatever the operator does: exact "
        f"distance to Ω ≤ {ON_CONSTRAINT_M * 1e6:g} µm from t = {cfg.converged:g} s",
        v <= ON_CONSTRAINT_M,
        f"max distance {v * 1e3:.2e} mm (max |h| = {per['1']['max_abs_h_converged']:.1e})",
        Source.paper("000", "§IV-A, Fig. 4 (right)"),
        v,
        "m",
        f"≤ {ON_CONSTRAINT_M:g} m",
    )


def _order_claim(key, statement, gs, values, fmt, where, decreasing, bound, what) -> Claim:
    """A claim that a per-γ value (``what``) moves monotonically with γ by ≥
    :data:`ORDER_MARGIN`; not evaluated with fewer than two γ or a NaN value (naming its γ)."""
    ok, worst = _ordered(values, decreasing=decreasing)
    nan = nan_why(what, {f"γ = {g}": x for g, x in zip(gs, values, strict=True)})
    few = "" if len(gs) >= 2 else f"{len(gs)} γ trial(s): an order needs two or more"
    return Claim(
        key,
        statement,
        ok,
        ", ".join(f"γ={g}: {fmt(x)}" for g, x in zip(gs, values, strict=True)),
        Source.paper("000", where),
        None if nan else worst,
        "",
        bound,
        few or nan,
    )


def _order_claims(per: dict, gs: list[str]) -> list[Claim]:
    return [
        _order_claim(
            "deviation_decreases",
            "the RMS (exact) distance to the constraint decreases as γ grows, by ≥ "
            f"{ORDER_MARGIN:.0%} per step",
            gs,
            [per[g]["rms_deviation_m"] for g in gs],
            lambda d: f"{d * 1e3:.3g} mm",
            "§IV-A, Fig. 5",
            True,
            f"largest ratio of successive RMS distances ≤ {1 - ORDER_MARGIN:g}",
            "the RMS deviation",
        ),
        _order_claim(
            "operator_force_grows",
            "the operator's mean transversal force grows with γ for the same intent, by ≥ "
            f"{ORDER_MARGIN:.0%} per step",
            gs,
            [per[g]["mean_transversal_operator_force_N"] for g in gs],
            lambda x: f"{x:.2f} N",
            "§IV-A, Fig. 5 caption",
            False,
            f"smallest ratio of successive forces ≥ {1 + ORDER_MARGIN:g}",
            "the mean transversal force",
        ),
    ]


def _restoring_claim(comp: dict | None, spec: dict) -> Claim:
    if comp is None:
        return spec["restoring_state_function"].not_evaluated(
            "fewer than two partially constrained trials (0 < γ < 1) to compare"
        )
    ga, gb = comp["gammas"]
    if comp["median_ratio"] is None:
        return spec["restoring_state_function"].not_evaluated(
            f"no cell of the transversal state visited by both the γ = {ga:g} and the "
            f"γ = {gb:g} trial with ≥ {RESTORING_MIN_SAMPLES} samples"
        )
    r = comp["median_ratio"]
    lo, hi = RESTORING_BAND
    return Claim(
        "restoring_state_function",
        "the restoring force depends on the state only, not on γ: at equal transversal "
        f"state (h₁, ḣ₁) the γ = {ga:g} and γ = {gb:g} trials' restoring forces agree "
        f"(median ratio in [{lo:g}, {hi:g}]; a field scaled by γ would give "
        f"{ga / gb:.2f})",
        lo <= r <= hi,
        f"median ratio {r:.3f} (10–90 %: {comp['ratio_p10']:.2f}–"
        f"{comp['ratio_p90']:.2f}) over {comp['cells_compared']} cells of "
        f"{RESTORING_CELL:g} × {RESTORING_CELL:g} s⁻¹; the plain trial means differ "
        f"({comp['mean_restoring_a_N']:.2f} N vs {comp['mean_restoring_b_N']:.2f} N) "
        "because the softer trial strays further from Ω",
        Source.paper("000", "§IV-A, Fig. 5 (restoring forces independent of γ > 0)"),
        r,
        "",
        f"{lo:g} ≤ median ratio ≤ {hi:g}",
    )


def _gamma0_claims(per: dict, spec: dict) -> list[Claim]:
    if "0" not in per:
        return [
            spec["gamma0_follows_target"].not_evaluated("no γ = 0 trial"),
            spec["gamma0_u_equals_tau"].not_evaluated("no γ = 0 trial"),
        ]
    p0 = per["0"]
    ratio = p0["rms_distance_to_target_m"] / max(p0["rms_deviation_m"], 1e-300)
    follows = Claim(
        "gamma0_follows_target",
        "γ = 0: the operator follows the target: RMS distance to the target ellipse ≤ "
        f"{FOLLOW_RATIO:g} × the RMS distance to the constraint",
        ratio <= FOLLOW_RATIO,
        f"RMS distance to the target {p0['rms_distance_to_target_m'] * 1e3:.2f} mm, to "
        f"the constraint {p0['rms_deviation_m'] * 1e3:.1f} mm",
        Source.paper("000", "§IV-A, Fig. 5 (γ = 0)"),
        ratio,
        "",
        f"≤ {FOLLOW_RATIO:g}",
    )
    c0 = p0.get("max_correction_gamma0_N")
    if c0 is None:
        return [
            follows,
            spec["gamma0_u_equals_tau"].not_evaluated("the γ = 0 trial logged no u − τ"),
        ]
    identity = Claim(
        "gamma0_u_equals_tau",
        "γ = 0 leaves the operator's force unchanged, u = τ (Objective 1; true by "
        "construction, sgn 0 = 0, kept as a regression check)",
        c0 == 0.0,
        f"max ‖u − τ‖ at γ = 0: {c0:.1e} N",
        Source.own("eq. (12) at γ = 0 (identity of the law)"),
        c0,
        "N",
        "= 0",
    )
    return [follows, identity]


def claims(metrics: dict, cfg: EllipseConfig) -> list[Claim]:
    """The claims of paper 000 §IV-A (Fig. 4–5) and our own checks, from :func:`analyse`.

    Args:
        metrics: The metrics of :func:`~.measures.analyse` (``per_gamma``, and
            ``restoring_comparison`` when two partially constrained trials ran).
        cfg: The configuration of the trials.

    Returns:
        One claim per entry of :data:`CLAIMS`, "not evaluated (why)" where the trials it needs
        are missing.
    """
    per = metrics["per_gamma"]
    gs = [g for g in (f"{g:g}" for g in sorted(cfg.gammas)) if g in per]
    spec = {s.key: s for s in CLAIMS}
    out = [
        _gamma1_claim(per, cfg, spec),
        *_order_claims(per, gs),
        _restoring_claim(metrics.get("restoring_comparison"), spec),
        *_gamma0_claims(per, spec),
    ]
    return settle(CLAIMS, out)


def seed_claims(cfg: EllipseConfig, seed: int) -> list[Claim]:
    """The claims of one seed on the virtual trials — a top-level function of (configuration,
    seed), so that seeds can run in worker processes (:func:`~.seeds.run_seeds`).

    Args:
        cfg: The configuration.
        seed: The operator-noise seed.

    Returns:
        The claims of that seed's trials.
    """
    cfg = replace(cfg, seed=seed, robot=False)
    return evaluate(cfg, virtual_trials(cfg))[1]
