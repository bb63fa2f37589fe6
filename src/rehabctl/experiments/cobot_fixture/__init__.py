"""Paper 002 §IV: a guiding virtual fixture on a Franka Panda in MuJoCo, simulated patient.

The therapist's demonstration is a figure-eight (lemniscate of Gerono, 0.30 m × 0.15 m in the
horizontal plane at (0.5, 0, 0.3) m in the Panda's base frame, one 8 s loop sampled at 1 kHz
with 0.5 mm noise, :func:`rehabctl.paths.figure_eight_demonstration`), fitted by the smoothing
spline of eq. (28)–(29) (2 Hz cut-off) and reparameterised by arc length (closed path,
L ≈ 0.91 m). The Panda (MuJoCo, URDF torque limits 87/87/87/87/12/12/12 N·m, F/T sensor under
a 0.2 kg handle) runs the controller at 1 kHz: the proxy of eq. (7)–(8) driven by the measured
force, the band-type elastic force of eq. (24)–(27) (κ = 1000 N/m tangentially, saturated at
50 N), the Cartesian impedance of eq. (9)–(15) with the sign fixes, orientation held (handle
pointing down, flange axes parallel to the base axes), and the null-space joint-range objective
of eq. (30)–(32) with the square. M(q) and b(q, q̇) come from the controller's own model; it
sees only q, q̇ and the F/T wrench.

The patient (:mod:`rehabctl.sim.patient`) is an impedance towards an intent point that runs
along the path at 0.1 m/s and drifts off it (15 mm per axis below 0.5 Hz), with force noise
and saturation. A trial is the 1 s start ramp plus one lap of the intent (10.1 s); statistics
use t ≥ 1 s. Conditions: χ ∈ {100, 500, 2500} N/m × δ ∈ {0.01, 0.02, 0.03} m with m = 5 kg,
b = 15 N·s/m (the sweep, Fig. 8–11); m = 1 kg, b = 3 N·s/m at χ = 500 N/m, δ = 0.03 m
(Fig. 12); F_a = ±1 N at the same χ, δ with m = 5, b = 15 (Fig. 13). Ten repetitions each;
repetition r uses patient seed 1000·seed + r in every condition (common random numbers), so
conditions are compared on the same patients. Trials are tasks of :mod:`rehabctl.engine`
(local processes or Ray; the seed is part of each trial, so the engine does not change them).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import asdict

from ...engine import Executor, per_worker
from ...paths.demo import DemoConfig, build_demonstration, build_path
from ..results import ExperimentResult
from . import claim_checks, config, figures, measures, report, trials
from .claim_checks import (
    CLAIMS,
    _limited_by_safety,
    _stop_text,
    _stopped_by_safety,
    claims,
    evaluate,
    seed_study,
)
from .config import (
    GROUPS,
    NAME,
    ORIENTATION,
    CobotConfig,
    TrialSpec,
    condition_name,
    default_config,
    n_trials,
    n_workers,
    trial_duration,
    trial_specs,
)
from .figures import (
    _box_by_chi,
    _channel,
    _gather,
    _samples,
    figure8,
    figure12,
    figure13,
    figure_box,
    figure_passivity,
)
from .measures import (
    _cond,
    _mean,
    _normal_force,
    barrier_shell,
    condition_metrics,
    path_distance,
    residual_bound,
    stop_tick,
    summarize,
)
from .trials import TrialRunner, dt_convergence, run_trial, run_trials


def run(
    cfg: CobotConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> ExperimentResult:
    """The experiment; trials on ``executor`` (default: ``cfg.workers`` local processes),
    finished trials stored in (and resumed from) the folder ``checkpoint`` if given.

    Args:
        cfg: A :class:`CobotConfig` (default: χ × δ sweep, light proxy, assist/resist).
        progress: Called as each of the 120 trials finishes.
        executor: Engine for the trials (local processes or Ray).
        checkpoint: Where finished trials are stored and resumed from.

    Returns:
        Fig. 8–13, the energy balance, per-condition metrics and the claims.
    """
    cfg = cfg or CobotConfig()
    t_all = time.perf_counter()
    # compiles every kernel once (disk cache) before the workers; reused by in-process trials
    runner = per_worker(TrialRunner, cfg)
    specs = trial_specs(cfg)
    results, walls = run_trials(cfg, specs, progress, executor, checkpoint)
    per = condition_metrics(results, specs)
    worst = max(
        (s for s in specs if s.group == "sweep"), key=lambda s: (-s.chi, -s.delta, -s.rep)
    )  # smallest χ and δ, repetition 0: the harshest barrier
    convergence = dt_convergence(runner, worst) if cfg.convergence_check else None
    if progress and convergence:
        progress("time-step convergence check")
    out_claims = claims(cfg, per, results, convergence)
    study, seed_note = seed_study(cfg, specs, results, out_claims)
    total_wall = time.perf_counter() - t_all
    sim_s = sum(r["metrics"]["simulated_s"] for r in results.values())
    trial_wall = sum(r["metrics"]["wall_s"] for r in results.values())
    workers = executor.workers if executor is not None else n_workers(cfg, len(specs))
    timing = {
        "workers": workers,
        "wall_s_by_group": walls,
        "wall_s_total": total_wall,
        "trial_duration_s": runner.duration,
        "simulated_s_total": sim_s,
        "mean_trial_wall_s": trial_wall / max(len(results), 1),
        "mean_step_us": 1e6 * trial_wall / max(sim_s / cfg.dt, 1),
    }
    return ExperimentResult(
        name=NAME,
        title="Guiding virtual fixture on a Franka Panda, simulated patient (paper 002, Fig. 8–13)",
        summary=report.summary(cfg, runner, specs, workers, total_wall),
        parameters=report.parameters(cfg, runner),
        metrics=report.metrics(cfg, runner, results, per, convergence, timing),
        claims=out_claims,
        figures=report.figures(cfg, runner, results),
        captions=report.captions(cfg),
        series={k: r["series"] for k, r in results.items()},
        seed_study=study,
        seed_note=seed_note,
        declared=CLAIMS,
        notes=report.notes(cfg),
    )


__all__ = [
    "CLAIMS",
    "GROUPS",
    "NAME",
    "ORIENTATION",
    "CobotConfig",
    "DemoConfig",
    "TrialRunner",
    "TrialSpec",
    "_box_by_chi",
    "_channel",
    "_cond",
    "_gather",
    "_limited_by_safety",
    "_mean",
    "_normal_force",
    "_samples",
    "_stop_text",
    "_stopped_by_safety",
    "asdict",
    "barrier_shell",
    "build_demonstration",
    "build_path",
    "claim_checks",
    "claims",
    "condition_metrics",
    "condition_name",
    "config",
    "default_config",
    "dt_convergence",
    "evaluate",
    "figure8",
    "figure12",
    "figure13",
    "figure_box",
    "figure_passivity",
    "figures",
    "measures",
    "n_trials",
    "n_workers",
    "path_distance",
    "report",
    "residual_bound",
    "run",
    "run_trial",
    "run_trials",
    "seed_study",
    "stop_tick",
    "summarize",
    "trial_duration",
    "trial_specs",
    "trials",
]
