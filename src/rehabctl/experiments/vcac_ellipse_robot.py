"""The ellipse experiment with the robot in the loop (paper 000 §III-A.1, the V-Rex set-up).

The admittance output (the virtual point, m = 10 kg, b = 15 N·s/m) is the reference of a UR10
arm in MuJoCo — a stand-in for the V-Rex's Kawasaki industrial manipulator: differential IK of
the virtual point (tool pointing down), computed-torque joint tracking at 1 kHz, and the
operator's force measured by the simulated F/T sensor at the handle (that reading, not the true
force, feeds the admittance controller). The operator model acts on the real handle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict

import numpy as np

from .. import constraints
from ..robots import ur10
from ..sim.arm import ArmGains, TaskSpaceArm
from ..sim.virtual import TraceRecorder
from .results import Claim, ExperimentResult
from .vcac_ellipse import (
    NAME,
    EllipseConfig,
    build_controller,
    build_operator,
    claims,
    distance_to,
    figure4,
    figure5,
    restoring_is_state_function,
    trial_metrics,
)

#: world position of the task frame: the ellipses' centre sits at the UR10's home grip point
#: (0.688, 0.164, 0.597) m, 0.7 m in front of the base, tool pointing down.
TASK_ORIGIN = (0.688, 0.164 + 0.45, 0.597)


def robot_trial(cfg: EllipseConfig, gamma: float, arm: TaskSpaceArm, ctrl, op_kernel, noise):
    steps = round(cfg.duration / cfg.dt)
    rec = TraceRecorder(steps, cfg.dt, 3, 2, extra={"ee": 3, "ee_vel": 3, "force_true": 3})
    ctrl.strength = gamma
    arm.reset(cfg.start)
    theta, dtheta = np.array(cfg.start, dtype=float), np.zeros(3)
    out = (np.zeros(3), np.zeros(3))
    for i in range(steps):
        x_ee, v_ee = arm.grip_task(), arm.grip_velocity()
        op_kernel.call(i * cfg.dt, x_ee, v_ee, noise[i])
        force_true = op_kernel.outputs["force"].copy()
        f_meas = arm.measured_force()
        terms = ctrl.evaluate(theta, dtheta, f_meas)
        rec.record(
            i, gamma, theta, dtheta, f_meas, terms, ee=x_ee, ee_vel=v_ee, force_true=force_true
        )
        theta, dtheta = ctrl.step(theta, dtheta, f_meas, cfg.dt, out=out)
        theta, dtheta = theta.copy(), dtheta.copy()
        arm.apply(arm.track(theta, dtheta), force_true)
    log = {"theta": rec.data["theta"], "tau": rec.data["tau"], **rec.extra}
    return rec.trace(theta, dtheta), log


def run_robot(
    cfg: EllipseConfig, progress: Callable[[str], None] | None = None
) -> ExperimentResult:
    ctrl = build_controller(cfg)
    op = build_operator(cfg)
    opk = op.kernel()
    con = constraints.Ellipse(cfg.center, cfg.constraint_axes)
    target = constraints.Ellipse(cfg.center, cfg.target_axes)
    robot = ur10()
    gains = ArmGains()
    steps = round(cfg.duration / cfg.dt)
    noise = op.noise_sequence(steps, cfg.dt, cfg.seed)
    traces, logs, per = {}, {}, {}
    for g in cfg.gammas:
        arm = TaskSpaceArm(robot, TASK_ORIGIN, gains=gains)
        tr, log = robot_trial(cfg, g, arm, ctrl, opk, noise)
        traces[g], logs[g] = tr, log
        m = trial_metrics(tr, cfg, target, con)
        late = tr.t >= cfg.settle
        conv = tr.t >= cfg.converged
        err = np.linalg.norm(log["ee"] - log["theta"], axis=1)
        ferr = np.linalg.norm(log["tau"] - log["force_true"], axis=1)
        ee_dev = distance_to(con, log["ee"])
        m.update(
            {
                "tracking_error_rms_m": float(np.sqrt(np.mean(err[late] ** 2))),
                "tracking_error_max_m": float(np.max(err[late])),
                "tracking_error_max_converged_m": float(np.max(err[conv])),
                "ee_deviation_max_converged_m": float(np.max(ee_dev[conv])),
                "ee_rms_deviation_m": float(np.sqrt(np.mean(ee_dev[late] ** 2))),
                "force_measurement_error_rms_N": float(np.sqrt(np.mean(ferr[late] ** 2))),
                "torque_saturated_steps": arm.saturated_steps,
            }
        )
        per[f"{g:g}"] = m
        if progress:
            progress(f"γ = {g} (robot)")
    positive = [g for g in cfg.gammas if g > 0]
    worst = (
        restoring_is_state_function(ctrl, traces[positive[0]], positive)
        if len(positive) > 1
        else 0.0
    )
    out_claims = claims(per, cfg, worst)
    if "1" in per:
        p1 = per["1"]
        out_claims.append(
            Claim(
                "γ = 1: the robot's end effector stays on the ellipse within its tracking error",
                p1["ee_deviation_max_converged_m"] <= p1["tracking_error_max_converged_m"] + 1e-6,
                f"max EE distance to the ellipse {p1['ee_deviation_max_converged_m'] * 1e3:.3f} mm ≤ "
                f"max tracking error {p1['tracking_error_max_converged_m'] * 1e3:.3f} mm "
                f"(t ≥ {cfg.converged:g} s)",
                "paper 000 §IV-A (V-Rex)",
            )
        )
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
            "F/T sensor's reading (handle weight compensated)."
        ),
        parameters={
            "config": asdict(cfg),
            "operator_model": op.describe(),
            "mode": "robot",
            "robot": robot.summary(),
            "task_origin_m": list(TASK_ORIGIN),
            "arm_gains": asdict(gains),
        },
        metrics={"per_gamma": per, "restoring_state_function_max_diff_N": worst},
        claims=out_claims,
        figures={
            "fig4_transversal": figure4(traces, cfg),
            "fig5_trajectories": figure5(traces, cfg, ctrl, ee={g: logs[g]["ee"] for g in traces}),
        },
        captions={
            "fig4_transversal": "Transversal states of the virtual point and transversal "
            "component of the measured operator force, robot in the loop (cf. Fig. 4).",
            "fig5_trajectories": "Virtual point (blue) and UR10 grip point (grey) with the "
            "constraint (red) and target (green) ellipses; arrows as in Fig. 5.",
        },
        series=series,
        notes=[
            "The UR10 stands in for the V-Rex's Kawasaki RS-007L (not available as a model).",
            "The measured force includes the handle's unmodelled inertial force m·a, as on a "
            "real device; its RMS error against the true operator force is in metrics.json.",
        ],
    )
