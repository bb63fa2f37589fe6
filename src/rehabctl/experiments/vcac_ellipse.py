"""Paper 000 §III-A / §IV-A: path-guided reaching on an ellipse with a restoring field.

A 10 kg / 15 N·s/m virtual point in 3-D is constrained to the ellipse of eq. (20)
(a = 0.15 m along x₁, b = 0.20 m along x₂, centre (0, −0.45) m, plane x₃ = 0) while a simulated
operator tries to follow the *target* ellipse — the same ellipse turned 90° (a = 0.20 m,
b = 0.15 m) — starting at its left-most point (−0.20, −0.45) m, for 30 s per trial and
γ ∈ {0, 0.3, 0.7, 1}. The restoring field is the linear transversal law v_i = −ωₙ² h_i − 2ζωₙ ḣ_i
with ωₙ = 5 rad/s, ζ = 1 (not printed in the paper; chosen and stated here). Every trial uses
the same operator and the same noise seed, so the γ are compared on the same intent.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import matplotlib

matplotlib.use("Agg")
import functools
import itertools
import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

from .. import constraints
from ..control import LinearTransversal, VirtualConstraintController
from ..dynamics import MassDamper
from ..engine import Executor
from ..errors import ParameterError
from ..sim.operator import BandLimitedNoise, EllipseIntent, ImpedanceOperator
from ..sim.virtual import Trace, VirtualLoop
from .results import (
    Claim,
    ClaimOverSeeds,
    ClaimSpec,
    ExperimentResult,
    Source,
    over_seeds,
    settle,
)
from .seeds import run_seeds

NAME = "vcac-ellipse"


@dataclass(frozen=True)
class OperatorConfig:
    stiffness: float = 300.0  # N/m, human endpoint stiffness in posture (few hundred N/m)
    damping: float = 30.0  # N s/m
    max_force: float = 60.0  # N
    noise_std: float = 2.0  # N per axis
    noise_cutoff_hz: float = 2.0
    period: float = 30.0  # s per loop of the target ellipse (paper: ~30 s per trial)


@dataclass(frozen=True)
class EllipseConfig:
    mass: float = 10.0  # kg (paper 000 §III-A.1)
    damping: float = 15.0  # N s/m
    center: tuple[float, float] = (0.0, -0.45)  # m, both ellipses
    constraint_axes: tuple[float, float] = (0.15, 0.20)  # m (a along x1, b along x2), eq. (20)
    target_axes: tuple[float, float] = (0.20, 0.15)  # m: the constraint turned by 90°
    start: tuple[float, float, float] = (-0.20, -0.45, 0.0)  # target's left-most point
    gammas: tuple[float, ...] = (0.0, 0.3, 0.7, 1.0)
    duration: float = 30.0  # s
    dt: float = 1e-3  # s (1 kHz)
    omega_n: float = 5.0  # rad/s, restoring field
    zeta: float = 1.0
    max_correction: float = 200.0  # N, bound on ‖u − τ‖
    settle: float = 2.0  # s: statistics exclude the first seconds
    converged: float = 5.0  # s: (1 + ωₙt)e^{−ωₙt}·0.78 < 1e-8 from here on, for γ = 1
    seed: int = 0
    seeds: int = 10  # the claims are evaluated on seeds seed … seed + seeds − 1
    workers: int = 2  # processes for the seeds (when run without an executor)
    robot: bool = False  # robot in the loop (UR10 in MuJoCo) instead of perfect tracking
    operator: OperatorConfig = field(default_factory=OperatorConfig)


def default_config(seed: int | None = None, robot: bool = False) -> EllipseConfig:
    cfg = EllipseConfig()
    return replace(cfg, seed=cfg.seed if seed is None else seed, robot=robot)


def n_trials(cfg: EllipseConfig) -> int:
    """Progress ticks: the main seed's trials (one per γ with the robot), then one per other
    seed of the seed study."""
    return (len(cfg.gammas) if cfg.robot else 1) + max(cfg.seeds, 1) - 1


def build_controller(cfg: EllipseConfig, backend: str = "auto") -> VirtualConstraintController:
    gains = LinearTransversal.from_natural_frequency(cfg.omega_n, cfg.zeta, 2).gains
    return VirtualConstraintController(
        MassDamper([cfg.mass] * 3, [cfg.damping] * 3),
        constraints.Ellipse(cfg.center, cfg.constraint_axes),
        gains,
        strength=1.0,
        max_correction=cfg.max_correction,
        backend=backend,
    )


def build_operator(cfg: EllipseConfig) -> ImpedanceOperator:
    o = cfg.operator
    return ImpedanceOperator(
        EllipseIntent(cfg.center, cfg.target_axes, period=o.period, phase=np.pi),
        stiffness=o.stiffness,
        damping=o.damping,
        max_force=o.max_force,
        noise=BandLimitedNoise(o.noise_std, o.noise_cutoff_hz),
    )


def run(
    cfg: EllipseConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> ExperimentResult:
    """All trials (virtual only: perfect tracking, as the paper assumes), then the claims on
    ``cfg.seeds`` operator-noise seeds (:func:`seed_study`: one task per seed on ``executor``,
    default ``cfg.workers`` local processes; finished seeds kept in the folder
    ``checkpoint``). The main seed's four γ trials take well under a second and run here."""
    cfg = cfg or EllipseConfig()
    if cfg.robot:
        raise ParameterError(
            "vcac_ellipse.run is the virtual variant; run the UR10 in the loop with "
            "rehabctl.experiments.vcac_ellipse_robot.run"
        )
    ctrl = build_controller(cfg)
    op = build_operator(cfg)
    traces = virtual_trials(cfg, ctrl)
    if progress:
        progress(f"γ ∈ {list(cfg.gammas)}")
    metrics, out_claims = evaluate(cfg, traces)
    study, note = seed_study(cfg, out_claims, progress, executor=executor, checkpoint=checkpoint)
    return ExperimentResult(
        name=NAME,
        title="VCAC path-guided reaching on an ellipse (paper 000, Fig. 4–5)",
        summary=(
            f"Virtual point m = {cfg.mass} kg, b = {cfg.damping} N·s/m in 3-D, constrained to the "
            f"ellipse of eq. (20) (a = {cfg.constraint_axes[0]} m, b = {cfg.constraint_axes[1]} m) "
            f"while a simulated operator follows the target ellipse turned by 90°; "
            f"γ ∈ {list(cfg.gammas)}, {cfg.duration:g} s per trial at {1 / cfg.dt:g} Hz, restoring "
            f"field ωₙ = {cfg.omega_n} rad/s, ζ = {cfg.zeta}. Virtual only (perfect tracking). "
            f"Figures and the 'holds' column: seed {cfg.seed}."
        ),
        parameters={"config": asdict(cfg), "operator_model": op.describe(), "mode": "virtual"},
        metrics=metrics,
        claims=out_claims,
        figures={
            "fig4_transversal": figure4(traces, cfg),
            "fig5_trajectories": figure5(traces, cfg, ctrl),
        },
        captions={
            "fig4_transversal": CAPTION_FIG4.format(settle=cfg.settle),
            "fig5_trajectories": "x₁–x₂ trajectories (blue) with the constraint (red) and target "
            "(green) ellipses; red arrows: restoring force A#(v − L_f²h); orange arrows: "
            "transversal operator force along the constraint's normal (cf. paper 000 Fig. 5).",
        },
        series={f"gamma_{g:g}": traces[g].columns() for g in cfg.gammas},
        notes=list(NOTES),
        seed_study=study,
        seed_note=note,
        declared=CLAIMS,
    )


CAPTION_FIG4 = (
    "Transversal states h₁, h₂ of eq. (20) and transversal operator force N(x)τ (eq. 25) per γ "
    "(cf. paper 000 Fig. 4, which shows γ = 0.7 and 1); grey band: the first {settle:g} s, left "
    "out of the statistics."
)

NOTES = (
    "The restoring-field gains are not printed in the paper; ωₙ = 5 rad/s, ζ = 1 are ours "
    "(docs: Defaults).",
    "The operator is a model (impedance towards an intent point going round the target "
    "ellipse in 30 s, band-limited noise, saturation); its parameters are in metrics.json "
    "(docs: Operator and patient models).",
    "Inverse: dynamically consistent A# = Jᵀ(JM⁻¹Jᵀ)⁻¹ (equal to Moore–Penrose here, since "
    "M = 10 I).",
    "Distances to the ellipses are exact (closest point on the curve), not the first-order "
    "|h₁|/‖∇h₁‖.",
)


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
    per seed."""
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


def distance_to(ellipse: constraints.Ellipse, x: np.ndarray) -> np.ndarray:
    """Exact distance [m] of each row of x to an ellipse (:meth:`Ellipse.distance`)."""
    return ellipse.distance(x)


def trial_metrics(tr: Trace, cfg: EllipseConfig, target: constraints.Ellipse, con) -> dict:
    """Per-trial statistics (t ≥ ``cfg.settle`` unless named otherwise); distances exact [m]."""
    late = tr.t >= cfg.settle
    conv = tr.t >= cfg.converged
    ntau = np.linalg.norm(tr.transversal_force, axis=1)
    dev = distance_to(con, tr.theta)
    to_target = distance_to(target, tr.theta)
    return {
        "rms_h1": float(np.sqrt(np.mean(tr.h[late, 0] ** 2))),
        "rms_h2": float(np.sqrt(np.mean(tr.h[late, 1] ** 2))),
        "max_abs_h1": float(np.max(np.abs(tr.h[late, 0]))),
        "max_abs_h2": float(np.max(np.abs(tr.h[late, 1]))),
        "max_abs_h_converged": float(np.max(np.abs(tr.h[conv]))) if conv.any() else None,
        "max_distance_converged_m": float(np.max(dev[conv])) if conv.any() else None,
        "rms_deviation_m": float(np.sqrt(np.mean(dev[late] ** 2))),
        "rms_distance_to_target_m": float(np.sqrt(np.mean(to_target[late] ** 2))),
        "mean_transversal_operator_force_N": float(np.mean(ntau[late])),
        "peak_transversal_operator_force_N": float(np.max(ntau[late])),
        "mean_restoring_force_N": float(np.mean(np.linalg.norm(tr.restoring[late], axis=1))),
        "max_correction_gamma0_N": float(np.max(np.linalg.norm(tr.u - tr.tau, axis=1)))
        if np.all(tr.gamma == 0.0)
        else None,
        "mean_operator_force_N": float(np.mean(np.linalg.norm(tr.tau[late], axis=1))),
        "saturated_steps": int(np.sum(tr.saturated)),
        "masked_row_steps": int(np.sum(tr.masked_rows > 0)),
    }


#: cell size of the transversal state (h₁ [-], ḣ₁ [1/s]) at which the partial trials' restoring
#: forces are compared, and the samples each trial needs in a cell for it to count
RESTORING_CELL = 0.02
RESTORING_MIN_SAMPLES = 30
#: the median ratio of the two trials' restoring forces at equal state must lie in this band;
#: γ itself differs 2.33× between the trials, so a field scaled with γ would give 0.43
RESTORING_BAND = (0.8, 1.25)


def restoring_comparison(a: Trace, b: Trace, settle: float) -> dict:
    """The restoring force of two trials compared at equal transversal state (paper 000 §IV-A:
    "only a function of the system's state, resulting in minimal variation in the two partially
    constrained trials").

    Samples (t ≥ ``settle``) are grouped in cells of (h₁, ḣ₁) of :data:`RESTORING_CELL`; in
    every cell both trials visit with ≥ :data:`RESTORING_MIN_SAMPLES` samples, the ratio of the
    mean in-plane restoring force ‖A#(v − L_f²h)‖ of trial ``a`` to that of ``b``. Returns the
    median and 10–90 % of the ratios, the cells compared, and both trials' plain means (which
    differ because the trials visit different states).
    """
    cells: dict[tuple[int, ...], dict[str, tuple[float, int]]] = {}
    means = {}
    for key, tr in (("a", a), ("b", b)):
        late = tr.t >= settle
        r = np.linalg.norm(tr.restoring[late, :2], axis=1)
        means[key] = float(np.mean(r)) if len(r) else math.nan
        if not len(r):
            continue
        state = np.column_stack([tr.h[late, 0], tr.hdot[late, 0]])
        ij = np.floor(state / RESTORING_CELL).astype(np.int64)
        keys, inv = np.unique(ij, axis=0, return_inverse=True)
        inv = inv.ravel()
        for cell, total, count in zip(
            map(tuple, keys), np.bincount(inv, r), np.bincount(inv), strict=True
        ):
            cells.setdefault(cell, {})[key] = (total / count, int(count))
    ratios = np.array(
        [
            c["a"][0] / c["b"][0]
            for c in cells.values()
            if len(c) == 2
            and min(c["a"][1], c["b"][1]) >= RESTORING_MIN_SAMPLES
            and c["b"][0] > 0.0
        ]
    )
    has = len(ratios) > 0
    return {
        "cells_compared": len(ratios),
        "median_ratio": float(np.median(ratios)) if has else None,
        "ratio_p10": float(np.percentile(ratios, 10)) if has else None,
        "ratio_p90": float(np.percentile(ratios, 90)) if has else None,
        "mean_restoring_a_N": means["a"],
        "mean_restoring_b_N": means["b"],
    }


@functools.lru_cache(maxsize=4)
def _loop(cfg: EllipseConfig) -> VirtualLoop:
    """The compiled closed loop of a configuration (its seed only selects the noise, so the
    loop is built once per process for every seed: call with ``seed = 0``)."""
    return VirtualLoop(build_controller(cfg), build_operator(cfg), cfg.dt)


def virtual_trials(
    cfg: EllipseConfig, ctrl: VirtualConstraintController | None = None
) -> dict[float, Trace]:
    """One virtual trial per γ (perfect tracking), all on the same operator noise (cfg.seed).

    ``ctrl`` (default :func:`build_controller`) lets a test run a modified law.
    """
    loop = (
        _loop(replace(cfg, seed=0))
        if ctrl is None
        else VirtualLoop(ctrl, build_operator(cfg), cfg.dt)
    )
    return {g: loop.run(cfg.start, cfg.duration, g, seed=cfg.seed) for g in cfg.gammas}


def analyse(cfg: EllipseConfig, traces: dict[float, Trace]) -> dict:
    """The metrics of a set of trials (γ → trace): per γ, and the restoring comparison of the
    partially constrained trials (the smallest and largest γ in (0, 1))."""
    con = constraints.Ellipse(cfg.center, cfg.constraint_axes)
    target = constraints.Ellipse(cfg.center, cfg.target_axes)
    per = {f"{g:g}": trial_metrics(tr, cfg, target, con) for g, tr in traces.items()}
    partial = sorted(g for g in traces if 0.0 < g < 1.0)
    comp = (
        {
            "gammas": [partial[0], partial[-1]],
            **restoring_comparison(traces[partial[0]], traces[partial[-1]], cfg.settle),
        }
        if len(partial) >= 2
        else None
    )
    return {"per_gamma": per, "restoring_comparison": comp}


def evaluate(cfg: EllipseConfig, traces: dict[float, Trace]) -> tuple[dict, list[Claim]]:
    """(metrics, claims) of given virtual trials — apart from running them, so the claims can
    be evaluated on any trial data (the tests feed trials of deliberately broken controllers)."""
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
#: each step up in γ must change the RMS deviation / the transversal force by ≥ 10 %
ORDER_MARGIN = 0.10
#: γ = 0 follows the target: RMS distance to the target ≤ this fraction of that to Ω
FOLLOW_RATIO = 0.5


def _ordered(values: list[float], decreasing: bool) -> tuple[bool, float | None]:
    """Strict order with :data:`ORDER_MARGIN`; returns (holds, worst successive ratio)."""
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


def claims(metrics: dict, cfg: EllipseConfig) -> list[Claim]:
    """The claims of paper 000 §IV-A (Fig. 4–5) and our own checks, from :func:`analyse`:
    one per entry of :data:`CLAIMS`, "not evaluated (why)" where the trials it needs are
    missing."""
    per = metrics["per_gamma"]
    gs = [g for g in (f"{g:g}" for g in sorted(cfg.gammas)) if g in per]
    spec = {s.key: s for s in CLAIMS}
    out = []
    if "1" not in per:
        out.append(spec["gamma1_on_constraint"].not_evaluated("no γ = 1 trial"))
    elif per["1"]["max_distance_converged_m"] is None:
        out.append(
            spec["gamma1_on_constraint"].not_evaluated(
                f"the γ = 1 trial ({cfg.duration:g} s) ends before t = {cfg.converged:g} s, "
                "where the claim starts"
            )
        )
    else:
        v = per["1"]["max_distance_converged_m"]
        out.append(
            Claim(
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
        )
    few = f"{len(gs)} γ trial(s): an order needs two or more"
    dev = [per[g]["rms_deviation_m"] for g in gs]
    ok, worst = _ordered(dev, decreasing=True)
    out.append(
        Claim(
            "deviation_decreases",
            "the RMS (exact) distance to the constraint decreases as γ grows, by ≥ "
            f"{ORDER_MARGIN:.0%} per step",
            ok,
            ", ".join(f"γ={g}: {d * 1e3:.3g} mm" for g, d in zip(gs, dev, strict=True)),
            Source.paper("000", "§IV-A, Fig. 5"),
            worst,
            "",
            f"largest ratio of successive RMS distances ≤ {1 - ORDER_MARGIN:g}",
            "" if len(gs) >= 2 else few,
        )
    )
    f = [per[g]["mean_transversal_operator_force_N"] for g in gs]
    ok, worst = _ordered(f, decreasing=False)
    out.append(
        Claim(
            "operator_force_grows",
            "the operator's mean transversal force grows with γ for the same intent, by ≥ "
            f"{ORDER_MARGIN:.0%} per step",
            ok,
            ", ".join(f"γ={g}: {x:.2f} N" for g, x in zip(gs, f, strict=True)),
            Source.paper("000", "§IV-A, Fig. 5 caption"),
            worst,
            "",
            f"smallest ratio of successive forces ≥ {1 + ORDER_MARGIN:g}",
            "" if len(gs) >= 2 else few,
        )
    )
    comp = metrics.get("restoring_comparison")
    if comp is None:
        out.append(
            spec["restoring_state_function"].not_evaluated(
                "fewer than two partially constrained trials (0 < γ < 1) to compare"
            )
        )
    elif comp["median_ratio"] is None:
        ga, gb = comp["gammas"]
        out.append(
            spec["restoring_state_function"].not_evaluated(
                f"no cell of the transversal state visited by both the γ = {ga:g} and the "
                f"γ = {gb:g} trial with ≥ {RESTORING_MIN_SAMPLES} samples"
            )
        )
    else:
        r = comp["median_ratio"]
        lo, hi = RESTORING_BAND
        ga, gb = comp["gammas"]
        out.append(
            Claim(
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
        )
    if "0" not in per:
        out.append(spec["gamma0_follows_target"].not_evaluated("no γ = 0 trial"))
        out.append(spec["gamma0_u_equals_tau"].not_evaluated("no γ = 0 trial"))
        return settle(CLAIMS, out)
    p0 = per["0"]
    ratio = p0["rms_distance_to_target_m"] / max(p0["rms_deviation_m"], 1e-300)
    out.append(
        Claim(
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
    )
    c0 = p0.get("max_correction_gamma0_N")
    out.append(
        Claim(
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
        if c0 is not None
        else spec["gamma0_u_equals_tau"].not_evaluated("the γ = 0 trial logged no u − τ")
    )
    return settle(CLAIMS, out)


def seed_claims(cfg: EllipseConfig, seed: int) -> list[Claim]:
    """The claims of one seed on the virtual trials — a top-level function of (configuration,
    seed), so that seeds can run in worker processes (:func:`~.seeds.run_seeds`)."""
    cfg = replace(cfg, seed=seed, robot=False)
    return evaluate(cfg, virtual_trials(cfg))[1]


def figure4(traces: dict[float, Trace], cfg: EllipseConfig):
    gs = list(traces)
    fig, axes = plt.subplots(3, len(gs), figsize=(3.6 * len(gs), 7.5), sharex=True, squeeze=False)
    for j, g in enumerate(gs):
        tr = traces[g]
        axes[0, j].plot(tr.t, tr.h[:, 0], color="C0")
        axes[1, j].plot(tr.t, tr.h[:, 1] * 1e3, color="C0")
        axes[2, j].plot(tr.t, tr.transversal_force[:, 0], label="row 1 (ellipse)", color="C1")
        axes[2, j].plot(tr.t, tr.transversal_force[:, 1], label="row 2 (plane)", color="C2", lw=0.8)
        axes[0, j].set_title(f"γ = {g:g}")
        axes[2, j].set_xlabel("t [s]")
        for i in range(3):
            axes[i, j].grid(alpha=0.3)
            axes[i, j].axvspan(0, cfg.settle, color="0.9", zorder=0)
    axes[0, 0].set_ylabel("h₁ [-]")
    axes[1, 0].set_ylabel("h₂ = x₃ [mm]")
    axes[2, 0].set_ylabel("N(x)τ [N]")
    band = Patch(color="0.9", label=f"t < {cfg.settle:g} s: not in the statistics")
    handles, _ = axes[2, 0].get_legend_handles_labels()
    axes[2, 0].legend(handles=[*handles, band], fontsize=7)
    fig.suptitle("Transversal states and transversal operator force (cf. paper 000 Fig. 4)")
    fig.tight_layout()
    return fig


def figure5(
    traces: dict[float, Trace],
    cfg: EllipseConfig,
    ctrl: VirtualConstraintController,
    ee: dict[float, np.ndarray] | None = None,
):
    gs = list(traces)
    con = constraints.Ellipse(cfg.center, cfg.constraint_axes)
    tgt = constraints.Ellipse(cfg.center, cfg.target_axes)
    fig, axes = plt.subplots(1, len(gs), figsize=(3.6 * len(gs), 4.2), squeeze=False)
    scale = 0.004  # m per N for the arrows
    for j, g in enumerate(gs):
        ax, tr = axes[0, j], traces[g]
        ax.plot(*con.points(400)[:, :2].T, color="red", lw=1.5, label="constraint")
        ax.plot(*tgt.points(400)[:, :2].T, color="green", lw=1.5, label="target")
        ax.plot(tr.theta[:, 0], tr.theta[:, 1], color="C0", lw=1.0, label="trajectory")
        if ee is not None:
            ax.plot(ee[g][:, 0], ee[g][:, 1], color="0.4", lw=0.7, ls="--", label="robot grip")
        idx = np.arange(int(cfg.settle / cfg.dt), len(tr.t), int(0.75 / cfg.dt))
        p = tr.theta[idx]
        J = np.array([con.jacobian(x)[0, :2] for x in p])
        nrm = J / np.maximum(np.linalg.norm(J, axis=1, keepdims=True), 1e-12)
        ntau = nrm * tr.transversal_force[idx, :1]
        r = tr.restoring[idx, :2]
        arrows = {"angles": "xy", "scale_units": "xy", "scale": 1, "width": 0.006}
        ax.quiver(
            p[:, 0],
            p[:, 1],
            r[:, 0] * scale,
            r[:, 1] * scale,
            color="red",
            label="restoring force A#(v − L_f²h)",
            **arrows,
        )
        ax.quiver(
            p[:, 0],
            p[:, 1],
            ntau[:, 0] * scale,
            ntau[:, 1] * scale,
            color="orange",
            label="operator's transversal force",
            **arrows,
        )
        ax.set_aspect("equal")
        ax.set_title(f"γ = {g:g}")
        ax.set_xlabel("x₁ [m]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("x₂ [m]")
    handles, labels = axes[0, -1].get_legend_handles_labels()
    fig.suptitle(f"Trajectories; arrows {scale * 1e3:g} mm/N (cf. paper 000 Fig. 5)")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8)
    return fig
