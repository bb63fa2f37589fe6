"""The vcac-bimanual claims: paper 000's statements on the bimanual task, checked on the trial's metrics, per seed and over seeds."""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np

from ...engine import Executor
from ...robots.models import Robot
from ...sim.virtual import Trace
from ..claims import nan_why
from ..results import Claim, ClaimOverSeeds, ClaimSpec, Source, over_seeds, settle
from ..seeds import run_seeds
from .config import BimanualConfig
from .measures import RECOVERY_END, analyse
from .trials import _virtual_setup, run_virtual


def evaluate(
    cfg: BimanualConfig, robot: Robot, ctrl, tr: Trace, mp=None, mp_ctrl=None, op=None
) -> tuple[dict, list[Claim]]:
    """(metrics, claims) of given trial data — apart from running the trials, so the claims
    can be evaluated on any trial (the tests feed trials of deliberately broken controllers).

    Args:
        cfg: The trial's configuration.
        robot: Its two Table I arms.
        ctrl: The VCAC controller that ran it.
        tr: Its trace (free, held, released).
        mp: The held segment again with the other inverse (or None).
        mp_ctrl: That segment's controller.
        op: The operator whose intents the release claim compares with.

    Returns:
        (metrics of :func:`~.measures.analyse`, claims of :func:`claims`).
    """
    metrics = analyse(cfg, robot, ctrl, tr, mp, mp_ctrl, op)
    return metrics, claims(cfg, metrics)


#: the recovery after a contact must follow eq. (17)'s closed form to this fraction of the
#: deviation it starts from: the midpoint step's global error is O((ωₙΔt)²) = 1e-4 of it
RECOVERY_REL_TOL = 1e-3


#: ‖Jθ̇‖/(‖J‖‖θ̇‖) away from limits: the share of the joint motion that leaves the manifold
TRANSVERSAL_VELOCITY_TOL = 1e-4


#: the hands must travel this far while held for the rigid-object claim to mean anything [m].
#: It guards against a vacuous pass: hands that barely move keep h at its snapshot whatever the
#: law does. 0.1 m (the task's lateral amplitude, ObjectTask.lateral) is our choice: 1e4× the
#: rigidity bound h_tol = 1e-5, so a law that did not hold the object would show it. It fails
#: when either hand's path while held is shorter than 10 cm.
MIN_TRAVEL_M = 0.1


#: after the release the relative hand position must change by this share of the intent's.
#: A rigid coupling keeps the hands' distance fixed (share 0); free hands approach their intents
#: with the admittance's lag, so the mean over the time left is below 1. 50 %, midway between
#: the two, is our choice; γ ignored (the object still held) gives < 0.1
#: (tests/test_claims_can_fail.py).
RELEASE_SHARE = 0.5


#: own check: |work of the constraint forces along Ω| with the dynamic inverse [J] …
WORKLESS_J = 1e-3


#: … and, with Moore–Penrose, at least this share of the operator's work along Ω. With Table
#: I's anisotropic inertias the Moore–Penrose correction is not M-orthogonal to the tangent
#: space, so it does work there; 1 % is our choice of "does work", well above the numerical
#: floor (the dynamic inverse's |W| ≤ WORKLESS_J) and far below what it does (docs: ≈ 35 %).
#: It fails for inertias under which the two inverses coincide (isotropic M: share ≈ 0).
MP_WORK_SHARE = 0.01


#: the experiment's claims, declared up front: every report lists each of them, evaluated or
#: "not evaluated (why)"
CLAIMS = (
    ClaimSpec(
        "object_rigid",
        Source.paper("000", "§IV-B, Fig. 7"),
        "γ = 1 holds the virtual object rigid while it moves (away from joint-limit contacts)",
        "m or rad",
    ),
    ClaimSpec(
        "deviations_at_limits",
        Source.paper("000", "§IV-B, Fig. 7–8 (spikes at the wrist limit)"),
        "deviations occur at joint-limit contacts and only there",
    ),
    ClaimSpec(
        "motion_on_manifold",
        Source.paper("000", "§IV-B (the 14 − 6 dimensional constraint manifold), Fig. 6"),
        "the held motion stays in the tangent space of the constraint manifold",
    ),
    ClaimSpec(
        "released_hands_independent",
        Source.paper("000", "§IV-B, Fig. 6 (4), Fig. 7 (right grey region)"),
        "after γ returns to 0 the hands move independently",
    ),
    ClaimSpec(
        "dynamic_inverse_workless",
        Source.own("the inverse of eq. (12) (docs: Math, dynamic vs Moore–Penrose)"),
        "the dynamically consistent inverse does no work on motion along Ω; Moore–Penrose does",
        "J",
    ),
)


#: why the claims on the held motion away from joint limits cannot be evaluated
NO_FREE = "no sample of the held window away from joint-limit contacts and their recovery windows"


def _rigid_claim(cfg: BimanualConfig, m: dict, spec: dict) -> Claim:
    tol, away = cfg.h_tol, m["max_abs_h_away_from_limits"]
    travel = min(m["right_hand_travel_m"], m["left_hand_travel_m"])
    excl = (
        f"{m['fraction_of_window_excused']:.0%} of the window left out: "
        f"{m['fraction_of_window_at_limits']:.0%} at joint limits, "
        f"{m['fraction_of_window_recovering']:.0%} in the decay after a contact or the switch "
        f"as eq. (17) predicts it, down to {RECOVERY_END * tol:g} (tested in the next claim)"
    )
    if away is None:
        return spec["object_rigid"].not_evaluated(NO_FREE)
    # min() keeps the first of (a number, NaN): a NaN travel would pass the travel bound
    nan = nan_why(
        "the hand travel",
        {"the right hand": m["right_hand_travel_m"], "the left hand": m["left_hand_travel_m"]},
    )
    return Claim(
        "object_rigid",
        f"γ = 1 holds the virtual object rigid while it moves: away from joint-limit contacts "
        f"every coordinate of h stays within {tol:g} (m, rad) of the snapshot, both hands "
        f"travelling ≥ {MIN_TRAVEL_M:g} m ({excl})",
        away <= tol and travel >= MIN_TRAVEL_M,
        f"max |h| position {m['max_abs_h_position_away_from_limits_m'] * 1e3:.2e} mm, "
        f"orientation {np.degrees(m['max_abs_h_orientation_away_from_limits_rad']):.2e}°; "
        f"hand travel {m['right_hand_travel_m']:.2f} m / {m['left_hand_travel_m']:.2f} m; "
        f"object travel {m['object_travel_m']:.2f} m",
        Source.paper("000", "§IV-B, Fig. 7"),
        away,
        "m or rad",
        f"≤ {tol:g}",
        nan,
    )


def _limits_claim(cfg: BimanualConfig, m: dict) -> Claim:
    tol, away = cfg.h_tol, m["max_abs_h_away_from_limits"]
    contacts = m["limit_contacts_s"]
    rec = m["recovery_max_relative_error_vs_closed_form"]
    joints = [", ".join(j) or "—" for j in m.get("limit_contact_joints", [[]] * len(contacts))]
    why_limits = (
        NO_FREE
        if away is None
        else "no joint-limit contact in the held window: no deviation to attribute to one"
        if not contacts
        else nan_why("max |h|", {"the joint-limit contacts": m["max_abs_h_with_limit_contact"]})
    )
    return Claim(
        "deviations_at_limits",
        f"deviations occur at joint-limit contacts and only there: |h| > {tol:g} only during "
        "a contact or the recovery after it, which follows the linear error decay of eq. "
        f"(17) (error ≤ {RECOVERY_REL_TOL:g} of the deviation it starts from)",
        bool(contacts)
        and m["max_abs_h_with_limit_contact"] > tol
        and away is not None
        and away <= tol
        and rec <= RECOVERY_REL_TOL,
        f"{len(contacts)} contacts ("
        + "; ".join(f"{a:.1f}–{b:.1f} s: {j}" for (a, b), j in zip(contacts, joints, strict=True))
        + f"); max |h| with contact {m['max_abs_h_with_limit_contact']:.3f}; recovery vs "
        f"closed form {m['recovery_max_error_vs_closed_form']:.1e} absolute, {rec:.1e} "
        "relative",
        Source.paper("000", "§IV-B, Fig. 7–8 (spikes at the wrist limit)"),
        rec,
        "",
        f"recovery error ≤ {RECOVERY_REL_TOL:g} of the deviation; contacts with |h| > {tol:g}",
        why_limits,
    )


def _manifold_claim(m: dict) -> Claim:
    away = m["max_abs_h_away_from_limits"]
    rv = m["max_relative_transversal_velocity_away_from_limits"]
    return Claim(
        "motion_on_manifold",
        f"the held motion stays in the {m['tangent_space_dimension']}-dimensional tangent "
        f"space (14 joints − 6 constraints): ‖Jθ̇‖/(‖J‖‖θ̇‖) ≤ {TRANSVERSAL_VELOCITY_TOL:g} "
        "away from limits",
        m["tangent_space_dimension"] == 8 and rv <= TRANSVERSAL_VELOCITY_TOL,
        f"dim null(J) = {m['tangent_space_dimension']}; max ‖Jθ̇‖/(‖J‖‖θ̇‖) = {rv:.1e}",
        Source.paper("000", "§IV-B (the 14 − 6 dimensional constraint manifold), Fig. 6"),
        rv,
        "",
        f"≤ {TRANSVERSAL_VELOCITY_TOL:g}",
        NO_FREE if away is None else "",
    )


def _release_claim(cfg: BimanualConfig, m: dict, spec: dict) -> Claim:
    change, want = (
        m["hand_distance_growth_after_release_m"],
        m["intended_hand_distance_growth_after_release_m"],
    )
    if change is None:
        return spec["released_hands_independent"].not_evaluated(
            f"no sample from 2 s after the release (t = {cfg.t_off:g} s) on: the trial "
            f"ends at {cfg.duration:g} s"
        )
    if not want:
        return spec["released_hands_independent"].not_evaluated(
            "the operator's intents ask for no change of the hands' distance (or no "
            "operator model was given)"
        )
    share = change / want
    return Claim(
        "released_hands_independent",
        "after γ returns to 0 the hands move independently: from 2 s after the release "
        f"the distance between them grows by ≥ {RELEASE_SHARE:.0%} of what the "
        "operator's two intents ask for (mean over the time left)",
        share >= RELEASE_SHARE,
        f"hand distance grew by {change * 1e3:.0f} mm on average; the intents' by "
        f"{want * 1e3:.0f} mm (each intent moves {cfg.task.release_out * 1e3:g} mm "
        "outwards)",
        Source.paper("000", "§IV-B, Fig. 6 (4), Fig. 7 (right grey region)"),
        share,
        "",
        f"≥ {RELEASE_SHARE:g}",
    )


def _inverse_claim(m: dict, spec: dict) -> Claim:
    wd, wm = m["tangent_work_dynamic_J"], m["tangent_work_moore_penrose_J"]
    if wd is None or wm is None:
        return spec["dynamic_inverse_workless"].not_evaluated(
            "the held segment was not re-run with the other inverse"
        )
    op_work = m.get("operator_tangent_work_other_inverse_J") or m["operator_tangent_work_J"]
    share = abs(wm) / max(abs(op_work), 1e-300)
    # a NaN Moore–Penrose share fails the criterion, but the figure (|W| dynamic) would not say
    nan = nan_why("the work along Ω", {"Moore–Penrose": wm, "the operator": op_work})
    return Claim(
        "dynamic_inverse_workless",
        f"the dynamically consistent inverse does no work on motion along Ω (|W| ≤ "
        f"{WORKLESS_J * 1e3:g} mJ); Moore–Penrose (as printed) with Table I's anisotropic "
        f"inertias does (|W| ≥ {MP_WORK_SHARE:.0%} of the operator's work along Ω)",
        abs(wd) <= WORKLESS_J and share >= MP_WORK_SHARE,
        f"∫(u−τ)ᵀPθ̇ dt away from limits: dynamic {wd:.1e} J, Moore–Penrose {wm:.2e} J "
        f"({share:.0%} of the operator's {op_work:.2f} J)",
        Source.own("the inverse of eq. (12) (docs: Math, dynamic vs Moore–Penrose)"),
        abs(wd),
        "J",
        f"≤ {WORKLESS_J:g} J and MP share ≥ {MP_WORK_SHARE:g}",
        nan,
    )


def claims(cfg: BimanualConfig, m: dict) -> list[Claim]:
    """The claims of paper 000 §IV-B (Fig. 6–8) and our own checks, from :func:`analyse`.

    Args:
        cfg: The configuration of the trial.
        m: The trial's metrics (:func:`~.measures.analyse`).

    Returns:
        One claim per entry of :data:`CLAIMS`, "not evaluated (why)" where the trial lacks
        what a claim speaks of.
    """
    spec = {s.key: s for s in CLAIMS}
    out = [
        _rigid_claim(cfg, m, spec),
        _limits_claim(cfg, m),
        _manifold_claim(m),
        _release_claim(cfg, m, spec),
        _inverse_claim(m, spec),
    ]
    return settle(CLAIMS, out)


def seed_claims(cfg: BimanualConfig, seed: int) -> list[Claim]:
    """The claims of one seed on the virtual trial (with the Moore–Penrose re-run) — a
    top-level function of (configuration, seed) for worker processes.

    Args:
        cfg: The configuration.
        seed: The operator-noise seed.

    Returns:
        The claims of that seed's trial.
    """
    robot, con, ctrl, op, ctrl_mp, loops = _virtual_setup(replace(cfg, seed=0, robot=False))
    cfg = replace(cfg, seed=seed, robot=False)
    tr, _, mp = run_virtual(cfg, robot, ctrl, con, op, inverse_ctrl=ctrl_mp, loops=loops)
    return evaluate(cfg, robot, ctrl, tr, mp, ctrl_mp, op)[1]


def seed_study(
    cfg: BimanualConfig,
    main_claims: list[Claim],
    progress=None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> tuple[dict[str, ClaimOverSeeds], str]:
    """The claims on seeds cfg.seed … cfg.seed + cfg.seeds − 1, each on the virtual trial (the
    main run's claims are reused for cfg.seed when it is virtual): one task per seed (key
    ``seed-<s>``, the same virtual task for both variants) on ``executor`` (default
    ``cfg.workers`` local processes), ticking ``progress`` once per seed.

    Args:
        cfg: The configuration (its seed, seeds and workers).
        main_claims: The main run's claims.
        progress: Called once per finished seed.
        executor: Where the seeds run (default: ``cfg.workers`` local processes).
        checkpoint: The folder finished seeds are kept in (or None).

    Returns:
        (claim key → its verdict over the seeds, a note describing the study).
    """
    seeds = list(range(cfg.seed, cfg.seed + max(cfg.seeds, 1)))
    todo = seeds if cfg.robot else seeds[1:]
    per = run_seeds(
        seed_claims,
        cfg,
        todo,
        cfg.workers,
        executor,
        progress=progress,
        checkpoint=checkpoint,
        label=" (virtual)",
    )
    if not cfg.robot:
        per[cfg.seed] = main_claims
    note = (
        f"every claim on {len(seeds)} operator-noise seeds ({seeds[0]}–{seeds[-1]}) on the "
        f"virtual trial ({cfg.duration:g} s, plus the Moore–Penrose re-run of the held segment)"
        + (
            f"; the exoskeleton in the loop runs for seed {cfg.seed} only (its 'holds' column), "
            "since one exoskeleton trial costs as much as the ten virtual ones together."
            if cfg.robot
            else "."
        )
    )
    # the virtual trial's claims (the exoskeleton's safety check is not run per seed)
    return over_seeds(per, "virtual", [s.key for s in CLAIMS]), note
