"""The comparison with the robot in the loop: every method drives the UR10 of vcac-ellipse.

As in the ``vcac-ellipse`` reproduction (paper 000 §III-A.1, the V-Rex set-up), each method's
output — the virtual point θ of its admittance — is the reference of a UR10 in MuJoCo tracked
by differential IK and computed torque at 1 kHz; the operator pushes the real handle and the
controller sees the F/T sensor's reading through the safety filter's input guard; the
filter's output limiter sits between the controller and the arm
(:class:`rehabctl.sim.robot_loop.SafeRobotLoop`). The task, the operator data per seed
(common random numbers), the controller and its parameters are those of the virtual table;
only the loop differs. Tasks: the ellipse and the figure-eight, both centred on the UR10's
home grip point (0.7 m in front of the base, tool pointing down).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ...devices.mujoco_device import MujocoDevice
from ...errors import ParameterError
from ...robots import ur10
from ...sim.arm import ArmGains, TaskSpaceArm
from ...sim.robot_loop import RobotTrace, SafeRobotLoop
from .. import vcac_ellipse_robot
from . import methods
from .config import ComparisonConfig
from .tasks import FIGURE8_CENTER, Task

#: the UR10's home grip point [m, world]: the task frames put each set's centre there
HOME_GRIP = (0.688, 0.164, 0.597)
#: world position of each task frame's origin (task axes = world axes)
ORIGIN = {
    "ellipse": vcac_ellipse_robot.TASK_ORIGIN,  # the vcac-ellipse reproduction's placement
    "figure8": tuple(h - c for h, c in zip(HOME_GRIP, FIGURE8_CENTER, strict=True)),
}
#: readings the guard accepts: the grip within 5 cm and 0.5 m/s of the command (the
#: vcac-ellipse robot trials' tolerances; the arm tracks to < 2 cm)
TRACKING_TOLERANCE = 0.05
VELOCITY_TOLERANCE = 0.5


def safety(task: Task):
    """The task's filter limits plus the readings' tolerances of a robot in the loop.

    Args:
        task: The task (its :class:`~rehabctl.safety.SafetyConfig`).

    Returns:
        A copy of ``task.safety`` with ``tracking_tolerance`` = 0.05 m and
        ``velocity_tolerance`` = 0.5 m/s.
    """
    return replace(
        task.safety,
        tracking_tolerance=TRACKING_TOLERANCE,
        velocity_tolerance=VELOCITY_TOLERANCE,
    )


_LOOPS: dict = {}


def loop(method: str, task_name: str, cfg: ComparisonConfig) -> SafeRobotLoop:
    """The robot loop of ``method`` on ``task_name``, built once per process.

    The controller is built afresh by :func:`.methods.build`: the same law and parameters as
    the virtual table's, its compiled kernels from the cache.

    Args:
        method: The method's name.
        task_name: ``"ellipse"`` or ``"figure8"`` (a key of :data:`ORIGIN`).
        cfg: The study's configuration (its dt must be the UR10 model's time step).

    Returns:
        The :class:`~rehabctl.sim.robot_loop.SafeRobotLoop`.
    """
    key = (method, task_name, cfg.dt, cfg.gains, cfg.baselines)
    if key not in _LOOPS:
        task = methods.task(task_name, cfg)
        ctrl = methods.build(method, task, cfg)
        arm = TaskSpaceArm(MujocoDevice(ur10()), ORIGIN[task_name], gains=ArmGains())
        if abs(arm.dt - cfg.dt) > 1e-15:
            raise ParameterError(f"the UR10's time step {arm.dt} differs from the study's {cfg.dt}")
        _LOOPS[key] = SafeRobotLoop(ctrl, task.operator, arm, safety(task))
    return _LOOPS[key]


def run(method: str, task_name: str, seed: int, cfg: ComparisonConfig) -> tuple[RobotTrace, Task]:
    """One robot trial: the task's operator data for ``seed``, from the task's start.

    Args:
        method: The method's name.
        task_name: ``"ellipse"`` or ``"figure8"``.
        seed: The trial's seed.
        cfg: The study's configuration.

    Returns:
        The trace and the task.
    """
    task = methods.task(task_name, cfg)
    lp = loop(method, task_name, cfg)
    tr = lp.run(task.theta0, task.duration, task.data(seed, cfg.dt))
    return tr, task


def describe(cfg: ComparisonConfig) -> dict:
    """The robot set-up, for the results' parameters.

    Args:
        cfg: The study's configuration (its ``robot_tasks``).

    Returns:
        A JSON-ready dict: the robot's summary, task origins [m], arm gains, reading tolerances
        and the loop's chain.
    """
    g = ArmGains()
    return {
        "robot": ur10().summary(),
        "task_origin_m": {t: list(ORIGIN[t]) for t in cfg.robot_tasks},
        "arm_gains": {
            "omega_n_rad_per_s": g.omega_n,
            "zeta": g.zeta,
            "ik_gain_per_s": g.ik_gain,
            "ik_damping": g.ik_damping,
        },
        "reading_tolerance": {
            "position_m": TRACKING_TOLERANCE,
            "velocity_m_per_s": VELOCITY_TOLERANCE,
        },
        "loop": "operator on the handle -> F/T reading (weight compensated) -> safety guard -> "
        "controller -> safety limiter -> differential IK + computed torque -> device (MuJoCo) step",
    }


def measures(tr: RobotTrace, task: Task) -> dict:
    """What the robot adds, after the task's settle time: the handle's distance to the set,
    the tracking error ‖p_g − θ‖ (the robot's own share), the F/T reading's error against
    the true force, and the ticks at a joint-torque limit.

    Args:
        tr: The robot trial's trace.
        task: The task it ran.

    Returns:
        Metric name → value (RMS and max in [m] or [N], and ``torque_saturated_ticks``).
    """
    late = tr.t >= task.settle
    grip_dev = task.geometry.deviation(tr.grip[late])
    err = tr.tracking_error[late]
    ferr = np.linalg.norm(tr.force_measured[late] - tr.tau_operator[late], axis=1)
    return {
        "grip_deviation_rms_m": float(np.sqrt(np.mean(grip_dev**2))),
        "grip_deviation_max_m": float(np.max(grip_dev)),
        "tracking_error_rms_m": float(np.sqrt(np.mean(err**2))),
        "tracking_error_max_m": float(np.max(err)),
        "force_measurement_error_rms_N": float(np.sqrt(np.mean(ferr**2))),
        "torque_saturated_ticks": int(np.sum(tr.torque_saturated > 0.5)),
    }
