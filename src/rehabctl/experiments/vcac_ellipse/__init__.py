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
from dataclasses import asdict

import matplotlib

matplotlib.use("Agg")
from ...engine import Executor
from ...errors import ParameterError
from ..results import ExperimentResult
from . import claim_checks, config, figures, measures, trials
from .claim_checks import (
    CLAIMS,
    FOLLOW_RATIO,
    ON_CONSTRAINT_M,
    ORDER_MARGIN,
    ROBOT_ON_CONSTRAINT_M,
    _ordered,
    claims,
    converged_missing,
    evaluate,
    seed_claims,
    seed_study,
)
from .config import EllipseConfig, OperatorConfig, default_config, n_trials
from .figures import figure4, figure5
from .measures import (
    RESTORING_BAND,
    RESTORING_CELL,
    RESTORING_MIN_SAMPLES,
    analyse,
    distance_to,
    restoring_comparison,
    trial_metrics,
)
from .trials import _loop, build_controller, build_operator, virtual_trials

NAME = "vcac-ellipse"


def run(
    cfg: EllipseConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> ExperimentResult:
    """All trials (virtual only: perfect tracking, as the paper assumes), then the claims on
    ``cfg.seeds`` operator-noise seeds (:func:`seed_study`: one task per seed on ``executor``,
    default ``cfg.workers`` local processes; finished seeds kept in the folder
    ``checkpoint``). The main seed's four γ trials take well under a second and run here.

    Args:
        cfg: An :class:`EllipseConfig` (default: four γ, 30 s trials, ten seeds).
        progress: Ticked once for the γ trials, then once per further seed.
        executor: Runs one task per seed; default ``cfg.workers`` processes.
        checkpoint: Folder of finished seeds, so that a second start resumes.

    Returns:
        Fig. 4–5, the metrics per γ and the claims on every seed.
    """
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


__all__ = [
    "CAPTION_FIG4",
    "CLAIMS",
    "FOLLOW_RATIO",
    "NAME",
    "NOTES",
    "ON_CONSTRAINT_M",
    "ORDER_MARGIN",
    "RESTORING_BAND",
    "RESTORING_CELL",
    "RESTORING_MIN_SAMPLES",
    "ROBOT_ON_CONSTRAINT_M",
    "EllipseConfig",
    "OperatorConfig",
    "_loop",
    "_ordered",
    "analyse",
    "build_controller",
    "build_operator",
    "claim_checks",
    "claims",
    "config",
    "converged_missing",
    "default_config",
    "distance_to",
    "evaluate",
    "figure4",
    "figure5",
    "figures",
    "measures",
    "n_trials",
    "restoring_comparison",
    "run",
    "seed_claims",
    "seed_study",
    "trial_metrics",
    "trials",
    "virtual_trials",
]
