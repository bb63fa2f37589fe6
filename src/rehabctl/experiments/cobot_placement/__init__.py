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
import time
from collections.abc import Callable
from dataclasses import asdict

import numpy as np

from ... import placement as pl
from ...engine import Executor, LocalExecutor, Task
from ...placement.figures import figure_map_3d, figure_map_slices, figure_placement
from ...robots import panda
from ..results import ExperimentResult
from . import claim_checks, config, measures, report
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
    (default: ``cfg.workers`` local processes), map tasks checkpointed in ``checkpoint``."""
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
    maps: dict[str, pl.PayloadMap] = {}
    for o in cfg.orientations:
        maps[o] = pl.compute_map(arm, grid, o, seed=cfg.seed, executor=ex, checkpoint=checkpoint)
        tick(f"map {o}")
    points, path_info = pl.figure_eight(
        cfg.path.n_points, width=cfg.path.width, height=cfg.path.height, center=cfg.path.center
    )
    z_path = float(np.mean(points[:, 2]))
    layers: dict[str, pl.PayloadMap] = {}
    for o in cfg.orientations:
        layers[o] = pl.compute_map(
            arm, _layer_grid(cfg, z_path), o, seed=cfg.seed, executor=ex, checkpoint=checkpoint
        )
        tick(f"layer {o}")
    search = pl.SearchOptions(
        grid_step=cfg.grid_step,
        grid_angle=np.radians(cfg.grid_angle_deg),
        popsize=cfg.popsize,
        maxiter=cfg.maxiter,
        seed=cfg.seed,
    )
    t0 = time.perf_counter()
    res_p = pl.optimise_placement(points, layers, index="payload", options=search, executor=ex)
    t_opt = time.perf_counter() - t0
    tick("placement (payload index)")
    res_m = pl.optimise_placement(
        points, layers, index="manipulability", options=search, executor=ex
    )
    tick("placement (manipulability)")
    placed = {o: r for o, r in res_p.per_orientation.items() if r.best is not None}
    evaluations = ex.map(
        (
            Task(
                f"exact_{o}",
                pl.evaluate_path,
                (arm, r.best.apply(points, res_p.centroid), layers[o].rotation),
                {"pmap": layers[o]},
            )
            for o, r in placed.items()
        ),
        checkpoint=checkpoint,
    )
    exact = dict.fromkeys(res_p.per_orientation)
    for o, ev in zip(placed, evaluations, strict=True):
        exact[o] = {
            "pi": ev.pi("payload"),
            "status_counts": {
                pl.Status(s).name.lower(): int(np.sum(ev.status == s)) for s in np.unique(ev.status)
            },
            "fz_down_min_N": float(np.nanmin(ev.fz_down))
            if np.any(np.isfinite(ev.fz_down))
            else None,
            "placed_points": ev.points,
        }
    tick("exact check")
    audits = ex.map(
        (
            Task(
                f"audit_{o}",
                pl.audit_unreachable,
                (arm, maps[o]),
                {"samples": cfg.audit_samples, "seeds": cfg.audit_seeds, "rng_seed": cfg.seed},
            )
            for o in cfg.orientations
        ),
        checkpoint=checkpoint,
    )
    audit = dict(zip(cfg.orientations, audits, strict=True))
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
    series = {f"map_{o}": m.columns() for o, m in maps.items()}
    series.update({f"layer_{o}": m.columns() for o, m in layers.items()})
    for o, e in exact.items():
        if e:
            P = e["placed_points"]
            series[f"placed_path_{o}"] = {"x": P[:, 0], "y": P[:, 1], "z": P[:, 2]}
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
        captions={
            "fig2_map_slices": "Payload index F_z,max (downward load) on horizontal slices and the "
            "x–z plane through the base, per handle orientation (cf. paper Fig. 2); grey: not "
            "reached by IK, white: beyond the reach bound, black dots: reached only at a limit.",
            "fig2_map_3d": "Reached grid points coloured by F_z,max (cf. paper Fig. 2).",
            "fig3_placement": "Optimal placement of the figure-eight per orientation (red) with the "
            "runner-ups (orange) on the map layer at the path height; below, the brute-force "
            "landscape (best π over ψ) over the centroid position (paper 002 §II; the paper has "
            "no figure of the placement, its Fig. 3 is the methodology's flowchart).",
            "fig3_placement_manipulability": "The same with the manipulability index "
            "m(q) = √det(JJᵀ) of the authors' earlier work.",
        },
        series=series,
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
]
