"""The cobot-placement claims: paper 003's statements on the optimal base placement, checked on the searches' results."""

from __future__ import annotations

from ..claims import nan_why
from ..results import Claim, ClaimSpec, Source, settle
from .config import PlacementConfig
from .measures import VARIES_REL

#: "varies significantly": some pair of orientations differs by more than VARIES_REL on at
#: least this share of the points both reach. Paper 002 says "significantly" without a number:
#: a quarter of the common points is our choice, so that a difference confined to a fringe of
#: the workspace (its boundary, a singular region) does not count. It fails when the
#: orientation is ignored (share 0; tests/test_claims_can_fail.py).
VARIES_SHARE = 0.25


#: the map estimate is "not optimistic" where π re-computed by IK is ≥ this share of it. The
#: optimiser reads π off an interpolated map layer, and interpolating between grid points can
#: over-estimate a minimum over the path; 5 % is our allowance for that interpolation error,
#: not derived from a bound on it. A map 10 % optimistic fails (tests/test_claims_can_fail.py).
EXACT_SHARE = 0.95


#: a random multi-start may reach at most this share of the points flagged unreachable. IK from
#: a finite set of starts can miss a point just inside the reach boundary, so a few flagged
#: points may be reachable after all; 5 % is our allowance for such boundary misses (no bound
#: on them is derived). A map whose IK gives up early on reachable points fails by far (≥ 50 %
#: recovered, tests/test_claims_can_fail.py).
RECOVERED_MAX = 0.05


#: our down-vs-up hypotheses hold when flange down exceeds flange up by this factor (a margin
#: of ours, as the hypotheses are: the paper states neither)
DOWN_UP_MARGIN = 1.02
_BY_MORE = f"by more than {100 * (DOWN_UP_MARGIN - 1):g} %"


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
        f"flange down reaches more of the grid than flange up ({_BY_MORE})",
        "",
        f"> {DOWN_UP_MARGIN:g}",
    ),
    ClaimSpec(
        "down_stronger_near_base",
        Source.own("a hypothesis of ours; the paper's Fig. 2 is not in its text"),
        f"flange down has a larger P_z near the base than flange up, {_BY_MORE}",
        "",
        f"> {DOWN_UP_MARGIN:g}",
    ),
)


def _varies_claim(comp: dict, spec: dict) -> Claim:
    pair = comp["pairwise"]
    if not pair:
        return spec["payload_varies_with_orientation"].not_evaluated(
            "no pair of orientations reaches a common grid point"
        )
    big = max(v["fraction_over_10pct"] for v in pair.values())
    # max() skips a NaN that is not first: a NaN pair is named, never dropped
    nan = nan_why(
        "the share of points that differ", {k: v["fraction_over_10pct"] for k, v in pair.items()}
    )
    return Claim(
        "payload_varies_with_orientation",
        "the payload index varies significantly with the flange orientation (some pair of "
        f"orientations differs by > {VARIES_REL:.0%} on ≥ {VARIES_SHARE:.0%} of the "
        "points both reach)",
        big >= VARIES_SHARE,
        "; ".join(
            f"{k}: {100 * v['fraction_over_10pct']:.0f} % of {v['common_points']} "
            f"points > {100 * VARIES_REL:g} %, median {100 * v['median_rel_diff']:.1f} %"
            for k, v in pair.items()
        ),
        Source.paper("002", "§II, Fig. 2 (text: significant variation with orientation)"),
        None if nan else big,
        "",
        f"≥ {VARIES_SHARE:g}",
        nan,
    )


def _grid_claims(res_p, res_m, spec: dict) -> list[Claim]:
    out: list[Claim] = []
    for key, label, res in (
        ("optimiser_beats_grid_payload", "payload index", res_p),
        ("optimiser_beats_grid_manipulability", "manipulability index", res_m),
    ):
        ev = "; ".join(
            f"{o}: optimiser {_fmt(r.pi)} vs grid {_fmt(r.grid_pi)} ({r.grid_evaluated} placements)"
            for o, r in res.per_orientation.items()
        )
        gaps = {
            o: r.pi - r.grid_pi
            for o, r in res.per_orientation.items()
            if r.pi is not None and r.grid_pi is not None
        }
        # min() skips a NaN that is not first: a NaN π is named, never dropped
        nan = nan_why("optimiser − grid", gaps)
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
                None if nan else min(gaps.values(), default=None),
                "N" if label == "payload index" else "",
                "optimiser − grid ≥ 0",
                nan,
            )
        )
    return out


def _eq3_claim(metrics: dict) -> Claim:
    cons = metrics["consistency"]
    return Claim(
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


def _down_up_claims(metrics: dict, comp: dict, cfg: PlacementConfig, spec: dict) -> list[Claim]:
    out: list[Claim] = []
    if "down" not in comp or "up" not in comp:
        why = "the maps do not include both the flange-down and the flange-up orientation"
        out.append(spec["down_reaches_more_than_up"].not_evaluated(why))
        out.append(spec["down_stronger_near_base"].not_evaluated(why))
        return out
    d, u = comp["down"], comp["up"]
    out.append(
        Claim(
            "down_reaches_more_than_up",
            f"flange down reaches more of the grid than flange up ({_BY_MORE})",
            d["reached_points"] > DOWN_UP_MARGIN * u["reached_points"],
            f"reached points: down {d['reached_points']}, up {u['reached_points']} of "
            f"{metrics['maps']['down']['points']}",
            Source.own("a hypothesis of ours; the paper's Fig. 2 is not in its text"),
            d["reached_points"] / max(u["reached_points"], 1),
            "",
            f"> {DOWN_UP_MARGIN:g}",
        )
    )
    dn, un = d["near_base_median_fz_N"], u["near_base_median_fz_N"]
    out.append(
        Claim(
            "down_stronger_near_base",
            f"flange down has a larger P_z near the base than flange up, {_BY_MORE} "
            f"(median over reached points within {cfg.near_base_radius} m of the base axis, "
            f"z ∈ [{cfg.near_base_z[0]}, {cfg.near_base_z[1]}] m)",
            dn is not None and un is not None and dn > DOWN_UP_MARGIN * un,
            f"down {_fmt(dn)} N over {d['near_base_reached']} points, up {_fmt(un)} N over "
            f"{u['near_base_reached']} points",
            Source.own("a hypothesis of ours; the paper's Fig. 2 is not in its text"),
            dn / un if dn is not None and un else None,
            "",
            f"> {DOWN_UP_MARGIN:g}",
        )
        if dn is not None and un
        else spec["down_stronger_near_base"].not_evaluated(
            "no reached point near the base in "
            + " and ".join(o for o, v in (("down", dn), ("up", un)) if not v)
        )
    )
    return out


def claims(metrics: dict, res_p, res_m, exact: dict, cfg: PlacementConfig) -> list[Claim]:
    """The claim of paper 002 §II (Fig. 2) and our own checks of the method, from the metrics.

    Callable on any maps' metrics (a test feeds maps that ignore the orientation). None holds
    by default: a check with nothing to check (no placement found, no unreachable point
    sampled, …) is "not evaluated (why)".

    Args:
        metrics: The experiment's metrics (maps, orientation comparison, consistency, audit).
        res_p: The placement result by the payload index.
        res_m: The placement result by the manipulability index.
        exact: Orientation → the exact check of the payload placement (or None).
        cfg: The configuration.

    Returns:
        One claim per entry of :data:`CLAIMS`.
    """
    spec = {s.key: s for s in CLAIMS}
    comp = metrics["orientation_comparison"]
    out = [
        _varies_claim(comp, spec),
        *_grid_claims(res_p, res_m, spec),
        _exact_claim(res_p, exact, spec["map_estimate_not_optimistic"]),
        _unreachable_claim(metrics, spec["unreachable_flagged"]),
        _eq3_claim(metrics),
        *_down_up_claims(metrics, comp, cfg, spec),
    ]
    return settle(CLAIMS, out)


def _exact_claim(res_p, exact: dict, spec: ClaimSpec) -> Claim:
    """``map_estimate_not_optimistic``: per orientation with a placement, π re-computed by IK
    at every path point against the map estimate; not evaluated without any placement, and
    failing where a placement has no re-computed π."""
    placed = {o: r for o, r in res_p.per_orientation.items() if r.pi is not None}
    if not placed:
        return spec.not_evaluated("the optimiser found no feasible placement in any orientation")
    ev, shares, missing = [], {}, []
    for o, r in placed.items():
        e = exact.get(o)
        pe = e["pi"] if e else None
        if pe is None or not r.pi:
            missing.append(o)
        else:
            shares[o] = pe / r.pi
        ev.append(f"{o}: map estimate {r.pi:.2f} N, re-computed {_fmt(pe)} N")
    if missing:
        ev.append(f"no re-computed π for {', '.join(missing)}: fails")
    worst = min(shares.values()) if shares else None
    # min() skips a NaN that is not first: a NaN π (map or re-computed) is named, never dropped
    nan = nan_why("re-computed π / map estimate", shares)
    return Claim(
        "map_estimate_not_optimistic",
        "the map estimate of π at each optimal placement is not optimistic: π re-computed by IK "
        f"at every path point is ≥ {EXACT_SHARE:.0%} of it",
        not missing and worst is not None and worst >= EXACT_SHARE,
        "; ".join(ev),
        Source.own("the interpolated map layer used by the optimiser"),
        None if nan else worst,
        "",
        f"≥ {EXACT_SHARE:g}",
        nan,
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
