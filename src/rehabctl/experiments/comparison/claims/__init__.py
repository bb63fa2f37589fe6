"""Paper 000's comparative statements as claims the numbers can refute, and our own checks.

Each claim is a :class:`~rehabctl.experiments.results.Claim` with a key and its source (a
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

from ...results import Claim, ClaimSpec, Source, settle
from ..aggregate import stat
from ..config import ComparisonConfig
from . import common, contact, on_robot
from .common import (
    BASE_TASKS,
    DEVIATION_LIMIT,
    OWN,
    REGIME_MEANING,
    _crossing,
    _finite,
    _fmt,
    _switch_reason,
    _switching,
    _switching_claim,
    _worst_deviation_metric,
)
from .contact import penalty_prediction, stiff_contact
from .on_robot import (
    ROBOT_CARRY_OVER_ABS,
    ROBOT_CARRY_OVER_REL,
    ROBOT_GRIP_LIMIT,
    crossing_robot,
    generalizability_robot,
    robot_carries_over,
    robot_claims,
    switching_robot,
)


def generalizability(cells: dict, cfg: ComparisonConfig, tasks: list[str]) -> Claim:
    """One law holds every set at γ = 1: the worst max deviation over the tasks < 1 mm.

    A task whose deviation is NaN or missing leaves the claim not evaluated (naming it): it is
    never dropped from the claim.

    Args:
        cells: The study's cells (``task/method`` → per-seed metrics), all seeds or one seed's.
        cfg: The study's configuration (unused).
        tasks: The tasks the claim covers (those of ``BASE_TASKS`` in the configuration).

    Returns:
        The claim; its figure is the worst max deviation [m].
    """
    worst = {t: stat(cells, f"{t}/vcac-1", _worst_deviation_metric(t), "max") for t in tasks}
    bad = [t for t, v in worst.items() if not math.isfinite(v)]
    why = ""
    if not tasks:
        why = "none of the tasks " + ", ".join(BASE_TASKS) + " in the configuration"
    elif bad:
        why = "no finite max deviation of VCAC (γ = 1) on " + ", ".join(bad) + " (NaN)"
    fig = max(worst.values()) if tasks and not bad else None
    over = [t for t, v in worst.items() if math.isfinite(v) and v >= DEVIATION_LIMIT]
    return Claim(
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
    paths; the worst tick is reported as a number only.

    Args:
        cells: The study's cells (``task/method`` → per-seed metrics); only the
            nearest-point search's iterations are read from them (reported, not judged).
        compute: ``<task>/<method>`` → the controller's timing (:mod:`..timing`).

    Returns:
        The claim; its figure is the largest ratio VCAC / baseline of the median and the p99.
    """
    rows, ratios, fails, untimed, nan = [], [], [], [], []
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
            # max() skips a NaN that is not first (and r ≥ 1 is False for NaN): named instead
            if any(math.isnan(v[k] / o[k]) for k in COMPUTATION_STATS):
                nan.append(f"{t}: VCAC vs {m}")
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
    elif nan:
        why = "the C timing is NaN for " + ", ".join(nan)
    elif not ratios:
        why = "no VCAC / nearest-point / tunnel cell timed on the ellipse or the figure-eight"
    fig = max(ratios) if ratios and not why else None
    return Claim(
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


#: transparency: VCAC may cost the operator at most this much more tangential force [N]. In
#: theory VCAC's correction is transversal and costs nothing along Ω; the margin is our choice,
#: not derived: about a tenth of the operators' 5–10 N push, and of the order of the baselines'
#: own extra cost (0.1–0.4 N at 0.05 m/s; VCAC measured 0.76 N against admittance's 0.94 N,
#: docs/comparison.md). A law that resists motion along Ω with an extra damping above 10 N·s/m
#: fails at the 0.05 m/s probe (0.5 N / 0.05 m/s).
TRANSPARENCY_MARGIN = 0.5


def transparency(cells: dict, cfg: ComparisonConfig) -> Claim:
    """Moving along the ellipse at γ = 1 costs the operator no more tangential force than plain
    admittance, within :data:`TRANSPARENCY_MARGIN`, at every probe speed.

    Args:
        cells: The study's cells (``task/method`` → per-seed metrics), all seeds or one seed's.
        cfg: The study's configuration.

    Returns:
        The claim; its figure is the largest excess of VCAC over admittance [N].
    """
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
    return Claim(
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


#: "continuous" tunnel force profile: its largest one-tick step at a tube-wall crossing at most
#: this many times its largest step elsewhere (a bound of ours: Table II states no number). A
#: continuous profile with a slope switch at the wall steps there by about K·|ḋ|·Δt, as it does
#: anywhere outside the tube (ratio ≈ 1); a force jump at the wall adds its whole height to one
#: tick's step (the 5 N jump of tests/test_comparison.py fails; docs: 0.17 N at the wall without
#: it). 3 is our choice between the two, leaving room for a wall crossing at a larger |ḋ| than
#: the motion elsewhere.
TUNNEL_STEP_RATIO = 3.0


def tunnel_continuity(cells: dict) -> Claim:
    """The tunnel's force profile is continuous: on the ellipse, its largest one-tick force step at
    a tube-wall crossing is at most :data:`TUNNEL_STEP_RATIO` times its largest step elsewhere.

    Args:
        cells: The study's cells (``task/method`` → per-seed metrics), all seeds or one seed's.

    Returns:
        The claim; its figure is that ratio.
    """
    name = "ellipse/tunnel"
    text = (
        "Asl [14]'s tunnel has continuous force profiles (Table II: switching '=' ours): on the "
        "ellipse, the largest one-tick force step at a tube-wall crossing is no larger than "
        f"{TUNNEL_STEP_RATIO:g}× the largest step elsewhere"
    )
    src = Source.paper("000", "Table II (row Asl [14])")
    if name not in cells:
        why = "no tunnel trial on the ellipse"
        return Claim("tunnel_continuity", text, False, why, src, why_not=why)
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
    return Claim(
        "tunnel_continuity",
        text,
        ratio is not None and ratio <= TUNNEL_STEP_RATIO,
        f"wall crossings per trial {_fmt(crossings, '', 1, 3)}; largest step at the wall "
        f"{_fmt(wall, ' N')}, elsewhere {_fmt(rest, ' N')}",
        src,
        ratio,
        "",
        f"largest step at the wall / largest step elsewhere ≤ {TUNNEL_STEP_RATIO:g}",
        why,
    )


def crossing(cells: dict) -> Claim:
    """At the figure-eight's crossing the proxy keeps its branch: no jump of its s.

    Args:
        cells: The study's cells (``task/method`` → per-seed metrics), all seeds or one seed's.

    Returns:
        The claim.
    """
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
    """Every trial ran behind the safety filter without an event of :data:`FAULT_KINDS`.

    Args:
        cells: The study's cells (``task/method`` → per-seed metrics), all seeds or one seed's.

    Returns:
        The claim; its figure is the number of such events (None without cells).
    """
    bad = {}
    for name, c in cells.items():
        k = c.get("safety_kinds", {})
        n = sum(k.get(kind, 0) for kind in FAULT_KINDS)
        if n:
            bad[name] = n
    return Claim(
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


def claim_specs(cfg: ComparisonConfig) -> tuple[ClaimSpec, ...]:
    """The study's claims, declared up front: the virtual loop's (always) and, with
    ``cfg.robot``, the robot loop's. Every report lists each, evaluated or not.

    Args:
        cfg: The study's configuration.

    Returns:
        The claim specifications, in report order.
    """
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
    :func:`~.aggregate.seed_cells`) and the timing ``compute``.

    Args:
        cells: The study's cells (``task/method`` → per-seed metrics), all seeds or one seed's.
        compute: ``<task>/<method>`` → the controller's timing (:mod:`..timing`).
        cfg: The study's configuration.

    Returns:
        One claim per specification (settled: a spec without an evaluation is "not evaluated").
    """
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


__all__ = [
    "BASE_TASKS",
    "COMPUTATION_STATS",
    "DEVIATION_LIMIT",
    "FAULT_KINDS",
    "OWN",
    "REGIME_MEANING",
    "ROBOT_CARRY_OVER_ABS",
    "ROBOT_CARRY_OVER_REL",
    "ROBOT_GRIP_LIMIT",
    "TRANSPARENCY_MARGIN",
    "TUNNEL_STEP_RATIO",
    "_crossing",
    "_finite",
    "_fmt",
    "_switch_reason",
    "_switching",
    "_switching_claim",
    "_worst_deviation_metric",
    "all_claims",
    "claim_specs",
    "common",
    "computation",
    "contact",
    "crossing",
    "crossing_robot",
    "generalizability",
    "generalizability_robot",
    "on_robot",
    "penalty_prediction",
    "robot_carries_over",
    "robot_claims",
    "safety",
    "stiff_contact",
    "switching",
    "switching_robot",
    "transparency",
    "tunnel_continuity",
]
