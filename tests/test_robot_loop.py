"""The robot-in-the-loop cycle (rehabctl.sim.robot_loop) against the vcac-ellipse robot trial.

The oracle is the reproduction's own loop (``vcac_ellipse_robot.robot_trial``): the operator
kernel, the F/T reading, the safety filter's guard and limiter, VCAC's step and the arm's
tracking kernel called one after the other from Python. :class:`SafeRobotLoop` fuses all of
it into one compiled kernel per cycle; both evaluate the same expressions, so they agree to
rounding (observed ~1e-11 N, ~1e-16 m over 2 s).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rehabctl.control.baselines import VCACTick
from rehabctl.devices.mujoco_device import MujocoDevice
from rehabctl.errors import NumericalError, ParameterError
from rehabctl.experiments import vcac_ellipse_robot as ver
from rehabctl.experiments.vcac_ellipse import EllipseConfig, build_controller
from rehabctl.robots import ur10
from rehabctl.sim.arm import ArmGains, TaskSpaceArm
from rehabctl.sim.robot_loop import SafeRobotLoop

CFG = replace(EllipseConfig(), duration=2.0, gammas=(1.0,), robot=True)


@pytest.fixture(scope="module")
def parts():
    ctrl = build_controller(CFG)
    op = ver.build_operator(CFG)
    arm = TaskSpaceArm(MujocoDevice(ur10()), ver.TASK_ORIGIN, gains=ArmGains())
    loop = SafeRobotLoop(VCACTick(ctrl, 1.0), op, arm, ver.safety_config(CFG))
    noise = op.noise_sequence(round(CFG.duration / CFG.dt), CFG.dt, CFG.seed)
    return ctrl, op, arm, loop, noise


def test_matches_the_reproductions_robot_trial(parts):
    ctrl, op, _, loop, noise = parts
    arm = TaskSpaceArm(MujocoDevice(ur10()), ver.TASK_ORIGIN, gains=ArmGains())
    _, ref = ver.robot_trial(CFG, 1.0, arm, ctrl, op.kernel(), noise, ver.safety_config(CFG))
    tr = loop.run(CFG.start, CFG.duration, noise)
    # rounding only: 1e-9 m and 1e-8 N are > 1000× what the two evaluation orders give
    np.testing.assert_allclose(tr.theta, ref["theta"], atol=1e-9, rtol=0)
    np.testing.assert_allclose(tr.grip, ref["ee"], atol=1e-9, rtol=0)
    np.testing.assert_allclose(tr.tau_operator, ref["force_true"], atol=1e-8, rtol=0)
    np.testing.assert_allclose(tr.force_measured, ref["force_meas"], atol=1e-8, rtol=0)
    np.testing.assert_allclose(tr.tau, ref["tau"], atol=1e-8, rtol=0)
    assert tr.events["events"] == ref["safety"]["events"]
    # the robot's own share: the arm (ωₙ = 150 rad/s) lags its reference by under 2 cm
    # (the filter's reading tolerance is 5 cm) and by more than nothing
    assert 0.0 < tr.tracking_error.max() < 0.02


def test_runs_are_repeatable(parts):
    *_, loop, noise = parts
    a = loop.run(CFG.start, 0.5, noise[:500])
    b = loop.run(CFG.start, 0.5, noise[:500])
    np.testing.assert_array_equal(a.theta, b.theta)
    np.testing.assert_array_equal(a.grip, b.grip)


def test_non_finite_operator_data_stops_the_loop(parts):
    *_, loop, noise = parts
    bad = noise[:200].copy()
    bad[100, 0] = np.nan
    with pytest.raises(NumericalError, match="cycle 100"):
        loop.run(CFG.start, 0.2, bad)


def test_bad_arguments_are_named(parts):
    ctrl, op, arm, loop, noise = parts
    with pytest.raises(ParameterError, match="'noise'"):
        loop.run(CFG.start, 0.2, noise[:10])
    with pytest.raises(ParameterError, match="cycle_time"):
        SafeRobotLoop(
            VCACTick(ctrl, 1.0), op, arm, replace(ver.safety_config(CFG), cycle_time=2e-3)
        )
    with pytest.raises(ParameterError, match="'arm'"):
        SafeRobotLoop(VCACTick(ctrl, 1.0), op, object(), ver.safety_config(CFG))
