"""Whole-trial timings: how fast the reproductions run (wall time vs simulated time)."""

from __future__ import annotations

import time
from dataclasses import replace


def ellipse_virtual(duration: float = 30.0, repeat: int = 3) -> dict:
    """Best-of-``repeat`` wall time of one virtual-only ellipse trial (compiled rollout)."""
    from ..experiments import vcac_ellipse as ve
    from ..sim.virtual import VirtualLoop

    cfg = replace(ve.EllipseConfig(), duration=duration)
    loop = VirtualLoop(ve.build_controller(cfg), ve.build_operator(cfg), cfg.dt)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        loop.run(cfg.start, cfg.duration, 1.0, seed=cfg.seed)
        best = min(best, time.perf_counter() - t0)
    return {
        "trial": "vcac-ellipse virtual",
        "simulated_s": duration,
        "wall_s": best,
        "x_real_time": duration / best,
        "targets": {"x_real_time": 300.0},  # a 30 s trial in ≤ 0.1 s
    }


def ellipse_robot(duration: float = 30.0) -> dict:
    """Wall time of one UR10-in-the-loop ellipse trial (Python loop, compiled kernels)."""
    from ..experiments import vcac_ellipse as ve
    from ..experiments import vcac_ellipse_robot as vr
    from ..robots import ur10
    from ..sim.arm import TaskSpaceArm

    cfg = replace(ve.EllipseConfig(), duration=duration, robot=True)
    ctrl, op = ve.build_controller(cfg), ve.build_operator(cfg)
    opk = op.kernel()
    noise = op.noise_sequence(round(duration / cfg.dt), cfg.dt, cfg.seed)
    arm = TaskSpaceArm(ur10(), vr.TASK_ORIGIN)
    t0 = time.perf_counter()
    vr.robot_trial(cfg, 1.0, arm, ctrl, opk, noise)
    wall = time.perf_counter() - t0
    return {
        "trial": "vcac-ellipse UR10 in the loop",
        "simulated_s": duration,
        "wall_s": wall,
        "x_real_time": duration / wall,
        "targets": {"x_real_time": 10.0},
    }


def cobot_panda(duration: float = 10.0) -> dict:
    from . import cobot

    return {**cobot.trial(duration), "targets": {"x_real_time": 10.0}}


TRIALS = {
    "ellipse-virtual": ellipse_virtual,
    "ellipse-robot": ellipse_robot,
    "cobot-panda": cobot_panda,
}
