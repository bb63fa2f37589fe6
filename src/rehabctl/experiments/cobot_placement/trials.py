"""The cobot-placement trials: the payload maps, the placement searches, the exact check of
their answers and the audit of the unreached grid points, as engine tasks."""

from __future__ import annotations

import time

import numpy as np

from ... import placement as pl
from ...engine import Executor, Task
from .config import PlacementConfig, _layer_grid


def maps_and_layers(cfg: PlacementConfig, arm, grid, tick, ex: Executor, checkpoint):
    """The payload maps per orientation, the figure-eight and the map layers at its height.

    Args:
        cfg: The configuration.
        arm: The arm (:class:`rehabctl.placement.Arm`).
        grid: The maps' grid.
        tick: Progress callback, called once per map and layer.
        ex: Where the map tasks run.
        checkpoint: The folder finished map tasks are kept in (or None).

    Returns:
        (maps, layers, points, path_info, z_path): orientation → map, orientation → layer,
        the path's points [m], its description, and its height [m].
    """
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
    return maps, layers, points, path_info, z_path


def placements(cfg: PlacementConfig, points, layers: dict, tick, ex: Executor):
    """The optimal placements of the path by the payload and the manipulability index.

    Args:
        cfg: The configuration (grid step and angle, population, iterations, seed).
        points: The path's points [m].
        layers: Orientation → map layer at the path's height.
        tick: Progress callback, called after each search.
        ex: Where the searches' tasks run.

    Returns:
        (payload result, manipulability result, the payload search's wall time [s]).
    """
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
    return res_p, res_m, t_opt


def exact_check(arm, points, layers: dict, res_p, ex: Executor, checkpoint) -> dict:
    """The payload placements re-computed without interpolation (IK at every path point).

    Args:
        arm: The arm.
        points: The path's points [m].
        layers: Orientation → map layer (its rotation; the map as IK seed).
        res_p: The payload index's placement result.
        ex: Where the checks run.
        checkpoint: The folder finished tasks are kept in (or None).

    Returns:
        Orientation → ``pi``, ``status_counts``, ``fz_down_min_N``, ``placed_points`` (None
        for an orientation without a placement).
    """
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
    return exact


def audit(cfg: PlacementConfig, arm, maps: dict, ex: Executor, checkpoint) -> dict:
    """The audit of each map's unreached grid points (IK from more seeds).

    Args:
        cfg: The configuration (samples, seeds, seed).
        arm: The arm.
        maps: Orientation → payload map.
        ex: Where the audits run.
        checkpoint: The folder finished tasks are kept in (or None).

    Returns:
        Orientation → the audit of :func:`rehabctl.placement.audit_unreachable`.
    """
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
    return dict(zip(cfg.orientations, audits, strict=True))
