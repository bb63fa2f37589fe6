"""The vcac-ellipse robot claims: the virtual claims on the robot's trials, the robot's own claims and the safety check."""

from __future__ import annotations

from dataclasses import replace

from ..results import Claim, ClaimSpec, Source, settle
from ..vcac_ellipse import CLAIMS, ROBOT_ON_CONSTRAINT_M, EllipseConfig, claims, converged_missing
from .config import safety_config
from .measures import interventions, robot_metrics
from .trials import robot_trials

#: where the safety check comes from (the robot and exoskeleton variants share it)
SAFETY_SOURCE = Source.own("the safety layer in the loop (docs: Safety layer)")


def safety_spec(subject: str) -> ClaimSpec:
    """The declaration of the safety check, ``subject`` as in :func:`safety_claim`.

    Args:
        subject: The claim's subject with its verb ("nominal trials need").

    Returns:
        The :class:`ClaimSpec` ``no_safety_intervention``.
    """
    return ClaimSpec(
        "no_safety_intervention",
        SAFETY_SOURCE,
        f"{subject} no safety intervention",
        "events",
        "= 0",
    )


def safety_claim(subject: str, summaries: dict[str, dict], suffix: str) -> Claim:
    """The claim that nominal trials need no safety intervention.

    Args:
        subject: the claim's subject with its verb ("nominal trials need").
        summaries: label → :meth:`EventLog.summary`; the evidence lists each as
            "<label>N events (KIND ×c, …)", joined by "; ".
        suffix: appended to the evidence.

    Returns:
        The claim; its figure is the number of intervention episodes (holds at 0).
    """
    fired = {label: interventions(s) for label, s in summaries.items()}

    def events(label: str) -> str:
        kinds = ", ".join(f"{n} ×{c}" for n, c in fired[label].items())
        return f"{label}{summaries[label]['events']} events" + (f" ({kinds})" if kinds else "")

    n = sum(sum(f.values()) for f in fired.values())
    return Claim(
        "no_safety_intervention",
        f"{subject} no safety intervention (the filter's limits lie above the task's "
        "envelope; every event of an intervention kind would be counted)",
        not any(fired.values()),
        "; ".join(events(label) for label in summaries) + suffix,
        SAFETY_SOURCE,
        n,
        "events",
        "= 0",
    )


#: the robot-in-the-loop experiment's claims: the virtual ones (on the virtual states), the
#: grip point's claim second, the safety check last
CLAIMS_ROBOT = (
    CLAIMS[0],
    ClaimSpec(
        "robot_on_constraint",
        Source.paper("000", "§IV-A, Fig. 5 (γ = 1, the manipulator's trajectory)"),
        "γ = 1: the robot's grip point stays on the ellipse despite the operator's forces",
        "m",
        f"≤ {ROBOT_ON_CONSTRAINT_M:g} m",
    ),
    *CLAIMS[1:],
    safety_spec("nominal trials need"),
)


def robot_claims(cfg: EllipseConfig, metrics: dict, stop_cycles: int | None = None) -> list[Claim]:
    """The virtual claims on the virtual states, the grip point's claim, the safety check: one
    per entry of :data:`CLAIMS_ROBOT`.

    Args:
        cfg: The configuration.
        metrics: The robot trials' metrics.
        stop_cycles: The safety layer's stop bound [cycles], for the evidence.

    Returns:
        The claims, settled against :data:`CLAIMS_ROBOT`.
    """
    per = metrics["per_gamma"]
    out = claims(metrics, cfg)
    spec = {s.key: s for s in CLAIMS_ROBOT}
    missing = converged_missing(
        spec["robot_on_constraint"], per, "ee_deviation_max_converged_m", cfg
    )
    if missing is not None:
        out.append(missing)
    else:
        p1 = per["1"]
        v = p1["ee_deviation_max_converged_m"]
        out.append(
            Claim(
                "robot_on_constraint",
                "γ = 1: the robot's grip point stays on the ellipse despite the operator's "
                f"forces: exact distance ≤ {ROBOT_ON_CONSTRAINT_M * 1e3:g} mm from t = "
                f"{cfg.converged:g} s (a tenth of the 50 mm between the two ellipses)",
                v <= ROBOT_ON_CONSTRAINT_M,
                f"max distance {v * 1e3:.3f} mm; the arm's tracking error of the virtual point "
                f"≤ {p1['tracking_error_max_converged_m'] * 1e3:.3f} mm",
                Source.paper("000", "§IV-A, Fig. 5 (γ = 1, the manipulator's trajectory)"),
                v,
                "m",
                f"≤ {ROBOT_ON_CONSTRAINT_M:g} m",
            )
        )
    suffix = " (no soft start" + (f"; stop bound {stop_cycles} cycles)" if stop_cycles else ")")
    if per:
        out.append(
            safety_claim(
                "nominal trials need", {f"γ = {k}: ": per[k]["safety"] for k in per}, suffix
            )
        )
    else:
        out.append(spec["no_safety_intervention"].not_evaluated("no trial ran"))
    return settle(CLAIMS_ROBOT, out)


def robot_evaluate(cfg: EllipseConfig, traces, logs, saturated=None):
    """(metrics, claims) of given robot-in-the-loop trials.

    Args:
        cfg: The configuration.
        traces: γ → the virtual states' trace.
        logs: γ → the robot's log.
        saturated: γ → the torque-saturated cycles, if recorded.

    Returns:
        (metrics, claims).
    """
    metrics = robot_metrics(cfg, traces, logs, saturated)
    return metrics, robot_claims(cfg, metrics, safety_config(cfg).stop_cycles)


def robot_seed_claims(cfg: EllipseConfig, seed: int) -> list[Claim]:
    """The claims of one seed with the UR10 in the loop (a top-level function of (configuration,
    seed), for worker processes).

    Args:
        cfg: The configuration.
        seed: The operator-noise seed.

    Returns:
        The claims of that seed with the UR10 in the loop.
    """
    cfg = replace(cfg, seed=seed, robot=True)
    traces, logs, setup = robot_trials(cfg)
    return robot_evaluate(cfg, traces, logs, setup["torque_saturated_steps"])[1]
