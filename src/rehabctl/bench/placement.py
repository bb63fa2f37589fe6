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

    Default: a 10×10 patch at the 40×40 map's spacing (4.6 cm between neighbours) around
    ``PATCH_CENTRES[orientation]``. Only the IK from the neighbour's solution is tried (no
    retries): points it misses are counted in ``reached``."""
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
    """Wall time of whole maps (default grid 40×40×20) per orientation."""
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


def mink_comparison(
    samples: int = 40, orientation: str = "down", seed: int = 0, reach_tol: float = 1e-4
) -> dict[str, Any]:
    """PoseIK and mink on the same random targets and seeds (targets: FK of random
    configurations inside the limits re-oriented to ``orientation``, so some are unreachable).

    A solver "reaches" a target when its position error ≤ ``reach_tol`` m and rotation error
    ≤ 10·``reach_tol`` rad (mink's limit dampers approach slowly, so its 1e-5 m stopping
    tolerance is often not met within its 200 iterations even when it gets there).
    """
    arm = pl.Arm.from_robot(panda())
    R = pl.orientation(arm, orientation).rotation
    rng = np.random.default_rng(seed)
    lm, mk = pl.PoseIK(arm), pl.MinkIK(arm)
    lo, hi = np.asarray(arm.lower), np.asarray(arm.upper)
    rows = []
    t_lm = t_mk = 0.0
    for _ in range(samples):
        target = arm.site_pose(rng.uniform(lo, hi))[0]
        seed_q = np.array(arm.home)
        t0 = time.perf_counter()
        a = lm.solve(target, R, seed_q)
        t1 = time.perf_counter()
        b = mk.solve(target, R, seed_q)
        t2 = time.perf_counter()
        t_lm += t1 - t0
        t_mk += t2 - t1
        ok_a = a.position_error <= reach_tol and a.rotation_error <= 10 * reach_tol
        ok_b = b.position_error <= reach_tol and b.rotation_error <= 10 * reach_tol
        rows.append((ok_a, ok_b, a.iterations, b.iterations))
    arr = np.array(rows, dtype=float)
    return {
        "samples": samples,
        "orientation": orientation,
        "reached_by_poseik": int(arr[:, 0].sum()),
        "reached_by_mink": int(arr[:, 1].sum()),
        "reached_by_both": int(np.sum(arr[:, 0] * arr[:, 1])),
        "reached_only_by_mink": int(np.sum((1 - arr[:, 0]) * arr[:, 1])),
        "poseik_ms_per_solve": 1e3 * t_lm / samples,
        "mink_ms_per_solve": 1e3 * t_mk / samples,
        "poseik_iterations_mean": float(arr[:, 2].mean()),
        "mink_iterations_mean": float(arr[:, 3].mean()),
    }


def run(quick: bool = False, workers: int | None = None) -> dict[str, Any]:
    """All three (``quick``: a 20×20×10 map grid and fewer samples)."""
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
