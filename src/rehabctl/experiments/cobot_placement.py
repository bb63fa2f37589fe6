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
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from .. import placement as pl
from ..engine import Executor, LocalExecutor, Task
from ..placement.figures import figure_map_3d, figure_map_slices, figure_placement
from ..robots import panda
from .results import Claim, ClaimSpec, ExperimentResult, Source, settle

NAME = "cobot-placement"

COARSE = ((-0.9, 0.9, 20), (-0.9, 0.9, 20), (-0.3, 1.2, 10))
FINE = ((-0.9, 0.9, 40), (-0.9, 0.9, 40), (-0.3, 1.2, 20))


@dataclass(frozen=True)
class PathConfig:
    width: float = 0.30  # m
    height: float = 0.15  # m
    center: tuple[float, float, float] = (0.5, 0.0, 0.3)  # m, robot base frame
    n_points: int = 120


@dataclass(frozen=True)
class PlacementConfig:
    grid: tuple = COARSE  # (x, y, z) each (low, high, count) [m]
    layer_step: float = 0.03  # m, spacing of the optimiser's map layer at the path height
    layer_box: tuple[float, float] = (-0.9, 0.9)  # m, x and y extent of that layer
    orientations: tuple[str, ...] = pl.NAMES
    path: PathConfig = field(default_factory=PathConfig)
    grid_step: float = 0.05  # m, brute-force placement grid
    grid_angle_deg: float = 15.0
    popsize: int = 30
    maxiter: int = 300
    near_base_radius: float = 0.4  # m, "near the base" for the down/up comparison
    near_base_z: tuple[float, float] = (0.0, 0.6)  # m
    audit_samples: int = 100
    audit_seeds: int = 20
    workers: int | None = None  # default: all cores
    fine: bool = False
    seed: int = 0


def default_config(seed: int | None = None, robot: bool = False, fine: bool = False):
    """Coarse maps by default (CI-friendly); ``fine=True``: 40×40×20 maps, 0.02 m layer.
    (``robot`` is accepted for the common interface; this experiment always uses the Panda.)"""
    cfg = PlacementConfig(seed=0 if seed is None else int(seed))
    if fine:
        cfg = replace(cfg, grid=FINE, layer_step=0.02, fine=True)
    return cfg


def n_trials(cfg: PlacementConfig) -> int:
    """Progress ticks: maps, layers, two optimisations, the exact check, the audit."""
    return 2 * len(cfg.orientations) + 4


def _grid(cfg: PlacementConfig) -> pl.WorkspaceGrid:
    return pl.WorkspaceGrid(*cfg.grid)


def _layer_grid(cfg: PlacementConfig, z: float) -> pl.WorkspaceGrid:
    lo, hi = cfg.layer_box
    n = round((hi - lo) / cfg.layer_step) + 1
    return pl.WorkspaceGrid((lo, hi, n), (lo, hi, n), (z, z, 1))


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
                    "fraction_over_10pct": float(np.mean(rel > 0.10)),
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


#: "varies significantly": some pair of orientations differs by more than 10 % …
VARIES_REL = 0.10
#: … on at least this share of the points both reach
VARIES_SHARE = 0.25


#: the map estimate is "not optimistic" where π re-computed by IK is ≥ this share of it
EXACT_SHARE = 0.95
#: a random multi-start may reach at most this share of the points flagged unreachable
RECOVERED_MAX = 0.05


#: the experiment's claims, declared up front: every report lists each of them, evaluated or
#: "not evaluated (why)" (e.g. no placement found, no unreachable point sampled)
CLAIMS = (
    ClaimSpec(
        "payload_varies_with_orientation",
        Source.paper("002", "§II, Fig. 2 (text: significant variation with orientation)"),
        "the payload index varies significantly with the flange orientation",
        "",
        f"≥ {VARIES_SHARE:g}",
    ),
    ClaimSpec(
        "optimiser_beats_grid_payload",
        Source.own("our optimiser of π_opt = max_j π_j (paper 002 §II)"),
        "the optimiser's π (payload index) is ≥ every brute-force grid placement",
        "N",
        "optimiser − grid ≥ 0",
    ),
    ClaimSpec(
        "optimiser_beats_grid_manipulability",
        Source.own("our optimiser of π_opt = max_j π_j (paper 002 §II)"),
        "the optimiser's π (manipulability index) is ≥ every brute-force grid placement",
        "",
        "optimiser − grid ≥ 0",
    ),
    ClaimSpec(
        "map_estimate_not_optimistic",
        Source.own("the interpolated map layer used by the optimiser"),
        "the map estimate of π at each optimal placement is not optimistic",
        "",
        f"≥ {EXACT_SHARE:g}",
    ),
    ClaimSpec(
        "unreachable_flagged",
        Source.own("the map's point statuses"),
        "unreachable points are flagged, never given a number",
        "",
        f"≤ {RECOVERED_MAX:g} recovered",
    ),
    ClaimSpec(
        "eq3_below_downward_bound",
        Source.own("eq. (3) vs the exact downward bound (docs: Math, payload index)"),
        "eq. (3) as printed never exceeds the exact downward-load bound",
        "points",
        "= 0",
    ),
    ClaimSpec(
        "down_reaches_more_than_up",
        Source.own("a hypothesis of ours; the paper's Fig. 2 is not in its text"),
        "flange down reaches more of the grid than flange up (by more than 2 %)",
        "",
        "> 1.02",
    ),
    ClaimSpec(
        "down_stronger_near_base",
        Source.own("a hypothesis of ours; the paper's Fig. 2 is not in its text"),
        "flange down has a larger P_z near the base than flange up, by more than 2 %",
        "",
        "> 1.02",
    ),
)


def claims(metrics: dict, res_p, res_m, exact: dict, cfg: PlacementConfig) -> list[Claim]:
    """The claim of paper 002 §II (Fig. 2) and our own checks of the method, from the metrics
    (callable on any maps' metrics: a test feeds maps that ignore the orientation). One claim
    per entry of :data:`CLAIMS`; none holds by default: a check with nothing to check (no
    placement found, no unreachable point sampled, …) is "not evaluated (why)"."""
    out = []
    spec = {s.key: s for s in CLAIMS}
    comp = metrics["orientation_comparison"]
    pair = comp["pairwise"]
    if not pair:
        out.append(
            spec["payload_varies_with_orientation"].not_evaluated(
                "no pair of orientations reaches a common grid point"
            )
        )
    else:
        big = max(v["fraction_over_10pct"] for v in pair.values())
        out.append(
            Claim(
                "payload_varies_with_orientation",
                "the payload index varies significantly with the flange orientation (some pair of "
                f"orientations differs by > {VARIES_REL:.0%} on ≥ {VARIES_SHARE:.0%} of the "
                "points both reach)",
                big >= VARIES_SHARE,
                "; ".join(
                    f"{k}: {100 * v['fraction_over_10pct']:.0f} % of {v['common_points']} "
                    f"points > 10 %, median {100 * v['median_rel_diff']:.1f} %"
                    for k, v in pair.items()
                ),
                Source.paper("002", "§II, Fig. 2 (text: significant variation with orientation)"),
                big,
                "",
                f"≥ {VARIES_SHARE:g}",
            )
        )
    for key, label, res in (
        ("optimiser_beats_grid_payload", "payload index", res_p),
        ("optimiser_beats_grid_manipulability", "manipulability index", res_m),
    ):
        ev = "; ".join(
            f"{o}: optimiser {_fmt(r.pi)} vs grid {_fmt(r.grid_pi)} ({r.grid_evaluated} placements)"
            for o, r in res.per_orientation.items()
        )
        gaps = [
            r.pi - r.grid_pi
            for r in res.per_orientation.values()
            if r.pi is not None and r.grid_pi is not None
        ]
        if not any(r.grid_pi is not None for r in res.per_orientation.values()):
            out.append(
                spec[key].not_evaluated(
                    "the brute-force grid found no feasible placement in any orientation: "
                    "nothing to beat",
                    evidence=ev,
                )
            )
            continue
        out.append(
            Claim(
                key,
                f"the optimiser's π ({label}) is ≥ every brute-force grid placement, per orientation",
                res.beats_grid,
                ev,
                Source.own("our optimiser of π_opt = max_j π_j (paper 002 §II)"),
                min(gaps, default=None),
                "N" if label == "payload index" else "",
                "optimiser − grid ≥ 0",
            )
        )
    out.append(_exact_claim(res_p, exact, spec["map_estimate_not_optimistic"]))
    out.append(_unreachable_claim(metrics, spec["unreachable_flagged"]))
    cons = metrics["consistency"]
    out.append(
        Claim(
            "eq3_below_downward_bound",
            "eq. (3) as printed never exceeds the exact downward-load bound (an identity of the "
            "two formulas, (τ − |g|)/|J| ≤ (τ − sgn(J)g)/|J|; a regression check of the maps)",
            cons["eq3_above_downward"] == 0,
            "points where eq. (3) is smaller: "
            + ", ".join(
                f"{o} {100 * s.get('eq3_below_down_fraction', 0):.1f} %"
                for o, s in metrics["maps"].items()
            ),
            Source.own("eq. (3) vs the exact downward bound (docs: Math, payload index)"),
            cons["eq3_above_downward"],
            "points",
            "= 0",
        )
    )
    if "down" not in comp or "up" not in comp:
        why = "the maps do not include both the flange-down and the flange-up orientation"
        out.append(spec["down_reaches_more_than_up"].not_evaluated(why))
        out.append(spec["down_stronger_near_base"].not_evaluated(why))
        return settle(CLAIMS, out)
    d, u = comp["down"], comp["up"]
    out.append(
        Claim(
            "down_reaches_more_than_up",
            "flange down reaches more of the grid than flange up (by more than 2 %)",
            d["reached_points"] > 1.02 * u["reached_points"],
            f"reached points: down {d['reached_points']}, up {u['reached_points']} of "
            f"{metrics['maps']['down']['points']}",
            Source.own("a hypothesis of ours; the paper's Fig. 2 is not in its text"),
            d["reached_points"] / max(u["reached_points"], 1),
            "",
            "> 1.02",
        )
    )
    dn, un = d["near_base_median_fz_N"], u["near_base_median_fz_N"]
    out.append(
        Claim(
            "down_stronger_near_base",
            f"flange down has a larger P_z near the base than flange up, by more than 2 % "
            f"(median over reached points within {cfg.near_base_radius} m of the base axis, "
            f"z ∈ [{cfg.near_base_z[0]}, {cfg.near_base_z[1]}] m)",
            dn is not None and un is not None and dn > 1.02 * un,
            f"down {_fmt(dn)} N over {d['near_base_reached']} points, up {_fmt(un)} N over "
            f"{u['near_base_reached']} points",
            Source.own("a hypothesis of ours; the paper's Fig. 2 is not in its text"),
            dn / un if dn is not None and un else None,
            "",
            "> 1.02",
        )
        if dn is not None and un
        else spec["down_stronger_near_base"].not_evaluated(
            "no reached point near the base in "
            + " and ".join(o for o, v in (("down", dn), ("up", un)) if not v)
        )
    )
    return settle(CLAIMS, out)


def _exact_claim(res_p, exact: dict, spec: ClaimSpec) -> Claim:
    """``map_estimate_not_optimistic``: per orientation with a placement, π re-computed by IK
    at every path point against the map estimate; not evaluated without any placement, and
    failing where a placement has no re-computed π."""
    placed = {o: r for o, r in res_p.per_orientation.items() if r.pi is not None}
    if not placed:
        return spec.not_evaluated("the optimiser found no feasible placement in any orientation")
    ev, shares, missing = [], [], []
    for o, r in placed.items():
        e = exact.get(o)
        pe = e["pi"] if e else None
        if pe is None or not r.pi:
            missing.append(o)
        else:
            shares.append(pe / r.pi)
        ev.append(f"{o}: map estimate {r.pi:.2f} N, re-computed {_fmt(pe)} N")
    if missing:
        ev.append(f"no re-computed π for {', '.join(missing)}: fails")
    worst = min(shares) if shares else None
    return Claim(
        "map_estimate_not_optimistic",
        "the map estimate of π at each optimal placement is not optimistic: π re-computed by IK "
        f"at every path point is ≥ {EXACT_SHARE:.0%} of it",
        not missing and worst is not None and worst >= EXACT_SHARE,
        "; ".join(ev),
        Source.own("the interpolated map layer used by the optimiser"),
        worst,
        "",
        f"≥ {EXACT_SHARE:g}",
    )


def _unreachable_claim(metrics: dict, spec: ClaimSpec) -> Claim:
    """``unreachable_flagged``: the 2 m point is flagged, every value matches its status, and
    the random multi-start recovers ≤ :data:`RECOVERED_MAX` of the sampled unreachable points;
    not evaluated when no unreachable point was sampled (nothing to audit)."""
    far = metrics["point_2m_away"]
    cons = metrics["consistency"]
    aud = metrics["unreachable_audit"]
    sampled = {o: a for o, a in aud.items() if a.get("unreachable_sampled", 0) > 0}
    ev = (
        f"2 m point: beyond bound {far['beyond_reach_bound']}, IK converged {far['ik_converged']} "
        f"(error {far['ik_position_error_m']:.2f} m); value/status mismatches "
        f"{cons['value_status_mismatches']}; recovered by multi-start: "
        + (
            ", ".join(
                f"{o} {a.get('unreachable_recovered', 0)}/{a.get('unreachable_sampled', 0)}"
                for o, a in aud.items()
            )
            or "no audit"
        )
    )
    if not sampled:
        return spec.not_evaluated(
            "no point flagged unreachable was sampled by the multi-start audit", evidence=ev
        )
    worst = max(a["unreachable_recovered"] / a["unreachable_sampled"] for a in sampled.values())
    return Claim(
        "unreachable_flagged",
        "unreachable points are flagged, never given a number (a point 2 m away is beyond the "
        "reach bound; values exist exactly where the status says so; a 20-seed random "
        f"multi-start reaches ≤ {RECOVERED_MAX:.0%} of the points flagged unreachable)",
        bool(far["beyond_reach_bound"])
        and not far["ik_converged"]
        and cons["value_status_mismatches"] == 0
        and worst <= RECOVERED_MAX,
        ev,
        Source.own("the map's point statuses"),
        worst,
        "",
        f"≤ {RECOVERED_MAX:g} recovered",
    )


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.5g}"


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
