"""The vcac-bimanual result: metrics, claims, figures and series of a trial, as an experiment result."""

from __future__ import annotations

from dataclasses import asdict, replace

import numpy as np

from ... import constraints
from ...robots import human_arms
from ...robots.models import Robot
from ...sim.bimanual import BimanualOperator
from ...sim.virtual import Trace
from ..results import Claim, ClaimSpec, ExperimentResult
from .claim_checks import CLAIMS
from .config import NAME, BimanualConfig
from .figures import figure6, figure7, figure8, relative_coordinates, render_keyframes


def result(
    cfg: BimanualConfig,
    robot: Robot,
    con: constraints.RelativePose,
    op: BimanualOperator,
    tr: Trace,
    snapshot: np.ndarray,
    metrics: dict,
    claims_: list[Claim],
    mode: str,
    extra_series: dict[str, np.ndarray] | None = None,
    notes: tuple[str, ...] | list[str] = (),
    declared: tuple[ClaimSpec, ...] | None = None,
) -> ExperimentResult:
    """The :class:`ExperimentResult` of one trial (figures, series, notes) with its claims.

    Args:
        cfg: The configuration of the trial.
        robot: The two arms (:func:`~.trials.exo_arms`).
        con: The relative-pose constraint.
        op: The simulated operator.
        tr: The trial's trace (:func:`~.trials.run_virtual`).
        snapshot: The constraint's parameters snapshotted at the grasp.
        metrics: The trial's metrics (:func:`~.measures.analyse`).
        claims_: The trial's claims.
        mode: ``"virtual"`` or ``"exo"`` (the parameters' mode).
        extra_series: Further per-cycle series to store with the trace's.
        notes: Further notes for the report.
        declared: The claims the result declares, settled against (default :data:`CLAIMS`).

    Returns:
        The experiment's result.
    """
    rel = relative_coordinates(con, snapshot, tr.theta)
    figures, captions, render_notes = _figures(cfg, robot, tr, rel, metrics)
    return ExperimentResult(
        name=NAME,
        title="VCAC bimanual virtual rigid object (paper 000, Fig. 6–8, Table I)"
        + (", exoskeleton in the loop" if mode == "exo" else ""),
        summary=_summary(cfg, mode),
        parameters={
            "config": asdict(cfg),
            "operator_model": op.describe(),
            "mode": mode,
            "robot": robot.summary(),
            "snapshot": np.asarray(snapshot).tolist(),
        },
        metrics=metrics,
        claims=list(claims_),
        figures=figures,
        captions=captions,
        series={"trial": _series(tr, rel, extra_series)},
        notes=[*_NOTES, *render_notes, *notes],
        declared=declared or CLAIMS,
    )


#: the notes of every vcac-bimanual report (before the render's and the caller's)
_NOTES = (
    "The transversal gains are not printed in the paper; ωₙ = 10 rad/s, ζ = 1 on all six rows are ours.",
    "The tray's pitch amplitude (46°) is part of the task design: it exceeds what the right "
    "wrist's −30° flexion limit allows, reproducing the limit contacts of the paper's Fig. 8.",
    "Away from limits means: outside limit contacts and outside the recovery windows after the "
    "switch and after each contact, during which h must follow the closed-form decay of the "
    "linear error system (the error against it is reported).",
)


def _figures(cfg: BimanualConfig, robot: Robot, tr: Trace, rel: np.ndarray, metrics: dict):
    """(figures, captions, notes): Fig. 6–8 and, where MuJoCo renders offscreen, the
    keyframes' renders (else a note saying why not)."""
    figures = {
        "fig6_keyframes": figure6(cfg, robot, tr),
        "fig7_relative_pose": figure7(cfg, tr, rel, metrics),
        "fig8_joint_limit": figure8(cfg, robot, tr, rel, metrics),
    }
    captions = {
        "fig6_keyframes": "Stick figures of both arms at four keyframes; the held virtual object in gold.",
        "fig7_relative_pose": "The six coordinates of eq. (22) relative to the snapshot; gray: γ = 0; "
        "pale red: a virtual joint at its limit; orange: transversal operator force.",
        "fig8_joint_limit": "Z and α₂ of the relative pose and the right wrist flexion angle.",
    }
    render_notes = []
    visual = replace(human_arms(visual=True))
    render, why = render_keyframes(cfg, visual, tr)
    if render is not None:
        figures["fig6_render"] = render
        captions["fig6_render"] = "MuJoCo offscreen renders of the same keyframes."
    else:
        render_notes.append(why)
    return figures, captions, render_notes


def _series(tr: Trace, rel: np.ndarray, extra_series: dict | None) -> dict:
    """The trace's columns, the six relative coordinates (``rel_x`` … ``rel_a3``) and any
    ``extra_series``."""
    series_cols = tr.columns()
    for i, lab in enumerate(("x", "y", "z", "a1", "a2", "a3")):
        series_cols[f"rel_{lab}"] = rel[:, i]
    if extra_series:
        series_cols.update(extra_series)
    return series_cols


def _summary(cfg: BimanualConfig, mode: str) -> str:
    """The report's one-paragraph description of the trial's set-up."""
    return (
        f"Two 7-joint arms (example-robot-data human model; right wrist flexion ≥ "
        f"{cfg.wrist_flexion_lower_deg:g}°), joint-space mass–dampers from Table I, the relative "
        f"wrist pose held by eq. (12) with the {cfg.chart} chart, inverse '{cfg.inverse}', "
        f"ωₙ = {cfg.omega_n} rad/s, {cfg.integrator} step at {1 / cfg.dt:g} Hz. γ = 0 until {cfg.t_on:g} s, 1 until {cfg.t_off:g} s, then "
        f"0; virtual joint bounds at the model's limits. Mode: {mode}."
    )
