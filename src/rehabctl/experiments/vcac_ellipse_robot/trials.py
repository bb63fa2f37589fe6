"""The vcac-ellipse robot trials: the UR10 in the loop (differential IK, computed torque, the operator on the handle) per γ, as engine tasks."""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np

from ...devices.mujoco_device import MujocoDevice
from ...engine import Executor, LocalExecutor, Task, per_worker
from ...robots import ur10
from ...safety import SafetyConfig, SafetyFilter
from ...sim.arm import ArmGains, TaskSpaceArm
from ...sim.virtual import TraceRecorder
from ..vcac_ellipse import EllipseConfig, build_controller, build_operator
from .config import TASK_ORIGIN, safety_config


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
        arm: the arm's controller side over its simulated device (reset here to ``cfg.start``).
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
        if filt is not None:  # the guard sees what the controller knows: the reading's q, q̇
            x_s, v_s = arm.sensed_grip()
        tau = f_meas if filt is None else filt.guard(f_meas, float(i), x_s, v_s)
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
        """One trial on a fresh arm (a fresh simulated UR10, :class:`MujocoDevice`).

        Args:
            cfg: The configuration.
            gamma: γ of the trial.

        Returns:
            (trace, log, the arm's torque-saturated steps).
        """
        arm = TaskSpaceArm(MujocoDevice(self.robot), TASK_ORIGIN, gains=self.gains)
        tr, log = robot_trial(cfg, gamma, arm, self.ctrl, self.opk, self.noise, self.filt)
        return tr, log, arm.saturated_steps

    def setup(self, saturated: dict) -> dict:
        """The set-up of :func:`robot_trials` (arm gains, robot, safety, operator).

        Args:
            saturated: γ → the arm's torque-saturated steps.

        Returns:
            {"robot", "gains", "safety", "operator", "torque_saturated_steps"}.
        """
        return {
            "robot": self.robot,
            "gains": self.gains,
            "safety": self.scfg,
            "operator": self.op,
            "torque_saturated_steps": saturated,
        }


def robot_gamma_trial(cfg: EllipseConfig, gamma: float):
    """A task of the robot γ sweep, on this worker's :class:`RobotTrials` of ``cfg``.

    Args:
        cfg: The configuration.
        gamma: γ of the trial.

    Returns:
        As :meth:`RobotTrials.run`.
    """
    return per_worker(RobotTrials, cfg).run(cfg, gamma)


def _collect(cfg: EllipseConfig, found) -> tuple[dict, dict, dict]:
    traces, logs, saturated = {}, {}, {}
    for g, (tr, log, sat) in zip(cfg.gammas, found, strict=True):
        traces[g], logs[g], saturated[g] = tr, log, sat
    return traces, logs, saturated


def robot_trials(cfg: EllipseConfig, ctrl=None):
    """The γ trials with the UR10 in the loop on one operator-noise seed (cfg.seed), one after
    the other in this process (a seed of the seed study; :func:`run_robot` runs the main
    seed's γ trials as engine tasks instead, with the same results).

    Args:
        cfg: The configuration (its ``gammas`` and ``seed``).
        ctrl: The controller (default :func:`build_controller`); lets a test run a modified law.

    Returns:
        (traces by γ, logs by γ, set-up): the set-up holds the robot, the arm gains, the
        safety configuration, the operator and the torque-saturated steps per γ.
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
    """:func:`robot_trials` of the main seed with each γ trial a task (key ``gamma_<γ>_robot``).

    Args:
        cfg: The configuration.
        progress: Called as ``progress("γ = … (robot)")`` as each trial finishes.
        executor: Where the trials run (default: a one-process local executor).
        checkpoint: The folder finished trials are kept in (or None).

    Returns:
        (traces by γ, logs by γ, set-up): the set-up holds the robot, the arm gains, the
        safety configuration, the operator and the torque-saturated steps per γ.
    """
    tasks = [Task(f"gamma_{g:g}_robot", robot_gamma_trial, (cfg, g)) for g in cfg.gammas]
    names = {t.key: f"γ = {g} (robot)" for t, g in zip(tasks, cfg.gammas, strict=True)}
    tick = (lambda key: progress(names[key])) if progress else None
    shared = per_worker(RobotTrials, cfg)  # built here first: the workers find the kernels
    ex = executor or LocalExecutor(1)
    traces, logs, saturated = _collect(cfg, ex.map(tasks, progress=tick, checkpoint=checkpoint))
    return traces, logs, shared.setup(saturated)
