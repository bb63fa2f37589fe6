"""The cobot-fixture trials: the Panda, the guiding fixture and the patient in one process, run as tasks of the engine."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable

import numpy as np

from ...control.fixture import GuidingFixture
from ...control.impedance import CartesianImpedance, FixtureImpedanceController
from ...devices.mujoco_device import MujocoDevice
from ...engine import Executor, LocalExecutor, Task, per_worker
from ...paths.demo import build_path
from ...robots import panda
from ...safety import TorqueSafetyFilter, presets
from ...sim.panda import PandaFixtureLoop, inverse_kinematics, passivity_balance
from .config import GROUPS, ORIENTATION, CobotConfig, TrialSpec, n_workers, trial_duration
from .measures import summarize


class TrialRunner:
    """Everything one process needs to run trials: path, robot, kernels, loop, start pose."""

    def __init__(self, cfg: CobotConfig) -> None:
        self.cfg = cfg
        self.path = build_path(cfg.demo)
        self.robot = panda()
        R_d = np.array(ORIENTATION)
        imp = CartesianImpedance.from_robot(self.robot, R_d, cfg.gains)
        fx = GuidingFixture(
            self.path,
            cfg.mass,
            cfg.damping,
            cfg.chis[0],
            cfg.deltas[0],
            cfg.kappa,
            max_force=cfg.max_force,
        )
        self.controller = FixtureImpedanceController(fx, imp)
        lo, hi = np.asarray(self.robot.joint_ranges).T
        safe = TorqueSafetyFilter(presets.panda_torque(lo, hi)) if cfg.safety else None
        self.loop = PandaFixtureLoop(
            MujocoDevice(self.robot), self.controller, cfg.patient, safety=safe
        )
        self.q0 = inverse_kinematics(self.robot, self.path.position(cfg.s0), R_d)
        self.duration = trial_duration(cfg, self.path.length)
        self.K_D = imp.damping_matrix

    def run(self, spec: TrialSpec) -> dict:
        """One trial of ``spec`` on this runner's loop (the fixture's parameters set from the spec).

        Args:
            spec: The trial (condition and seed of the patient's plan).

        Returns:
            The trial's summary (:func:`~.measures.summarize`).
        """
        cfg = self.cfg
        fx = self.controller.fixture
        fx.mass, fx.damping = spec.mass, spec.damping
        fx.chi, fx.delta = spec.chi, spec.delta
        fx.f_assist = spec.f_assist
        plan = cfg.patient.plan(self.path, cfg.s0, self.duration, cfg.dt, spec.seed)
        t0 = time.perf_counter()
        log = self.loop.run(self.q0, plan, s0=cfg.s0)
        wall = time.perf_counter() - t0
        bal = passivity_balance(log, spec.damping, self.K_D, spec.f_assist, cfg.passivity_tolerance)
        return summarize(spec, log, bal, cfg, wall, self.robot.torque_limits, self.path)


def run_trial(cfg: CobotConfig, spec: TrialSpec) -> dict:
    """One trial on this worker's :class:`TrialRunner` (built once per process).

    Args:
        cfg: The configuration.
        spec: The trial.

    Returns:
        The trial's summary (:func:`~.measures.summarize`).
    """
    return per_worker(TrialRunner, cfg).run(spec)


def run_trials(
    cfg: CobotConfig,
    specs: list[TrialSpec],
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
    runner: TrialRunner | None = None,
) -> tuple[dict[str, dict], dict[str, float]]:
    """Run ``specs`` group by group on ``executor`` (default: :func:`n_workers` local
    processes; in this process for 1 worker); returns the summaries by label, in the order of
    ``specs``, and the wall time of each group [s]. A trial's seed is in its spec, so results
    do not depend on the engine or on which worker ran which trial.

    ``runner`` (a test's modified controller) runs every trial on that object, one after the
    other in this process (it cannot travel to workers by reference); no executor then.

    Args:
        cfg: The configuration.
        specs: The trials.
        progress: Called once per finished trial.
        executor: Where the trials run (default: local processes).
        checkpoint: The folder finished trials are kept in (or None).
        runner: The in-process runner to reuse (default: built on demand).

    Returns:
        (label → summary, group → wall time [s]).
    """
    results: dict[str, dict] = {}
    walls: dict[str, float] = {}
    phases = [[s for s in specs if s.group == g] for g in GROUPS]
    phases = [p for p in phases if p]
    if runner is not None:
        for phase in phases:
            t0 = time.perf_counter()
            for s in phase:
                res = runner.run(s)
                results[res["label"]] = res
                if progress:
                    progress(res["label"])
            walls[phase[0].group] = time.perf_counter() - t0
        return results, walls
    ex = executor or LocalExecutor(n_workers(cfg, len(specs)))
    try:
        for phase in phases:
            t0 = time.perf_counter()
            tasks = [Task(s.label, run_trial, (cfg, s)) for s in phase]
            for res in ex.map(tasks, progress=progress, checkpoint=checkpoint):
                results[res["label"]] = res
            walls[phase[0].group] = time.perf_counter() - t0
    finally:
        if executor is None:
            ex.close()
    return results, walls


def dt_convergence(runner: TrialRunner, spec: TrialSpec) -> dict:
    """Where the energy-balance residual comes from, on one trial with the same
    continuous-time patient: (A) the trial as run (dt, the URDF's joint damping, which the
    controller's rigid-body model does not contain); (B) dt without joint damping (the
    controller's model is then exact); (C) as B at dt/2. ratio = max|r_B| / max|r_C| ≈ 2 shows
    that B's residual is first-order discretisation; r_A − r_B at the end is the share of the
    unmodelled joint damping.

    Args:
        runner: The runner whose path, start and duration are used.
        spec: The trial to re-run (the three runs have no safety layer).

    Returns:
        {"trial", "runs": A/B/C → dt [s], joint damping, max and final residual [J], "ratio",
        "joint_damping_share_J", "joint_damping_Nms_per_rad"}.
    """
    cfg = runner.cfg
    plan = cfg.patient.plan(runner.path, cfg.s0, runner.duration, cfg.dt, spec.seed)
    runs = {}
    for name, h, damped in (("A", cfg.dt, True), ("B", cfg.dt, False), ("C", cfg.dt / 2, False)):
        robot = panda()
        robot.model.opt.timestep = h
        if not damped:
            robot.model.dof_damping[:] = 0.0
        imp = CartesianImpedance.from_robot(robot, np.array(ORIENTATION), cfg.gains)
        fx = GuidingFixture(
            runner.path,
            spec.mass,
            spec.damping,
            spec.chi,
            spec.delta,
            cfg.kappa,
            spec.f_assist,
            cfg.max_force,
        )
        loop = PandaFixtureLoop(
            MujocoDevice(robot), FixtureImpedanceController(fx, imp), cfg.patient
        )
        log = loop.run(runner.q0, plan if h == cfg.dt else plan.resampled(h), s0=cfg.s0)
        r = passivity_balance(log, spec.damping, imp.damping_matrix, spec.f_assist, 0.0).residual
        runs[name] = {
            "dt_s": h,
            "joint_damping": damped,
            "max_abs_residual_J": float(np.max(np.abs(r))),
            "final_residual_J": float(r[-1]),
        }
    b, c = runs["B"]["max_abs_residual_J"], runs["C"]["max_abs_residual_J"]
    return {
        "trial": spec.label,
        "runs": runs,
        "ratio": b / c if c > 0 else math.inf,
        "joint_damping_share_J": runs["A"]["final_residual_J"] - runs["B"]["final_residual_J"],
        "joint_damping_Nms_per_rad": float(np.max(runner.robot.model.dof_damping)),
    }
