"""Paper 000 §III-B / §IV-B: two hands holding a rigid virtual object (exoskeleton or virtual).

Fig. 6–8, Table I; the exoskeleton in the loop (default) or the virtual dynamics only
(``--virtual``).

This module is the experiment's entry (:func:`run`); the virtual variant, the task, the
analysis and the claims are in :mod:`.vcac_bimanual`, which this module imports (never the
other way).

The virtual joint state (Table I mass–dampers + eq. 12) is the reference of the simulated
EXO-UL8-like exoskeleton: the operator's hands push on the wrist cuffs of the MuJoCo model,
six cuff F/T sensors (with noise) are fused into joint torques τ = Σ J_sᵀ W_s, which drive the
admittance, and a computed-torque controller makes the physical joints follow the virtual ones
within the simulator's physical joint limits.

The safety filter (:class:`~rehabctl.safety.SafetyFilter`, limits from :func:`safety_config`)
sits in the loop: the fused joint torques go through its input guard before the controller,
the controller's proposed virtual joint state through its output limiter before the
exoskeleton tracks it. Every intervention is an event counted in ``metrics["safety"]``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import asdict, replace

import numpy as np

from ..engine import Executor
from ..safety import SafetyConfig, SafetyFilter, presets
from ..sim.exo import ExoGains, Exoskeleton
from ..sim.virtual import TraceRecorder
from . import vcac_bimanual
from .results import ClaimSpec, Source, settle
from .vcac_bimanual import (
    NAME,
    BimanualConfig,
    analyse,
    build,
    relative_coordinates,
    result,
    run_virtual,
    seed_study,
)
from .vcac_ellipse_robot import safety_claim

#: the exoskeleton-in-the-loop experiment's claims: the virtual ones and the safety check
CLAIMS_EXO = (
    *vcac_bimanual.CLAIMS,
    ClaimSpec(
        "no_safety_intervention",
        Source.own("the safety layer in the loop (docs: Safety layer)"),
        "the nominal trial needs no safety intervention",
        "events",
        "= 0",
    ),
)

__all__ = ["NAME", "default_config", "n_trials", "run", "run_exo"]

default_config = vcac_bimanual.default_config
n_trials = vcac_bimanual.n_trials


def run(
    cfg: BimanualConfig | None = None,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
):
    """The experiment: the exoskeleton in the loop if ``cfg.robot``, else the virtual trial;
    the seed study runs on ``executor`` with finished seeds kept in the folder ``checkpoint``."""
    cfg = cfg or BimanualConfig()
    variant = run_exo if cfg.robot else vcac_bimanual.run
    return variant(cfg, progress, executor, checkpoint)


#: How far the filter's joint bounds lie outside the model's joint ranges [rad]: the virtual
#: dynamics already stop each joint inelastically at its range (VirtualBounds), so the filter's
#: bounds, with their braking zone (margin 2AΔt/r ≈ 9 mm plus the cascade's reach, < 5 mm at
#: 1 rad/s), must lie outside them or the two would fight at every limit contact.
BOUND_MARGIN = 0.05


def safety_config(cfg: BimanualConfig, robot) -> SafetyConfig:
    """The safety filter's limits for this task (14 virtual joints, rad and N·m), stated.

    The envelope of the nominal trial (35 s, logged virtual joint states and fused torques):
    |θ̇| < 0.72 rad/s; |θ̈| < 10 rad/s² except at the limit contacts, where the dynamics'
    inelastic stop zeroes a joint's velocity in one cycle (|θ̈| up to 474 rad/s² = v/Δt);
    |Δθ̈|/Δt up to 9·10³ rad/s³ away from contacts (noisy fused torques on Table I's small
    inertias), 5·10⁵ at them; |τ| < 19.3 N·m, changing by < 2 N·m per cycle except at the
    grasp (t = 5 s), where the held object's load steps in by 19.4 N·m in one cycle; the
    exoskeleton within 0.03 rad of the virtual joints. The limits:

    * joint bounds: the model's joint ranges widened by :data:`BOUND_MARGIN` (the dynamics'
      bounds act first; the filter's are the backstop should they ever be passed);
    * V = 2 rad/s (2.8×); A = 2000 rad/s² = V/Δt and no jerk limit: the filter must admit the
      dynamics' inelastic stops at the joint ranges (a velocity step of up to V in one cycle,
      and the step's position change up to AΔt²/2 = 1 mm), or it would fight them;
    * reading range ±100 N·m, rated 40 N·m (2× the peak), slew 40 N·m per cycle (2× the
      grasp step); the exoskeleton's joints within 0.1 rad of the command (3.4× the error);
    * no soft start (T = 0): its damping would change the controller's input and thus h.
    """
    r = np.asarray(robot.joint_ranges, dtype=float)
    return presets.exoskeleton_joints(
        cfg.dt, r[:, 0] - BOUND_MARGIN, r[:, 1] + BOUND_MARGIN, cfg.max_correction
    )


def exo_trial(
    cfg: BimanualConfig,
    robot,
    con,
    ctrl,
    op,
    safety: SafetyConfig | None = None,
    *,
    use_safety: bool = True,
    progress: Callable[[str], None] | None = None,
):
    """The loop; returns (trace, log, snapshot, exo). ``log["safety"]`` is the filter's
    :meth:`EventLog.summary` (None with ``use_safety=False``, the pass-through reference)."""
    exo = Exoskeleton(robot, ExoGains(), seed=cfg.seed + 1)
    opk = op.kernel()
    steps = round(cfg.duration / cfg.dt)
    noise = op.noise_sequence(steps, cfg.dt, cfg.seed)
    n = robot.n
    rec = TraceRecorder(steps, cfg.dt, n, 6, extra={"q": n, "tau_true": n, "tau_meas": n})
    exo.reset(robot.home)
    filt = None
    if use_safety:
        filt = SafetyFilter(safety or safety_config(cfg, robot))
        filt.reset(robot.home)
    theta, dtheta = np.array(robot.home, dtype=float), np.zeros(n)
    snapshot = con.params
    ctrl.strength = 0.0
    i_on, i_off = round(cfg.t_on / cfg.dt), round(cfg.t_off / cfg.dt)
    out = (np.zeros(n), np.zeros(n))
    wr, wl = opk.outputs["right"], opk.outputs["left"]  # rewritten by each call
    step_info = ctrl.kernel("step").outputs["info"]  # (masked rows, saturated, at bound)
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
        q, dq = exo.q, exo.dq
        opk.call(i * cfg.dt, q, dq, noise[i])
        tau_meas = exo.fused_torque()
        tau = tau_meas if filt is None else filt.guard(tau_meas, float(i), q, dq)
        terms = ctrl.evaluate(theta, dtheta, tau)
        rec.record(
            i,
            ctrl.strength,
            theta,
            dtheta,
            tau,
            terms,
            q=q,
            tau_true=opk.outputs["tau"],
            tau_meas=tau_meas,
        )
        theta, dtheta = ctrl.step(theta, dtheta, tau, cfg.dt, out=out)
        if filt is not None:
            theta, dtheta = filt.limit(theta, dtheta)
        rec.mark_bound(i, step_info[2])
        exo.apply(exo.track(theta, dtheta), wr, wl)
    tr = rec.trace(theta, dtheta)
    log = {"theta": rec.data["theta"], "tau": rec.data["tau"], **rec.extra}
    log["safety"] = filt.events.summary() if filt is not None else None
    log["safety_events"] = list(filt.events.events) if filt is not None else None
    return tr, log, snapshot, exo


def inverse_comparison(cfg: BimanualConfig, robot, progress=None) -> dict:
    """Work of the constraint forces along Ω, dynamic vs Moore–Penrose inverse, on the
    virtual-only run of the same task (a property of the law, not of the exoskeleton)."""
    _, con_v, ctrl_v, op_v = build(replace(cfg, inverse="dynamic", robot=False))
    _, _, ctrl_mp, _ = build(replace(cfg, inverse="moore-penrose", robot=False))
    tr, _, mp = run_virtual(cfg, robot, ctrl_v, con_v, op_v, inverse_ctrl=ctrl_mp)
    m = analyse(cfg, robot, ctrl_v, tr, mp, ctrl_mp, op_v)
    if progress:
        progress("inverse comparison (virtual)")
    return {
        "tangent_work_dynamic_J": m["tangent_work_dynamic_J"],
        "tangent_work_moore_penrose_J": m["tangent_work_moore_penrose_J"],
        "operator_tangent_work_other_inverse_J": m.get("operator_tangent_work_other_inverse_J"),
        "inverse_comparison_mode": "virtual-only run of the same task and seed",
    }


def run_exo(
    cfg: BimanualConfig,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
):
    """The exoskeleton-in-the-loop trial (one run, in this process) and its inverse
    comparison, then the seed study (virtual, :func:`.vcac_bimanual.seed_study`) on
    ``executor``."""
    robot, con, ctrl, op = build(cfg)
    scfg = safety_config(cfg, robot)
    tr, log, snapshot, exo = exo_trial(cfg, robot, con, ctrl, op, scfg, progress=progress)
    if progress:
        progress("released")
    metrics = analyse(cfg, robot, ctrl, tr, None, op=op)
    err = np.abs(log["q"] - log["theta"])
    held = (tr.t >= cfg.t_on) & (tr.t < cfg.t_off)
    # the physical hands: relative pose of the simulated exoskeleton w.r.t. the snapshot
    rel_q = relative_coordinates(con, snapshot, log["q"][held][::10])
    metrics.update(
        {
            "joint_tracking_error_max_rad": float(err.max()),
            "joint_tracking_error_rms_rad": float(np.sqrt(np.mean(err**2))),
            "fused_torque_error_rms_Nm": float(
                np.sqrt(np.mean((log["tau"] - log["tau_true"]) ** 2))
            ),
            "torque_saturated_steps": exo.saturated_steps,
            "exo_gains": asdict(exo.gains),
            "physical_relative_pose_max_abs_h_held": float(np.abs(rel_q).max()),
            "safety": log["safety"],
        }
    )
    metrics.update(inverse_comparison(cfg, robot, progress))
    out_claims = vcac_bimanual.claims(cfg, metrics)
    out_claims.append(
        safety_claim(
            "the nominal trial needs",
            {"": log["safety"]},
            f"; no soft start; joint bounds the model's ranges ± {BOUND_MARGIN} rad",
        )
    )
    out_claims = settle(CLAIMS_EXO, out_claims)
    extra = {f"q_{j + 1}": log["q"][:, j] for j in range(robot.n)}
    res = result(
        cfg,
        robot,
        con,
        op,
        tr,
        snapshot,
        metrics,
        out_claims,
        mode="exo",
        extra_series=extra,
        declared=CLAIMS_EXO,
        notes=[
            "The physical relative pose deviates by the joint tracking error; "
            "metrics.json reports it (physical_relative_pose_max_abs_h_held).",
            "The safety filter sits between the fused torques and the controller and between "
            "the controller and the exoskeleton; its events are in metrics.json (safety).",
        ],
    )
    res.parameters["safety"] = scfg.describe()
    res.seed_study, res.seed_note = seed_study(cfg, out_claims, progress, executor, checkpoint)
    return res
