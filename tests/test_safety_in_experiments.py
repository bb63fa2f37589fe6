"""The safety filter in the robot-in-the-loop reproductions: pass-through when no limit binds,
typed events (and finite commands) on injected sensor faults, event counts in the outputs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rehabctl.devices.mujoco_device import MujocoDevice
from rehabctl.experiments import vcac_bimanual as vb
from rehabctl.experiments import vcac_bimanual_exo as vx
from rehabctl.experiments import vcac_ellipse as ve
from rehabctl.experiments import vcac_ellipse_robot as vr
from rehabctl.robots import ur10
from rehabctl.safety import EventKind, StopReason
from rehabctl.sim.arm import ArmGains, TaskSpaceArm
from rehabctl.sim.bimanual import ObjectTask


@pytest.fixture(scope="module")
def ellipse_setup():
    cfg = replace(ve.EllipseConfig(), robot=True, duration=3.0)
    ctrl = ve.build_controller(cfg)
    op = ve.build_operator(cfg)
    noise = op.noise_sequence(round(cfg.duration / cfg.dt), cfg.dt, cfg.seed)
    return cfg, ctrl, op.kernel(), noise, ur10()


def _trial(setup, gamma, **kw):
    cfg, ctrl, opk, noise, robot = setup
    arm = TaskSpaceArm(MujocoDevice(robot), vr.TASK_ORIGIN, gains=ArmGains())
    return vr.robot_trial(cfg, gamma, arm, ctrl, opk, noise, **kw)


@pytest.mark.parametrize("gamma", [0.0, 1.0])
def test_ellipse_filter_passes_nominal_trial_through(ellipse_setup, gamma):
    ref, ref_log = _trial(ellipse_setup, gamma, use_safety=False)
    tr, log = _trial(ellipse_setup, gamma)
    assert log["safety"]["events"] == 0 and log["safety_events"] == []
    for key in ("theta", "dtheta", "h", "hdot"):
        np.testing.assert_allclose(getattr(tr, key), getattr(ref, key), rtol=0, atol=1e-12)
    np.testing.assert_allclose(log["ee"], ref_log["ee"], rtol=0, atol=1e-12)
    # the F/T reading includes the handle's inertial force: the arm's stiff tracking turns
    # the filter's 1e-16 rounding of the command into ~1e-11 N (acceleration ~ δθ/Δt²)
    for key in ("tau", "u"):
        np.testing.assert_allclose(getattr(tr, key), getattr(ref, key), rtol=0, atol=1e-9)
    np.testing.assert_allclose(tr.final_theta, ref.final_theta, rtol=0, atol=1e-12)


def test_exo_filter_passes_nominal_trial_through_including_limit_contact():
    task = replace(ObjectTask(), t_grasp=2.0, t_release=6.5)
    cfg = replace(vb.BimanualConfig(), duration=9.0, t_on=2.0, t_off=6.5, task=task, robot=True)
    runs = {}
    for use in (False, True):
        robot, con, ctrl, op = vb.build(cfg)
        runs[use] = vx.exo_trial(cfg, robot, con, ctrl, op, use_safety=use)
    (ref, ref_log, snap_ref, _), (tr, log, snap, _) = runs[False], runs[True]
    assert tr.at_bound.any()  # a wrist-limit contact: the dynamics' bounds act, not the filter
    assert log["safety"]["events"] == 0
    for key in ("theta", "dtheta", "h", "hdot", "tau", "u"):
        np.testing.assert_allclose(getattr(tr, key), getattr(ref, key), rtol=0, atol=1e-12)
    np.testing.assert_allclose(log["q"], ref_log["q"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(snap), np.asarray(snap_ref), rtol=0, atol=1e-12)


def test_exo_filter_bounds_are_not_tighter_than_the_dynamics():
    cfg = vb.BimanualConfig()
    robot = vb.exo_arms(cfg)
    s = vx.safety_config(cfg, robot)
    r = np.asarray(robot.joint_ranges)
    m = s.gains.margin
    assert np.all(s.lower + m < r[:, 0]) and np.all(s.upper - m > r[:, 1])


def _kinds(events):
    return [e.kind for e in events]


def test_nan_burst_and_spike_give_typed_events_and_finite_commands(ellipse_setup):
    cfg = ellipse_setup[0]
    scfg = vr.safety_config(cfg)
    nan_at, nan_len, spike_at, clip_at = 500, 5, 900, 1500
    assert nan_len <= scfg.hold_cycles  # bridged by holding, no stop

    def fault(i, f):
        f = f.copy()
        if nan_at <= i < nan_at + nan_len:
            f[1] = np.nan
        elif i == spike_at:
            f[:] = 1e9
        elif i == clip_at:
            f[0] = 400.0  # inside the sensor's range, above the rated force
        return f

    ref, _ = _trial(ellipse_setup, 1.0)
    tr, log = _trial(ellipse_setup, 1.0, force_fault=fault)
    ev = log["safety_events"]
    by = log["safety"]["by_kind"]
    nonfinite = [e for e in ev if e.kind == EventKind.WRENCH_NONFINITE]
    assert len(nonfinite) == 1
    assert (nonfinite[0].cycle, nonfinite[0].cycles, nonfinite[0].value) == (nan_at, nan_len, 1.0)
    assert nonfinite[0].time == pytest.approx(nan_at * cfg.dt)
    spike = [e for e in ev if e.kind == EventKind.WRENCH_OUT_OF_RANGE]
    assert [(e.cycle, e.cycles, e.value) for e in spike] == [(spike_at, 1, 3.0)]
    clipped = [e for e in ev if e.kind == EventKind.WRENCH_CLIPPED]
    assert [(e.cycle, e.value) for e in clipped] == [(clip_at, 1.0)]
    limited = [e for e in ev if e.kind == EventKind.WRENCH_RATE_LIMITED]
    assert limited and limited[0].cycle == clip_at
    assert EventKind.STOP_TRIGGERED not in _kinds(ev)
    assert by["WRENCH_NONFINITE"]["cycles"] == nan_len
    assert log["safety"]["events"] == len(ev) and log["safety"]["dropped_from_buffer"] == 0
    # the controller never saw a bad value, the command stayed finite
    for arr in (tr.theta, tr.dtheta, tr.tau, tr.h, log["ee"]):
        assert np.all(np.isfinite(arr))
    assert np.max(np.abs(tr.tau)) <= scfg.max_force[0] + 1e-12
    # held value: the guarded force during the burst and at the spike is the last good one
    np.testing.assert_array_equal(tr.tau[nan_at : nan_at + nan_len], tr.tau[[nan_at - 1] * nan_len])
    np.testing.assert_array_equal(tr.tau[spike_at], tr.tau[spike_at - 1])
    # up to the first fault the run is the nominal one
    np.testing.assert_allclose(tr.theta[:nan_at], ref.theta[:nan_at], rtol=0, atol=1e-12)
    # the claim is computed from these counts: it would fail on this trial
    assert vr.interventions(log["safety"])


def test_long_nan_burst_brings_the_command_to_a_controlled_stop(ellipse_setup):
    cfg = ellipse_setup[0]
    scfg = vr.safety_config(cfg)
    start = 400

    def fault(i, f):
        return np.full(3, np.nan) if i >= start else f

    tr, log = _trial(ellipse_setup, 1.0, force_fault=fault)
    ev = log["safety_events"]
    trig = [e for e in ev if e.kind == EventKind.STOP_TRIGGERED]
    assert len(trig) == 1 and trig[0].detail == StopReason.SENSOR.name
    assert trig[0].cycle == start + scfg.hold_cycles
    stopped = [e for e in ev if e.kind == EventKind.STOPPED]
    assert len(stopped) == 1 and stopped[0].value <= scfg.stop_cycles
    for arr in (tr.theta, tr.dtheta, tr.tau, log["ee"]):
        assert np.all(np.isfinite(arr))
    assert np.all(tr.tau[trig[0].cycle + 1 :] == 0.0)  # operator ignored during the stop
    assert np.all(tr.final_dtheta == 0.0)
    assert np.all(tr.dtheta[stopped[0].cycle + 1 :] == 0.0)


def test_ellipse_outputs_count_events_and_claim():
    cfg = replace(ve.EllipseConfig(), robot=True, duration=6.0, gammas=(1.0,), seeds=1)
    res = vr.run(cfg)  # duration ≥ cfg.converged
    s = res.metrics["per_gamma"]["1"]["safety"]
    assert s == {"events": 0, "dropped_from_buffer": 0, "by_kind": {}}
    assert res.parameters["safety"]["jerk_limit"] == [2500.0] * 3
    claim = [c for c in res.own_checks if c.key == "no_safety_intervention"]
    assert len(claim) == 1 and claim[0].holds and claim[0].figure == 0
