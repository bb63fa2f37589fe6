"""Paper 000 §III-B / §IV-B: two hands holding a rigid virtual object (Fig. 6–8, Table I).

Two anthropomorphic 7-joint arms (example-robot-data's human model, right wrist flexion
limited to −30° as on the EXO-UL8) with joint-space virtual dynamics from Table I. The operator
moves both hands freely (γ = 0) for 5 s, then the relative pose of the wrists is snapshot and
held (γ = 1, eq. 22 with the SO(3)-log chart) while the operator carries the object around for
25 s, then γ = 0 again and the hands let go. The virtual joints are bounded at the model's joint
limits (the physical limits of the exoskeleton), which is what makes the relative pose deviate
when the right wrist reaches its limit (paper Fig. 8).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import replace

from ...engine import Executor
from ...errors import ParameterError
from ..results import ExperimentResult
from . import claim_checks, config, figures, measures, report, trials
from .claim_checks import (
    CLAIMS,
    MIN_TRAVEL_M,
    MP_WORK_SHARE,
    RECOVERY_REL_TOL,
    RELEASE_SHARE,
    TRANSVERSAL_VELOCITY_TOL,
    WORKLESS_J,
    claims,
    evaluate,
    seed_claims,
    seed_study,
)
from .config import (
    NAME,
    TABLE_I_DAMPING,
    TABLE_I_INERTIA,
    WRIST_FLEXION,
    BimanualConfig,
    _other,
    default_config,
    n_trials,
)
from .figures import (
    LABELS,
    SCALE,
    _add_object,
    _short,
    arm_points,
    figure6,
    figure7,
    figure8,
    relative_coordinates,
    render_keyframes,
    shade,
)
from .measures import (
    RECOVERY_END,
    _contact_joints,
    _slice,
    analyse,
    at_limit_mask,
    closed_form_h,
    correction_work,
    hand_positions,
    intended_separation,
    intervals,
    path_length,
    recovery_windows,
    tangent_work,
)
from .report import result
from .trials import _virtual_setup, build, concat, exo_arms, run_virtual, wrist_fk, wrist_motion


def run(
    cfg: BimanualConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> ExperimentResult:
    """The virtual trial (perfect tracking), its claims, and the claims on ``cfg.seeds``
    seeds (one task per seed on ``executor``, default ``cfg.workers`` local processes;
    finished seeds kept in the folder ``checkpoint``). The trial itself is one run whose
    segments start where the previous one ended (no sweep): it runs in this process. The
    exoskeleton-in-the-loop variant is :func:`.vcac_bimanual_exo.run`.

    Args:
        cfg: A :class:`BimanualConfig`; None means Table I's arms and the default task.
        progress: One call per segment of the trial and per extra seed.
        executor: Pool for the seed study (local processes unless given).
        checkpoint: Seeds already done are read back from here.

    Returns:
        Fig. 6–8, the trial's metrics, its claims and those over seeds.
    """
    cfg = cfg or BimanualConfig()
    if cfg.robot:
        raise ParameterError(
            "vcac_bimanual.run is the virtual variant; run the exoskeleton in the loop with "
            "rehabctl.experiments.vcac_bimanual_exo.run"
        )
    robot, con, ctrl, op = build(cfg)
    ctrl_mp = build(replace(cfg, inverse=_other(cfg.inverse)))[2]
    tr, snapshot, mp = run_virtual(
        cfg, robot, ctrl, con, op, inverse_ctrl=ctrl_mp, progress=progress
    )
    metrics, out_claims = evaluate(cfg, robot, ctrl, tr, mp, ctrl_mp, op)
    res = result(cfg, robot, con, op, tr, snapshot, metrics, out_claims, mode="virtual")
    res.seed_study, res.seed_note = seed_study(cfg, out_claims, progress, executor, checkpoint)
    return res


__all__ = [
    "CLAIMS",
    "LABELS",
    "MIN_TRAVEL_M",
    "MP_WORK_SHARE",
    "NAME",
    "RECOVERY_END",
    "RECOVERY_REL_TOL",
    "RELEASE_SHARE",
    "SCALE",
    "TABLE_I_DAMPING",
    "TABLE_I_INERTIA",
    "TRANSVERSAL_VELOCITY_TOL",
    "WORKLESS_J",
    "WRIST_FLEXION",
    "BimanualConfig",
    "_add_object",
    "_contact_joints",
    "_other",
    "_short",
    "_slice",
    "_virtual_setup",
    "analyse",
    "arm_points",
    "at_limit_mask",
    "build",
    "claim_checks",
    "claims",
    "closed_form_h",
    "concat",
    "config",
    "correction_work",
    "default_config",
    "evaluate",
    "exo_arms",
    "figure6",
    "figure7",
    "figure8",
    "figures",
    "hand_positions",
    "intended_separation",
    "intervals",
    "measures",
    "n_trials",
    "path_length",
    "recovery_windows",
    "relative_coordinates",
    "render_keyframes",
    "report",
    "result",
    "run",
    "run_virtual",
    "seed_claims",
    "seed_study",
    "shade",
    "tangent_work",
    "trials",
    "wrist_fk",
    "wrist_motion",
]
