"""The bimanual experiment with the exoskeleton in the loop (paper 000 §III-B.1).

The virtual joint state (Table I mass–dampers + eq. 12) is the reference of the simulated
EXO-UL8-like exoskeleton: the operator's hands push on the wrist cuffs of the MuJoCo model,
six cuff F/T sensors (with noise) are fused into joint torques τ = Σ J_sᵀ W_s, which drive the
admittance, and a computed-torque controller makes the physical joints follow the virtual ones
within the simulator's physical joint limits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict

import casadi as ca
import numpy as np

from ..kernels import KernelSpec, Port
from ..kernels import build as build_kernels
from ..sim.exo import ExoGains, Exoskeleton
from ..sim.virtual import TraceRecorder
from .vcac_bimanual import BimanualConfig, analyse, build, result


def operator_kernel(op):
    t, q, dq, n = ca.SX.sym("t"), ca.SX.sym("q", 14), ca.SX.sym("dq", 14), ca.SX.sym("n", 12)
    wr, wl, Jr, Jl = op.wrenches(t, q, dq, n)
    tau = ca.vertcat(ca.mtimes(Jr.T, wr), ca.mtimes(Jl.T, wl))
    spec = KernelSpec(
        "bimanual_operator",
        ca.Function("bimanual_operator", [t, q, dq, n, ca.SX.sym("p", 0)], [wr, wl, tau]),
        (Port("t", 1), Port("q", 14), Port("dq", 14), Port("noise", 12)),
        (Port("right", 6), Port("left", 6), Port("tau", 14)),
        0,
        doc="the two-hand operator's wrist wrenches and their joint torques",
    )
    return build_kernels([spec], np.zeros(0))["bimanual_operator"]


def run_exo(cfg: BimanualConfig, progress: Callable[[str], None] | None = None):
    robot, con, ctrl, op = build(cfg)
    gains = ExoGains()
    exo = Exoskeleton(robot, gains, seed=cfg.seed + 1)
    opk = operator_kernel(op)
    steps = round(cfg.duration / cfg.dt)
    noise = op.noise_sequence(steps, cfg.dt, cfg.seed)
    n = 14
    rec = TraceRecorder(steps, cfg.dt, n, 6, extra={"q": n, "tau_true": n})
    exo.reset(robot.home)
    theta, dtheta = np.array(robot.home, dtype=float), np.zeros(n)
    snapshot = con.params
    ctrl.strength = 0.0
    i_on, i_off = round(cfg.t_on / cfg.dt), round(cfg.t_off / cfg.dt)
    out = (np.zeros(n), np.zeros(n))
    for i in range(steps):
        if i == i_on:
            snapshot = con.snapshot(theta)
            ctrl.set_constraint_params(snapshot)
            ctrl.strength = 1.0
            if progress:
                progress("free motion")
        elif i == i_off:
            ctrl.strength = 0.0
            if progress:
                progress("object held (γ = 1)")
        opk.call(i * cfg.dt, exo.q, exo.dq, noise[i])
        wr, wl = opk.outputs["right"].copy(), opk.outputs["left"].copy()
        tau_meas = exo.fused_torque()
        terms = ctrl.evaluate(theta, dtheta, tau_meas)
        rec.record(
            i, ctrl.strength, theta, dtheta, tau_meas, terms, q=exo.q, tau_true=opk.outputs["tau"]
        )
        theta, dtheta = ctrl.step(theta, dtheta, tau_meas, cfg.dt, out=out)
        theta, dtheta = theta.copy(), dtheta.copy()
        rec.mark_bound(i, ctrl.last_step_info["at_bound"])
        exo.apply(exo.track(theta, dtheta), wr, wl)
    if progress:
        progress("released")
    tr = rec.trace(theta, dtheta)
    log = {"theta": rec.data["theta"], "tau": rec.data["tau"], **rec.extra}
    metrics, _ = analyse(cfg, robot, ctrl, tr, None)
    err = np.abs(log["q"] - log["theta"])
    held = (tr.t >= cfg.t_on) & (tr.t < cfg.t_off)
    metrics.update(
        {
            "joint_tracking_error_max_rad": float(err.max()),
            "joint_tracking_error_rms_rad": float(np.sqrt(np.mean(err**2))),
            "fused_torque_error_rms_Nm": float(
                np.sqrt(np.mean((log["tau"] - log["tau_true"]) ** 2))
            ),
            "torque_saturated_steps": exo.saturated_steps,
            "exo_gains": asdict(gains),
            "physical_relative_pose_max_abs_h_held": None,
        }
    )
    # the physical hands: relative pose of the simulated exoskeleton w.r.t. the snapshot
    from .vcac_bimanual import relative_coordinates

    rel_q = relative_coordinates(con, snapshot, log["q"][held][::10])
    metrics["physical_relative_pose_max_abs_h_held"] = float(np.abs(rel_q).max())
    extra = {f"q_{j + 1}": log["q"][:, j] for j in range(n)}
    return result(
        cfg,
        robot,
        con,
        op,
        tr,
        snapshot,
        metrics,
        mode="exo",
        extra_series=extra,
        notes=[
            "The physical relative pose deviates by the joint tracking error; "
            "metrics.json reports it (physical_relative_pose_max_abs_h_held)."
        ],
    )
