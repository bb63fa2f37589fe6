"""Paper 000's comparative statements as claims the numbers can refute, and our own checks.

Each claim is built by :func:`claim` with a key and its source (a
:class:`~rehabctl.experiments.results.Source`: a paper and section, or :data:`OWN` for a check
of our own); the reports list paper claims and own checks apart. The study declares its claims
up front (:func:`claim_specs`): :func:`all_claims` returns every one of them, "not evaluated
(why)" where the configuration or the data lack what it needs (a task not run, a metric that
is NaN, no C timing), and no criterion holds by default.

Every claim but the computation claim can be evaluated on the cells of one seed alone
(:func:`~.aggregate.seed_cells`): that is the study's "holds over seeds".
"""

from __future__ import annotations

import math

from ..results import Claim, ClaimSpec, Source, settle
from ..vcac_ellipse import ROBOT_ON_CONSTRAINT_M
from .aggregate import stability_limit, stat
from .config import ComparisonConfig
from .measures import penalty_zoh_threshold

OWN = Source.own("the comparison study")
DEVIATION_LIMIT = 1e-3  # m: "held" at γ = 1 (the operator pushes with up to 60 N)


def claim(
    key: str,
    text: str,
    holds: bool,
    evidence: str,
    source: Source,
    figure: float | None = None,
    unit: str = "",
    criterion: str = "",
    why_not: str = "",
) -> Claim:
    """One claim under ``key``; ``source`` is ``Source.paper(…)`` or :data:`OWN`; ``figure``
    the number the ``criterion`` compares; ``why_not`` (non-empty) makes it not evaluated."""
    return Claim(key, text, bool(holds), evidence, source, figure, unit, criterion, why_not)


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


def _fmt(x: float, unit: str = "", scale: float = 1.0, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x * scale:.{digits}g}{unit}"


#: the tasks of the virtual-loop claims, in the order of the tables
BASE_TASKS = ("ellipse", "figure8", "sphere", "bimanual")


def _worst_deviation_metric(task: str) -> str:
    # the relative pose: away from joint-limit contacts, as paper 000 Fig. 8
    return "deviation_free_max_m" if task == "bimanual" else "deviation_max_m"


def generalizability(cells: dict, cfg: ComparisonConfig, tasks: list[str]) -> Claim:
    """One law holds every set at γ = 1: the worst max deviation over the tasks < 1 mm. A
    task whose deviation is NaN or missing leaves the claim not evaluated (naming it): it is
    never dropped from the claim."""
    worst = {t: stat(cells, f"{t}/vcac-1", _worst_deviation_metric(t), "max") for t in tasks}
    bad = [t for t, v in worst.items() if not math.isfinite(v)]
    why = ""
    if not tasks:
        why = "none of the tasks " + ", ".join(BASE_TASKS) + " in the configuration"
    elif bad:
        why = "no finite max deviation of VCAC (γ = 1) on " + ", ".join(bad) + " (NaN)"
    fig = max(worst.values()) if tasks and not bad else None
    over = [t for t, v in worst.items() if math.isfinite(v) and v >= DEVIATION_LIMIT]
    return claim(
        "generalizability",
        "Generalizability (Table II: 'zero level set of h'): one law holds every set of the "
        f"study at γ = 1 — paths, the self-crossing figure-eight, the sphere, the 8-D relative "
        f"pose — with a max deviation below {DEVIATION_LIMIT * 1e3:g} mm over all seeds "
        "(relative pose: away from joint-limit contacts, as paper 000 Fig. 8; tasks: "
        + (", ".join(tasks) or "none")
        + ")",
        fig is not None and fig < DEVIATION_LIMIT,
        "; ".join(f"{t}: {_fmt(v, ' mm', 1e3)}" for t, v in worst.items())
        + (
            f". Fails on {', '.join(over)}: max deviation ≥ {DEVIATION_LIMIT * 1e3:g} mm"
            if over
            else ""
        )
        + ". Path-based baselines cannot express the sphere (tunnel, proxy) or the relative "
        "pose (all three).",
        Source.paper("000", "Table II, §V-A items 1–2"),
        fig,
        "m",
        f"< {DEVIATION_LIMIT:g} m",
        why,
    )


#: what a change of each regime flag means (the reason a switching claim fails)
REGIME_MEANING = {
    "outside": "the tunnel's wall crossed",
    "barrier_saturated": "the band barrier saturated",
    "breached": "the band breached",
    "masked_rows": "rows of h masked (eq. 26–27: a virtual joint bound reached)",
    "saturated": "the force bound ‖u − τ‖ reached",
}


def _switch_reason(cells: dict, prefix: str, vc: dict[str, float]) -> str:
    """Why VCAC switched: per task with changes, which regime flags changed how often (worst
    seed), and the ticks at a virtual bound."""
    parts = []
    for t, v in vc.items():
        if not (math.isfinite(v) and v > 0):
            continue
        name = f"{prefix}{t}/vcac-1"
        flags = [
            f"{REGIME_MEANING.get(k, k)} ×{n:g}"
            for k in REGIME_MEANING
            if math.isfinite(n := stat(cells, name, f"regime_changes_{k}", "max")) and n > 0
        ]
        at = stat(cells, name, "bound_ticks", "max")
        parts.append(
            f"{t}: "
            + (", ".join(flags) or "a regime flag changed")
            + (f" (up to {at:g} ticks at a virtual bound in a trial)" if _finite(at) and at else "")
        )
    return "VCAC changes regime on " + "; ".join(parts) if parts else ""


def _switching(cells: dict, tasks: list[str], prefix: str) -> tuple[dict, list[str], str, str]:
    """(VCAC's worst regime changes per task, the baselines' summary, why not evaluated,
    why it fails) for the switching claims on the cells under ``prefix``."""
    vc = {t: stat(cells, f"{prefix}{t}/vcac-1", "regime_changes", "max") for t in tasks}
    others = []
    for m in ("tunnel", "proxy", "nearest-point", "penalty"):
        tot = [stat(cells, f"{prefix}{t}/{m}", "regime_changes", "max") for t in tasks]
        tot = [v for v in tot if math.isfinite(v)]
        if tot:
            others.append(f"{m} up to {max(tot):g}")
    bad = [t for t, v in vc.items() if not math.isfinite(v)]
    why = (
        "no task in the configuration"
        if not tasks
        else "no regime count of VCAC (γ = 1) on " + ", ".join(bad)
        if bad
        else ""
    )
    return vc, others, why, _switch_reason(cells, prefix, vc)


def _switching_claim(
    cells: dict, tasks: list[str], prefix: str, key: str, statement: str, bound: str
) -> Claim:
    """VCAC's force law changes no regime on the tasks' cells under ``prefix``."""
    vc, others, why, reason = _switching(cells, tasks, prefix)
    fig = max(vc.values()) if vc and not why else None
    return claim(
        key,
        statement,
        fig == 0,
        "regime changes per trial, worst seed: VCAC "
        + ", ".join(f"{t} {_fmt(v, '', 1, 3)}" for t, v in vc.items())
        + "; "
        + ", ".join(others)
        + (f". Fails: {reason}" if reason else ""),
        Source.paper("000", "Table II"),
        fig,
        "changes",
        bound,
        why,
    )


def switching(cells: dict, tasks: list[str]) -> Claim:
    """The switching claim on the virtual loop's cells.

    Args:
        cells: The study's cells (``task/method`` → per-seed metrics).
        tasks: The tasks the claim covers.

    Returns:
        The claim.
    """
    return _switching_claim(
        cells,
        tasks,
        "",
        "switching",
        "Switching (Table II: 'None'): VCAC's force law never changes regime — no tube wall, "
        "band or gain boundary, and no masked rows (eq. 26–27) or force saturation — on any "
        "task and seed (γ = 1)",
        "= 0 on every task and seed",
    )


#: the statistics of the per-tick C cost the computation claim compares: the median and the
#: 99th percentile over the recorded trial's ticks (each tick the best of its timing passes).
#: Both rest on thousands of ticks, so one slow tick (a cold cache, an interrupt) cannot move
#: them; the worst tick can, and flipped the verdict between runs: it is reported, not judged.
COMPUTATION_STATS = ("c_median_ns", "c_p99_ns")


def computation(cells: dict, compute: dict) -> Claim:
    """VCAC costs less per tick than the iterative and the sampled closest-point methods: its
    median and p99 per-tick C cost below each of theirs (:data:`COMPUTATION_STATS`) on both
    paths; the worst tick is reported as a number only."""
    rows, ratios, fails, untimed = [], [], [], []
    for t in ("ellipse", "figure8"):
        v = compute.get(f"{t}/vcac-1")
        for m in ("nearest-point", "tunnel"):
            o = compute.get(f"{t}/{m}")
            if v is None or o is None:
                continue
            if any(x.get(k) is None for x in (v, o) for k in COMPUTATION_STATS):
                untimed.append(f"{t}: VCAC vs {m}")
                rows.append(
                    f"{t}: instructions VCAC {v.get('instructions', '—')} vs {m} "
                    f"{o.get('instructions', '—')} (no C timing)"
                )
                continue
            r = max(v[k] / o[k] for k in COMPUTATION_STATS)
            ratios.append(r)
            if r >= 1.0:
                fails.append(f"{t} vs {m}")
            worst = (
                f" (worst tick {v['c_worst_ns']:.0f} vs {o['c_worst_ns']:.0f})"
                if v.get("c_worst_ns") is not None and o.get("c_worst_ns") is not None
                else ""
            )
            rows.append(
                f"{t}: VCAC median {v['c_median_ns']:.0f} ns, p99 {v['c_p99_ns']:.0f} ns vs {m} "
                f"median {o['c_median_ns']:.0f} ns, p99 {o['c_p99_ns']:.0f} ns{worst}; "
                f"instructions {v.get('instructions', '—')} vs {o.get('instructions', '—')}"
            )
    its = [
        f"{t} nearest-point iterations mean {stat(cells, f'{t}/nearest-point', 'iterations_mean'):.2f}"
        f", max {stat(cells, f'{t}/nearest-point', 'iterations_max', 'max'):.0f}"
        for t in ("ellipse", "figure8", "sphere")
        if math.isfinite(stat(cells, f"{t}/nearest-point", "iterations_mean"))
    ]
    why = ""
    if untimed:
        why = "no C timing for " + ", ".join(untimed) + " (bench off, or no C compiler)"
    elif not ratios:
        why = "no VCAC / nearest-point / tunnel cell timed on the ellipse or the figure-eight"
    fig = max(ratios) if ratios and not why else None
    return claim(
        "computation",
        "Computation (Table II: 'Analytical' vs 'Iterative (Newton)' / 'Sampling'): VCAC needs "
        "no iterative subroutine and its tick costs less than the nearest-point (Newton) and "
        "tunnel (sampling) ticks — its median and its 99th-percentile per-tick C cost over the "
        "recorded trial both below theirs (C, same run; the worst single tick is reported, not "
        "judged: one cold-cache tick would decide it)",
        fig is not None and fig < 1.0,
        "; ".join(rows + its)
        + (f". Fails: VCAC's median or p99 is not below {', '.join(fails)}" if fails else ""),
        Source.paper("000", "Table II, §V-A"),
        fig,
        "",
        "largest ratio VCAC / baseline of the median and of the p99 < 1",
        why,
    )


def stiff_contact(cells: dict, cfg: ComparisonConfig) -> Claim:
    text = (
        "Stiff contact ('does not suffer from instability of contacting high-stiffness "
        "objects'): VCAC at γ = 1 holds the rigid rail stably at 1 kHz at every wall "
        f"stiffness of the sweep ({min(cfg.contact.stiffnesses):g}–"
        f"{max(cfg.contact.stiffnesses):g} N/m), with its default gains and with its "
        "transversal stiffness m ωₙ² set to K, for both integrators"
    )
    parts, unstable, missing = [], 0, []
    for m in ("vcac-1", "vcac-1-K"):
        for integ in cfg.contact.integrators:
            lim = stability_limit(cells, m, integ)
            if not lim["stiffnesses"]:
                missing.append(f"{m} ({integ})")
                continue
            fu = lim["first_unstable_N_per_m"]
            unstable += sum(f > 0 for f in lim["unstable_fraction"])
            parts.append(
                f"{m} ({integ}): "
                + ("stable at every K" if fu is None else f"unstable from K = {fu:g} N/m")
            )
    others = []
    for m in ("penalty", "nearest-point", "tunnel", "proxy"):
        for integ in cfg.contact.integrators:
            lim = stability_limit(cells, m, integ)
            if lim["stiffnesses"]:
                fu = lim["first_unstable_N_per_m"]
                others.append(
                    f"{m} ({integ}) " + ("stable" if fu is None else f"unstable ≥ {fu:g}")
                )
    why = (
        "the contact task is not in the configuration"
        if "contact" not in cfg.tasks
        else "no contact cells for " + ", ".join(missing)
        if missing
        else ""
    )
    return claim(
        "stiff_contact",
        text,
        not why and unstable == 0,
        "; ".join(parts)
        + ". Others: "
        + (", ".join(others) or "—")
        + (
            f". Fails: {unstable} VCAC cell(s) (variant × integrator × K) with an unstable seed"
            if unstable
            else ""
        ),
        Source.paper("000", "§V-A.2"),
        None if why else unstable,
        "cells",
        "= 0 VCAC cells with an unstable seed",
        why,
    )


def penalty_prediction(cells: dict, cfg: ComparisonConfig) -> Claim:
    """The sampled penalty wall's measured threshold against the linear discrete-time one."""
    text = (
        "The sampled penalty wall (force held over the tick) loses stability where the linear "
        "discrete-time analysis of the wall + hand + mass–damper predicts: its energy grows "
        f"faster than the detection threshold ({cfg.contact.growth_threshold:g}/s) from the "
        "predicted K on"
    )
    lim = stability_limit(cells, "penalty", "zoh")
    if "contact" not in cfg.tasks or "zoh" not in cfg.contact.integrators:
        why = "no contact sweep with the 'zoh' integrator in the configuration"
        return claim("penalty_prediction", text, False, why, OWN, why_not=why)
    if not lim["stiffnesses"]:
        why = "no penalty cell of the contact sweep"
        return claim("penalty_prediction", text, False, why, OWN, why_not=why)
    g = cfg.gains
    args = (g.mass, g.damping, g.normal_damping, (300.0, 30.0), cfg.dt)
    K_marginal = penalty_zoh_threshold(*args)
    K_pred = penalty_zoh_threshold(*args, growth=cfg.contact.growth_threshold)
    lo, hi = lim["largest_stable_N_per_m"], lim["first_unstable_N_per_m"]
    ok = (lo is None or lo < K_pred) and (hi is None or K_pred <= hi)
    return claim(
        "penalty_prediction",
        text,
        ok,
        f"predicted: growth > {cfg.contact.growth_threshold:g}/s from K = {K_pred:.3g} N/m "
        f"(spectral radius > 1 from {K_marginal:.3g} N/m, growing too slowly below the first "
        f"to be told from noise in a trial); measured: largest stable {_fmt(lo, ' N/m')}, "
        f"first unstable {_fmt(hi, ' N/m')}",
        OWN,
        K_pred,
        "N/m",
        f"largest stable ({_fmt(lo, ' N/m')}) < predicted K ≤ first unstable ({_fmt(hi, ' N/m')})",
    )


#: transparency: VCAC may cost the operator at most this much more tangential force [N]
TRANSPARENCY_MARGIN = 0.5


def transparency(cells: dict, cfg: ComparisonConfig) -> Claim:
    text = (
        "Transparency along Ω ('remaining transparent to permissible motions'): moving along "
        "the ellipse at γ = 1 costs the operator no more tangential force than plain "
        f"admittance (within {TRANSPARENCY_MARGIN:g} N, mean over the steady state) at every "
        "probe speed"
    )
    rows, excess, missing = [], [], []
    for v in cfg.transparency_speeds:
        ref = stat(cells, f"transparency/admittance/v={v:g}", "tangential_resistance_N")
        vc = stat(cells, f"transparency/vcac-1/v={v:g}", "tangential_resistance_N")
        if not (math.isfinite(ref) and math.isfinite(vc)):
            missing.append(f"{v:g} m/s")
            continue
        excess.append(vc - ref)
        px = stat(cells, f"transparency/proxy/v={v:g}", "tangential_resistance_N")
        rows.append(f"{v:g} m/s: VCAC {vc:.2f} N, admittance {ref:.2f} N, proxy {_fmt(px, ' N')}")
    why = (
        "the transparency probe is not in the configuration"
        if "transparency" not in cfg.tasks
        else "no finite tangential resistance of VCAC or admittance at " + ", ".join(missing)
        if missing
        else "no probe speed"
        if not excess
        else ""
    )
    fig = max(excess) if excess and not why else None
    return claim(
        "transparency",
        text,
        fig is not None and fig <= TRANSPARENCY_MARGIN,
        "; ".join(rows) or "—",
        Source.paper("000", "§VI, Objective 1"),
        fig,
        "N",
        f"max over speeds of VCAC − admittance ≤ {TRANSPARENCY_MARGIN:g} N",
        why,
    )


def tunnel_continuity(cells: dict) -> Claim:
    name = "ellipse/tunnel"
    text = (
        "Asl [14]'s tunnel has continuous force profiles (Table II: switching '=' ours): on the "
        "ellipse, the largest one-tick force step at a tube-wall crossing is no larger than "
        "3× the largest step elsewhere"
    )
    src = Source.paper("000", "Table II (row Asl [14])")
    if name not in cells:
        why = "no tunnel trial on the ellipse"
        return claim("tunnel_continuity", text, False, why, src, why_not=why)
    wall = stat(cells, name, "boundary_force_step_max_N", "max")
    rest = stat(cells, name, "force_step_max_elsewhere_N", "max")
    crossings = stat(cells, name, "boundary_crossings", "mean")
    why = (
        "the tunnel's wall was never crossed: no step at the wall to compare"
        if not crossings > 0
        else "no force step away from the wall"
        if not rest > 0
        else ""
    )
    ratio = wall / rest if not why else None
    return claim(
        "tunnel_continuity",
        text,
        ratio is not None and ratio <= 3.0,
        f"wall crossings per trial {_fmt(crossings, '', 1, 3)}; largest step at the wall "
        f"{_fmt(wall, ' N')}, elsewhere {_fmt(rest, ' N')}",
        src,
        ratio,
        "",
        "largest step at the wall / largest step elsewhere ≤ 3",
        why,
    )


def _crossing(cells: dict, prefix: str, key: str, text: str, source: Source) -> Claim:
    """The proxy keeps its branch at the figure-eight's crossing (cells under ``prefix``)."""
    if f"{prefix}figure8/proxy" not in cells:
        why = "no proxy trial on the figure-eight" + (" with the robot" if prefix else "")
        return claim(key, text, False, why, source, why_not=why)
    jumps = {
        m: stat(cells, f"{prefix}figure8/{m}", "branch_jumps", "mean")
        for m in ("proxy", "nearest-point", "tunnel")
    }
    return claim(
        key,
        text,
        jumps["proxy"] == 0,
        ", ".join(f"{m}: {_fmt(v, '', 1, 3)} jumps per trial" for m, v in jumps.items()),
        source,
        jumps["proxy"],
        "jumps per trial",
        "= 0",
        "" if math.isfinite(jumps["proxy"]) else "the proxy's branch jumps are NaN",
    )


def crossing(cells: dict) -> Claim:
    return _crossing(
        cells,
        "",
        "crossing",
        "At the figure-eight's crossing the proxy keeps its branch (its point on the path is "
        "chosen by the parameter s, not the nearest point): no jump of s",
        Source.own("the figure-eight's crossing (paper 002 §III)"),
    )


#: events that count as a fault: the controller's output unusable, a controlled stop, a kernel
#: failure, a reading (the robot's handle) too far from the command
FAULT_KINDS = ("CONTROLLER_FAULT", "STOP_TRIGGERED", "KERNEL_FAULT", "READING_REJECTED")


def safety(cells: dict) -> Claim:
    bad = {}
    for name, c in cells.items():
        k = c.get("safety_kinds", {})
        n = sum(k.get(kind, 0) for kind in FAULT_KINDS)
        if n:
            bad[name] = n
    return claim(
        "safety",
        "Every trial of every method ran behind the safety filter without a controller fault "
        "or a controlled stop (no NaN, no force beyond the bounds; with the robot in the loop "
        "also no reading of the handle rejected as too far from the command)",
        bool(cells) and not bad,
        "faults/stops: " + (", ".join(f"{k} ×{v}" for k, v in bad.items()) or "none"),
        OWN,
        sum(bad.values()) if cells else None,
        "events",
        "= 0",
        "" if cells else "no trial",
    )


# ----------------------------------------------------------------------------- robot loop
#: γ = 1, robot in the loop: bound on the handle's distance to the set [m] — the vcac-ellipse
#: robot reproduction's (a tenth of the 50 mm between its two ellipses; paper 000 Fig. 5)
ROBOT_GRIP_LIMIT = ROBOT_ON_CONSTRAINT_M
#: the robot loop "does not change the comparison": each method's RMS deviation of its
#: admittance reference within this fraction of the virtual loop's, or within
#: ROBOT_CARRY_OVER_ABS. The a-priori error budget: the F/T reading differs from the true
#: force by the handle's inertial force (≲ 2 % of the operators' 5–10 N) and the handle lags
#: the reference by ≲ 1 mm (< 10 % of the smallest baseline deviation, ~6 mm), so a robot that
#: only adds its own error moves the method's deviation by a few percent.
ROBOT_CARRY_OVER_REL = 0.10
ROBOT_CARRY_OVER_ABS = 0.5e-3  # m: the order of the robot's RMS tracking error


def generalizability_robot(cells: dict, tasks: list[str]) -> Claim:
    ref = {t: stat(cells, f"robot/{t}/vcac-1", "deviation_max_m", "max") for t in tasks}
    grip = {t: stat(cells, f"robot/{t}/vcac-1", "grip_deviation_max_m", "max") for t in tasks}
    trk = {t: stat(cells, f"robot/{t}/vcac-1", "tracking_error_max_m", "max") for t in tasks}
    bad = [t for t in tasks if not (math.isfinite(ref[t]) and math.isfinite(grip[t]))]
    why = (
        "no robot task in the configuration"
        if not tasks
        else "no finite deviation of VCAC (γ = 1) with the robot on " + ", ".join(bad)
        if bad
        else ""
    )
    # the figure: the worst share of its bound, over both bounds and every robot task
    share = (
        max(max(ref[t] / DEVIATION_LIMIT, grip[t] / ROBOT_GRIP_LIMIT) for t in tasks)
        if not why
        else None
    )
    return claim(
        "generalizability_robot",
        "Generalizability with the robot in the loop: with the UR10 tracking it and the "
        "operator pushing the real handle (F/T reading through the safety guard), VCAC at "
        f"γ = 1 keeps its admittance reference within {DEVIATION_LIMIT * 1e3:g} mm of the set "
        f"and the robot's handle within {ROBOT_GRIP_LIMIT * 1e3:g} mm, on every robot task and "
        "seed",
        share is not None and max(ref.values()) < DEVIATION_LIMIT and share <= 1.0,
        "; ".join(
            f"{t}: reference max {_fmt(ref[t], ' mm', 1e3)}, handle max "
            f"{_fmt(grip[t], ' mm', 1e3)} (tracking error max {_fmt(trk[t], ' mm', 1e3)})"
            for t in tasks
        ),
        Source.paper("000", "Table II, §V-A items 1–2; §IV-A Fig. 5 (the manipulator's path)"),
        share,
        "",
        f"max over tasks of reference max / {DEVIATION_LIMIT:g} m and handle max / "
        f"{ROBOT_GRIP_LIMIT:g} m: < 1 and ≤ 1",
        why,
    )


def switching_robot(cells: dict, tasks: list[str]) -> Claim:
    """The switching claim on the robot loop's cells (``robot/…``).

    Args:
        cells: The study's cells.
        tasks: The robot tasks the claim covers.

    Returns:
        The claim.
    """
    return _switching_claim(
        cells,
        tasks,
        "robot/",
        "switching_robot",
        "Switching (Table II: 'None') with the robot in the loop: VCAC's force law never "
        "changes regime (no masked rows, no force saturation) on any robot task and seed "
        "(γ = 1), fed the F/T sensor's reading instead of the true force",
        "= 0 on every robot task and seed",
    )


def robot_carries_over(cells: dict, cfg: ComparisonConfig, tasks: list[str]) -> Claim:
    rows, missing, n = [], [], 0
    worst_rel: tuple | None = None  # largest relative change where the 10 % rule applies
    worst_abs: tuple | None = None  # largest change where the 0.5 mm floor applies
    worst_share = -math.inf  # largest change / its allowance
    for t in tasks:
        for m in cfg.methods:
            r = stat(cells, f"robot/{t}/{m}", "deviation_rms_m")
            v = stat(cells, f"{t}/{m}", "deviation_rms_m")
            if not (math.isfinite(r) and math.isfinite(v)):
                missing.append(f"{t}/{m}")
                continue
            n += 1
            diff = abs(r - v)
            allowed = max(ROBOT_CARRY_OVER_REL * v, ROBOT_CARRY_OVER_ABS)
            worst_share = max(worst_share, diff / allowed)
            if ROBOT_CARRY_OVER_REL * v >= ROBOT_CARRY_OVER_ABS:
                if worst_rel is None or diff / v > worst_rel[0]:
                    worst_rel = (diff / v, t, m, v, r)
            elif worst_abs is None or diff > worst_abs[0]:
                worst_abs = (diff, t, m, v, r)
            if diff > allowed:
                rows.append(f"{t}/{m}: virtual {v * 1e3:.3g} mm, robot {r * 1e3:.3g} mm")
    parts = []
    if worst_rel is not None:
        q, t, m, v, r = worst_rel
        parts.append(
            f"largest relative change {q:.1%} ({t}/{m}: virtual {v * 1e3:.3g} mm, robot "
            f"{r * 1e3:.3g} mm)"
        )
    if worst_abs is not None:
        q, t, m, v, r = worst_abs
        parts.append(
            f"largest change below {ROBOT_CARRY_OVER_ABS / ROBOT_CARRY_OVER_REL * 1e3:g} mm "
            f"{q * 1e3:.2g} mm ({t}/{m}: virtual {v * 1e3:.3g} mm, robot {r * 1e3:.3g} mm)"
        )
    why = (
        "no robot task in the configuration"
        if not tasks
        else "no finite RMS deviation in both loops for " + ", ".join(missing)
        if missing
        else ""
    )
    return claim(
        "robot_carries_over",
        "The robot loop does not change the comparison: every method's RMS deviation (of its "
        "admittance reference) with the UR10 in the loop is within "
        f"{ROBOT_CARRY_OVER_REL:.0%} (or {ROBOT_CARRY_OVER_ABS * 1e3:g} mm) of its virtual-loop "
        "value, on every robot task (mean over the same seeds)",
        not why and n > 0 and not rows,
        ("outside: " + "; ".join(rows) + ". " if rows else "") + "; ".join(parts),
        Source.own("the robot loop against the virtual loop"),
        worst_share if n and not why else None,
        "",
        f"max |robot − virtual| / max({ROBOT_CARRY_OVER_REL:g} × virtual, "
        f"{ROBOT_CARRY_OVER_ABS:g} m) ≤ 1",
        why,
    )


def crossing_robot(cells: dict) -> Claim:
    return _crossing(
        cells,
        "robot/",
        "crossing_robot",
        "With the robot in the loop, too, the proxy keeps its branch at the figure-eight's "
        "crossing: no jump of s",
        Source.own("the figure-eight's crossing (paper 002 §III), robot loop"),
    )


def robot_claims(cells: dict, cfg: ComparisonConfig) -> list[Claim]:
    """The claims also checked with the robot in the loop (docs/comparison.md says which and
    why: the stiff-contact, transparency and computation claims are not)."""
    if not cfg.robot:
        return []
    tasks = list(cfg.robot_tasks)
    return [
        generalizability_robot(cells, tasks),
        switching_robot(cells, tasks),
        robot_carries_over(cells, cfg, tasks),
        crossing_robot(cells),
    ]


def claim_specs(cfg: ComparisonConfig) -> tuple[ClaimSpec, ...]:
    """The study's claims, declared up front: the virtual loop's (always) and, with
    ``cfg.robot``, the robot loop's. Every report lists each, evaluated or not."""
    paper = Source.paper
    specs = [
        ClaimSpec("generalizability", paper("000", "Table II, §V-A items 1–2"), "Generalizability"),
        ClaimSpec("switching", paper("000", "Table II"), "Switching: VCAC never changes regime"),
        ClaimSpec(
            "computation",
            paper("000", "Table II, §V-A"),
            "Computation: VCAC's tick costs less than the nearest-point and tunnel ticks",
        ),
        ClaimSpec(
            "stiff_contact", paper("000", "§V-A.2"), "Stiff contact: VCAC holds the rigid rail"
        ),
        ClaimSpec("penalty_prediction", OWN, "The sampled penalty wall's stability threshold"),
        ClaimSpec("transparency", paper("000", "§VI, Objective 1"), "Transparency along Ω"),
        ClaimSpec(
            "tunnel_continuity",
            paper("000", "Table II (row Asl [14])"),
            "Asl [14]'s tunnel has continuous force profiles",
        ),
        ClaimSpec(
            "crossing",
            Source.own("the figure-eight's crossing (paper 002 §III)"),
            "The proxy keeps its branch at the figure-eight's crossing",
        ),
    ]
    if cfg.robot:
        specs += [
            ClaimSpec(
                "generalizability_robot",
                paper("000", "Table II, §V-A items 1–2; §IV-A Fig. 5 (the manipulator's path)"),
                "Generalizability with the robot in the loop",
            ),
            ClaimSpec(
                "switching_robot", paper("000", "Table II"), "Switching with the robot in the loop"
            ),
            ClaimSpec(
                "robot_carries_over",
                Source.own("the robot loop against the virtual loop"),
                "The robot loop does not change the comparison",
            ),
            ClaimSpec(
                "crossing_robot",
                Source.own("the figure-eight's crossing (paper 002 §III), robot loop"),
                "The proxy keeps its branch at the crossing with the robot in the loop",
            ),
        ]
    specs.append(ClaimSpec("safety", OWN, "Every trial ran without a fault or a controlled stop"))
    return tuple(specs)


def all_claims(cells: dict, compute: dict, cfg: ComparisonConfig) -> list[Claim]:
    """Every claim of :func:`claim_specs` on ``cells`` (all seeds, or one seed's
    :func:`~.aggregate.seed_cells`) and the timing ``compute``."""
    base_tasks = [t for t in BASE_TASKS if t in cfg.tasks]
    out = [
        generalizability(cells, cfg, base_tasks),
        switching(cells, base_tasks),
        computation(cells, compute),
        stiff_contact(cells, cfg),
        penalty_prediction(cells, cfg),
        transparency(cells, cfg),
        tunnel_continuity(cells),
        crossing(cells),
        *robot_claims(cells, cfg),
        safety(cells),
    ]
    return settle(claim_specs(cfg), out)
