"""The torque safety layer (rehabctl.safety.torque) and paper 002's controller behind it.

Exact pass-through is tested with ``array_equal`` (the guard and the limiter select the input
itself when no limit binds); the limits to 1e-12 relative (one rounding of τ⁻ ± τ̇Δt).
"""

from __future__ import annotations

import numpy as np
import pytest

from rehabctl.bench.soak import make_target
from rehabctl.errors import ParameterError
from rehabctl.safety import EventKind, Mode, StopReason, TorqueSafetyFilter, fuzz, presets
from rehabctl.safety.torque import FRANKA_TORQUE_LIMITS, FRANKA_TORQUE_RATE

CFG = presets.panda_torque()
Q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
TAU_MAX = np.array(FRANKA_TORQUE_LIMITS)
STEP = FRANKA_TORQUE_RATE * 1e-3


@pytest.fixture(scope="module")
def filt():
    return TorqueSafetyFilter(CFG)


Z6, Z7 = np.zeros(6), np.zeros(7)


def cycle(f, k, tau_p, wrench=Z6, q=Q0, dq=Z7, bias=Z7, **kw):
    w, qg, dqg = f.guard(wrench, k, q, dq, **kw)
    out = (w.copy(), qg.copy(), dqg.copy(), f.running)
    return out, f.limit(tau_p if out[3] else np.zeros(7), bias)


def test_franka_limits_are_the_published_ones():
    """libfranka rate_limiting.h: kMaxTorqueRate = 1000 − 1e-3 N·m/s; datasheet torques."""
    assert FRANKA_TORQUE_RATE == pytest.approx(1000.0 - 1e-3)
    np.testing.assert_array_equal(CFG.torque_limit, [87, 87, 87, 87, 12, 12, 12])
    assert CFG.stop_cycles == int(np.ceil(2 * 87 / STEP))  # 2τ_max/(τ̇Δt) cycles, 175


def test_valid_inputs_pass_unchanged(filt, rng):
    filt.reset(Q0, np.zeros(7))
    tau = np.zeros(7)
    for k in range(200):
        wrench = rng.uniform(-20, 20, 6) * 0.05 * (k + 1) / 200  # slow, within the rated force
        q, dq = Q0 + rng.uniform(-0.1, 0.1, 7), rng.uniform(-0.5, 0.5, 7)
        tau_p = tau + rng.uniform(-0.9, 0.9, 7) * STEP
        (w, qg, dqg, run), tau = cycle(filt, k + 1, tau_p, wrench, q, dq)
        assert run
        np.testing.assert_array_equal(w, wrench)
        np.testing.assert_array_equal(qg, q)
        np.testing.assert_array_equal(dqg, dq)
        np.testing.assert_array_equal(tau, tau_p)
    assert filt.events.total == 0


def test_rate_and_torque_limits_and_events(filt):
    filt.reset(Q0, np.zeros(7))
    tau_p = 10.0 * TAU_MAX  # far beyond: ramps at τ̇Δt, then stops at τ_max
    prev = np.zeros(7)
    for k in range(400):
        _, tau = cycle(filt, k + 1, tau_p)
        assert np.all(np.abs(tau - prev) <= STEP * (1 + 1e-12))
        assert np.all(np.abs(tau) <= TAU_MAX)
        prev = tau
    np.testing.assert_array_equal(prev, TAU_MAX)  # the limit, exactly
    assert filt.events.cycles(EventKind.TORQUE_RATE_LIMITED) >= 87 / STEP - 1
    assert filt.events.cycles(EventKind.TORQUE_LIMITED) > 0


def test_wrench_guard_clips_slews_and_holds(filt):
    filt.reset(Q0, np.zeros(7))
    (w, *_), _ = cycle(filt, 1, np.zeros(7), wrench=np.array([1e3, 0, 0, 0, 0, 0.0]))
    assert w[0] == 0.0  # out of the ±500 N sensor range: rejected, the last good one held
    (w, *_), _ = cycle(filt, 2, np.zeros(7), wrench=np.array([400.0, 0, 0, 0, 0, 0]))
    assert w[0] == 20.0  # valid, clipped to 150 N and slewed by 20 N per cycle
    (w, *_), _ = cycle(filt, 2, np.zeros(7), wrench=np.full(6, np.nan))
    assert w[0] == 20.0  # same sample id (stale) and NaN: held
    assert filt.events.count(EventKind.WRENCH_OUT_OF_RANGE) == 1
    assert filt.events.count(EventKind.WRENCH_CLIPPED) == 1


@pytest.mark.parametrize(
    "fault, reason",
    [
        (dict(wrench=np.full(6, np.nan)), StopReason.SENSOR),
        (dict(q=np.full(7, np.inf)), StopReason.READING),
        (dict(stale=True), StopReason.STALE),
        (dict(tau_p=np.full(7, np.nan)), StopReason.CONTROLLER),
        (dict(stop=True), StopReason.REQUESTED),
    ],
    ids=["sensor", "reading", "watchdog", "controller", "requested"],
)
def test_every_fault_stops_to_the_braking_law_then_holds(filt, fault, reason):
    """Faults past their hold count stop the arm: the proposal is dropped and the command goes
    at the rate limit to b − D q̇, and to b + K(q_s − q) − D q̇ once at rest; reset restarts."""
    filt.reset(Q0, np.full(7, 5.0))
    bias = np.array([0.0, -30.0, 0.5, 15.0, 0.4, 1.8, 0.0])
    for k in range(60):
        kw = {"tau_p": np.full(7, 5.0), "bias": bias}
        kw.update({key: v for key, v in fault.items() if key != "stale"})
        sid = 1 if fault.get("stale") else k + 1
        if reason == StopReason.REQUESTED and k > 0:
            kw.pop("stop")
        cycle(filt, sid, **kw)
    assert filt.mode in (Mode.STOPPING, Mode.STOPPED) and filt.stop_reason & reason
    assert filt.events.count(EventKind.STOP_TRIGGERED) == 1
    for k in range(CFG.stop_cycles + 5):  # no fault any more; still stopped (latched)
        _, tau = cycle(filt, 100 + k, np.full(7, 50.0), bias=bias)
    np.testing.assert_allclose(tau, bias, atol=1e-12)  # at rest: q̇ = 0, q = q_s ⇒ τ = b
    assert filt.mode == Mode.STOPPED
    (_, _, _, run), _ = cycle(filt, 1000, np.zeros(7), bias=bias, reset=True)
    assert run and filt.mode == Mode.RUN


def test_bad_configuration_is_named():
    with pytest.raises(ParameterError, match="max_force"):
        presets.panda_torque(max_force=1e4)
    with pytest.raises(ParameterError, match="joint_lower"):
        presets.panda_torque(joint_lower=[1.0] * 7, joint_upper=[0.0] * 7)
    with pytest.raises(ParameterError, match="torque_rate_limit"):
        presets.panda_torque(torque_rate_limit=-1.0)
    with pytest.raises(ParameterError, match="tau0"):
        TorqueSafetyFilter(CFG).reset(Q0, np.full(7, 100.0))


@pytest.mark.parametrize("name, steps", [("cobot-filter", 60_000), ("cobot", 6_000)])
def test_torque_targets_soak_without_violation(name, steps):
    """The soak's own generator on the torque layer: alone around a misbehaving controller
    (C rollout), and with paper 002's controller on the Panda in MuJoCo (Python loop)."""
    res = fuzz.soak(make_target(name), steps, seed=11)
    assert not res.violations, res.violations[:5]
    assert res.stops > 0
    assert res.flag_cycles[EventKind.TORQUE_RATE_LIMITED] > 0
    if name == "cobot-filter":  # the harness's arm pauses: stopped at rest, then restarted
        assert res.flag_cycles[EventKind.STOPPED] > 0 and res.flag_cycles[EventKind.RESET] > 0


def test_reproduction_loop_is_unchanged_where_the_filter_does_not_bind():
    """The cobot loop behind the safety layer gives the same trial, bit for bit, when no
    limit binds (χ = 500 N/m, δ = 0.03 m: torque rates ≤ 260 N·m/s, forces ≤ 15 N)."""
    from rehabctl.control.fixture import GuidingFixture
    from rehabctl.control.impedance import CartesianImpedance, FixtureImpedanceController
    from rehabctl.devices.mujoco_device import MujocoDevice
    from rehabctl.experiments import cobot_fixture as cf
    from rehabctl.robots import panda
    from rehabctl.sim.panda import PandaFixtureLoop, inverse_kinematics
    from rehabctl.sim.patient import PatientModel

    path, robot = cf.build_path(cf.DemoConfig()), panda()
    R_d = np.array(cf.ORIENTATION)
    imp = CartesianImpedance.from_robot(robot, R_d)
    ctl = FixtureImpedanceController(GuidingFixture(path, 5.0, 15.0, 500.0, 0.03, 1000.0), imp)
    patient = PatientModel()
    plan = patient.plan(path, 0.0, 2.0, 1e-3, seed=5)
    q0 = inverse_kinematics(robot, path.position(0.0), R_d)
    plain = PandaFixtureLoop(MujocoDevice(robot), ctl, patient).run(q0, plan, s0=0.0)
    lo, hi = np.array(robot.joint_ranges).T
    safe = TorqueSafetyFilter(presets.panda_torque(lo, hi))
    guarded = PandaFixtureLoop(MujocoDevice(robot), ctl, patient, safety=safe)
    guarded = guarded.run(q0, plan, s0=0.0)
    for name in ("tau", "q", "x", "s", "f_meas", "normal_deviation", "storage"):
        np.testing.assert_array_equal(getattr(plain, name), getattr(guarded, name))
    assert guarded.parameters["safety"]["events"] == 0
