"""The cobot-fixture claims: paper 002's statements, checked on the conditions' metrics, per seed and over seeds."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

from ..claims import nan_why
from ..results import Claim, ClaimOverSeeds, ClaimSpec, Source, over_seeds, settle
from .config import CobotConfig, TrialSpec
from .measures import _cond, condition_metrics

#: the experiment's claims, declared up front: every report lists each of them, evaluated or
#: "not evaluated (why)" (e.g. the m, b and assist comparisons when χ, δ of those conditions
#: are not in the sweep)
CLAIMS = (
    ClaimSpec(
        "channel_never_left",
        Source.paper("002", "§IV-C, Fig. 8 (the band barrier of eq. 24–27)"),
        "‖x̃⊥‖ < δ always (every tick of every trial while the fixture is in the loop)",
        "m",
        "max (‖x̃⊥‖ − δ) < 0",
    ),
    ClaimSpec(
        "deviation_decreases_with_chi",
        Source.paper("002", "§IV-C, Fig. 9"),
        "the mean deviation ‖x̃⊥‖ decreases as χ grows, for each δ",
        "",
        "largest ratio of successive means < 1",
    ),
    ClaimSpec(
        "peak_force_largest_at_smallest_chi",
        Source.paper("002", "§IV-C, Fig. 11"),
        "peak normal forces are largest for the smallest χ, for each δ",
        "N",
        "min over δ of [peak(χ_min) − max peak(other χ)] > 0",
    ),
    ClaimSpec(
        "light_proxy_lowers_force",
        Source.paper("002", "§IV-C, Fig. 12"),
        "a lighter, less damped proxy lowers the tangential user force",
        "",
        "< 1",
    ),
    ClaimSpec(
        "assist_shifts_force",
        Source.paper("002", "§IV-C, Fig. 13"),
        "±1 N assist/resist shifts the mean tangential user force by ∓1 N",
        "N",
    ),
    ClaimSpec(
        "passive_eq20",
        Source.paper("002", "§III-A, eq. (17)–(20)"),
        "the fixture is passive w.r.t. ⟨ẋ, F_h⟩ (eq. 20 as printed)",
        "J",
        "≤ 0 J",
    ),
    ClaimSpec(
        "energy_balance_first_order",
        Source.own("the energy balance behind eq. (19)–(20), all terms accounted"),
        "the energy balance with the terms eq. (20) omits closes to the first-order error bound",
        "",
        "≤ 1",
    ),
)


def _stop_text(stopped: dict[str, dict]) -> str:
    """ "label (stopped at t s, then up to d mm from the path)" of each stopped trial."""
    parts = []
    for k, r in stopped.items():
        m = r["metrics"]
        t, d = m.get("stopped_at_s"), m.get("path_distance_after_stop_max_m")
        parts.append(
            k
            + (f" (stopped at {t:.2f} s" if t is not None else " (stopped")
            + (f", then braked up to {d * 1e3:.1f} mm from the path)" if d is not None else ")")
        )
    return ", ".join(parts)


def _channel_claim(cfg: CobotConfig, results: dict, stopped: dict, spec: dict, src: str) -> Claim:
    # the channel is never left
    worst = {}
    for r in results.values():
        d = r["spec"]["delta"]
        worst[d] = max(worst.get(d, 0.0), r["metrics"]["normal_deviation_max_m"])
    breaches = sum(r["metrics"]["breached_steps"] for r in results.values())
    saturated = sum(r["metrics"]["barrier_saturated_steps"] for r in results.values())
    if not results:
        return spec["channel_never_left"].not_evaluated("no trial")
    # max() above keeps the first of (a number, NaN): a NaN trial is named, never dropped
    nan = nan_why(
        "the max deviation ‖x̃⊥‖",
        {k: r["metrics"]["normal_deviation_max_m"] for k, r in results.items()},
    )
    crossing = max(v - d for d, v in worst.items())
    ticks = sum(
        r["metrics"].get("fixture_ticks", round(r["metrics"]["simulated_s"] / cfg.dt))
        for r in results.values()
    )
    return Claim(
        "channel_never_left",
        "‖x̃⊥‖ < δ always (every tick of every trial while the fixture is in the loop: "
        "a trial the torque safety layer stopped counts up to its stop)",
        crossing < 0 and breaches == 0,
        "; ".join(f"δ = {d * 1e3:g} mm: max {v * 1e3:.2f} mm" for d, v in sorted(worst.items()))
        + f"; ticks with ‖x̃⊥‖ ≥ δ: {breaches}, with the barrier saturated: {saturated} "
        f"(of {ticks} ticks with the fixture in the loop)"
        + (
            f"; {len(stopped)} trial(s) stopped by the torque safety layer, counted up to "
            f"the stop: {_stop_text(stopped)}"
            if stopped
            else ""
        ),
        Source.paper("002", f"{src}, Fig. 8 (the band barrier of eq. 24–27)"),
        None if nan else crossing,
        "m",
        "max (‖x̃⊥‖ − δ) < 0",
        nan,
    )


def _chi_claims(cfg: CobotConfig, per: dict, src: str) -> list[Claim]:
    out: list[Claim] = []
    m, b = cfg.mass, cfg.damping
    few_chi = f"{len(cfg.chis)} χ in the sweep: an order needs two or more"
    # 2. mean deviation decreases with χ
    ev, ratios, means = [], [], {}
    for d in cfg.deltas:
        v = [_cond(per, "sweep", c, d, m, b)["normal_deviation_mean_m"] for c in cfg.chis]
        means |= {f"χ = {c:g}, δ = {d * 1e3:g} mm": x for c, x in zip(cfg.chis, v, strict=True)}
        ratios += [y / x if x > 0 else math.inf for x, y in itertools.pairwise(v)]
        ev.append(f"δ = {d * 1e3:g} mm: " + " > ".join(f"{x * 1e3:.2f}" for x in v) + " mm")
    # max()/min() skip a NaN that is not first: a NaN condition mean is named, never dropped
    nan = nan_why("the mean deviation", means)
    out.append(
        Claim(
            "deviation_decreases_with_chi",
            "the mean deviation ‖x̃⊥‖ decreases as χ grows, for each δ (mean over the "
            f"repetitions of the per-trial mean; χ = {', '.join(f'{c:g}' for c in cfg.chis)} N/m)",
            bool(ratios) and max(ratios) < 1.0,
            "; ".join(ev),
            Source.paper("002", f"{src}, Fig. 9"),
            max(ratios) if ratios and not nan else None,
            "",
            "largest ratio of successive means < 1",
            ("" if len(cfg.chis) >= 2 and cfg.deltas else few_chi) or nan,
        )
    )
    # 3. peak forces are largest for the smallest χ
    ev, gaps, peaks = [], [], {}
    c0 = min(cfg.chis)
    for d in cfg.deltas:
        v = {c: _cond(per, "sweep", c, d, m, b)["normal_force_peak_mean_N"] for c in cfg.chis}
        peaks |= {f"χ = {c:g}, δ = {d * 1e3:g} mm": x for c, x in v.items()}
        others = [v[c] for c in cfg.chis if c != c0]
        if others:
            gaps.append(v[c0] - max(others))
        ev.append(f"δ = {d * 1e3:g} mm: " + ", ".join(f"χ={c:g}: {x:.2f} N" for c, x in v.items()))
    nan = nan_why("the mean peak force", peaks)
    out.append(
        Claim(
            "peak_force_largest_at_smallest_chi",
            f"peak normal forces are largest for the smallest χ ({c0:g} N/m), for each δ (mean "
            "over the repetitions of the per-trial peak of ‖F̂⊥‖)",
            bool(gaps) and min(gaps) > 0.0,
            "; ".join(ev),
            Source.paper("002", f"{src}, Fig. 11"),
            min(gaps) if gaps and not nan else None,
            "N",
            "min over δ of [peak(χ_min) − max peak(other χ)] > 0",
            ("" if gaps else few_chi) or nan,
        )
    )
    return out


def _condition_claims(cfg: CobotConfig, per: dict, spec: dict, src: str) -> list[Claim]:
    out: list[Claim] = []
    m, b = cfg.mass, cfg.damping
    c, d = cfg.condition_chi, cfg.condition_delta
    std = _cond(per, "sweep", c, d, m, b) if c in cfg.chis and d in cfg.deltas else None
    no_std = (
        "no repetitions of the m, b and assist conditions"
        if not cfg.repetitions
        else f"their reference condition (χ = {c:g} N/m, δ = {d:g} m) is not in the sweep"
    )
    # 4. light proxy
    if std is None or not cfg.repetitions:
        out.append(spec["light_proxy_lowers_force"].not_evaluated(no_std))
        out.append(spec["assist_shifts_force"].not_evaluated(no_std))
    else:
        lt = _cond(per, "light", c, d, cfg.light_mass, cfg.light_damping)
        ratio = lt["tangential_force_mean_abs_N"] / max(std["tangential_force_mean_abs_N"], 1e-300)
        out.append(
            Claim(
                "light_proxy_lowers_force",
                f"m = {cfg.light_mass:g} kg, b = {cfg.light_damping:g} N·s/m lowers the "
                f"tangential user force vs m = {m:g} kg, b = {b:g} N·s/m (mean |F∥|, χ = {c:g} "
                f"N/m, δ = {d:g} m)",
                ratio < 1.0,
                f"mean |F∥| {lt['tangential_force_mean_abs_N']:.3f} N vs "
                f"{std['tangential_force_mean_abs_N']:.3f} N; mean F∥ "
                f"{lt['tangential_force_mean_N']:.3f} N vs {std['tangential_force_mean_N']:.3f} N",
                Source.paper("002", f"{src}, Fig. 12"),
                ratio,
                "",
                "< 1",
            )
        )
        # 5. assist / resist
        ev, errs, shifts = [], [], {}
        for fa in cfg.assist:
            a = _cond(per, "assist", c, d, m, b, fa)
            shift = a["tangential_force_mean_N"] - std["tangential_force_mean_N"]
            errs.append(abs(shift + fa))
            shifts[f"F_a = {fa:+g} N"] = shift
            ev.append(f"F_a = {fa:+g} N: shift {shift:+.4f} N (expected {-fa:+g} N)")
        # max() skips a NaN that is not first: a NaN shift is named, never dropped
        nan = nan_why("the shift of the mean tangential force", shifts)
        out.append(
            Claim(
                "assist_shifts_force",
                "±1 N assist/resist shifts the mean tangential user force by ∓1 N "
                f"(± {cfg.assist_tolerance:g} N, i.e. {cfg.assist_tolerance:.0%} of F_a)",
                bool(errs) and max(errs) <= cfg.assist_tolerance,
                "; ".join(ev),
                Source.paper("002", f"{src}, Fig. 13"),
                max(errs) if errs and not nan else None,
                "N",
                f"max |shift + F_a| ≤ {cfg.assist_tolerance:g} N",
                ("" if errs else "no assist force in the configuration") or nan,
            )
        )
    return out


def _passivity_claims(
    results: dict, stopped: dict, spec: dict, convergence: dict | None
) -> list[Claim]:
    # 6. passivity — of the fixture + impedance while it is in the loop: a trial the torque
    # safety layer stopped (braking/hold law instead of the controller) is left out and named
    kept = {k: r for k, r in results.items() if k not in stopped}
    left_out = (
        f"; {len(stopped)} trial(s) stopped by the torque safety layer left out "
        f"({', '.join(stopped)})"
        if stopped
        else ""
    )
    return [
        _passive_eq20_claim(kept, left_out, spec),
        _energy_balance_claim(kept, left_out, spec, convergence),
    ]


def _passive_eq20_claim(kept: dict, left_out: str, spec: dict) -> Claim:
    # as printed: eq. (20), on the trials it speaks of (no assist force)
    by_label = {k: r["metrics"]["passivity"] for k, r in kept.items() if r["spec"]["f_assist"] == 0}
    plain = list(by_label.values())
    if not plain:
        return spec["passive_eq20"].not_evaluated(
            "no trial without an assist force ran to its end" + left_out
        )
    # max() skips a NaN that is not first: a NaN excess is named, never dropped
    nan = nan_why(
        "S(t) − S(0) − ∫ẋᵀF_h dt", {k: p["printed_worst_excess_J"] for k, p in by_label.items()}
    )
    excess = max(p["printed_worst_excess_J"] for p in plain)
    n_ok = sum(p["printed_worst_excess_J"] <= 0.0 for p in plain)
    return Claim(
        "passive_eq20",
        "the fixture is passive w.r.t. ⟨ẋ, F_h⟩: S(t) − S(0) ≤ ∫ẋᵀF_h dt at every tick "
        "(eq. 20 as printed, no tolerance; the trials without an assist force, which "
        "the proof leaves out)",
        n_ok == len(plain),
        f"{n_ok}/{len(plain)} trials; max over trials and ticks t > 0 of S(t) − S(0) − "
        f"∫ẋᵀF_h dt: {excess:+.2e} J (S is the storage of eq. 17 from the controller's "
        f"state, F_h the true patient force, ẋ the simulated handle){left_out}",
        Source.paper("002", "§III-A, eq. (17)–(20)"),
        None if nan else excess,
        "J",
        "≤ 0 J",
        nan,
    )


def _energy_balance_claim(kept: dict, left_out: str, spec: dict, convergence: dict | None) -> Claim:
    # own: the energy balance with the terms eq. (20) omits closes at first order in dt. It is
    # the balance of the controller's command: where the torque layer changed the command
    # (Franka's rate or torque limit), the most work that change can have done on the arm,
    # Σ|Δτᵀ Δq|, joins the error bound (0 where the layer passes the command unchanged)
    by_label = {k: r["metrics"]["passivity"] for k, r in kept.items()}
    pas = list(by_label.values())
    if not pas:
        return spec["energy_balance_first_order"].not_evaluated(
            "no trial ran to its end" + left_out
        )
    lim = lambda p: p.get("limiter_work_abs_J", 0.0)  # noqa: E731
    shares = {
        k: p["max_abs_residual_J"] / max(p["residual_bound_J"] + lim(p), 1e-300)
        for k, p in by_label.items()
    }
    share = max(shares.values())
    # max() skips a NaN that is not first: a NaN residual or bound is named, never dropped
    nan = nan_why("|residual| / bound", shares)
    n_lim = sum(lim(p) > 0.0 for p in pas)
    if n_lim:
        left_out += (
            f"; in {n_lim} trial(s) the torque safety layer changed the command (rate- or "
            f"torque-limited): its work, up to {max(lim(p) for p in pas) * 1e3:.2f} mJ, is in "
            "their bound"
        )
    if convergence:
        # the dt-halving window: the rectangle rule's residual is e(Δt) = aΔt + bΔt² + …, so
        # halving Δt divides it by 2(1 + x)/(1 + x/2), x = bΔt/a: exactly 2 for a first-order
        # error; 1.8–2.2 (±10 %) admits a second-order share −0.18 ≤ x ≤ 0.22 at the 1 ms step
        # and rejects a residual that does not shrink with Δt (ratio 1: a modelling gap, such
        # as an unaccounted energy term) or a second-order one (ratio 4). The ±10 % itself is
        # our choice; the run's ratio is in the evidence.
        nan = nan or nan_why("the dt-halving ratio", {convergence["trial"]: convergence["ratio"]})
        first_order = 1.8 <= convergence["ratio"] <= 2.2
        criterion = "≤ 1 and dt-halving ratio 1.8–2.2"
        conv = (
            f"; on {convergence['trial']}, without the URDF's joint damping (unmodelled by the "
            f"controller), halving dt divides the residual by {convergence['ratio']:.2f} (first "
            "order ⇒ 2; required 1.8–2.2); the joint damping adds "
            f"{convergence['joint_damping_share_J'] * 1e3:+.2f} mJ"
        )
    else:  # the dt-halving check runs once, on the main run: not part of a per-seed criterion
        first_order = None
        criterion = "≤ 1 (the dt-halving check not run here)"
        conv = "; the dt-halving check was not run on these trials"
    return Claim(
        "energy_balance_first_order",
        "with the terms eq. (20) omits (assist ∫F_a ṡ dt, curvature, sensing) the energy "
        "balance S(t) − S(0) = supplied − dissipated closes to the first-order error bound "
        "of the 1 ms step: |residual| ≤ (Δt/2)·TV(net power) in every trial (plus, where "
        "the torque safety layer changed the command, the most work that change can do)",
        share <= 1.0 and first_order is not False,
        f"largest |residual| / bound over {len(pas)} trials: {share:.3f} (residual ≤ "
        f"{max(p['max_abs_residual_J'] for p in pas) * 1e3:.2f} mJ, bounds ≥ "
        f"{min(p['residual_bound_J'] for p in pas) * 1e3:.1f} mJ){conv}{left_out}",
        Source.own("the energy balance behind eq. (19)–(20), all terms accounted"),
        None if nan else share,
        "",
        criterion,
        nan,
    )


def claims(
    cfg: CobotConfig, per: dict, results: dict[str, dict], convergence: dict | None = None
) -> list[Claim]:
    """The claims of paper 002 (§III-A, §IV-C, Fig. 8–13) and our own checks.

    Callable on any set of trials (one repetition, a test's short trials of a broken
    controller, …).

    Args:
        cfg: The configuration of the trials.
        per: The condition means (:func:`~.measures.condition_metrics`).
        results: The trial summaries, label → :func:`~.measures.summarize`.
        convergence: The dt-halving check (:func:`~.trials.dt_convergence`), if it ran.

    Returns:
        One claim per entry of :data:`CLAIMS`, "not evaluated (why)" where the trials it
        compares are missing.
    """
    spec = {s.key: s for s in CLAIMS}
    src = "§IV-C"
    # a trial the torque safety layer stopped (braking/hold law instead of the controller):
    # its ticks count while the fixture was in the loop, i.e. up to the stop
    stopped = {k: r for k, r in results.items() if _stopped_by_safety(r)}
    out = [
        _channel_claim(cfg, results, stopped, spec, src),
        *_chi_claims(cfg, per, src),
        *_condition_claims(cfg, per, spec, src),
        *_passivity_claims(results, stopped, spec, convergence),
    ]
    return settle(CLAIMS, out)


def _stopped_by_safety(result: dict) -> bool:
    """Whether the torque safety layer stopped the trial (a controlled stop began)."""
    kinds = (result["metrics"].get("safety_layer") or {}).get("by_kind", {})
    return "STOP_TRIGGERED" in kinds


def _limited_by_safety(result: dict) -> bool:
    """Whether the torque safety layer changed the controller's command in some cycle."""
    kinds = (result["metrics"].get("safety_layer") or {}).get("by_kind", {})
    return "TORQUE_RATE_LIMITED" in kinds or "TORQUE_LIMITED" in kinds


def evaluate(
    cfg: CobotConfig, results: dict[str, dict], convergence: dict | None = None
) -> tuple[dict, list[Claim]]:
    """(condition metrics, claims) of given trial summaries (label → :func:`summarize`).

    Args:
        cfg: The configuration of the trials.
        results: The trial summaries, label → :func:`~.measures.summarize`.
        convergence: The dt-halving check, if it ran.

    Returns:
        (condition metrics, claims).
    """
    specs = [TrialSpec(**r["spec"]) for r in results.values()]
    per = condition_metrics(results, specs)
    return per, claims(cfg, per, results, convergence)


def seed_study(
    cfg: CobotConfig, specs: list[TrialSpec], results: dict[str, dict], main: list[Claim]
) -> tuple[dict[str, ClaimOverSeeds], str]:
    """Every claim on each patient seed alone: repetition r of every condition uses the same
    patient seed 1000·seed + r, so one repetition of the whole sweep is one seed of the patient
    noise. The paper's statistics (means over the repetitions) stay the main claims; the
    time-step check is not repeated per seed.

    Args:
        cfg: The configuration.
        specs: The trials.
        results: The trial summaries by label.
        main: The claims on all repetitions.

    Returns:
        (claim key → its verdict over the seeds, a note describing the study).
    """
    per_seed = {}
    for r in range(cfg.repetitions):
        sub = {s.label: results[s.label] for s in specs if s.rep == r and s.label in results}
        if sub:
            per_seed[1000 * cfg.seed + r] = evaluate(replace(cfg, repetitions=1), sub)[1]
    keys = [c.key for c in main]
    note = (
        f"every claim on {len(per_seed)} patient seeds ({min(per_seed)}–{max(per_seed)}): the "
        f"{cfg.repetitions} repetitions of the sweep are {cfg.repetitions} seeds of the patient "
        "model (repetition r of every condition uses seed 1000·seed + r), so each seed is "
        "evaluated on its own trial of every condition (the 'holds' column is the paper's "
        f"statistic over all {cfg.repetitions}); the time-step check runs once."
        if per_seed
        else ""
    )
    return over_seeds(per_seed, "1 repetition", keys), note
