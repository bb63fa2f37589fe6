"""Paper 000 §III-A / §IV-A: reaching on an ellipse with a restoring field (UR10 or virtual).

The UR10 in the loop (default) or the virtual dynamics only (``--virtual``).

This module is the experiment's entry (:func:`run`); the virtual variant, the analysis and the
claims are in :mod:`.vcac_ellipse`, which this module imports (never the other way). With the
robot in the loop (paper 000 §III-A.1, the V-Rex set-up):

The admittance output (the virtual point, m = 10 kg, b = 15 N·s/m) is the reference of a UR10
arm in MuJoCo — a stand-in for the V-Rex's Kawasaki industrial manipulator: differential IK of
the virtual point (tool pointing down), computed-torque joint tracking at 1 kHz, and the
operator's force measured by the simulated F/T sensor at the handle (that reading, not the true
force, feeds the admittance controller). The operator model acts on the real handle.

The safety filter (:class:`~rehabctl.safety.SafetyFilter`, limits from :func:`safety_config`)
sits in the loop as on a real device: the F/T reading goes through its input guard before the
controller, and the controller's proposed (θ, θ̇) through its output limiter before the arm
tracks it. Its limits lie above the task's envelope, so in nominal trials it passes the
proposal through (to rounding) and every intervention it makes is an event counted in
``metrics["per_gamma"][γ]["safety"]``.
"""

# ruff: noqa: F401 (the virtual variant's names and the parts are re-exported here)
from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import asdict

from ...engine import Executor
from .. import vcac_ellipse
from ..results import ExperimentResult
from ..vcac_ellipse import (
    CAPTION_FIG4,
    CLAIMS,
    NAME,
    ROBOT_ON_CONSTRAINT_M,
    EllipseConfig,
    analyse,
    build_controller,
    build_operator,
    claims,
    distance_to,
    figure4,
    figure5,
    seed_study,
)
from . import claim_checks, config, measures, trials
from .claim_checks import (
    CLAIMS_ROBOT,
    robot_claims,
    robot_evaluate,
    robot_seed_claims,
    safety_claim,
)
from .config import TASK_ORIGIN, safety_config
from .measures import interventions, robot_metrics
from .trials import RobotTrials, _collect, gamma_sweep, robot_gamma_trial, robot_trial, robot_trials

default_config = vcac_ellipse.default_config
n_trials = vcac_ellipse.n_trials


def run(
    cfg: EllipseConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
):
    """The experiment: the UR10 in the loop if ``cfg.robot``, else the virtual trials; the
    sweeps (the γ trials with the robot, the seed study) run on ``executor`` with finished
    tasks kept in the folder ``checkpoint``.

    Args:
        cfg: ``cfg.robot`` picks the variant; default the virtual one.
        progress: Passed on to the variant's run.
        executor: Passed on, too.
        checkpoint: And so is the folder of finished tasks.

    Returns:
        What the chosen variant returns.
    """
    cfg = cfg or EllipseConfig()
    variant = run_robot if cfg.robot else vcac_ellipse.run
    return variant(cfg, progress, executor, checkpoint)


def run_robot(
    cfg: EllipseConfig,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> ExperimentResult:
    """The UR10-in-the-loop experiment: the main seed's γ trials (:func:`gamma_sweep`), then
    the seed study with every other seed's four γ trials as one task (:func:`robot_seed_claims`),
    both on ``executor`` (default: the γ trials in this process, the seeds on ``cfg.workers``
    local processes).

    Args:
        cfg: The ellipse's configuration; its ``robot`` flag is set here.
        progress: One tick per γ trial on the UR10, then per seed.
        executor: Where γ trials and seeds run (``cfg.workers`` processes by default).
        checkpoint: None, or where finished γ trials and seeds are stored.

    Returns:
        The UR10 variant's result: virtual claims, the grip point's and the safety check.
    """
    ctrl = build_controller(cfg)
    traces, logs, setup = gamma_sweep(cfg, progress, executor, checkpoint)
    metrics, out_claims = robot_evaluate(cfg, traces, logs, setup["torque_saturated_steps"])
    study, note = seed_study(
        cfg, out_claims, progress, robot_seed_claims, executor=executor, checkpoint=checkpoint
    )
    op, robot, gains, scfg = setup["operator"], setup["robot"], setup["gains"], setup["safety"]
    series = {}
    for g in cfg.gammas:
        cols = traces[g].columns()
        for key in ("ee", "force_true"):
            for i in range(3):
                cols[f"{key}_{i + 1}"] = logs[g][key][:, i]
        series[f"gamma_{g:g}"] = cols
    return ExperimentResult(
        name=NAME,
        title="VCAC path-guided reaching on an ellipse, UR10 in the loop (paper 000, Fig. 4–5)",
        summary=(
            f"As the virtual experiment, but the virtual point (m = {cfg.mass} kg, b = "
            f"{cfg.damping} N·s/m) is the reference of a UR10 in MuJoCo: differential IK, "
            f"computed-torque tracking (ωₙ = {gains.omega_n} rad/s) at {1 / cfg.dt:g} Hz; the "
            "operator pushes the real handle and the admittance controller sees the simulated "
            "F/T sensor's reading (handle weight compensated), through the safety filter's "
            "input guard; the filter's output limiter sits between the controller and the arm. "
            f"Figures and the 'holds' column: seed {cfg.seed}."
        ),
        parameters={
            "config": asdict(cfg),
            "operator_model": op.describe(),
            "mode": "robot",
            "robot": robot.summary(),
            "task_origin_m": list(TASK_ORIGIN),
            "arm_gains": asdict(gains),
            "safety": scfg.describe(),
        },
        metrics=metrics,
        claims=out_claims,
        figures={
            "fig4_transversal": figure4(traces, cfg),
            "fig5_trajectories": figure5(traces, cfg, ctrl, ee={g: logs[g]["ee"] for g in traces}),
        },
        captions={
            "fig4_transversal": CAPTION_FIG4.format(settle=cfg.settle)
            + " Robot in the loop: the force is the measured one.",
            "fig5_trajectories": "Virtual point (blue) and UR10 grip point (grey, dashed) with the "
            "constraint (red) and target (green) ellipses; red arrows: restoring force, orange "
            "arrows: transversal operator force (cf. paper 000 Fig. 5).",
        },
        series=series,
        notes=[
            "The UR10 stands in for the V-Rex's Kawasaki RS-007L (not available as a model).",
            "The measured force includes the handle's unmodelled inertial force m·a, as on a "
            "real device; its RMS error against the true operator force is in metrics.json.",
            "Distances to the ellipses are exact (closest point on the curve).",
        ],
        seed_study=study,
        seed_note=note,
        declared=CLAIMS_ROBOT,
    )


__all__ = ["NAME", "default_config", "n_trials", "run", "run_robot"]
