"""The vcac-ellipse measures: distances to the ellipses, per-trial statistics and the restoring comparison."""

from __future__ import annotations

import math

import numpy as np

from ... import constraints
from ...sim.virtual import Trace
from .config import EllipseConfig


def distance_to(ellipse: constraints.Ellipse, x: np.ndarray) -> np.ndarray:
    """Exact distance of each row of x to an ellipse (:meth:`Ellipse.distance`).

    Args:
        ellipse: The ellipse (3-D: with its plane).
        x: Points [m], shape (N, 3).

    Returns:
        The distances [m], shape (N,).
    """
    return ellipse.distance(x)


def trial_metrics(tr: Trace, cfg: EllipseConfig, target: constraints.Ellipse, con) -> dict:
    """Per-trial statistics (t ≥ ``cfg.settle`` unless named otherwise); distances exact [m].

    Args:
        tr: The trial's trace.
        cfg: The configuration (``settle`` and ``converged`` [s]).
        target: The operator's target ellipse.
        con: The constraint ellipse.

    Returns:
        Metric name → value: RMS and max of h₁, h₂; max |h| and distance after
        ``cfg.converged`` (None if the trial is shorter); RMS distances to the constraint and the
        target [m]; mean and peak transversal operator force, mean restoring and operator force
        [N]; the largest correction at γ = 0 [N] (None otherwise); saturated and masked steps.
    """
    late = tr.t >= cfg.settle
    conv = tr.t >= cfg.converged
    ntau = np.linalg.norm(tr.transversal_force, axis=1)
    dev = distance_to(con, tr.theta)
    to_target = distance_to(target, tr.theta)
    return {
        "rms_h1": float(np.sqrt(np.mean(tr.h[late, 0] ** 2))),
        "rms_h2": float(np.sqrt(np.mean(tr.h[late, 1] ** 2))),
        "max_abs_h1": float(np.max(np.abs(tr.h[late, 0]))),
        "max_abs_h2": float(np.max(np.abs(tr.h[late, 1]))),
        "max_abs_h_converged": float(np.max(np.abs(tr.h[conv]))) if conv.any() else None,
        "max_distance_converged_m": float(np.max(dev[conv])) if conv.any() else None,
        "rms_deviation_m": float(np.sqrt(np.mean(dev[late] ** 2))),
        "rms_distance_to_target_m": float(np.sqrt(np.mean(to_target[late] ** 2))),
        "mean_transversal_operator_force_N": float(np.mean(ntau[late])),
        "peak_transversal_operator_force_N": float(np.max(ntau[late])),
        "mean_restoring_force_N": float(np.mean(np.linalg.norm(tr.restoring[late], axis=1))),
        "max_correction_gamma0_N": float(np.max(np.linalg.norm(tr.u - tr.tau, axis=1)))
        if np.all(tr.gamma == 0.0)
        else None,
        "mean_operator_force_N": float(np.mean(np.linalg.norm(tr.tau[late], axis=1))),
        "saturated_steps": int(np.sum(tr.saturated)),
        "masked_row_steps": int(np.sum(tr.masked_rows > 0)),
    }


#: cell size of the transversal state (h₁ [-], ḣ₁ [1/s]) at which the partial trials' restoring
#: forces are compared, and the samples each trial needs in a cell for it to count
RESTORING_CELL = 0.02


RESTORING_MIN_SAMPLES = 30


#: the median ratio of the two trials' restoring forces at equal state must lie in this band;
#: γ itself differs 2.33× between the trials, so a field scaled with γ would give 0.43
RESTORING_BAND = (0.8, 1.25)


def restoring_comparison(a: Trace, b: Trace, settle: float) -> dict:
    """The restoring force of two trials compared at equal transversal state (paper 000 §IV-A:
    "only a function of the system's state, resulting in minimal variation in the two partially
    constrained trials").

    Samples (t ≥ ``settle``) are grouped in cells of (h₁, ḣ₁) of :data:`RESTORING_CELL`; in
    every cell both trials visit with ≥ :data:`RESTORING_MIN_SAMPLES` samples, the ratio of the
    mean in-plane restoring force ‖A#(v − L_f²h)‖ of trial ``a`` to that of ``b``.

    Args:
        a: The first trial's trace (the ratio's numerator).
        b: The second trial's trace.
        settle: Start of the compared samples [s].

    Returns:
        ``cells_compared``; the median and 10–90 % of the ratios (None without a cell
        compared); both trials' plain mean restoring forces [N] (which differ because the trials
        visit different states).
    """
    cells: dict[tuple[int, ...], dict[str, tuple[float, int]]] = {}
    means = {}
    for key, tr in (("a", a), ("b", b)):
        late = tr.t >= settle
        r = np.linalg.norm(tr.restoring[late, :2], axis=1)
        means[key] = float(np.mean(r)) if len(r) else math.nan
        if not len(r):
            continue
        state = np.column_stack([tr.h[late, 0], tr.hdot[late, 0]])
        ij = np.floor(state / RESTORING_CELL).astype(np.int64)
        keys, inv = np.unique(ij, axis=0, return_inverse=True)
        inv = inv.ravel()
        for cell, total, count in zip(
            map(tuple, keys), np.bincount(inv, r), np.bincount(inv), strict=True
        ):
            cells.setdefault(cell, {})[key] = (total / count, int(count))
    ratios = np.array(
        [
            c["a"][0] / c["b"][0]
            for c in cells.values()
            if len(c) == 2
            and min(c["a"][1], c["b"][1]) >= RESTORING_MIN_SAMPLES
            and c["b"][0] > 0.0
        ]
    )
    has = len(ratios) > 0
    return {
        "cells_compared": len(ratios),
        "median_ratio": float(np.median(ratios)) if has else None,
        "ratio_p10": float(np.percentile(ratios, 10)) if has else None,
        "ratio_p90": float(np.percentile(ratios, 90)) if has else None,
        "mean_restoring_a_N": means["a"],
        "mean_restoring_b_N": means["b"],
    }


def analyse(cfg: EllipseConfig, traces: dict[float, Trace]) -> dict:
    """The metrics of a set of trials (γ → trace): per γ, and the restoring comparison of the
    partially constrained trials (the smallest and largest γ in (0, 1)).

    Args:
        cfg: The configuration of the trials.
        traces: γ → the trial's trace.

    Returns:
        ``per_gamma`` (γ as ``f"{γ:g}"`` → :func:`trial_metrics`) and ``restoring_comparison``
        (None with fewer than two partial γ).
    """
    con = constraints.Ellipse(cfg.center, cfg.constraint_axes)
    target = constraints.Ellipse(cfg.center, cfg.target_axes)
    per = {f"{g:g}": trial_metrics(tr, cfg, target, con) for g, tr in traces.items()}
    partial = sorted(g for g in traces if 0.0 < g < 1.0)
    comp = (
        {
            "gammas": [partial[0], partial[-1]],
            **restoring_comparison(traces[partial[0]], traces[partial[-1]], cfg.settle),
        }
        if len(partial) >= 2
        else None
    )
    return {"per_gamma": per, "restoring_comparison": comp}
