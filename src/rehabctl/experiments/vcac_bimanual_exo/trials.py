"""The vcac-bimanual exoskeleton trials: the 14-joint exoskeleton in the loop, and the two inverses compared on it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ...devices import Fault
from ...devices.exo import ExoDevice
from ...errors import NumericalError
from ...safety import SafetyConfig, SafetyFilter
from ...sim.exo import ExoGains, JointTracker
from ...sim.virtual import TraceRecorder
from ..vcac_bimanual import BimanualConfig, analyse, build, run_virtual
from .config import safety_config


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
    """The loop, through the device seam (:class:`rehabctl.devices.exo.ExoDevice`); returns
    (trace, log, snapshot, tracker). ``log["safety"]`` is the filter's
    :meth:`EventLog.summary` (None with ``use_safety=False``, the pass-through reference).

    Args:
        cfg: The configuration.
        robot: The two arms.
        con: The relative-pose constraint.
        ctrl: The controller.
        op: The operator.
        safety: The filter's limits (default :func:`~.config.safety_config`).
        use_safety: False: the pass-through reference without the filter.
        progress: Called after each segment.

    Returns:
        (trace, log, snapshot, exoskeleton).
    """
    dev = ExoDevice(robot, ExoGains(), seed=cfg.seed + 1)
    tracker = JointTracker(dev.robot, dev.gains, dev.dt)
    opk = op.kernel()
    steps = round(cfg.duration / cfg.dt)
    noise = op.noise_sequence(steps, cfg.dt, cfg.seed)
    n = robot.n
    rec = TraceRecorder(steps, cfg.dt, n, 6, extra={"q": n, "tau_true": n, "tau_meas": n})
    dev.reset(robot.home)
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
        if i in (i_on, i_off):
            snapshot = _segment_starts(i == i_on, con, ctrl, theta, snapshot, progress)
        r = dev.read()
        q, dq, tau_meas = r.q, r.dq, r.tau_ext
        opk.call(i * cfg.dt, q, dq, noise[i])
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
        dev.apply_hand_wrenches(wr, wl)
        dev.write(tracker.torque(theta, dtheta, q, dq))
        if dev.faults & Fault.DIVERGED:
            raise NumericalError("the exoskeleton simulation diverged")
    return rec.trace(theta, dtheta), _log(rec, filt), snapshot, tracker


def _segment_starts(hold: bool, con, ctrl, theta, snapshot, progress):
    """A segment of :func:`exo_trial` starts: with ``hold`` the constraint is the snapshot of θ
    and γ = 1 (the object held), else γ = 0 (released); ``progress`` hears of the segment
    that ended.

    Args:
        hold: True at ``t_on``, False at ``t_off``.
        con, ctrl, progress: As in :func:`exo_trial`.
        theta: The virtual joint state θ now.
        snapshot: The constraint's parameters so far.

    Returns:
        The constraint's parameters from now on.
    """
    if hold:
        snapshot = con.snapshot(theta)
        ctrl.set_constraint_params(snapshot)
        ctrl.strength = 1.0
        if progress:
            progress("free motion")
    else:
        ctrl.strength = 0.0
        if progress:
            progress("object held (γ = 1)")
    return snapshot


def _log(rec: TraceRecorder, filt: SafetyFilter | None) -> dict:
    """The log of :func:`exo_trial`: θ and τ per tick, the recorder's extra columns and the
    filter's events (None without the filter)."""
    log = {"theta": rec.data["theta"], "tau": rec.data["tau"], **rec.extra}
    log["safety"] = filt.events.summary() if filt is not None else None
    log["safety_events"] = list(filt.events.events) if filt is not None else None
    return log


def inverse_comparison(cfg: BimanualConfig, robot, progress=None) -> dict:
    """Work of the constraint forces along Ω, dynamic vs Moore–Penrose inverse, on the
    virtual-only run of the same task (a property of the law, not of the exoskeleton).

    Args:
        cfg: The configuration (its ``inverse`` and ``robot`` are overridden).
        robot: The two arms.
        progress: Called once with ``"inverse comparison (virtual)"`` when done.

    Returns:
        ``tangent_work_dynamic_J``, ``tangent_work_moore_penrose_J`` [J], the operator's
        tangent work with the other inverse [J] (if measured) and ``inverse_comparison_mode``.
    """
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
