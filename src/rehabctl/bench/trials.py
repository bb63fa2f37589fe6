"""Whole-trial timings: how fast the reproductions run (wall time vs simulated time)."""

from __future__ import annotations

import time
from dataclasses import replace

from .runner import best_ns, trial_result


def ellipse_virtual(duration: float = 30.0, repeat: int = 3) -> dict:
    """Best-of-``repeat`` wall time of one virtual-only ellipse trial (compiled rollout).

    Args:
        duration: Simulated time of the trial [s].
        repeat: Timed runs; the fastest counts.

    Returns:
        The row of the trial table (target 300× real time).
    """
    from ..experiments import vcac_ellipse as ve
    from ..sim.virtual import VirtualLoop

    cfg = replace(ve.EllipseConfig(), duration=duration)
    loop = VirtualLoop(ve.build_controller(cfg), ve.build_operator(cfg), cfg.dt)
    best = best_ns(lambda: loop.run(cfg.start, cfg.duration, 1.0, seed=cfg.seed), 1, repeat)
    # a 30 s trial in ≤ 0.1 s
    return trial_result("vcac-ellipse virtual", duration, best / 1e9, {"x_real_time": 300.0})


def ellipse_robot(duration: float = 30.0) -> dict:
    """Wall time of one UR10-in-the-loop ellipse trial (Python loop, compiled kernels).

    Args:
        duration: Simulated time of the trial [s].

    Returns:
        The row of the trial table (target 10× real time).
    """
    from ..devices.mujoco_device import MujocoDevice
    from ..experiments import vcac_ellipse as ve
    from ..experiments import vcac_ellipse_robot as vr
    from ..robots import ur10
    from ..sim.arm import TaskSpaceArm

    cfg = replace(ve.EllipseConfig(), duration=duration, robot=True)
    ctrl, op = ve.build_controller(cfg), ve.build_operator(cfg)
    opk = op.kernel()
    noise = op.noise_sequence(round(duration / cfg.dt), cfg.dt, cfg.seed)
    arm = TaskSpaceArm(MujocoDevice(ur10()), vr.TASK_ORIGIN)
    t0 = time.perf_counter()
    vr.robot_trial(cfg, 1.0, arm, ctrl, opk, noise)
    wall = time.perf_counter() - t0
    return trial_result("vcac-ellipse UR10 in the loop", duration, wall, {"x_real_time": 10.0})


def cobot_panda(duration: float = 10.0) -> dict:
    """Wall time of one Panda-in-the-loop cobot-fixture trial (:func:`rehabctl.bench.cobot.trial`).

    Args:
        duration: Simulated time of the trial [s].

    Returns:
        The row of the trial table.
    """
    from . import cobot

    return cobot.trial(duration)


TRIALS = {
    "ellipse-virtual": ellipse_virtual,
    "ellipse-robot": ellipse_robot,
    "cobot-panda": cobot_panda,
}
