"""Benchmarks of the payload maps (``rehabctl placement bench``): points/s/core, map times, and
the IK against ``mink``.

* :func:`payload_throughput` — the payload index with warm-started IK: a serpentine over a
  reachable patch (every point seeded with its neighbour's solution, one IK + F_z,max per
  point), single process, best of ``repeat`` runs → points per second per core.
* :func:`map_timing` — whole maps (:func:`rehabctl.placement.compute_map` with its default
  redundancy resolution, repair passes and probes) on a grid and a number of workers.
* :func:`mink_comparison` — the same targets solved by :class:`~rehabctl.placement.PoseIK` and
  by ``mink`` (:class:`~rehabctl.placement.MinkIK`) from the same seeds: agreement on
  reachability, pose errors, time per solve.

Times are wall-clock on this machine and depend on its load; compare ratios across machines.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .. import placement as pl
from ..robots import panda
from .rich_tables import new_table

#: the 40×40 map's grid spacing over 1.8 m
MAP_SPACING = 1.8 / 39


#: centres [m] of the benchmark patches (z = 0.3 m), inside each orientation's reached region
PATCH_CENTRES = {"down": (0.4, 0.3), "horizontal": (0.4, -0.45), "up": (0.4, 0.3)}


def _patch(
    orientation: str, n: int, spacing: float, centre: tuple[float, float] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Serpentine points of an n×n patch at z = 0.3 m and the orientation's rotation."""
    arm = pl.Arm.from_robot(panda())
    R = pl.orientation(arm, orientation).rotation
    cx, cy = centre or PATCH_CENTRES.get(orientation, (0.4, 0.3))
    half = spacing * (n - 1) / 2
    xs = cx + np.linspace(-half, half, n)
    ys = cy + np.linspace(-half, half, n)
    pts = [(x, y, 0.3) for i, x in enumerate(xs) for y in (ys if i % 2 == 0 else ys[::-1])]
    return np.array(pts), R


def payload_throughput(
    orientation: str = "down",
    n: int = 10,
    spacing: float = MAP_SPACING,
    repeat: int = 3,
    centre: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """Points/s/core of IK (warm-started from the previous, neighbouring point) + F_z,max.

    Only the IK from the neighbour's solution is tried (no retries): points it misses are
    counted in ``reached``.

    Args:
        orientation: The hand orientation's name (:data:`rehabctl.placement.NAMES`).
        n: The patch is n×n points (default 10×10).
        spacing: The distance between neighbours [m] (default the 40×40 map's, 4.6 cm).
        repeat: Timed runs; the fastest counts.
        centre: The patch's (x, y) centre at z = 0.3 m [m]; None for
            ``PATCH_CENTRES[orientation]``.

    Returns:
        ``orientation``, ``points``, ``spacing_m``, ``reached``, ``iterations_per_point``,
        ``seconds`` (the best run's wall time) and ``points_per_second_per_core``.
    """
    arm = pl.Arm.from_robot(panda())
    pts, R = _patch(orientation, n, spacing, centre)
    ik, pay = pl.PoseIK(arm), pl.PayloadIndex(arm)
    start = _start(arm, pts[0], R)  # a solution at the first point (not timed)
    best, reached, iters = np.inf, 0, 0
    for _ in range(repeat):
        q = start
        reached, iters = 0, 0
        t0 = time.perf_counter()
        for p in pts:
            sol = ik.solve_unchecked(p, R, q)
            iters += sol.iterations
            if sol.converged:
                pay.from_data(ik.data)
                reached += 1
                q = sol.q
        best = min(best, time.perf_counter() - t0)
    return {
        "orientation": orientation,
        "points": len(pts),
        "spacing_m": spacing,
        "reached": reached,
        "iterations_per_point": iters / len(pts),
        "seconds": best,
        "points_per_second_per_core": len(pts) / best,
    }


def _start(arm: pl.Arm, p: np.ndarray, R: np.ndarray) -> np.ndarray:
    solver = pl.LayerSolver(arm)
    rng = np.random.default_rng(0)
    seeds = [np.array(arm.home)] + [rng.uniform(arm.lower, arm.upper) for _ in range(30)]
    c, _ = solver.best_of(p, R, seeds)
    return np.array(arm.home) if c is None or c.rank < 1 else c.sol.q


def map_timing(
    grid: pl.WorkspaceGrid | None = None,
    orientations: tuple[str, ...] = pl.NAMES,
    workers: int | None = None,
) -> list[dict[str, Any]]:
    """Wall time of whole maps (default grid 40×40×20) per orientation.

    Args:
        grid: The workspace grid; None for the default :class:`~rehabctl.placement.WorkspaceGrid`.
        orientations: The orientations' names.
        workers: Worker processes for :func:`rehabctl.placement.compute_map`; None for its
            default.

    Returns:
        One row per orientation: grid shape, points, workers, ``seconds``, points per second
        (and per core), and the reached/unreachable/beyond-reach counts and mean iterations.
    """
    arm = pl.Arm.from_robot(panda())
    grid = grid or pl.WorkspaceGrid()
    out = []
    for o in orientations:
        t0 = time.perf_counter()
        m = pl.compute_map(arm, grid, o, workers=workers)
        dt = time.perf_counter() - t0
        s = m.summary()
        out.append(
            {
                "orientation": o,
                "grid": list(grid.shape),
                "points": grid.size,
                "workers": m.meta["workers"],
                "seconds": dt,
                "points_per_second": grid.size / dt,
                "points_per_second_per_core": grid.size / dt / m.meta["workers"],
                "reached": s["ok"] + s["at_limit"],
                "unreachable": s["unreachable"],
                "beyond_reach": s["beyond_reach"],
                "iterations_per_point": float(np.mean(m.iterations)),
            }
        )
    return out


#: the posture-task cost of the second mink set-up (a light regulariser towards home)
MINK_POSTURE_COST = 1e-3


def _solver_stats(rows: list[tuple], seconds: float, samples: int) -> dict[str, Any]:
    """Reached count, limit respect, pose errors, iterations and time of one solver."""
    arr = np.array(rows, dtype=float)  # reached, position error, rotation error, iters, limit
    reached = arr[:, 0] > 0
    return {
        "reached": int(reached.sum()),
        "converged_to_tolerance": int(np.sum(arr[:, 5] > 0)),
        "position_error_median_m": float(np.median(arr[reached, 1])) if reached.any() else None,
        "position_error_max_reached_m": float(np.max(arr[reached, 1])) if reached.any() else None,
        "rotation_error_max_reached_rad": float(np.max(arr[reached, 2])) if reached.any() else None,
        "min_limit_distance_rad": float(np.min(arr[:, 4])),
        "limit_violations": int(np.sum(arr[:, 4] < -1e-9)),
        "iterations_mean": float(arr[:, 3].mean()),
        "ms_per_solve": 1e3 * seconds / samples,
    }


def mink_comparison(
    samples: int = 40, orientation: str = "down", seed: int = 0, reach_tol: float = 1e-4
) -> dict[str, Any]:
    """PoseIK and mink on the same random targets and seeds (targets: FK of random
    configurations inside the limits re-oriented to ``orientation``, so some are unreachable).

    mink runs twice: as its examples set it up (frame task + configuration limits, no posture
    task) and with a light posture task towards the home pose (cost :data:`MINK_POSTURE_COST`),
    which competes with the pose target. "converged" counts the solves that met the stopping
    tolerances.

    Args:
        samples: The number of targets (every solver starts from the home pose).
        orientation: The hand orientation's name.
        seed: Seeds the random target configurations.
        reach_tol: A solver "reaches" a target when its position error ≤ ``reach_tol`` [m]
            and rotation error ≤ 10·``reach_tol`` [rad] (looser than the 1e-5 m stopping
            tolerance, which mink's limit dampers often approach only slowly).

    Returns:
        The set-up, and per solver (``solvers``): reached, converged, pose errors of the
        reached targets, the closest approach to a joint limit [rad] (negative = a
        violation), mean iterations and wall-clock ms per solve; plus the targets reached by
        one and not the other.
    """
    arm = pl.Arm.from_robot(panda())
    R = pl.orientation(arm, orientation).rotation
    rng = np.random.default_rng(seed)
    solvers = {
        "poseik": pl.PoseIK(arm),
        "mink": pl.MinkIK(arm),
        "mink_posture": pl.MinkIK(arm, posture_cost=MINK_POSTURE_COST),
    }
    lo, hi = np.asarray(arm.lower), np.asarray(arm.upper)
    rows: dict[str, list] = {k: [] for k in solvers}
    secs = dict.fromkeys(solvers, 0.0)
    for _ in range(samples):
        target = arm.site_pose(rng.uniform(lo, hi))[0]
        seed_q = np.array(arm.home)
        for name, solver in solvers.items():
            t0 = time.perf_counter()
            sol = solver.solve(target, R, seed_q)
            secs[name] += time.perf_counter() - t0
            ok = sol.position_error <= reach_tol and sol.rotation_error <= 10 * reach_tol
            limit = float(np.min(np.minimum(sol.q - lo, hi - sol.q)))
            rows[name].append(
                (ok, sol.position_error, sol.rotation_error, sol.iterations, limit, sol.converged)
            )
    reached = {k: np.array([r[0] for r in v], dtype=bool) for k, v in rows.items()}
    out: dict[str, Any] = {
        "samples": samples,
        "orientation": orientation,
        "reach_tol_m": reach_tol,
        "mink_posture_cost": MINK_POSTURE_COST,
        "solvers": {k: _solver_stats(v, secs[k], samples) for k, v in rows.items()},
    }
    for m in ("mink", "mink_posture"):
        out[f"reached_by_poseik_and_{m}"] = int(np.sum(reached["poseik"] & reached[m]))
        out[f"reached_only_by_{m}"] = int(np.sum(~reached["poseik"] & reached[m]))
        out[f"reached_only_by_poseik_vs_{m}"] = int(np.sum(reached["poseik"] & ~reached[m]))
    return out


def run(quick: bool = False, workers: int | None = None) -> dict[str, Any]:
    """All three (``quick``: a 20×20×10 map grid and fewer samples).

    Args:
        quick: The smaller map grid, fewer timing runs and 15 mink samples instead of 40.
        workers: Worker processes for the maps; None for the default.

    Returns:
        ``throughput`` (:func:`payload_throughput` rows), ``maps`` (:func:`map_timing`),
        ``mink`` (:func:`mink_comparison`) and ``cores``.
    """
    grid = pl.WorkspaceGrid(z=(-0.3, 1.2, 20))
    if quick:
        grid = pl.WorkspaceGrid((-0.9, 0.9, 20), (-0.9, 0.9, 20), (-0.3, 1.2, 10))
    return {
        "throughput": [payload_throughput(o, repeat=2 if quick else 3) for o in pl.NAMES]
        + [payload_throughput(o, n=30, spacing=0.01, repeat=2 if quick else 3) for o in pl.NAMES],
        "maps": map_timing(grid, workers=workers),
        "mink": mink_comparison(samples=15 if quick else 40),
        "cores": pl.default_workers(),
    }


def tables(r: dict[str, Any]) -> list:
    """The tables of :func:`run`'s result: the payload index throughput, the whole maps.

    Args:
        r: The result of :func:`run`.

    Returns:
        Two rich tables.
    """
    tables = []
    t = new_table(
        f"payload index, warm-started IK ({r['cores']} cores)",
        ("orientation", "spacing [m]", "reached", "it/point", "points/s/core"),
    )
    for row in r["throughput"]:
        t.add_row(
            row["orientation"],
            f"{row['spacing_m']:.3f}",
            f"{row['reached']}/{row['points']}",
            f"{row['iterations_per_point']:.2f}",
            f"{row['points_per_second_per_core']:.0f}",
        )
    tables.append(t)
    t = new_table("whole maps", ("orientation", "grid", "workers", "seconds", "points/s"))
    for row in r["maps"]:
        t.add_row(
            row["orientation"],
            "×".join(map(str, row["grid"])),
            str(row["workers"]),
            f"{row['seconds']:.1f}",
            f"{row['points_per_second']:.0f}",
        )
    tables.append(t)
    return tables
