"""The vcac-ellipse robot measures: the tracking error, the handle's deviation and the safety layer's interventions."""

from __future__ import annotations

import numpy as np

from ... import constraints
from ..vcac_ellipse import EllipseConfig, analyse, distance_to


def interventions(summary: dict) -> dict:
    """Episodes per kind of intervention in an :meth:`EventLog.summary` (it lists the kinds
    with any; no soft start is configured, so every event of a nominal trial is the filter
    changing a signal).

    Args:
        summary: The safety filter's event summary (its ``by_kind``).

    Returns:
        Kind name → number of episodes.
    """
    return {n: c["events"] for n, c in summary["by_kind"].items()}


def robot_metrics(cfg: EllipseConfig, traces, logs, saturated=None) -> dict:
    """:func:`~.vcac_ellipse.analyse` of the virtual states plus, per γ, the grip point's exact
    distance to Ω, the tracking and force-measurement errors and the safety summary.

    Args:
        cfg: The configuration.
        traces: γ → the virtual state's trace.
        logs: γ → the robot log (``ee``, ``theta``, ``tau``, ``force_true``, ``safety``).
        saturated: γ → the arm's torque-saturated steps (optional).

    Returns:
        The metrics of :func:`~.vcac_ellipse.analyse`, ``per_gamma`` extended with the robot's
        (errors and deviations [m], force error [N]).
    """
    metrics = analyse(cfg, traces)
    con = constraints.Ellipse(cfg.center, cfg.constraint_axes)
    for g, tr in traces.items():
        log = logs[g]
        late = tr.t >= cfg.settle
        conv = tr.t >= cfg.converged
        err = np.linalg.norm(log["ee"] - log["theta"], axis=1)
        ferr = np.linalg.norm(log["tau"] - log["force_true"], axis=1)
        ee_dev = distance_to(con, log["ee"])
        metrics["per_gamma"][f"{g:g}"].update(
            {
                "tracking_error_rms_m": float(np.sqrt(np.mean(err[late] ** 2))),
                "tracking_error_max_m": float(np.max(err[late])),
                "tracking_error_max_converged_m": float(np.max(err[conv])) if conv.any() else None,
                "ee_deviation_max_converged_m": float(np.max(ee_dev[conv])) if conv.any() else None,
                "ee_rms_deviation_m": float(np.sqrt(np.mean(ee_dev[late] ** 2))),
                "force_measurement_error_rms_N": float(np.sqrt(np.mean(ferr[late] ** 2))),
                "torque_saturated_steps": (saturated or {}).get(g),
                "safety": log["safety"],
            }
        )
    return metrics
