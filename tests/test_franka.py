"""franka://: FrankaDevice through pylibfranka against franka-sim (a simulator of the libfranka
network protocol), started by these tests on loopback with communication constraints and motion
limits enforced (rehabctl.devices.franka_sim; its virtual environment is created once and cached).

What is checked, with numbers:

* the checked arm model holds still under a zero torque command (the robot compensates gravity):
  drift ≤ 1e-3 rad over 2 s of the robot's time (the bare URDF arm drifted 0.1–0.6 rad);
* the flange pose (O_T_EE, corrected for franka-sim's link-7 origin) equals rehabctl's Panda
  flange kinematics within 1e-9 m, and libfranka's Jacobian equals rehabctl's within 1e-9;
* ``rehabctl device check`` connects, holds (drift ≤ 1e-3 rad) and reports a success rate in
  (0, 1]; an unreachable robot is one line on stderr and exit 2;
* faults: the rate limiter caps the commanded torque's change at 1 N·m per cycle (libfranka's
  1000 N·m/s); a sustained torque ends in the robot's velocity reflex, an unlimited torque step
  in its torque-discontinuity reflex, a non-finite command and a stalled loop in a fault — each
  a FAULT state, commands ignored, the arm handed back to the robot (motion finished), cleared
  only by recover(); a stopped and a killed simulator → CONNECTION_LOST | TIMEOUT;
* a simulated hand (the person, simulated on rehabctl's side) pulls the handle towards its
  target through the robot: the distance falls from 5 cm to under 1 cm.
"""

from __future__ import annotations

import gc
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from typer.testing import CliRunner

pytest.importorskip("pylibfranka")

from rehabctl.cli import app
from rehabctl.devices import DeviceState, Fault, open_device
from rehabctl.devices.franka import FrankaDevice
from rehabctl.devices.franka_sim import FLANGE_OFFSET, FrankaSim
from rehabctl.devices.wrench import SimulatedHand
from robot_timing import host_stall, without_host_stalls

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def franka_sim():
    """One franka-sim for this module (the FCI port 1337 is fixed: one robot per host), stopped
    at its end: the later modules start their own on the same port."""
    sim = FrankaSim(enforce_comm_constraints=True, enforce_motion_limits=True).start()
    yield sim
    sim.stop()


@pytest.fixture
def sim(franka_sim):
    """The session's simulator, restarted if a test killed it."""
    if not franka_sim.alive():
        franka_sim.start()
    yield franka_sim
    if franka_sim.alive():
        os.kill(franka_sim.process.pid, signal.SIGCONT)  # a test may have stopped it


@pytest.fixture
def dev(sim):
    d = open_device(sim.url, **sim.device_options())
    d.reset()
    yield d
    d.close()


def cycles(d, n, tau=None, until_fault=False):
    """n read/write cycles with torque tau(i, reading) (zero by default); the index of the first
    faulted cycle, or None."""
    zero = np.zeros(7)
    for i in range(n):
        r = d.read()
        if d.faults:
            return i
        d.write(zero if tau is None else tau(i, r))
        if d.faults and until_fault:
            return i
    return None


def test_zero_torque_holds_the_checked_model_still(dev):
    r = dev.read()
    q0, t0 = r.q.copy(), r.t
    while r.t - t0 < 2.0:
        dev.write(np.zeros(7))
        r = dev.read()
    assert dev.state == DeviceState.RUNNING and dev.faults == Fault.NONE
    assert np.max(np.abs(r.q - q0)) <= 1e-3
    assert 0.0 < dev.success_rate <= 1.0
    assert np.all(np.abs(r.wrench) < 1e-9)  # franka-sim estimates no external wrench


def test_pose_and_jacobian_match_rehabctl_kinematics(dev):
    from rehabctl.robots import panda

    r = dev.read()
    dev.write(np.zeros(7))
    p, R, J = panda().fk("flange", jacobian=True)(r.q)
    assert np.allclose(r.pose[:3, 3], np.array(p).ravel(), atol=1e-9)
    assert np.allclose(r.pose[:3, :3], np.array(R), atol=1e-9)
    assert np.allclose(dev._jac, np.array(J), atol=1e-9)
    raw = np.asarray(dev.robot_state.O_T_EE).reshape(4, 4, order="F")
    assert np.allclose(r.pose[:3, 3] - raw[:3, 3], FLANGE_OFFSET * raw[:3, 2], atol=1e-12)


def test_device_check_against_franka_sim(sim):
    def attempt(k):  # again only when the host stalled the hold (robot_timing)
        res = CliRunner().invoke(app, ["device", "check", sim.url, "--json"])
        report = json.loads(res.stdout)
        return (res, report), (report["hold"] if res.exit_code == 1 else None)

    res, report = without_host_stalls(sim, attempt)
    h = report["hold"]
    assert res.exit_code == 0, res.output
    assert h["state"] == "RUNNING" and h["faults"] == "NONE"
    assert h["seconds"] >= 2.0 and h["max_drift_rad"] <= 1e-3
    assert 0.0 < h["success_rate"] <= 1.0
    assert report["torque_limits"] == [87.0] * 4 + [12.0] * 3
    assert report["pylibfranka"].startswith("0.")


def test_unreachable_robot_is_one_line_and_exit_2():
    r = subprocess.run(
        [sys.executable, "-m", "rehabctl", "device", "check", "franka://robot.invalid"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: franka://robot.invalid: unreachable")
    assert "Traceback" not in r.stderr


def test_rate_limiter_then_velocity_reflex(dev):
    """A 5 N·m step on joint 7: the limiter lets it rise 1 N·m per cycle; held, it accelerates the
    wrist past its velocity limit and the robot's reflex ends the motion."""
    step = np.array([0, 0, 0, 0, 0, 0, 5.0])
    base, sent = [], []
    for _ in range(3):
        dev.read()
        base.append(dev.robot_state.tau_J_d[6])  # what the robot last received: the limit's base
        dev.write(step)
        sent.append(dev.sent_torque[6])
    # 999.9 N·m/s × 1 ms above what the robot received (libfranka limits from tau_J_d, so a
    # command lost on a loaded machine is not counted as sent): 1, 2, 3 N·m when none is lost
    assert np.allclose(sent, np.add(base, 0.9999), atol=1e-5), (base, sent)
    assert base[0] == pytest.approx(0.0, abs=1e-9) and sent[-1] <= 3.0
    dev.read()
    assert min(abs(dev.robot_state.tau_J_d[6] - v) for v in sent) < 1e-3  # one we sent
    i = cycles(dev, 5000, lambda i, r: step)
    assert i is not None, "no reflex within 5 s"
    assert dev.faults & Fault.ROBOT_ERROR and dev.state == DeviceState.FAULT
    assert "joint_velocity_violation" in dev.last_error
    before = dev.sent_torque.copy()
    dev.write(step * 2)  # ignored: a faulted device commands nothing
    assert np.array_equal(dev.sent_torque, before)
    dev.read()  # the robot still answers: robot-paced reads of its state continue
    assert dev.state == DeviceState.FAULT
    with pytest.raises(Exception, match="recover"):
        dev.reset()
    dev.recover()
    assert dev.state == DeviceState.RUNNING and dev.faults == Fault.NONE
    assert cycles(dev, 200) is None


def test_unlimited_torque_step_is_caught_by_a_reflex(sim):
    d = open_device(sim.url, limit_rate=False, cutoff_frequency=1000.0, **sim.device_options())
    d.reset()
    try:
        big = np.array([0, 0, 0, 0, 0, 0, 10.0])
        i = cycles(d, 200, lambda i, r: big if i >= 5 else np.zeros(7))
        assert i is not None and i >= 5
        assert d.faults & Fault.ROBOT_ERROR
        assert "controller_torque_discontinuity" in d.last_error
        d.recover()
        assert d.state == DeviceState.RUNNING
    finally:
        d.close()


def test_nonfinite_command_stops_the_motion(dev):
    cycles(dev, 10)
    dev.read()
    dev.write(np.array([0, 0, np.nan, 0, 0, 0, 0]))
    assert dev.faults == Fault.NONFINITE_COMMAND and dev.state == DeviceState.FAULT
    r = dev.read()
    assert np.all(np.isfinite(r.q))
    assert dev.robot_state.robot_mode.name in ("Idle", "Move")  # handed back, no reflex
    dev.recover()
    assert cycles(dev, 100) is None


def test_a_stalled_loop_is_a_fault(dev):
    """A 0.3 s pause between read and write: ≥ 20 lost cycles, which the FCI (franka-sim with
    constraints enforced) reports as communication_constraints_violation."""
    cycles(dev, 20)
    dev.read()
    time.sleep(0.3)
    dev.write(np.zeros(7))
    cycles(dev, 50)
    assert dev.faults & Fault.LATE_CYCLE, (dev.faults, dev.last_error)
    assert dev.state == DeviceState.FAULT
    # asleep, off the CPU: the wait was the host's by robot_timing's rule
    assert dev.longest_wait >= 0.3 and dev.longest_wait_cpu < 0.1, dev.wait_report
    assert dev.longest_wait_thread_cpu <= dev.longest_wait_cpu + 1e-3, dev.wait_report
    assert host_stall(wait_info(dev)) is not None
    dev.recover()
    assert cycles(dev, 100) is None


def wait_info(d) -> dict:
    """What a session's fault record holds of the device's wait (DeviceFaulted.info)."""
    return {
        "error": d.last_error,
        "longest_wait_ms": d.longest_wait * 1e3,
        "longest_wait_cpu_ms": d.longest_wait_cpu * 1e3,
        "late_cycles": d.late_cycles,
    }


def test_a_busy_stall_is_the_process_not_the_host(dev):
    """0.1 s of work between read and write (a garbage collection, a slow computation): lost
    commands as in a sleep, but on the CPU, so the tests' retry rule (robot_timing) does not
    excuse it."""
    cycles(dev, 20)
    dev.read()
    t = time.perf_counter()
    while time.perf_counter() - t < 0.1:
        pass
    dev.write(np.zeros(7))
    cycles(dev, 50)
    assert dev.faults & Fault.LATE_CYCLE, (dev.faults, dev.last_error)
    assert "communication_constraints_violation" in dev.last_error
    assert dev.longest_wait >= 0.1 and dev.longest_wait_cpu >= 0.08, dev.wait_report
    assert dev.longest_wait_thread_cpu >= 0.08, dev.wait_report  # the driving thread's work
    assert host_stall(wait_info(dev)) is None


def test_late_cycle_is_caught_when_the_robot_does_not_enforce(franka_sim):
    """franka-sim with communication constraints off holds the missed torque and carries on;
    the device's own check (a gap > late_limit in the robot's clock) still stops the motion."""
    franka_sim.stop()  # the FCI port is one robot's; the next test's fixture restarts it
    with FrankaSim(enforce_comm_constraints=False) as lax:
        d = open_device(lax.url, late_limit=0.02, **lax.device_options())
        d.reset()
        try:
            assert cycles(d, 20) is None
            d.read()
            time.sleep(0.3)
            d.write(np.zeros(7))
            cycles(d, 5)
            assert d.faults == Fault.LATE_CYCLE, (d.faults, d.last_error)
            assert d.period > 0.02 and "gap" in d.last_error
            assert d.state == DeviceState.FAULT
            d.recover()
            assert cycles(d, 50) is None
        finally:
            d.close()


def test_simulated_hand_moves_the_arm_through_the_robot(sim):
    def attempt(k):
        d = open_device(sim.url, **sim.device_options())
        d.connect()
        p0 = np.asarray(d.info()["O_T_EE"][12:15]) + FLANGE_OFFSET * np.array([0.0, 0.0, -1.0])
        target = p0 + np.array([0.0, 0.05, 0.0])
        hand = SimulatedHand(target, stiffness=300.0, damping=30.0)
        d.wrench_source = hand
        d.reset()
        try:
            r = d.read()
            assert np.linalg.norm(hand.x - target) == pytest.approx(0.05, abs=1e-3)
            # the sensor reading is what the flange exerts on the handle: −F_h in the flange frame
            assert np.allclose(r.pose[:3, :3] @ r.wrench[:3], -hand.applied_force, atol=1e-9)
            t0 = r.t
            while r.t - t0 < 3.0 and d.state == DeviceState.RUNNING:
                d.write(np.zeros(7))
                r = d.read()
            result = (d.state, d.last_error, float(np.linalg.norm(hand.x - target)))
            info = None if d.state == DeviceState.RUNNING else wait_info(d)
            return result, info
        finally:
            d.close()

    state, error, distance = without_host_stalls(sim, attempt)
    assert state == DeviceState.RUNNING, error
    assert distance < 0.01


def test_a_simulated_hand_at_the_grip_adds_its_force_and_moment(sim):
    """A hand's force at a grip point 0.1 m beyond the flange enters the command as J_gᵀ F,
    J_g the grip point's Jacobian (by finite differences of rehabctl's Panda kinematics here):
    the force at the flange and its moment about it. Filter and rate limiter off, so the sent
    torque is that and nothing else."""
    from rehabctl.robots import panda

    d = open_device(sim.url, limit_rate=False, cutoff_frequency=1000.0, **sim.device_options())
    d.connect()
    offset = np.array([0.0, 0.0, 0.1])
    p0 = np.asarray(d.info()["O_T_EE"][12:15]) + FLANGE_OFFSET * np.array([0.0, 0.0, -1.0])
    hand = SimulatedHand(p0 + np.array([0.03, -0.04, 0.12]), grip_offset=offset, max_force=100)
    d.wrench_source = hand
    d.reset()
    try:
        r = d.read()
        d.write(np.zeros(7))
        F, q = hand.applied_force.copy(), r.q.copy()
        assert np.linalg.norm(F) > 5.0
        fk = panda().fk("flange")

        def grip(q):
            p, R = (np.array(a) for a in fk(q)[:2])
            return p.ravel() + R @ offset

        J = np.zeros((3, 7))
        for i in range(7):
            e = np.zeros(7)
            e[i] = 1e-6
            J[:, i] = (grip(q + e) - grip(q - e)) / 2e-6
        np.testing.assert_allclose(d.sent_torque, J.T @ F, rtol=0, atol=1e-6)
        assert np.linalg.norm(d._jac[:3].T @ F - J.T @ F) > 0.1  # the moment matters here
    finally:
        d.close()


def test_stopped_simulator_is_a_timeout(dev, sim):
    cycles(dev, 20)
    os.kill(sim.process.pid, signal.SIGSTOP)
    try:
        i = cycles(dev, 5000)
    finally:
        os.kill(sim.process.pid, signal.SIGCONT)
    assert i is not None
    assert dev.faults & Fault.CONNECTION_LOST and dev.faults & Fault.TIMEOUT
    assert dev.state == DeviceState.FAULT


def test_killed_simulator_is_a_fault(dev, sim):
    cycles(dev, 20)
    sim.kill()
    i = cycles(dev, 5000)
    assert i is not None
    assert dev.faults & Fault.CONNECTION_LOST, dev.last_error
    dev.write(np.zeros(7))  # ignored
    r = dev.read()  # no robot: one cycle's wait, the last state, still FAULT
    assert dev.state == DeviceState.FAULT and np.all(np.isfinite(r.q))
    with pytest.raises(Exception, match=r"franka://127\.0\.0\.1"):
        dev.recover()  # nothing to recover to: the robot is gone


def test_franka_device_rejects_bad_options():
    with pytest.raises(ValueError, match="host"):
        FrankaDevice("")
    with pytest.raises(ValueError, match="late_limit"):
        FrankaDevice("h", late_limit=0.0)
    with pytest.raises(ValueError, match="wrench"):
        FrankaDevice("h", wrench=object())
    with pytest.raises(ValueError, match="priority"):
        FrankaDevice("h", priority=0)


def test_the_driving_thread_is_real_time_for_the_session_only(sim):
    """From reset to close the thread that drives the robot runs SCHED_FIFO 50 (the CI runs as
    root: permitted) and Python's cyclic collector is off (no collection pause in a cycle);
    close gives back the caller's scheduling and collector, so nothing started afterwards
    (a browser, a database) inherits a real-time priority and garbage is collected again."""
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    assert before[0] == os.SCHED_OTHER
    assert gc.isenabled()
    d = open_device(sim.url, **sim.device_options())
    try:
        d.reset()
        assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == (
            os.SCHED_FIFO,
            50,
        )
        assert not gc.isenabled()
        assert cycles(d, 50) is None
    finally:
        d.close()
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    assert gc.isenabled()


def test_a_caller_that_disabled_the_collector_keeps_it_disabled(sim):
    """The live loop's process runs with the collector off: the device leaves it off."""
    gc.disable()
    d = open_device(sim.url, **sim.device_options())
    try:
        d.reset()
        assert cycles(d, 20) is None
        d.close()
        assert not gc.isenabled()
    finally:
        d.close()
        gc.enable()


def test_a_torque_discontinuity_is_the_hosts_only_after_a_skipped_cycle():
    """robot_timing's rule: rehabctl limits the rate against the state's tau_J_d as libfranka
    does, so a discontinuity with every state read 1 ms apart is rehabctl's (it fails the
    test); after a skipped cycle the robot's record of the commands and the states were out of
    step, and it is not."""
    err = 'libfranka: Move command aborted: motion aborted by reflex! ["controller_torque_discontinuity"]'
    assert host_stall({"error": err, "late_cycles": 0}) is None
    assert host_stall({"error": err}) is None
    assert "skipped 2 cycle" in host_stall({"error": err, "late_cycles": 2})
    assert host_stall({"error": "joint_velocity_violation", "late_cycles": 5}) is None
