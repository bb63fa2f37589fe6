"""The comparison's claims with the robot in the loop: generalizability, switching, carry-over and crossing on the UR10."""

from __future__ import annotations

import math

from ...results import Claim, Source
from ...vcac_ellipse import ROBOT_ON_CONSTRAINT_M
from ..aggregate import stat
from ..config import ComparisonConfig
from .common import DEVIATION_LIMIT, _crossing, _fmt, _switching_claim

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
    """With the UR10 in the loop, VCAC at γ = 1 keeps its admittance reference within
    ``DEVIATION_LIMIT`` of the set and the handle within :data:`ROBOT_GRIP_LIMIT`, on every
    robot task and seed.

    Args:
        cells: The study's cells (``robot/task/method`` and ``task/method`` → per-seed metrics).
        tasks: The robot tasks the claim covers.

    Returns:
        The claim; its figure is the worst share of its bound over both bounds and tasks.
    """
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
    return Claim(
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
    """The robot loop does not change the comparison: every method's RMS deviation with the UR10
    in the loop is within :data:`ROBOT_CARRY_OVER_REL` (or :data:`ROBOT_CARRY_OVER_ABS`) of its
    virtual-loop value, on every robot task.

    Args:
        cells: The study's cells (``robot/task/method`` and ``task/method`` → per-seed metrics).
        cfg: The study's configuration (its methods).
        tasks: The robot tasks the claim covers.

    Returns:
        The claim; its figure is the largest change over its allowance.
    """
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
    return Claim(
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
    """With the robot in the loop, too, the proxy keeps its branch at the figure-eight's crossing.

    Args:
        cells: The study's cells (``robot/task/method`` and ``task/method`` → per-seed metrics).

    Returns:
        The claim.
    """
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
    why: the stiff-contact, transparency and computation claims are not).

    Args:
        cells: The study's cells (``robot/task/method`` and ``task/method`` → per-seed metrics).
        cfg: The study's configuration.

    Returns:
        Generalizability, switching, carry-over and crossing with the robot; empty unless
        ``cfg.robot``.
    """
    if not cfg.robot:
        return []
    tasks = list(cfg.robot_tasks)
    return [
        generalizability_robot(cells, tasks),
        switching_robot(cells, tasks),
        robot_carries_over(cells, cfg, tasks),
        crossing_robot(cells),
    ]
