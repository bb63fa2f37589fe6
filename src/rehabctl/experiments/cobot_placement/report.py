"""The cobot-placement report: the series, the figures' captions and the notes."""

from __future__ import annotations

from ... import placement as pl
from .config import PlacementConfig


def _notes(cfg: PlacementConfig, metrics: dict) -> list[str]:
    ms = metrics["maps"]
    per = metrics["placement_payload"]["per_orientation"]
    flat = ", ".join(
        f"{o} {r['grid_near_optimal']}/{r['grid_feasible']}" for o, r in per.items() if r["pi"]
    )
    return [
        f"Brute-force placements within 1 % of the optimiser's π (of the feasible ones): {flat}. "
        "Where many are, the optimum is a broad plateau and a designer can choose among "
        "near-optimal placements (the runner-ups list distinct ones); where none are, it is a "
        "narrow peak between grid nodes.",
        "Eq. (3) as printed, (τ_max − |g_i|)/|J_3,i|, is the bound for a load of either sign; "
        "the index used here is the exact bound for the downward load of the patient's arm, "
        "(τ_max − sgn(J_3,i) g_i)/|J_3,i| (≥ eq. 3, equal where the load adds to gravity); both "
        "are in the maps.",
        "The Panda is redundant: F_z,max depends on the elbow's self-motion, which the paper's "
        "q = IK(p) does not fix. The maps keep, of the IK solutions found from neighbours' "
        "solutions, the home pose and random probes, the one with the largest F_z,max.",
        "With the handle vertical (down/up) joint 6 (12 N·m) binds over most of the workspace: "
        "its lever arm to the vertical force line is the 0.088 m wrist offset, so F_z,max ≈ "
        "(12 − g_6)/0.088 ≈ 115–117 N on a wide plateau and the optimum placement is nearly "
        "degenerate (many placements within 1 N).",
        "These static bounds far exceed the Panda's rated 3 kg payload, which also covers "
        "dynamics and Franka's own limits; eq. (3) uses only the joint torque limits.",
        "No collision checks (links against the base, the table or the patient), as in the "
        "paper. The orientation matrices are ours (the paper prints none): see "
        "rehabctl.placement.orientations.",
        f"Map timings (workers = {cfg.workers or pl.default_workers()}): "
        + ", ".join(
            f"{o} {s.get('seconds', 0):.1f} s ({s.get('points_per_second', 0):.0f} points/s)"
            for o, s in ms.items()
        ),
    ]


def series(maps: dict, layers: dict, exact: dict) -> dict:
    """The result's series: the maps, the layers and the placed paths.

    Args:
        maps: Orientation → payload map.
        layers: Orientation → map layer.
        exact: Orientation → exact check (with ``placed_points``) or None.

    Returns:
        Series name → columns.
    """
    series = {f"map_{o}": m.columns() for o, m in maps.items()}
    series.update({f"layer_{o}": m.columns() for o, m in layers.items()})
    for o, e in exact.items():
        if e:
            P = e["placed_points"]
            series[f"placed_path_{o}"] = {"x": P[:, 0], "y": P[:, 1], "z": P[:, 2]}
    return series


#: the figures' captions
CAPTIONS = {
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
}
