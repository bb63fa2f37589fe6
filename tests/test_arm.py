"""The arm in the loop: F/T sensing, IK + computed-torque tracking, robot-mode reproduction."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rehabctl.devices.mujoco_device import MujocoDevice
from rehabctl.errors import NumericalError, ParameterError
from rehabctl.experiments import vcac_ellipse, vcac_ellipse_robot
from rehabctl.experiments.vcac_ellipse_robot import TASK_ORIGIN
from rehabctl.robots import ur10
from rehabctl.sim.arm import TaskSpaceArm


@pytest.fixture(scope="module")
def robot():
    return ur10()


def test_reset_places_grip_and_sensor_reads_zero_at_rest(robot):
    arm = TaskSpaceArm(MujocoDevice(robot), TASK_ORIGIN)
    arm.reset([-0.2, -0.45, 0.0])
    np.testing.assert_allclose(arm.grip_task(), [-0.2, -0.45, 0.0], atol=1e-9)
    x = arm.grip_task()
    for _ in range(300):  # hold still with no operator force
        arm.apply(arm.track(x, np.zeros(3)), np.zeros(3))
    np.testing.assert_allclose(arm.measured_force(), 0.0, atol=1e-3)
    np.testing.assert_allclose(arm.grip_task(), x, atol=1e-5)


def test_sensor_measures_the_applied_force(robot):
    arm = TaskSpaceArm(MujocoDevice(robot), TASK_ORIGIN)
    arm.reset([0.0, -0.3, 0.0])
    x = arm.grip_task()
    f = np.array([5.0, -8.0, 12.0])
    for _ in range(1500):
        arm.apply(arm.track(x, np.zeros(3)), f)
    # quasi-static: the handle's inertial force m·a has decayed; compensation of its weight
    np.testing.assert_allclose(arm.measured_force(), f, atol=1e-3)
    assert np.linalg.norm(arm.grip_task() - x) < 2e-3  # stiff position control


def test_tracking_follows_a_moving_reference(robot):
    arm = TaskSpaceArm(MujocoDevice(robot), TASK_ORIGIN)
    x0 = np.array([-0.2, -0.45, 0.0])
    arm.reset(x0)
    worst = 0.0
    for i in range(2000):
        t = i * 1e-3
        xr = x0 + 0.1 * np.array([np.sin(2 * t), 1 - np.cos(2 * t), 0.0])
        dxr = 0.2 * np.array([np.cos(2 * t), np.sin(2 * t), 0.0])
        arm.apply(arm.track(xr, dxr), np.zeros(3))
        worst = max(worst, float(np.linalg.norm(arm.grip_task() - xr)))
    assert worst < 1e-3  # 0.2 m/s along a circle, computed torque ωn = 150 rad/s
    # what the controller knows (its kinematics at the reading's q, q̇) is the simulation's grip
    x_s, v_s = arm.sensed_grip()
    np.testing.assert_allclose(x_s, arm.grip_task(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(v_s, arm.grip_velocity(), rtol=0, atol=1e-12)
    assert np.linalg.norm(v_s) > 0.1  # moving


def test_robot_mode_reproduction_short():
    cfg = replace(
        vcac_ellipse.EllipseConfig(), robot=True, duration=6.0, gammas=(0.0, 1.0), seeds=1
    )
    ticks: list[str] = []
    res = vcac_ellipse_robot.run(cfg, ticks.append)
    assert ticks == ["γ = 0.0 (robot)", "γ = 1.0 (robot)"]  # γ trials are tasks; no other seed
    assert len(ticks) == vcac_ellipse_robot.n_trials(cfg)
    assert res.parameters["mode"] == "robot"
    per = res.metrics["per_gamma"]
    assert per["1"]["max_abs_h_converged"] < 1e-6  # the virtual point, whatever the robot does
    # the grip point: on the ellipse to its tracking error (exact distance, mm)
    assert per["1"]["ee_deviation_max_converged_m"] < 5e-3
    assert per["1"]["tracking_error_max_m"] < 0.02
    assert per["1"]["force_measurement_error_rms_N"] < 0.5  # handle inertia, sensor delay
    assert per["0"]["mean_restoring_force_N"] == 0.0
    assert {c.key for c in res.claims} >= {"robot_on_constraint", "no_safety_intervention"}
    assert "ee_1" in res.series["gamma_1"]


def test_the_arm_takes_a_device_and_stops_on_its_fault(robot):
    with pytest.raises(ParameterError, match="MujocoDevice"):
        TaskSpaceArm(robot, TASK_ORIGIN)  # sim cannot build the device: the caller passes it
    arm = TaskSpaceArm(MujocoDevice(robot), TASK_ORIGIN)
    arm.reset([0.0, -0.3, 0.0])
    with pytest.raises(NumericalError, match="NONFINITE_COMMAND"):
        arm.apply(np.full(6, np.nan), np.zeros(3))
