"""Paper 000's comparative statements as claims the numbers can refute, and our own checks.

Each claim is built by :func:`claim` with a key and its source (a
:class:`~rehabctl.experiments.results.Source`: a paper and section, or :data:`OWN` for a check
of our own); the reports list paper claims and own checks apart.
"""

from __future__ import annotations

import math

from ..results import Claim, Source
from ..vcac_ellipse import ROBOT_ON_CONSTRAINT_M
from .aggregate import stability_limit, stat
from .config import ComparisonConfig
from .measures import penalty_zoh_threshold

OWN = Source.own("the comparison study")
DEVIATION_LIMIT = 1e-3  # m: "held" at γ = 1 (the operator pushes with up to 60 N)


def claim(key: str, text: str, holds: bool, evidence: str, source: Source) -> Claim:
    """One claim under ``key``; ``source`` is ``Source.paper(…)`` or :data:`OWN`."""
    return Claim(key, text, bool(holds), evidence, source)


def _fmt(x: float, unit: str = "", scale: float = 1.0, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x * scale:.{digits}g}{unit}"


def generalizability(cells: dict, cfg: ComparisonConfig, tasks: list[str]) -> Claim:
    worst = {}
    for t in tasks:
        metric = "deviation_free_max_m" if t == "bimanual" else "deviation_max_m"
        worst[t] = stat(cells, f"{t}/vcac-1", metric, "max")
    present = {t: v for t, v in worst.items() if math.isfinite(v)}
    ok = bool(present) and all(v < DEVIATION_LIMIT for v in present.values())
    return claim(
        "generalizability",
        "Generalizability (Table II: 'zero level set of h'): one law holds every set of the "
        f"study at γ = 1 — paths, the self-crossing figure-eight, the sphere, the 8-D relative "
        f"pose — with a max deviation below {DEVIATION_LIMIT * 1e3:g} mm over all seeds "
        "(relative pose: away from joint-limit contacts, as paper 000 Fig. 8)",
        ok,
        "; ".join(f"{t}: {_fmt(v, ' mm', 1e3)}" for t, v in present.items())
        + ". Path-based baselines cannot express the sphere (tunnel, proxy) or the relative "
        "pose (all three).",
        Source.paper("000", "Table II, §V-A items 1–2"),
    )


def switching(cells: dict, tasks: list[str]) -> Claim:
    vc = {t: stat(cells, f"{t}/vcac-1", "regime_changes", "max") for t in tasks}
    vc = {t: v for t, v in vc.items() if math.isfinite(v)}
    others = []
    for m in ("tunnel", "proxy", "nearest-point", "penalty"):
        tot = [stat(cells, f"{t}/{m}", "regime_changes", "max") for t in tasks]
        tot = [v for v in tot if math.isfinite(v)]
        if tot:
            others.append(f"{m} up to {max(tot):g}")
    return claim(
        "switching",
        "Switching (Table II: 'None'): VCAC's force law never changes regime — no tube wall, "
        "band or gain boundary, and no masked rows (eq. 26–27) or force saturation — on any "
        "task and seed (γ = 1)",
        bool(vc) and all(v == 0 for v in vc.values()),
        "regime changes per trial, worst seed: VCAC "
        + ", ".join(f"{t} {v:g}" for t, v in vc.items())
        + "; "
        + ", ".join(others),
        Source.paper("000", "Table II"),
    )


def computation(cells: dict, compute: dict) -> Claim:
    """VCAC costs less per tick than the iterative and the sampled closest-point methods."""
    rows, ok = [], True
    for t in ("ellipse", "figure8"):
        v = compute.get(f"{t}/vcac-1")
        for m in ("nearest-point", "tunnel"):
            o = compute.get(f"{t}/{m}")
            if v is None or o is None:
                continue
            if v.get("c_median_ns") is None or o.get("c_median_ns") is None:
                continue
            ok &= v["c_median_ns"] < o["c_median_ns"] and v["c_worst_ns"] < o["c_worst_ns"]
            rows.append(
                f"{t}: VCAC {v['c_median_ns']:.0f} ns (worst {v['c_worst_ns']:.0f}) vs {m} "
                f"{o['c_median_ns']:.0f} ns (worst {o['c_worst_ns']:.0f})"
            )
    its = [
        f"{t} nearest-point iterations mean {stat(cells, f'{t}/nearest-point', 'iterations_mean'):.2f}"
        f", max {stat(cells, f'{t}/nearest-point', 'iterations_max', 'max'):.0f}"
        for t in ("ellipse", "figure8", "sphere")
        if math.isfinite(stat(cells, f"{t}/nearest-point", "iterations_mean"))
    ]
    return claim(
        "computation",
        "Computation (Table II: 'Analytical' vs 'Iterative (Newton)' / 'Sampling'): VCAC needs "
        "no iterative subroutine and its tick costs less than the nearest-point (Newton) and "
        "tunnel (sampling) ticks, median and worst case (C, same run)",
        bool(rows) and ok,
        "; ".join(rows + its) or "no timing",
        Source.paper("000", "Table II, §V-A"),
    )


def stiff_contact(cells: dict, cfg: ComparisonConfig) -> Claim:
    parts, ok, any_cell = [], True, False
    for m in ("vcac-1", "vcac-1-K"):
        for integ in cfg.contact.integrators:
            lim = stability_limit(cells, m, integ)
            if not lim["stiffnesses"]:
                continue
            any_cell = True
            stable_all = lim["first_unstable_N_per_m"] is None
            ok &= stable_all
            parts.append(
                f"{m} ({integ}): "
                + (
                    "stable at every K"
                    if stable_all
                    else f"unstable from K = {lim['first_unstable_N_per_m']:g} N/m"
                )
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
    return claim(
        "stiff_contact",
        "Stiff contact ('does not suffer from instability of contacting high-stiffness "
        "objects'): VCAC at γ = 1 holds the rigid rail stably at 1 kHz at every wall "
        f"stiffness of the sweep ({min(cfg.contact.stiffnesses):g}–{max(cfg.contact.stiffnesses):g} N/m), "
        "with its default gains and with its transversal stiffness m ωₙ² set to K, for "
        "both integrators",
        any_cell and ok,
        "; ".join(parts) + ". Others: " + ", ".join(others),
        Source.paper("000", "§V-A.2"),
    )


def penalty_prediction(cells: dict, cfg: ComparisonConfig) -> Claim | None:
    """The sampled penalty wall's measured threshold against the linear discrete-time one."""
    if "zoh" not in cfg.contact.integrators:
        return None
    lim = stability_limit(cells, "penalty", "zoh")
    if not lim["stiffnesses"]:
        return None
    g = cfg.gains
    args = (g.mass, g.damping, g.normal_damping, (300.0, 30.0), cfg.dt)
    K_marginal = penalty_zoh_threshold(*args)
    K_pred = penalty_zoh_threshold(*args, growth=cfg.contact.growth_threshold)
    lo, hi = lim["largest_stable_N_per_m"], lim["first_unstable_N_per_m"]
    ok = (lo is None or lo < K_pred) and (hi is None or K_pred <= hi)
    return claim(
        "penalty_prediction",
        "The sampled penalty wall (force held over the tick) loses stability where the linear "
        "discrete-time analysis of the wall + hand + mass–damper predicts: its energy grows "
        f"faster than the detection threshold ({cfg.contact.growth_threshold:g}/s) from the "
        "predicted K on",
        ok,
        f"predicted: growth > {cfg.contact.growth_threshold:g}/s from K = {K_pred:.3g} N/m "
        f"(spectral radius > 1 from {K_marginal:.3g} N/m, growing too slowly below the first "
        f"to be told from noise in a trial); measured: largest stable {_fmt(lo, ' N/m')}, "
        f"first unstable {_fmt(hi, ' N/m')}",
        OWN,
    )


def transparency(cells: dict, cfg: ComparisonConfig) -> Claim | None:
    rows, ok = [], True
    for v in cfg.transparency_speeds:
        ref = stat(cells, f"transparency/admittance/v={v:g}", "tangential_resistance_N")
        vc = stat(cells, f"transparency/vcac-1/v={v:g}", "tangential_resistance_N")
        if not (math.isfinite(ref) and math.isfinite(vc)):
            continue
        ok &= vc <= ref + 0.5
        px = stat(cells, f"transparency/proxy/v={v:g}", "tangential_resistance_N")
        rows.append(f"{v:g} m/s: VCAC {vc:.2f} N, admittance {ref:.2f} N, proxy {_fmt(px, ' N')}")
    if not rows:
        return None
    return claim(
        "transparency",
        "Transparency along Ω ('remaining transparent to permissible motions'): moving along "
        "the ellipse at γ = 1 costs the operator no more tangential force than plain "
        "admittance (within 0.5 N, mean over the steady state) at every probe speed",
        ok,
        "; ".join(rows),
        Source.paper("000", "§VI, Objective 1"),
    )


def tunnel_continuity(cells: dict) -> Claim | None:
    name = "ellipse/tunnel"
    if name not in cells:
        return None
    wall = stat(cells, name, "boundary_force_step_max_N", "max")
    rest = stat(cells, name, "force_step_max_elsewhere_N", "max")
    crossings = stat(cells, name, "boundary_crossings", "mean")
    return claim(
        "tunnel_continuity",
        "Asl [14]'s tunnel has continuous force profiles (Table II: switching '=' ours): on the "
        "ellipse, the largest one-tick force step at a tube-wall crossing is no larger than "
        "3× the largest step elsewhere",
        crossings > 0 and wall <= 3.0 * rest,
        f"wall crossings per trial {crossings:.1f}; largest step at the wall {wall:.3g} N, "
        f"elsewhere {rest:.3g} N",
        Source.paper("000", "Table II (row Asl [14])"),
    )


def _crossing(cells: dict, prefix: str, key: str, text: str, source: Source) -> Claim | None:
    """The proxy keeps its branch at the figure-eight's crossing (cells under ``prefix``)."""
    if f"{prefix}figure8/proxy" not in cells:
        return None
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
    )


def crossing(cells: dict) -> Claim | None:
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
        not bad,
        "faults/stops: " + (", ".join(f"{k} ×{v}" for k, v in bad.items()) or "none"),
        OWN,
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


def generalizability_robot(cells: dict, tasks: list[str]) -> Claim | None:
    ref = {t: stat(cells, f"robot/{t}/vcac-1", "deviation_max_m", "max") for t in tasks}
    grip = {t: stat(cells, f"robot/{t}/vcac-1", "grip_deviation_max_m", "max") for t in tasks}
    trk = {t: stat(cells, f"robot/{t}/vcac-1", "tracking_error_max_m", "max") for t in tasks}
    present = [t for t in tasks if math.isfinite(ref[t])]
    if not present:
        return None
    ok = all(ref[t] < DEVIATION_LIMIT and grip[t] <= ROBOT_GRIP_LIMIT for t in present)
    return claim(
        "generalizability_robot",
        "Generalizability with the robot in the loop: with the UR10 tracking it and the "
        "operator pushing the real handle (F/T reading through the safety guard), VCAC at "
        f"γ = 1 keeps its admittance reference within {DEVIATION_LIMIT * 1e3:g} mm of the set "
        f"and the robot's handle within {ROBOT_GRIP_LIMIT * 1e3:g} mm, on every robot task and "
        "seed",
        ok,
        "; ".join(
            f"{t}: reference max {_fmt(ref[t], ' mm', 1e3)}, handle max "
            f"{_fmt(grip[t], ' mm', 1e3)} (tracking error max {_fmt(trk[t], ' mm', 1e3)})"
            for t in present
        ),
        Source.paper("000", "Table II, §V-A items 1–2; §IV-A Fig. 5 (the manipulator's path)"),
    )


def switching_robot(cells: dict, tasks: list[str]) -> Claim | None:
    vc = {t: stat(cells, f"robot/{t}/vcac-1", "regime_changes", "max") for t in tasks}
    vc = {t: v for t, v in vc.items() if math.isfinite(v)}
    if not vc:
        return None
    others = []
    for m in ("tunnel", "proxy", "nearest-point", "penalty"):
        tot = [stat(cells, f"robot/{t}/{m}", "regime_changes", "max") for t in tasks]
        tot = [v for v in tot if math.isfinite(v)]
        if tot:
            others.append(f"{m} up to {max(tot):g}")
    return claim(
        "switching_robot",
        "Switching (Table II: 'None') with the robot in the loop: VCAC's force law never "
        "changes regime (no masked rows, no force saturation) on any robot task and seed "
        "(γ = 1), fed the F/T sensor's reading instead of the true force",
        all(v == 0 for v in vc.values()),
        "regime changes per trial, worst seed: VCAC "
        + ", ".join(f"{t} {v:g}" for t, v in vc.items())
        + "; "
        + ", ".join(others),
        Source.paper("000", "Table II"),
    )


def robot_carries_over(cells: dict, cfg: ComparisonConfig, tasks: list[str]) -> Claim | None:
    rows, ok, n = [], True, 0
    worst_rel: tuple | None = None  # largest relative change where the 10 % rule applies
    worst_abs: tuple | None = None  # largest change where the 0.5 mm floor applies
    for t in tasks:
        for m in cfg.methods:
            r = stat(cells, f"robot/{t}/{m}", "deviation_rms_m")
            v = stat(cells, f"{t}/{m}", "deviation_rms_m")
            if not (math.isfinite(r) and math.isfinite(v)):
                continue
            n += 1
            diff = abs(r - v)
            good = diff <= max(ROBOT_CARRY_OVER_REL * v, ROBOT_CARRY_OVER_ABS)
            ok &= good
            if ROBOT_CARRY_OVER_REL * v >= ROBOT_CARRY_OVER_ABS:
                if worst_rel is None or diff / v > worst_rel[0]:
                    worst_rel = (diff / v, t, m, v, r)
            elif worst_abs is None or diff > worst_abs[0]:
                worst_abs = (diff, t, m, v, r)
            if not good:
                rows.append(f"{t}/{m}: virtual {v * 1e3:.3g} mm, robot {r * 1e3:.3g} mm")
    if not n:
        return None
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
    return claim(
        "robot_carries_over",
        "The robot loop does not change the comparison: every method's RMS deviation (of its "
        "admittance reference) with the UR10 in the loop is within "
        f"{ROBOT_CARRY_OVER_REL:.0%} (or {ROBOT_CARRY_OVER_ABS * 1e3:g} mm) of its virtual-loop "
        "value, on every robot task (mean over the same seeds)",
        ok,
        ("outside: " + "; ".join(rows) + ". " if rows else "") + "; ".join(parts),
        Source.own("the robot loop against the virtual loop"),
    )


def crossing_robot(cells: dict) -> Claim | None:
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
    out = [
        generalizability_robot(cells, tasks),
        switching_robot(cells, tasks),
        robot_carries_over(cells, cfg, tasks),
        crossing_robot(cells),
    ]
    return [c for c in out if c is not None]


def all_claims(cells: dict, compute: dict, cfg: ComparisonConfig) -> list[Claim]:
    tasks = [t for t in ("ellipse", "figure8", "sphere", "bimanual", "contact") if t in cfg.tasks]
    out = []
    base_tasks = [t for t in tasks if t != "contact"]
    if base_tasks:
        out.append(generalizability(cells, cfg, base_tasks))
        out.append(switching(cells, base_tasks))
    if any(c.get("c_median_ns") is not None for c in compute.values()):
        out.append(computation(cells, compute))
    if "contact" in cfg.tasks:
        out.append(stiff_contact(cells, cfg))
        pp = penalty_prediction(cells, cfg)
        if pp is not None:
            out.append(pp)
    for c in (transparency(cells, cfg), tunnel_continuity(cells), crossing(cells)):
        if c is not None:
            out.append(c)
    out.extend(robot_claims(cells, cfg))
    out.append(safety(cells))
    return out
