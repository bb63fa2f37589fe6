"""Paper 000 §III-A / §IV-A: reaching on an ellipse with a restoring field (UR10 or virtual).

The UR10 in the loop (default) or the virtual dynamics only (``--virtual``).

This module is the experiment's entry (:func:`run`); the virtual variant, the analysis and the
claims are in :mod:`.vcac_ellipse`, which this module imports (never the other way). With the
robot in the loop (paper 000 §III-A.1, the V-Rex set-up):

The admittance output (the virtual point, m = 10 kg, b = 15 N·s/m) is the reference of a UR10
arm in MuJoCo — a stand-in for the V-Rex's Kawasaki industrial manipulator: differential IK of
the virtual point (tool pointing down), computed-torque joint tracking at 1 kHz, and the
operator's force measured by the simulated F/T sensor at the handle (that reading, not the true
force, feeds the admittance controller). The operator model acts on the real handle.

The safety filter (:class:`~rehabctl.safety.SafetyFilter`, limits from :func:`safety_config`)
sits in the loop as on a real device: the F/T reading goes through its input guard before the
controller, and the controller's proposed (θ, θ̇) through its output limiter before the arm
tracks it. Its limits lie above the task's envelope, so in nominal trials it passes the
proposal through (to rounding) and every intervention it makes is an event counted in
``metrics["per_gamma"][γ]["safety"]``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import asdict, replace

import numpy as np

from .. import constraints
from ..engine import Executor, LocalExecutor, Task, per_worker
from ..robots import ur10
from ..safety import SafetyConfig, SafetyFilter, presets
from ..sim.arm import ArmGains, TaskSpaceArm
from ..sim.virtual import TraceRecorder
from . import vcac_ellipse
from .results import Claim, ClaimSpec, ExperimentResult, Source, settle
from .vcac_ellipse import (
    CAPTION_FIG4,
    CLAIMS,
    NAME,
    ROBOT_ON_CONSTRAINT_M,
    EllipseConfig,
    analyse,
    build_controller,
    build_operator,
    claims,
    distance_to,
    figure4,
    figure5,
    seed_study,
)

__all__ = ["NAME", "default_config", "n_trials", "run", "run_robot"]

default_config = vcac_ellipse.default_config
n_trials = vcac_ellipse.n_trials


def run(
    cfg: EllipseConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
):
    """The experiment: the UR10 in the loop if ``cfg.robot``, else the virtual trials; the
    sweeps (the γ trials with the robot, the seed study) run on ``executor`` with finished
    tasks kept in the folder ``checkpoint``."""
    cfg = cfg or EllipseConfig()
    variant = run_robot if cfg.robot else vcac_ellipse.run
    return variant(cfg, progress, executor, checkpoint)


#: world position of the task frame: the ellipses' centre sits at the UR10's home grip point
#: (0.688, 0.164, 0.597) m, 0.7 m in front of the base, tool pointing down.
TASK_ORIGIN = (0.688, 0.164 + 0.45, 0.597)


def safety_config(cfg: EllipseConfig) -> SafetyConfig:
    """The safety filter's limits for this task (task-space point, m and N), stated, not tuned.

    The envelope of the nominal trials (all four γ, 30 s, logged virtual-point states): |θ̇| <
    0.13 m/s, |θ̈| < 1.1 m/s², |Δθ̈| < 1.09 m/s² per cycle (the first cycle: for γ > 0 the
    start lies 5 cm off the constraint and eq. 12's restoring force acts at once, a step from
    rest to 1.09 m/s²; < 0.22 m/s² per cycle for γ = 0 and < 0.04 afterwards), measured force
    < 19 N, change < 2.2 N per cycle, the virtual point inside x ∈ [−0.22, 0.21],
    y ∈ [−0.64, −0.26], |z| < 0.02 m. The limits:

    * sensor range ±500 N, rated force 100 N: well above the operator model's 60 N saturation;
      slew 5 N per cycle (5 kN/s), 2.3× the largest nominal change;
    * V = 0.5 m/s (3.8×), A = 5 m/s² (4.5×), j = 2500 m/s³, i.e. 2.5 m/s² per cycle (2.3× the
      first-cycle step; 500 m/s³ would jerk-limit the first two cycles of every γ > 0 trial);
    * workspace box: the ellipses (x ∈ ±0.2, y ∈ [−0.65, −0.25], z = 0) plus 0.2 m each way;
    * readings: the grip point within 5 cm and 0.5 m/s of the command (tracking error < 2 cm);
    * no soft start (T = 0): a soft start's extra damping would change the controller's input
      during the settle time (2 s) and so the reproduced results; the trials start at rest
      with the operator's force building up continuously, so there is no step to soften.
    """
    return presets.cartesian_robot(
        cfg.dt,
        [-0.4, -0.85, -0.2],
        [0.4, -0.05, 0.2],
        cfg.max_correction,
        tracking_tolerance=0.05,
        velocity_tolerance=0.5,
    )


def interventions(summary: dict) -> dict:
    """Episodes per kind of intervention in an :meth:`EventLog.summary` (it lists the kinds
    with any; no soft start is configured, so every event of a nominal trial is the filter
    changing a signal)."""
    return {n: c["events"] for n, c in summary["by_kind"].items()}


def safety_claim(subject: str, summaries: dict[str, dict], suffix: str) -> Claim:
    """The claim that nominal trials need no safety intervention.

    Args:
        subject: the claim's subject with its verb ("nominal trials need").
        summaries: label → :meth:`EventLog.summary`; the evidence lists each as
            "<label>N events (KIND ×c, …)", joined by "; ".
        suffix: appended to the evidence.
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
        Source.own("the safety layer in the loop (docs: Safety layer)"),
        n,
        "events",
        "= 0",
    )


def robot_trial(
    cfg: EllipseConfig,
    gamma: float,
    arm: TaskSpaceArm,
    ctrl,
    op_kernel,
    noise,
    safety: SafetyConfig | SafetyFilter | None = None,
    *,
    use_safety: bool = True,
    force_fault: Callable[[int, np.ndarray], np.ndarray] | None = None,
):
    """One trial; returns (trace, log). With the filter, ``log["safety"]`` is its
    :meth:`EventLog.summary` and ``log["safety_events"]`` its events (a snapshot list).

    Args:
        safety: the filter's limits (default :func:`safety_config`) or a built filter.
        use_safety: False runs without the filter (the reference for the pass-through test).
        force_fault: (cycle, reading) → reading: corrupts the F/T reading (fault injection).
    """
    steps = round(cfg.duration / cfg.dt)
    rec = TraceRecorder(
        steps, cfg.dt, 3, 2, extra={"ee": 3, "ee_vel": 3, "force_true": 3, "force_meas": 3}
    )
    filt = None
    if use_safety:
        filt = (
            safety
            if isinstance(safety, SafetyFilter)
            else SafetyFilter(safety or safety_config(cfg))
        )
        filt.reset(cfg.start)
    ctrl.strength = gamma
    arm.reset(cfg.start)
    theta, dtheta = np.array(cfg.start, dtype=float), np.zeros(3)
    out = (np.zeros(3), np.zeros(3))
    force_true = op_kernel.outputs["force"]  # rewritten by each call
    for i in range(steps):
        x_ee, v_ee = arm.grip_task(), arm.grip_velocity()
        op_kernel.call(i * cfg.dt, x_ee, v_ee, noise[i])
        f_meas = arm.measured_force()
        if force_fault is not None:
            f_meas = force_fault(i, f_meas)
        tau = f_meas if filt is None else filt.guard(f_meas, float(i), x_ee, v_ee)
        terms = ctrl.evaluate(theta, dtheta, tau)
        rec.record(
            i,
            gamma,
            theta,
            dtheta,
            tau,
            terms,
            ee=x_ee,
            ee_vel=v_ee,
            force_true=force_true,
            force_meas=f_meas,
        )
        theta, dtheta = ctrl.step(theta, dtheta, tau, cfg.dt, out=out)
        if filt is not None:
            theta, dtheta = filt.limit(theta, dtheta)
        arm.apply(arm.track(theta, dtheta), force_true)
    log = {"theta": rec.data["theta"], "tau": rec.data["tau"], **rec.extra}
    log["safety"] = filt.events.summary() if filt is not None else None
    log["safety_events"] = list(filt.events.events) if filt is not None else None
    return rec.trace(theta, dtheta), log


class RobotTrials:
    """What the γ trials of one seed share (built once per worker by :func:`robot_gamma_trial`):
    the controller, the operator's kernel and its noise (``cfg.seed``), the UR10 model, the arm
    gains and the safety filter (reset per trial). Every trial gets a fresh arm, and the
    controller and filter carry no state from one trial to the next, so a trial's result does
    not depend on what ran on the worker before."""

    def __init__(self, cfg: EllipseConfig, ctrl=None) -> None:
        self.ctrl = ctrl or build_controller(cfg)
        self.op = build_operator(cfg)
        self.opk = self.op.kernel()
        self.robot = ur10()
        self.gains = ArmGains()
        steps = round(cfg.duration / cfg.dt)
        self.noise = self.op.noise_sequence(steps, cfg.dt, cfg.seed)
        self.scfg = safety_config(cfg)
        self.filt = SafetyFilter(self.scfg)

    def run(self, cfg: EllipseConfig, gamma: float):
        """One trial on a fresh arm: (trace, log, the arm's torque-saturated steps)."""
        arm = TaskSpaceArm(self.robot, TASK_ORIGIN, gains=self.gains)
        tr, log = robot_trial(cfg, gamma, arm, self.ctrl, self.opk, self.noise, self.filt)
        return tr, log, arm.saturated_steps

    def setup(self, saturated: dict) -> dict:
        """The set-up of :func:`robot_trials` (arm gains, robot, safety, operator)."""
        return {
            "robot": self.robot,
            "gains": self.gains,
            "safety": self.scfg,
            "operator": self.op,
            "torque_saturated_steps": saturated,
        }


def robot_gamma_trial(cfg: EllipseConfig, gamma: float):
    """A task of the robot γ sweep, on this worker's :class:`RobotTrials` of ``cfg``."""
    return per_worker(RobotTrials, cfg).run(cfg, gamma)


def _collect(cfg: EllipseConfig, found) -> tuple[dict, dict, dict]:
    traces, logs, saturated = {}, {}, {}
    for g, (tr, log, sat) in zip(cfg.gammas, found, strict=True):
        traces[g], logs[g], saturated[g] = tr, log, sat
    return traces, logs, saturated


def robot_trials(cfg: EllipseConfig, ctrl=None):
    """The four γ trials with the UR10 in the loop on one operator-noise seed (cfg.seed), one
    after the other in this process (a seed of the seed study; :func:`run_robot` runs the main
    seed's γ trials as engine tasks instead, with the same results).

    Returns (traces by γ, logs by γ, set-up) — the set-up holds the arm gains, the robot's
    summary and the safety configuration. ``ctrl`` (default :func:`build_controller`) lets a
    test run a modified law.
    """
    shared = RobotTrials(cfg, ctrl)
    traces, logs, saturated = _collect(cfg, [shared.run(cfg, g) for g in cfg.gammas])
    return traces, logs, shared.setup(saturated)


def gamma_sweep(
    cfg: EllipseConfig,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
):
    """:func:`robot_trials` of the main seed with each γ trial a task (key ``gamma_<γ>_robot``)
    on ``executor`` (default: in this process), ``progress("γ = … (robot)")`` as each
    finishes. Returns (traces, logs, set-up) as :func:`robot_trials`."""
    tasks = [Task(f"gamma_{g:g}_robot", robot_gamma_trial, (cfg, g)) for g in cfg.gammas]
    names = {t.key: f"γ = {g} (robot)" for t, g in zip(tasks, cfg.gammas, strict=True)}
    tick = (lambda key: progress(names[key])) if progress else None
    shared = per_worker(RobotTrials, cfg)  # built here first: the workers find the kernels
    ex = executor or LocalExecutor(1)
    traces, logs, saturated = _collect(cfg, ex.map(tasks, progress=tick, checkpoint=checkpoint))
    return traces, logs, shared.setup(saturated)


def robot_metrics(cfg: EllipseConfig, traces, logs, saturated=None) -> dict:
    """:func:`~.vcac_ellipse.analyse` of the virtual states plus, per γ, the grip point's exact
    distance to Ω, the tracking and force-measurement errors and the safety summary."""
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
    ClaimSpec(
        "no_safety_intervention",
        Source.own("the safety layer in the loop (docs: Safety layer)"),
        "nominal trials need no safety intervention",
        "events",
        "= 0",
    ),
)


def robot_claims(cfg: EllipseConfig, metrics: dict, stop_cycles: int | None = None) -> list[Claim]:
    """The virtual claims on the virtual states, the grip point's claim, the safety check: one
    per entry of :data:`CLAIMS_ROBOT`."""
    per = metrics["per_gamma"]
    out = claims(metrics, cfg)
    spec = {s.key: s for s in CLAIMS_ROBOT}
    if "1" not in per:
        out.append(spec["robot_on_constraint"].not_evaluated("no γ = 1 trial"))
    elif per["1"]["ee_deviation_max_converged_m"] is None:
        out.append(
            spec["robot_on_constraint"].not_evaluated(
                f"the γ = 1 trial ({cfg.duration:g} s) ends before t = {cfg.converged:g} s, "
                "where the claim starts"
            )
        )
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
    """(metrics, claims) of given robot-in-the-loop trials."""
    metrics = robot_metrics(cfg, traces, logs, saturated)
    return metrics, robot_claims(cfg, metrics, safety_config(cfg).stop_cycles)


def robot_seed_claims(cfg: EllipseConfig, seed: int) -> list[Claim]:
    """The claims of one seed with the UR10 in the loop (a top-level function of (configuration,
    seed), for worker processes)."""
    cfg = replace(cfg, seed=seed, robot=True)
    traces, logs, setup = robot_trials(cfg)
    return robot_evaluate(cfg, traces, logs, setup["torque_saturated_steps"])[1]


def run_robot(
    cfg: EllipseConfig,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> ExperimentResult:
    """The UR10-in-the-loop experiment: the main seed's γ trials (:func:`gamma_sweep`), then
    the seed study with every other seed's four γ trials as one task (:func:`robot_seed_claims`),
    both on ``executor`` (default: the γ trials in this process, the seeds on ``cfg.workers``
    local processes)."""
    ctrl = build_controller(cfg)
    traces, logs, setup = gamma_sweep(cfg, progress, executor, checkpoint)
    metrics, out_claims = robot_evaluate(cfg, traces, logs, setup["torque_saturated_steps"])
    study, note = seed_study(
        cfg, out_claims, progress, robot_seed_claims, executor=executor, checkpoint=checkpoint
    )
    op, robot, gains, scfg = setup["operator"], setup["robot"], setup["gains"], setup["safety"]
    series = {}
    for g in cfg.gammas:
        cols = traces[g].columns()
        for key in ("ee", "force_true"):
            for i in range(3):
                cols[f"{key}_{i + 1}"] = logs[g][key][:, i]
        series[f"gamma_{g:g}"] = cols
    return ExperimentResult(
        name=NAME,
        title="VCAC path-guided reaching on an ellipse, UR10 in the loop (paper 000, Fig. 4–5)",
        summary=(
            f"As the virtual experiment, but the virtual point (m = {cfg.mass} kg, b = "
            f"{cfg.damping} N·s/m) is the reference of a UR10 in MuJoCo: differential IK, "
            f"computed-torque tracking (ωₙ = {gains.omega_n} rad/s) at {1 / cfg.dt:g} Hz; the "
            "operator pushes the real handle and the admittance controller sees the simulated "
            "F/T sensor's reading (handle weight compensated), through the safety filter's "
            "input guard; the filter's output limiter sits between the controller and the arm. "
            f"Figures and the 'holds' column: seed {cfg.seed}."
        ),
        parameters={
            "config": asdict(cfg),
            "operator_model": op.describe(),
            "mode": "robot",
            "robot": robot.summary(),
            "task_origin_m": list(TASK_ORIGIN),
            "arm_gains": asdict(gains),
            "safety": scfg.describe(),
        },
        metrics=metrics,
        claims=out_claims,
        figures={
            "fig4_transversal": figure4(traces, cfg),
            "fig5_trajectories": figure5(traces, cfg, ctrl, ee={g: logs[g]["ee"] for g in traces}),
        },
        captions={
            "fig4_transversal": CAPTION_FIG4.format(settle=cfg.settle)
            + " Robot in the loop: the force is the measured one.",
            "fig5_trajectories": "Virtual point (blue) and UR10 grip point (grey, dashed) with the "
            "constraint (red) and target (green) ellipses; red arrows: restoring force, orange "
            "arrows: transversal operator force (cf. paper 000 Fig. 5).",
        },
        series=series,
        notes=[
            "The UR10 stands in for the V-Rex's Kawasaki RS-007L (not available as a model).",
            "The measured force includes the handle's unmodelled inertial force m·a, as on a "
            "real device; its RMS error against the true operator force is in metrics.json.",
            "Distances to the ellipses are exact (closest point on the curve).",
        ],
        seed_study=study,
        seed_note=note,
        declared=CLAIMS_ROBOT,
    )
