"""The live cycle without a browser (rehabctl.live.controller): modes, switching, safety."""

import mujoco
import numpy as np
import pytest

from rehabctl.devices import Device, MujocoDevice, make_device
from rehabctl.errors import ParameterError
from rehabctl.live.controller import LiveController, LiveMode, check_parameter
from rehabctl.live.cycle import apply_command
from rehabctl.robots import panda
from rehabctl.safety import EventKind, Mode


@pytest.fixture(scope="module")
def lc():
    return LiveController(make_device("point"))


def run(lc, steps, record=None):
    modes = []
    for _ in range(steps):
        lc.tick()
        modes.append(int(lc.safety_mode))
    return modes


def restart_free(lc):
    lc.reset()
    run(lc, 1)
    assert lc.safety_mode == Mode.RUN and lc.mode == LiveMode.FREE


def test_free_mode_follows_the_hand(lc):
    restart_free(lc)
    x0 = lc.device.grip[0].copy()
    lc.setpoint[:] = x0 + np.array([0.0, 0.05, 0.0])
    run(lc, 3000)
    # γ = 0 (u = τ): the virtual mass–damper moves until the coupling force vanishes; after
    # 3 s the handle is within 5 mm of the set-point (time constant m/b ≈ 0.7 s at the end)
    assert np.linalg.norm(lc.device.grip[0] - lc.setpoint) < 5e-3
    assert lc.gamma_applied == 0.0


def test_mode_switch_goes_through_a_controlled_stop(lc):
    restart_free(lc)
    lc.setpoint[:] = lc.device.grip[0] + np.array([0.0, 0.05, 0.0])
    run(lc, 300)  # moving
    lc.request_mode("vcac", "ellipse")
    modes = run(lc, 1500)
    stop_cycles = lc.safety_config.stop_cycles
    first_stopped = modes.index(int(Mode.STOPPED))
    assert modes[0] == int(Mode.STOPPING)
    assert first_stopped <= stop_cycles  # the filter's own bound
    restarted = first_stopped + modes[first_stopped:].index(int(Mode.RUN))
    assert restarted - first_stopped <= 3  # reset honoured at rest (acceleration back to 0)
    assert lc.mode == LiveMode.VCAC and lc.constraint == "ellipse"
    assert all(m == int(Mode.RUN) for m in modes[restarted:])


def test_vcac_keeps_the_handle_on_the_ellipse_while_the_hand_pulls_off_it(lc):
    restart_free(lc)
    lc.request_mode("vcac", "ellipse")
    run(lc, 800)
    lc.set_parameter("gamma", 1.0)
    x0 = lc.device.grip[0].copy()
    lc.setpoint[:] = x0 + np.array([0.0, 0.15, 0.0])  # straight along y: off the ellipse
    devs = []
    for _ in range(3000):
        lc.tick()
        devs.append(lc.metrics[0])
    x = lc.device.grip[0]
    assert x[1] - x0[1] > 0.05  # slid along the ellipse ...
    assert x[0] - x0[0] > 0.005  # ... following its curve
    # on Ω to within the tracking error of the handle, |F| / K_t ≤ 60 N / 3000 N/m = 2 cm
    assert max(devs) < 0.02
    a, b = lc.cfg.ellipse_axes
    c = lc.center
    h = ((lc.command[0][0] - c[0]) / a) ** 2 + ((lc.command[0][1] - c[1]) / b) ** 2 - 1
    assert abs(h) < 1e-3  # the admittance command itself is on Ω


def test_gamma_zero_in_vcac_mode_is_free_motion(lc):
    restart_free(lc)
    lc.request_mode("vcac", "circle")
    run(lc, 800)
    lc.set_parameter("gamma", 0.0)
    x0 = lc.device.grip[0].copy()
    lc.setpoint[:] = x0 + np.array([-0.05, 0.0, 0.0])  # straight out of the circle
    run(lc, 3000)
    assert np.linalg.norm(lc.device.grip[0] - lc.setpoint) < 5e-3
    lc.set_parameter("gamma", 1.0)


def test_bad_parameters_are_rejected_and_change_nothing(lc):
    before = dict(lc.values)
    for name, value in (("gamma", np.nan), ("gamma", 1.5), ("chi", -1), ("delta", "x")):
        with pytest.raises(ParameterError, match=name):
            lc.set_parameter(name, value)
    with pytest.raises(ParameterError, match="unknown parameter"):
        check_parameter("gain", 1.0)
    with pytest.raises(ParameterError, match="'mode'"):
        lc.request_mode("teleport")
    with pytest.raises(ParameterError, match="'constraint'"):
        lc.request_mode("vcac", "torus")
    assert lc.values == before
    assert lc._pending is None


def test_stop_brakes_to_rest_within_the_bound_and_freezes_the_command(lc):
    restart_free(lc)
    lc.setpoint[:] = lc.device.grip[0] + np.array([0.0, 0.1, 0.0])
    run(lc, 400)
    assert np.linalg.norm(lc.command[1]) > 0.05  # moving
    lc.stop()
    modes = run(lc, lc.safety_config.stop_cycles + 1)
    assert modes[-1] == int(Mode.STOPPED)
    assert 0 < lc.last_stop_cycles <= lc.safety_config.stop_cycles + 1
    x = lc.command[0].copy()
    run(lc, 200)
    np.testing.assert_array_equal(lc.command[0], x)
    assert np.all(lc.command[1] == 0.0)
    lc.start()
    modes = run(lc, 5)
    assert modes[-1] == int(Mode.RUN)


def test_watchdog_stops(lc):
    restart_free(lc)
    lc.trip_watchdog()
    modes = run(lc, lc.safety_config.stop_cycles + 1)
    assert modes[-1] == int(Mode.STOPPED)
    assert lc.filter.events.count(EventKind.STOP_TRIGGERED) == 1
    lc.start()
    assert run(lc, 5)[-1] == int(Mode.RUN)


def test_exercise_with_the_simulated_patient_advances_the_proxy(lc):
    from rehabctl.sim.patient import PatientModel

    restart_free(lc)
    lc.request_mode("exercise")
    run(lc, 800)
    assert lc.mode == LiveMode.EXERCISE and lc.safety_mode == Mode.RUN
    path = lc.path
    s0 = path.closest_arc_length(lc.device.grip[0])
    plan = PatientModel().plan(path, s0, 6.0, lc.dt, seed=0)
    lc.set_hand("patient", plan.drive)
    s = []
    dev = []
    for _ in range(6000):
        lc.tick()
        s.append(lc.proxy[0])
        dev.append(lc.metrics[0])
    ds = np.diff(np.unwrap(np.array(s), period=path.length))
    travelled = float(np.sum(ds))
    # the patient's intent runs at 0.1 m/s after a 1 s ramp: 0.55 m in 6 s; the proxy is
    # pushed along by the measured force and lags behind it; more than 0.25 m means it follows
    assert travelled > 0.25, travelled
    # the band keeps the handle near the path: deviation below the channel radius δ plus the
    # barrier's own give at its saturation force (F_max/χ = 50/500 = 0.1 m is the loosest)
    assert np.max(dev[1000:]) < lc.values["delta"] + 0.1
    assert lc.safety_mode == Mode.RUN
    lc.set_hand("mouse")
    with pytest.raises(ParameterError, match="drive"):
        lc.set_hand("patient", np.full((10, 3), np.nan))


def test_the_simulated_hand_as_a_wrench_source_is_what_sense_reads_back():
    """On a robot the hand is a wrench source computed from the measured flange pose; the
    controller's ``sense`` (its own model, handle weight compensated) must recover the hand's
    force exactly and no torque, and the grip point must be the model's grip site."""
    from rehabctl.control.impedance import CartesianImpedance
    from rehabctl.live.environment import Hand, HandWrench
    from rehabctl.robots import panda

    robot = panda()
    imp = CartesianImpedance.from_robot(robot)
    m = robot.model
    mass = float(m.body_subtreemass[m.body(robot.handle_body).id])
    hand = Hand()
    src = HandWrench(hand, robot, mass)
    q = np.asarray(robot.home) + np.array([0.2, -0.1, 0.15, 0.1, -0.2, 0.1, 0.3])
    p, R = (np.array(v) for v in robot.fk("flange")(q)[:2])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = R, p.ravel()
    x_grip = np.array(robot.fk()(q)[0]).ravel()
    hand.setpoint[:] = x_grip + np.array([0.03, -0.02, 0.01])
    w = src.update(0.0, pose, np.zeros(6)).copy()
    np.testing.assert_allclose(src.x, x_grip, atol=1e-12)
    sensed = imp.sense(q, np.zeros(7), w)
    assert np.linalg.norm(hand.force) > 5.0  # 300 N/m × 3.7 cm
    np.testing.assert_allclose(sensed.force, hand.force, atol=1e-9)
    np.testing.assert_allclose(sensed.torque, 0.0, atol=1e-9)
    np.testing.assert_allclose(sensed.x, x_grip, atol=1e-12)


def test_a_sim_device_is_seen_through_the_seam_only(lc):
    """The controller's device is the hand port over the simulator (reads, writes, faults);
    its grip estimate from q equals the simulator's ground truth."""
    from rehabctl.devices import Device
    from rehabctl.live.environment import HandPort

    assert isinstance(lc.device, HandPort) and isinstance(lc.device, Device)
    restart_free(lc)
    run(lc, 10)
    np.testing.assert_allclose(lc.x_sensed, lc.device.grip[0], atol=1e-9)


def test_a_patient_waits_while_the_robot_is_stopped(lc):
    """The patient's drive advances only while the robot runs: stopped, the hand holds the
    drive it has reached instead of walking on along its plan against a held handle (on
    franka-sim the walk built up 50 N before Start, and the arm then jumped)."""
    from rehabctl.sim.patient import PatientModel

    restart_free(lc)
    k_h = PatientModel().stiffness
    drive = np.tile(k_h * lc.device.grip[0], (20_000, 1))  # holds the hand where it is
    lc.set_hand("patient", drive)
    run(lc, 200)
    assert lc.hand_model.drive_index >= 199
    lc.stop()
    run(lc, lc.safety_config.stop_cycles + 20)
    assert lc.safety_mode == Mode.STOPPED
    held = lc.hand_model.drive_index
    run(lc, 500)
    assert lc.hand_model.drive_index == held
    lc.start()
    run(lc, 300)
    assert lc.safety_mode == Mode.RUN and lc.hand_model.drive_index > held + 200
    lc.set_hand("mouse")


def test_the_loop_takes_no_set_point_before_the_ui_wrote_one(lc):
    """The set-point block the UI has not written yet (id 0, zeros) is no set-point: taken as
    one, the mouse coupling pulled the handle towards the origin with its 60 N maximum in the
    first cycles of a robot's session."""
    from rehabctl.live.cycle import Cycle
    from rehabctl.live.layouts import SETPOINT

    class Block:
        def __init__(self):
            self.buf = np.zeros(SETPOINT.size)

        def read(self, out):
            out[:] = self.buf
            return out

    restart_free(lc)
    block = Block()
    cycle = Cycle(lc, None, block, None, np.zeros(8), None, 1.0)
    before = lc.setpoint.copy()
    cycle._inputs(0.0)
    assert np.array_equal(lc.setpoint, before)
    block.buf[SETPOINT["id"]] = 1.0  # the UI's first set-point
    block.buf[SETPOINT["x"]] = before + 0.01
    cycle._inputs(0.0)
    assert np.allclose(lc.setpoint, before + 0.01)
    restart_free(lc)


@pytest.mark.parametrize("dt", [1e-3, 2.5e-3])
def test_a_change_of_hand_takes_hold_over_grab_s_of_the_devices_time(dt):
    """The switch from the mouse's force to the patient's blends linearly over GRAB_S seconds of
    the device's time, whatever its cycle: half-way at GRAB_S / 2, the new hand's alone after."""
    from rehabctl.live.environment import GRAB_S, Hand

    hand = Hand()
    x, xd = np.zeros(3), np.zeros(3)
    hand.setpoint[:] = [0.01, 0.0, 0.0]
    f_mouse = hand.update(x, xd, 0.0).copy()
    assert f_mouse[0] > 0.0
    drive = np.tile([0.0, 5.0, 0.0], (2000, 1))
    hand.set("patient", drive)
    t0 = 1.0
    seen = {}
    for k in range(round(1.2 * GRAB_S / dt)):
        t = t0 + k * dt
        seen[round((t - t0) / GRAB_S, 6)] = hand.update(x, xd, t).copy()
    f_patient = seen[max(seen)]
    assert np.allclose(seen[0.0], f_mouse)  # the first cycle after the switch: the old force
    assert np.allclose(seen[0.5], 0.5 * f_mouse + 0.5 * f_patient)
    assert np.allclose(seen[1.0], f_patient) and f_patient[1] > 0.0 and f_patient[0] == 0.0


class CompensatedArm(Device):
    """A robot as the controller sees a Franka (name ``franka``: it sends torques without
    g(q)): a simulated Panda that adds g(q) to every command itself (the handle's weight
    included, which its F/T sensor still measures, as a robot with its load configured does).
    Like a robot, it starts again where it stands (only the first reset puts it at home), and
    it is not a :class:`~rehabctl.devices.SimulatedDevice`: the controller treats it as a
    robot. Its joints carry 0.1 kg·m² of rotor inertia (armature), as the MuJoCo FR3 model
    franka-sim simulates does: without it the wrist's inertia is so small that the 1 kHz joint
    hold of a move (D = 15 N·m·s/rad on joint 7, libfranka's example gains) is unstable."""

    name = "franka"

    def __init__(self) -> None:
        robot = panda()
        robot.model.dof_armature[:] = 0.1
        self.arm = MujocoDevice(robot)
        self.n, self.dt = self.arm.n, self.arm.dt
        self._model = self.arm.sim.model
        self._data = mujoco.MjData(self._model)  # g(q): the bias forces at rest
        self._bias = np.zeros(self._model.nv)
        self._dofs = self.arm.robot.dof_ids
        self._started = False

    def reset(self, q0=None) -> None:
        self.arm.reset(self.arm.sim.q.copy() if self._started and q0 is None else q0)
        self._started = True

    def read(self):
        return self.arm.read()

    def write(self, tau) -> None:
        m, d = self._model, self._data
        d.qpos[:] = self.arm.sim.data.qpos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_rne(m, d, 0, self._bias)  # q̇ = 0 in this data: gravity only
        self.arm.write(np.asarray(tau) + self._bias[self._dofs])

    @property
    def state(self):
        return self.arm.state

    @property
    def faults(self):
        return self.arm.faults

    @property
    def torque_limits(self):
        return self.arm.torque_limits


def test_the_move_to_the_exercise_start_reports_its_own_metrics():
    """On a robot a switch to the exercise moves the arm to the path's start first. Every
    cycle of that move says how far it still has to go (the grip point's distance from the
    start; the hand's force split along the path's tangent there), not the previous mode's
    deviation from its constraint: the move's last cycle is already in the exercise mode and
    running, and its stale value was once on the page and in the records (CI saw 58 mm
    against the 7.5 mm the move ends within)."""
    lc = LiveController(CompensatedArm())
    assert lc.on_robot
    run(lc, 200)
    assert lc.safety_mode == Mode.RUN and lc.mode == LiveMode.FREE
    lc.request_path(lc.path)
    rows = []
    for _ in range(20000):
        lc.tick()
        if lc.approach is not None or rows:
            rows.append(
                (lc.x_sensed.copy(), lc.metrics.copy(), lc.approach is None, lc.f_sensed.copy())
            )
        if rows and rows[-1][2]:
            break
    assert rows and rows[-1][2], "the move did not end"
    start, tangent = lc.path.position(lc.proxy[0]), lc.path.tangent(lc.proxy[0])
    tangent /= np.linalg.norm(tangent)
    for x, metrics, _, f in rows:
        assert metrics[0] == pytest.approx(np.linalg.norm(x - start), abs=1e-12)
        f_t = f @ tangent
        assert metrics[2] == pytest.approx(abs(f_t), abs=1e-12)
        assert metrics[1] == pytest.approx(np.linalg.norm(f - f_t * tangent), abs=1e-9)
    distance0, distance_end = rows[0][1][0], rows[-1][1][0]
    delta = lc.values["delta"]
    assert distance0 > 0.05  # a move long enough that a stale value cannot pass for it
    assert distance_end < 0.25 * delta, distance_end  # the move ended on the path
    assert lc.mode == LiveMode.EXERCISE and lc.safety_mode == Mode.RUN
    lc.tick()  # the fixture's first cycle: its deviation from the path, from the start
    assert lc.metrics[0] < 0.25 * delta


def test_an_exercise_out_of_reach_is_refused_and_the_loop_says_why():
    """On a robot the loop checks at the switch, at rest, that the arm reaches the path's
    start: a path 1 m further out is refused, the robot stays in free mode and runs again,
    the refusal count grows (the page watches it in the snapshot) and ``("refused",)`` gives
    the reason."""
    lc = LiveController(CompensatedArm())
    run(lc, 200)
    lc.request_path(lc.path.transformed(translation=(1.0, 0.0, 0.0)))
    run(lc, 300)
    assert lc.refusals == 1 and lc.refused.startswith("the path's start is out of the arm's reach")
    assert lc.mode == LiveMode.FREE and lc.approach is None and lc.safety_mode == Mode.RUN
    assert apply_command(lc, ("refused",)) == ("ok", "refused", lc.refused)
