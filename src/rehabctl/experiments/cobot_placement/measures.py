"""The cobot-placement measures: the optimum against the far point, the grids' consistency and the search's summary."""

from __future__ import annotations

import numpy as np

from ... import placement as pl
from .config import PlacementConfig

#: "varies significantly": a pair of orientations differs at a point by more than this share
#: of the larger value (the claim asks for it on a share of the common points)
VARIES_REL = 0.10


def _far_point(arm: pl.Arm, R: np.ndarray) -> dict:
    """A point 2 m from the base: flagged, never given a number."""
    solver = pl.LayerSolver(arm)
    p = np.array([2.0, 0.0, 0.3])
    beyond = solver.beyond_reach(p, R)
    sol = solver.ik.solve(p, R)
    return {
        "point_m": p.tolist(),
        "beyond_reach_bound": bool(beyond),
        "ik_converged": bool(sol.converged),
        "ik_position_error_m": sol.position_error,
    }


def _compare(maps: dict[str, pl.PayloadMap], cfg: PlacementConfig) -> dict:
    out: dict = {}
    pts = next(iter(maps.values())).grid.points()
    rho = np.hypot(pts[..., 0], pts[..., 1])
    near = (
        (rho <= cfg.near_base_radius)
        & (pts[..., 2] >= cfg.near_base_z[0])
        & (pts[..., 2] <= cfg.near_base_z[1])
    )
    for o, m in maps.items():
        f = m.feasible()
        out[o] = {
            "reached_points": int(np.sum(f)),
            "near_base_reached": int(np.sum(f & near)),
            "near_base_median_fz_N": float(np.median(m.fz_down[f & near]))
            if np.any(f & near)
            else None,
        }
    names = list(maps)
    diffs = {}
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            both = maps[a].feasible() & maps[b].feasible()
            if np.any(both):
                rel = np.abs(maps[a].fz_down[both] - maps[b].fz_down[both]) / np.maximum(
                    maps[a].fz_down[both], maps[b].fz_down[both]
                )
                diffs[f"{a}_vs_{b}"] = {
                    "common_points": int(np.sum(both)),
                    "median_rel_diff": float(np.median(rel)),
                    "fraction_over_10pct": float(np.mean(rel > VARIES_REL)),
                }
    out["pairwise"] = diffs
    return out


def _consistency(maps: dict[str, pl.PayloadMap]) -> dict:
    """Every value where the status has one, none elsewhere; eq. (3) ≤ the downward bound."""
    bad_values = 0
    eq3_above = 0
    for m in maps.values():
        has = m.feasible(include_at_limit=True)
        bad_values += int(np.sum(has != np.isfinite(m.fz_down)))
        bad_values += int(np.sum(has != np.isfinite(m.fz_eq3)))
        eq3_above += int(np.sum(m.fz_eq3[has] > m.fz_down[has] + 1e-9))
    return {"value_status_mismatches": bad_values, "eq3_above_downward": eq3_above}


def _summary(cfg: PlacementConfig, grid: pl.WorkspaceGrid, res: pl.PlacementResult) -> str:
    nx, ny, nz = grid.shape
    best = res.best
    where = (
        f"π_opt = {res.pi_opt:.1f} N with the handle {best.orientation}, centroid shifted by "
        f"({best.dx:+.3f}, {best.dy:+.3f}) m and turned {np.degrees(best.psi):+.1f}°"
        if best
        else "no feasible placement"
    )
    return (
        f"Franka Panda (URDF torque limits 87/87/87/87/12/12/12 N·m, 0.2 kg handle on the "
        f"flange). Payload index P_z = F_z,max (eq. 3) on a {nx}×{ny}×{nz} grid for the handle "
        f"down / horizontal / up, IK with joint limits at every point (redundancy resolved for "
        f"the payload), every point with a status. Figure-eight {cfg.path.width} m × "
        f"{cfg.path.height} m at z = {cfg.path.center[2]} m placed by differential evolution "
        f"over (Δx, Δy, ψ) per orientation, checked against a brute-force grid "
        f"({cfg.grid_step} m, {cfg.grid_angle_deg:g}°): {where}."
    )
