"""Paper 002 §II: payload maps of the Panda (Fig. 2) and placement of a figure-eight (§II).

Maps of the payload index P_z = F_z,max (eq. 3; the downward-load bound and eq. 3 as printed)
for the handle (0.2 kg, on the flange) held down, horizontal (pointing +x) and up, on a 3-D grid
(default 20×20×10 over x, y ∈ [−0.9, 0.9] m, z ∈ [−0.3, 1.2] m; ``fine=True``: 40×40×20),
then the optimal placement of a horizontal figure-eight (lemniscate of Gerono 0.30 m × 0.15 m
at z = 0.3 m, 120 points) by translation in x, y, rotation about its centroid and orientation,
maximising π = min_k P_z(φ_k); the same with the manipulability index m(q) = √det(JJᵀ). The
optimiser runs on a dedicated map layer at the path's height (0.03 m spacing; ``fine``: 0.02 m)
and its answer is re-computed without interpolation (IK at every path point).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import asdict

from ... import placement as pl
from ...engine import Executor, LocalExecutor
from ...placement.figures import figure_map_3d, figure_map_slices, figure_placement
from ...robots import panda
from ..results import ExperimentResult
from . import claim_checks, config, measures, report, trials
from .claim_checks import (
    CLAIMS,
    EXACT_SHARE,
    RECOVERED_MAX,
    VARIES_REL,
    VARIES_SHARE,
    _exact_claim,
    _fmt,
    _unreachable_claim,
    claims,
)
from .config import (
    COARSE,
    FINE,
    NAME,
    PathConfig,
    PlacementConfig,
    _grid,
    _layer_grid,
    default_config,
    n_trials,
)
from .measures import _compare, _consistency, _far_point, _summary
from .report import _notes


def run(
    cfg: PlacementConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> ExperimentResult:
    """The experiment; maps, searches, exact checks and audits run as tasks on ``executor``
    (default: ``cfg.workers`` local processes), map tasks checkpointed in ``checkpoint``.

    Args:
        cfg: Coarse maps unless a :class:`PlacementConfig` says otherwise.
        progress: Ticks per map, layer, search, exact check and audit.
        executor: The map and search tasks' engine; closed here if created here.
        checkpoint: Holds the map tasks once computed.

    Returns:
        Fig. 2 and the placements, with their claims.
    """
    cfg = cfg or PlacementConfig()
    ex = executor or LocalExecutor(cfg.workers)
    try:
        return _run(cfg, progress or (lambda _w: None), ex, checkpoint)
    finally:
        if executor is None:
            ex.close()


def _run(cfg: PlacementConfig, tick, ex: Executor, checkpoint) -> ExperimentResult:
    robot = panda()
    arm = pl.Arm.from_robot(robot)
    grid = _grid(cfg)
    maps, layers, points, path_info, z_path = trials.maps_and_layers(
        cfg, arm, grid, tick, ex, checkpoint
    )
    res_p, res_m, t_opt = trials.placements(cfg, points, layers, tick, ex)
    exact = trials.exact_check(arm, points, layers, res_p, ex, checkpoint)
    tick("exact check")
    audit = trials.audit(cfg, arm, maps, ex, checkpoint)
    far = _far_point(arm, maps[cfg.orientations[0]].rotation)
    tick("audit")

    metrics = {
        "maps": {o: m.summary() for o, m in maps.items()},
        "layers": {o: m.summary() for o, m in layers.items()},
        "placement_payload": res_p.as_dict(),
        "placement_manipulability": res_m.as_dict(),
        "placement_seconds": t_opt,
        "exact_check": {
            o: ({k: v for k, v in e.items() if k != "placed_points"} if e else None)
            for o, e in exact.items()
        },
        "unreachable_audit": audit,
        "point_2m_away": far,
        "orientation_comparison": _compare(maps, cfg),
        "consistency": _consistency(maps),
        "path": {**path_info, "n_points": len(points), "z_m": z_path},
    }
    return ExperimentResult(
        name=NAME,
        title="Cobot payload maps and exercise placement (paper 002 §II, Fig. 2)",
        summary=_summary(cfg, grid, res_p),
        parameters={
            "config": asdict(cfg),
            "robot": robot.summary(),
            "orientations": {o: maps[o].rotation.tolist() for o in maps},
            "ik_options": asdict(pl.IKOptions()),
            "map_defaults": {
                "redundancy": "payload",
                "restarts": pl.maps.RESTARTS,
                "probes": pl.maps.PROBES,
                "passes": pl.maps.PASSES,
            },
        },
        metrics=metrics,
        claims=claims(metrics, res_p, res_m, exact, cfg),
        figures={
            "fig2_map_slices": figure_map_slices(maps),
            "fig2_map_3d": figure_map_3d(maps),
            "fig3_placement": figure_placement(res_p, layers, points),
            "fig3_placement_manipulability": figure_placement(
                res_m, layers, points, index="manipulability"
            ),
        },
        captions=report.CAPTIONS,
        series=report.series(maps, layers, exact),
        notes=_notes(cfg, metrics),
        declared=CLAIMS,
        seed_note=(
            "one seed: this experiment has no operator or patient noise (its seed only picks "
            "the IK probes and the optimiser's population), so its claims are not repeated "
            "over seeds."
        ),
    )


__all__ = [
    "CLAIMS",
    "COARSE",
    "EXACT_SHARE",
    "FINE",
    "NAME",
    "RECOVERED_MAX",
    "VARIES_REL",
    "VARIES_SHARE",
    "PathConfig",
    "PlacementConfig",
    "_compare",
    "_consistency",
    "_exact_claim",
    "_far_point",
    "_fmt",
    "_grid",
    "_layer_grid",
    "_notes",
    "_run",
    "_summary",
    "_unreachable_claim",
    "claim_checks",
    "claims",
    "config",
    "default_config",
    "measures",
    "n_trials",
    "report",
    "run",
    "trials",
]
