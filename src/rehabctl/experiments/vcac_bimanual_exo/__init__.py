"""Paper 000 §III-B / §IV-B: two hands holding a rigid virtual object (exoskeleton or virtual).

Fig. 6–8, Table I; the exoskeleton in the loop (default) or the virtual dynamics only
(``--virtual``).

This module is the experiment's entry (:func:`run`); the virtual variant, the task, the
analysis and the claims are in :mod:`.vcac_bimanual`, which this module imports (never the
other way).

The virtual joint state (Table I mass–dampers + eq. 12) is the reference of the simulated
EXO-UL8-like exoskeleton: the operator's hands push on the wrist cuffs of the MuJoCo model,
six cuff F/T sensors (with noise) are fused into joint torques τ = Σ J_sᵀ W_s, which drive the
admittance, and a computed-torque controller makes the physical joints follow the virtual ones
within the simulator's physical joint limits.

The safety filter (:class:`~rehabctl.safety.SafetyFilter`, limits from :func:`safety_config`)
sits in the loop: the fused joint torques go through its input guard before the controller,
the controller's proposed virtual joint state through its output limiter before the
exoskeleton tracks it. Every intervention is an event counted in ``metrics["safety"]``.
"""

# ruff: noqa: F401 (the virtual variant's names and the parts are re-exported here)
from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import asdict

import numpy as np

from ...engine import Executor
from .. import vcac_bimanual
from ..results import settle
from ..vcac_bimanual import (
    NAME,
    BimanualConfig,
    analyse,
    build,
    relative_coordinates,
    result,
    run_virtual,
    seed_study,
)
from ..vcac_ellipse_robot.claim_checks import safety_claim, safety_spec
from . import config, trials
from .config import BOUND_MARGIN, safety_config
from .trials import exo_trial, inverse_comparison

#: the exoskeleton-in-the-loop experiment's claims: the virtual ones and the safety check
CLAIMS_EXO = (*vcac_bimanual.CLAIMS, safety_spec("the nominal trial needs"))


default_config = vcac_bimanual.default_config
n_trials = vcac_bimanual.n_trials


def run(
    cfg: BimanualConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
):
    """The experiment: the exoskeleton in the loop if ``cfg.robot``, else the virtual trial;
    the seed study runs on ``executor`` with finished seeds kept in the folder ``checkpoint``.

    Args:
        cfg: With ``cfg.robot`` the exoskeleton runs; otherwise the virtual arms.
        progress: Handed to whichever variant runs.
        executor: Handed on as well.
        checkpoint: Likewise.

    Returns:
        That variant's result.
    """
    cfg = cfg or BimanualConfig()
    variant = run_exo if cfg.robot else vcac_bimanual.run
    return variant(cfg, progress, executor, checkpoint)


def run_exo(
    cfg: BimanualConfig,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
):
    """The exoskeleton-in-the-loop trial (one run, in this process) and its inverse
    comparison, then the seed study (virtual, :func:`.vcac_bimanual.seed_study`) on
    ``executor``.

    Args:
        cfg: The bimanual configuration, run with the 14 exoskeleton joints in the loop.
        progress: Receives a label per segment and per seed.
        executor: Executes the seed study; ``cfg.workers`` local ones by default.
        checkpoint: Keeps finished seeds between interrupted starts.

    Returns:
        The exoskeleton variant's result, safety events included.
    """
    robot, con, ctrl, op = build(cfg)
    scfg = safety_config(cfg, robot)
    tr, log, snapshot, tracker = exo_trial(cfg, robot, con, ctrl, op, scfg, progress=progress)
    if progress:
        progress("released")
    metrics = analyse(cfg, robot, ctrl, tr, None, op=op)
    err = np.abs(log["q"] - log["theta"])
    held = (tr.t >= cfg.t_on) & (tr.t < cfg.t_off)
    # the physical hands: relative pose of the simulated exoskeleton w.r.t. the snapshot
    rel_q = relative_coordinates(con, snapshot, log["q"][held][::10])
    metrics.update(
        {
            "joint_tracking_error_max_rad": float(err.max()),
            "joint_tracking_error_rms_rad": float(np.sqrt(np.mean(err**2))),
            "fused_torque_error_rms_Nm": float(
                np.sqrt(np.mean((log["tau"] - log["tau_true"]) ** 2))
            ),
            "torque_saturated_steps": tracker.saturated_steps,
            "exo_gains": asdict(tracker.gains),
            "physical_relative_pose_max_abs_h_held": float(np.abs(rel_q).max()),
            "safety": log["safety"],
        }
    )
    metrics.update(inverse_comparison(cfg, robot, progress))
    out_claims = vcac_bimanual.claims(cfg, metrics)
    out_claims.append(
        safety_claim(
            "the nominal trial needs",
            {"": log["safety"]},
            f"; no soft start; joint bounds the model's ranges ± {BOUND_MARGIN} rad",
        )
    )
    out_claims = settle(CLAIMS_EXO, out_claims)
    extra = {f"q_{j + 1}": log["q"][:, j] for j in range(robot.n)}
    res = result(
        cfg,
        robot,
        con,
        op,
        tr,
        snapshot,
        metrics,
        out_claims,
        mode="exo",
        extra_series=extra,
        declared=CLAIMS_EXO,
        notes=[
            "The physical relative pose deviates by the joint tracking error; "
            "metrics.json reports it (physical_relative_pose_max_abs_h_held).",
            "The safety filter sits between the fused torques and the controller and between "
            "the controller and the exoskeleton; its events are in metrics.json (safety).",
        ],
    )
    res.parameters["safety"] = scfg.describe()
    res.seed_study, res.seed_note = seed_study(cfg, out_claims, progress, executor, checkpoint)
    return res


__all__ = ["NAME", "default_config", "n_trials", "run", "run_exo"]
