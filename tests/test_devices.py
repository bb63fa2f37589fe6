"""The device seam (rehabctl.devices): readings, commands, faults, the point robot."""

import numpy as np
import pytest

from rehabctl.devices import DeviceState, Fault, MujocoDevice, make_device, point_robot
from rehabctl.errors import ParameterError


@pytest.fixture(scope="module")
def point():
    return MujocoDevice(point_robot())


def test_reading_has_increasing_sample_ids_and_time(point):
    point.reset()
    r = point.read()
    ids, ts = [r.sample_id], [r.t]
    point.write(np.zeros(3))
    for _ in range(5):
        r = point.read()
        ids.append(r.sample_id)
        ts.append(r.t)
        point.write(np.zeros(3))
    assert ids == list(range(1, 7))
    np.testing.assert_allclose(np.diff(ts), point.dt, rtol=1e-9)


def test_point_robot_holds_with_gravity_torque_and_senses_the_handle_weight(point):
    point.reset()
    for _ in range(200):
        r = point.read()
        point.write(np.array([0.0, 0.0, 9.81 * 2.2]))  # carriage 2 kg + handle 0.2 kg
    x, xd = point.grip
    np.testing.assert_allclose(x, [0.5, 0.0, 0.35], atol=1e-6)  # the origin (q = 0)
    assert np.linalg.norm(xd) < 1e-6
    # the sensor carries the 0.2 kg handle: F_s = −m g in the (unrotated) sensor frame
    np.testing.assert_allclose(r.wrench[:3], [0.0, 0.0, 0.2 * 9.81], atol=1e-6)


def test_hand_force_is_measured_by_the_sensor(point):
    point.reset()
    f = np.array([5.0, -3.0, 2.0])
    for _ in range(300):
        point.read()
        point.apply_hand_force(f)
        point.write(np.array([0.0, 0.0, 9.81 * 2.2]) - f)  # hold: cancel the push
    r = point.read()
    # static equilibrium: R_sᵀ F_s = −f − m_h g with g = (0, 0, −9.81) (robots.models), R_s = I
    np.testing.assert_allclose(-r.wrench[:3] + np.array([0, 0, 0.2 * 9.81]), f, atol=1e-3)


def test_nonfinite_command_latches_a_fault_and_brakes(point):
    point.reset()
    point.read()
    point.write(np.array([np.nan, 0.0, 0.0]))
    assert point.state == DeviceState.FAULT and point.faults & Fault.NONFINITE_COMMAND
    x0 = point.grip[0].copy()
    for _ in range(100):
        point.read()
        point.write(np.zeros(3))
    assert np.linalg.norm(point.grip[0] - x0) < 1e-9  # brakes hold
    point.reset()
    assert point.state == DeviceState.RUNNING and point.faults == Fault.NONE


def test_torques_are_clipped_to_the_limits(point):
    point.reset()
    point.read()
    point.write(np.array([1e6, 0.0, 0.0]))
    assert point.clipped_cycles == 1
    assert point.state == DeviceState.RUNNING


def test_read_before_reset_and_unknown_robot_are_errors():
    d = MujocoDevice(point_robot())
    with pytest.raises(ParameterError, match="reset"):
        d.read()
    with pytest.raises(ParameterError, match="'robot'"):
        make_device("kuka")


@pytest.mark.parametrize("name,n", [("panda", 7), ("ur10", 6)])
def test_arms_behind_the_seam(name, n):
    d = make_device(name)
    d.reset()
    r = d.read()
    assert r.q.shape == (n,) and r.wrench.shape == (6,)
    poses = d.body_poses(np.zeros((len(d.display_bodies), 7)))
    assert np.all(np.isfinite(poses)) and np.allclose(np.linalg.norm(poses[:, 3:], axis=1), 1)


def test_reading_pose_is_the_sensor_frame_at_the_readings_q():
    """The pose of a reading is the F/T sensor frame's at that reading's q (and the grip the
    ground truth of the same state), also after steps that moved the arm — not the state
    before the last step."""
    import mujoco

    from rehabctl.robots import ur10

    d = MujocoDevice(ur10())
    d.reset()
    r = d.read()
    buf = r.pose
    for _ in range(50):  # a torque that moves the arm: q changes every step
        d.apply_hand_force(np.array([20.0, -10.0, 5.0]))
        d.write(np.full(6, 5.0))
        r = d.read()
    assert r.pose is buf  # the device's own buffer, refilled
    m = d.robot.model
    ref = mujoco.MjData(m)
    ref.qpos[d.robot.qpos_ids] = r.q
    mujoco.mj_kinematics(m, ref)
    s = m.site(d.robot.sensor_site).id
    assert np.linalg.norm(r.dq) > 1e-2  # the arm is moving
    np.testing.assert_allclose(r.pose[:3, :3], ref.site_xmat[s].reshape(3, 3), rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.pose[:3, 3], ref.site_xpos[s], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r.pose[3], [0.0, 0.0, 0.0, 1.0])
    grip = ref.site_xpos[m.site(d.robot.ee_site).id]
    np.testing.assert_allclose(d.grip[0], grip, rtol=0, atol=1e-12)


def test_move_to_refuses_a_device_that_is_not_running_and_a_bad_target():
    from rehabctl.devices.motion import move_to

    dev = make_device("panda")
    with pytest.raises(ParameterError, match="running"):
        move_to(dev, np.zeros(dev.n))
    dev.reset()
    with pytest.raises(ParameterError, match="q_target"):
        move_to(dev, np.zeros(3))
    with pytest.raises(ParameterError, match="q_target"):
        move_to(dev, np.full(dev.n, np.nan))
    with pytest.raises(ParameterError, match="speed"):
        move_to(dev, np.zeros(dev.n), speed=0.0)
    dev.close()


def test_joint_move_reaches_the_target_at_the_set_speed_and_then_rests():
    """JointMove on seven decoupled joints of 1 kg·m² (q̈ = τ, no gravity: as a robot that
    compensates it), 1 ms cycles: the reference's peak speed is the set speed (a quintic's
    1.875 Δq / T) and the arm's stays within 3 % of it; it ends at rest within 1e-3 rad of the
    target, and ``done`` comes only after the rest."""
    from types import SimpleNamespace

    from rehabctl.devices.motion import JointMove

    q0 = np.array([0.0, -0.3, 0.1, -2.0, 0.0, 1.6, 0.8])
    q1 = q0 + np.array([0.6, -0.2, 0.0, 0.4, -0.3, 0.1, 0.0])
    mv = JointMove(q1, speed=0.3, rest=0.5)
    r = SimpleNamespace(t=10.0, q=q0.copy(), dq=np.zeros(7))
    peak, k, dt = 0.0, 0, 1e-3
    while not mv.done:
        tau = mv.torque(r)
        r.dq += tau * dt  # semi-implicit Euler of q̈ = τ
        r.q += r.dq * dt
        r.t += dt
        peak = max(peak, float(np.max(np.abs(r.dq))))
        k += 1
    T = 1.875 * 0.6 / 0.3
    assert mv.duration == pytest.approx(T)
    assert k == pytest.approx((T + 0.5) / dt, abs=2)
    assert peak <= 0.3 * 1.03  # the set speed, tracked
    np.testing.assert_allclose(r.q, q1, atol=1e-3)  # at the target at the end
    assert np.max(np.abs(r.dq)) < 0.01  # and at rest
    with pytest.raises(ParameterError, match="q_target"):
        JointMove([0.0, np.inf])
    with pytest.raises(ParameterError, match="speed"):
        JointMove(q1, speed=-1.0)


def test_the_exoskeleton_is_a_device_whose_reading_carries_the_fused_cuff_torques():
    """ExoDevice (the vcac-bimanual exoskeleton): a Device; read() gives q, q̇ and tau_ext, the
    cuffs' fused joint torques, which at rest under the holding torques are the sensor noise
    and the cuff dynamics only (< 0.5 N·m RMS, as the reproduction's bound), and follow a
    hand's wrench: 10 N down at the right hand gives Jᵀ F on the right arm's joints."""
    from rehabctl.devices import Device, DeviceState
    from rehabctl.devices.exo import ExoDevice
    from rehabctl.robots.models import human_arms
    from rehabctl.sim.exo import ExoGains, JointTracker

    robot = human_arms(visual=False)
    dev = ExoDevice(robot, ExoGains(), seed=3)
    assert isinstance(dev, Device) and dev.state == DeviceState.IDLE
    dev.write(np.ones(dev.n))  # ignored before reset
    dev.reset()
    r = dev.read()
    assert r.t == 0.0 and r.q.shape == r.dq.shape == r.tau_ext.shape == (dev.n,)
    assert np.sqrt(np.mean(r.tau_ext**2)) < 0.5
    tracker = JointTracker(dev.robot, dev.gains, dev.dt)
    hold = r.q.copy()
    push = np.array([0.0, 0.0, -10.0, 0.0, 0.0, 0.0])
    taus = []
    for _ in range(200):
        dev.apply_hand_wrenches(push, np.zeros(6))
        dev.write(tracker.torque(hold, np.zeros(dev.n), r.q, r.dq))
        r = dev.read()
        taus.append(r.tau_ext.copy())
    assert r.t == pytest.approx(200 * dev.dt) and dev.state == DeviceState.RUNNING
    right = np.mean(taus[-50:], axis=0)[: dev.n // 2]
    assert np.linalg.norm(right) > 1.0  # the push is sensed on the right arm
