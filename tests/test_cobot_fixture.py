"""The Panda-in-the-loop guiding fixture (paper 002 §III–IV): simulator, patient, passivity.

Short trials (2–3 s of simulated time) so that the file runs in a few seconds. Tolerances
(observed values in brackets):

* the controller's own model gives the simulator's M(q) and b(q, q̇) to 1e-12 [~1e-15];
* at rest the handle-compensated force reading is 0 to 1e-9 N [~1e-13];
* passivity (eq. 17–20 with the assist, curvature and sensing terms accounted): the
  inequality holds with the experiment's 10 mJ tolerance and even without it
  (max_{t>0}(S − S(0) − supplied) ≤ 0); the energy-balance residual is ≤ 2 mJ over 3 s
  [~0.5 mJ] and, with the URDF's joint damping (not in the controller's rigid-body model)
  removed, first order in dt: halving dt divides it by 1.6–2.6 [2.0–2.2];
* leaving F_a ṡ out of the balance leaves a residual of F_a·Δs (to 2 mJ): the accounting is
  needed, not absorbed by the tolerance;
* patient: deviation ⟂ tangent to 1e-12 m; progress σ(T) = s₀ + v(T − T_r/2) to 1e-12 m.
"""

from __future__ import annotations

import json
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from rehabctl import paths
from rehabctl.control.fixture import GuidingFixture
from rehabctl.control.impedance import CartesianImpedance, FixtureImpedanceController
from rehabctl.devices import Fault
from rehabctl.devices.mujoco_device import MujocoDevice
from rehabctl.errors import NumericalError, ParameterError
from rehabctl.experiments import REGISTRY, write
from rehabctl.experiments import cobot_fixture as cf
from rehabctl.robots import panda
from rehabctl.sim.operator import BandLimitedNoise
from rehabctl.sim.panda import (
    ControllerModel,
    PandaFixtureLoop,
    PandaSim,
    inverse_kinematics,
    passivity_balance,
)
from rehabctl.sim.patient import PatientModel

R_D = np.array(cf.ORIENTATION)
PATIENT = PatientModel()


@pytest.fixture(scope="module")
def path():
    return cf.build_path(cf.DemoConfig())


def make_loop(
    path, chi=500.0, delta=0.02, mass=5.0, damping=15.0, f_assist=0.0, dt=1e-3, joint_damping=True
):
    robot = panda()
    robot.model.opt.timestep = dt
    if not joint_damping:  # the controller's rigid-body model is then exact
        robot.model.dof_damping[:] = 0.0
    imp = CartesianImpedance.from_robot(robot, R_D)
    fx = GuidingFixture(path, mass, damping, chi, delta, 1000.0, f_assist)
    loop = PandaFixtureLoop(MujocoDevice(robot), FixtureImpedanceController(fx, imp), PATIENT)
    q0 = inverse_kinematics(robot, path.position(0.0), R_D)
    return loop, q0, imp


@pytest.fixture(scope="module")
def setup(path):
    return make_loop(path)


def test_controller_model_is_the_simulator_model(setup, rng):
    loop, q0, _ = setup
    robot = loop.robot
    ctl = ControllerModel(robot)
    d = mujoco.MjData(robot.model)
    for _ in range(5):
        q = q0 + 0.2 * rng.uniform(-1, 1, 7)
        dq = rng.normal(0, 0.5, 7)
        d.qpos[:], d.qvel[:] = q, dq
        mujoco.mj_forward(robot.model, d)
        M_sim = np.zeros((7, 7))
        mujoco.mj_fullM(robot.model, d, M_sim)
        M, b = ctl.update(q, dq)
        np.testing.assert_allclose(M, M_sim, atol=1e-12)
        np.testing.assert_allclose(b, d.qfrc_bias, atol=1e-12)


def test_at_rest_the_compensated_force_is_zero(setup):
    loop, q0, imp = setup
    sim = PandaSim(loop.robot)
    sim.reset(q0)
    sim.begin_tick()
    raw = sim.wrench.copy()
    assert np.linalg.norm(raw[:3]) == pytest.approx(0.2 * 9.81, rel=1e-9)  # the handle's weight
    out = imp.sense(sim.q, sim.dq, sim.wrench)
    np.testing.assert_allclose(out.force, 0.0, atol=1e-9)
    np.testing.assert_allclose(out.x, path_start(loop), atol=1e-9)


def path_start(loop):
    return loop.controller.fixture.path.position(0.0)


def test_short_trial_is_passive_and_stays_in_the_channel(setup, path):
    loop, q0, imp = setup
    plan = PATIENT.plan(path, 0.0, 3.0, 1e-3, seed=7)
    log = loop.run(q0, plan, s0=0.0)
    bal = passivity_balance(log, 15.0, imp.damping_matrix, 0.0, 0.01)
    summary = bal.summary()
    assert bal.holds
    assert summary["worst_excess_J"] <= 0.0
    assert summary["max_abs_residual_J"] <= 2e-3
    assert summary["final_dissipated_J"] > 0.1
    assert np.max(log.normal_deviation) < 0.02
    assert np.sum(log.torque_saturated) == 0
    assert np.max(np.abs(log.tau) / loop.robot.torque_limits) < 1.0
    late = log.t >= PATIENT.ramp_time
    assert np.mean(log.s_dot[late]) == pytest.approx(PATIENT.speed, rel=0.2)
    assert np.max(log.orientation_error) < 0.1  # rad
    # the storage function's parts add up (eq. 17)
    np.testing.assert_allclose(log.storage[:, 0], np.sum(log.storage[:, 1:5], axis=1), atol=1e-12)


class SeamOnly:
    """A device that lets through only the seam's calls (anything else: AttributeError) and
    records them; ``fault_at`` makes it report a latched fault from that write on."""

    def __init__(self, device, fault_at=None):
        self._dev, self.n, self.dt = device, device.n, device.dt
        self.calls, self._fault_at, self._writes = [], fault_at, 0

    def reset(self, q0=None):
        self.calls.append("reset")
        self._dev.reset(q0)

    def read(self):
        self.calls.append("read")
        return self._dev.read()

    def write(self, tau):
        self.calls.append("write")
        self._writes += 1
        self._dev.write(tau)

    def apply_hand_force(self, force):
        self.calls.append("hand")
        self._dev.apply_hand_force(force)

    @property
    def grip(self):
        self.calls.append("grip")
        return self._dev.grip

    @property
    def faults(self):
        late = self._fault_at is not None and self._writes > self._fault_at
        return Fault.DIVERGED if late else self._dev.faults


def test_the_loop_sees_the_robot_only_through_the_device(setup, path):
    loop, q0, _ = setup
    robot = loop.robot
    plan = PATIENT.plan(path, 0.0, 0.2, 1e-3, seed=7)
    direct = loop.run(q0, plan, s0=0.0)
    seam = SeamOnly(MujocoDevice(robot))
    spied = PandaFixtureLoop(seam, loop.controller, PATIENT, robot=robot).run(q0, plan, s0=0.0)
    for name in ("tau", "q", "x", "x_next", "x_dot", "f_meas", "f_true", "s", "storage"):
        np.testing.assert_array_equal(getattr(spied, name), getattr(direct, name))
    tick = ["grip", "hand", "write", "read"]
    assert seam.calls == ["reset", "read", *tick * plan.steps, "grip"]
    with pytest.raises(ParameterError, match="MujocoDevice"):
        PandaFixtureLoop(robot, loop.controller, PATIENT)


def test_a_device_fault_stops_the_trial(setup, path):
    loop, q0, _ = setup
    seam = SeamOnly(MujocoDevice(loop.robot), fault_at=3)
    faulty = PandaFixtureLoop(seam, loop.controller, PATIENT, robot=loop.robot)
    with pytest.raises(NumericalError, match="tick 3"):
        faulty.run(q0, PATIENT.plan(path, 0.0, 0.2, 1e-3, seed=7), s0=0.0)


def test_balance_residual_is_first_order_in_dt(path):
    plan = PATIENT.plan(path, 0.0, 2.0, 1e-3, seed=3)
    res = []
    for dt in (1e-3, 5e-4):
        loop, q0, imp = make_loop(path, chi=2500.0, delta=0.01, dt=dt, joint_damping=False)
        log = loop.run(q0, plan if dt == 1e-3 else plan.resampled(dt), s0=0.0)
        res.append(np.max(np.abs(passivity_balance(log, 15.0, imp.damping_matrix, 0, 0).residual)))
    assert 1.6 <= res[0] / res[1] <= 2.6


def test_assist_energy_must_be_accounted(path):
    loop, q0, imp = make_loop(path, f_assist=1.0)
    log = loop.run(q0, PATIENT.plan(path, 0.0, 2.5, 1e-3, seed=5), s0=0.0)
    good = passivity_balance(log, 15.0, imp.damping_matrix, 1.0, 0.01)
    bad = passivity_balance(log, 15.0, imp.damping_matrix, 0.0, 0.01)
    progress = float(np.sum(log.arc_increments()))
    assert good.summary()["max_abs_residual_J"] <= 2e-3
    assert good.assist[-1] == pytest.approx(1.0 * progress, rel=1e-9)
    assert abs(bad.residual[-1] - good.residual[-1] - progress) <= 2e-3
    assert good.holds


# ----------------------------------------------------------------------------- patient
def test_patient_plan_is_seeded_and_documented(path):
    a = PATIENT.plan(path, 0.1, 3.0, 1e-3, seed=4)
    b = PATIENT.plan(path, 0.1, 3.0, 1e-3, seed=4)
    c = PATIENT.plan(path, 0.1, 3.0, 1e-3, seed=5)
    np.testing.assert_array_equal(a.drive, b.drive)
    assert not np.allclose(a.deviation, c.deviation)
    t_hat = path.tangent(a.progress)
    t_hat /= np.linalg.norm(t_hat, axis=1, keepdims=True)
    assert np.max(np.abs(np.sum(a.deviation * t_hat, axis=1))) < 1e-12
    T = a.t[-1]
    assert a.progress[-1] == pytest.approx(
        0.1 + PATIENT.speed * (T - PATIENT.ramp_time / 2), abs=1e-12
    )
    assert np.all(a.deviation[0] == 0.0) and np.all(np.diff(a.progress) >= 0)
    desc = PATIENT.describe()
    for key in ("speed_m_per_s", "stiffness_N_per_m", "damping_Ns_per_m", "max_force_N"):
        assert key in desc
    json.dumps(desc)


def test_patient_force_is_saturated(path):
    p = PatientModel(max_force=5.0, force_noise=BandLimitedNoise(0.0))
    plan = p.plan(path, 0.0, 1.0, 1e-3, seed=0)
    k = p.kernel()
    x_far = plan.intent[500] + np.array([0.3, 0.0, 0.0])
    k.call(plan.drive[500], x_far, np.zeros(3))
    f = k.outputs["force"]
    assert np.linalg.norm(f) == pytest.approx(5.0, rel=1e-12)
    np.testing.assert_allclose(f, p.force(plan, 500, x_far, np.zeros(3)), atol=1e-12)


# ----------------------------------------------------------------------------- experiment
def test_experiment_runs_in_parallel_and_writes_results(tmp_path):
    assert REGISTRY["cobot-fixture"] is cf
    cfg = replace(
        cf.default_config(seed=2),
        chis=(100.0, 2500.0),
        deltas=(0.02,),
        repetitions=1,
        condition_chi=2500.0,
        condition_delta=0.02,
        laps=0.15,
        workers=2,
        convergence_check=False,
    )
    ticks = []
    res = cf.run(cfg, progress=ticks.append)
    assert len(ticks) == cf.n_trials(cfg) == 5
    assert [c.key for c in res.paper_claims] == [
        "channel_never_left",
        "deviation_decreases_with_chi",
        "peak_force_largest_at_smallest_chi",
        "light_proxy_lowers_force",
        "assist_shifts_force",
        "passive_eq20",
    ]
    assert [c.key for c in res.own_checks] == ["energy_balance_first_order"]
    for c in res.claims:
        assert any(ch.isdigit() for ch in c.evidence) and c.figure is not None
    # one repetition: one patient seed in the seed study
    assert {s.n for s in res.seed_study.values()} == {1}
    assert res.metrics["timing"]["workers"] == 2
    per = res.metrics["conditions"]
    assert set(per) == {
        "sweep_chi100_delta0.02_m5_b15",
        "sweep_chi2500_delta0.02_m5_b15",
        "light_chi2500_delta0.02_m1_b3",
        "assist_chi2500_delta0.02_m5_b15_fa+1",
        "assist_chi2500_delta0.02_m5_b15_fa-1",
    }
    report = write(res, tmp_path / "cobot-fixture")
    for stem in ("fig8_paths", "fig9_deviation", "fig10_normal_force", "fig11_peak_force"):
        assert (tmp_path / "cobot-fixture" / f"{stem}.png").exists()
    assert (tmp_path / "cobot-fixture" / "fig13_assist.png").exists()
    assert len(list((tmp_path / "cobot-fixture" / "series").glob("*.parquet"))) == 5
    data = json.loads((tmp_path / "cobot-fixture" / "metrics.json").read_text())
    assert data["parameters"]["patient_model"]["speed_m_per_s"] == 0.1
    assert "Claims" in report.read_text()


def test_path_is_the_demonstrated_figure_eight(path):
    assert path.closed
    assert 0.85 < path.length < 0.95
    demo = cf.build_demonstration(cf.DemoConfig())
    s = path.closest_arc_length(demo.clean[1234])
    assert np.linalg.norm(path.position(s) - demo.clean[1234]) < 2e-3
    assert isinstance(path, paths.Path)


# ----------------------------------------------------------------------------- stopped trials
def test_stop_tick_and_distance_to_the_path(path):
    from types import SimpleNamespace

    cmd = np.zeros((10, 7))
    assert cf.stop_tick(SimpleNamespace(tau_command=cmd)) is None
    cmd[6:] = np.nan  # the safety layer stopped the arm at tick 6: no command from there
    assert cf.stop_tick(SimpleNamespace(tau_command=cmd)) == 6
    assert cf.stop_tick(SimpleNamespace(tau_command=None)) is None
    s = np.array([0.1, 0.3, 0.5])
    p, t = path.position(s), path.tangent(s)
    n = np.cross([0.0, 0.0, 1.0], t)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    # samples ≤ L/4000 apart: the distance is exact to L/8000 ≈ 0.1 mm
    np.testing.assert_allclose(cf.path_distance(path, p), 0.0, atol=1.2e-4)
    np.testing.assert_allclose(cf.path_distance(path, p + 0.02 * n), 0.02, atol=1.2e-4)


def _fake_trial(rep: int, nd_max: float, stopped_at=None, after=None) -> dict:
    spec = cf.TrialSpec("sweep", 100.0, 0.01, 5.0, 15.0, 0.0, rep, rep)
    t = np.arange(0.0, 3.0, 0.01)
    x = np.column_stack([0.5 + 0.1 * np.cos(t), 0.05 * np.sin(2 * t), np.full_like(t, 0.3)])
    safety = {"events": 1, "by_kind": {"STOP_TRIGGERED": {"events": 1}}} if stopped_at else {}
    passivity = {
        "printed_worst_excess_J": -1e-3,
        "max_abs_residual_J": 1e-4,
        "residual_bound_J": 1e-3,
    }
    metrics = {
        "normal_deviation_max_m": nd_max,
        "breached_steps": 0,
        "barrier_saturated_steps": 0,
        "simulated_s": 3.0,
        "safety_layer": safety,
        "stopped_at_s": stopped_at,
        "path_distance_after_stop_max_m": after,
        "passivity": passivity,
    }
    series = {"t": t, "x_1": x[:, 0], "x_2": x[:, 1]}
    return {"spec": cf.asdict(spec), "label": spec.label, "metrics": metrics, "series": series}


def test_a_stopped_trial_counts_up_to_its_stop_and_is_marked(path):
    """The barrier claim says which ticks it counts (the fixture in the loop: a stopped trial
    up to its stop) and names the stopped trial with its stop time and how far the braked arm
    went; the passivity claims leave it out; fig8_paths marks it where it stopped."""
    cfg = replace(cf.CobotConfig(), chis=(100.0,), deltas=(0.01,), repetitions=2)
    results = {r["label"]: r for r in (_fake_trial(0, 0.008), _fake_trial(1, 0.009, 1.85, 0.036))}
    stopped = _fake_trial(1, 0.009, 1.85, 0.036)["label"]
    per = {
        cf.condition_name("sweep", 100.0, 0.01, 5.0, 15.0): {
            "normal_deviation_mean_m": 0.004,
            "normal_force_peak_mean_N": 10.0,
        }
    }
    by = {c.key: c for c in cf.claims(cfg, per, results)}
    assert "an order needs two" in by["deviation_decreases_with_chi"].why_not  # one χ
    assert "not in the sweep" in by["light_proxy_lowers_force"].why_not
    ch = by["channel_never_left"]
    assert ch.holds and ch.figure == pytest.approx(0.009 - 0.01)
    assert "while the fixture is in the loop" in ch.text and "up to its stop" in ch.text
    assert f"{stopped} (stopped at 1.85 s, then braked up to 36.0 mm from the path)" in ch.evidence
    assert "1/1 trials" in by["passive_eq20"].evidence and stopped in by["passive_eq20"].evidence
    fig = cf.figure8(cfg, path, results)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "stopped by the safety layer: χ = 100 N/m, δ = 1 cm, rep. 1 at 1.85 s" in legend
    assert "after the stop (braked, not guided)" in legend
    ax = fig.axes[0]
    marks = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert len(marks) == 1
    k = int(np.searchsorted(results[stopped]["series"]["t"], 1.85))
    assert marks[0].get_xdata()[0] == results[stopped]["series"]["x_1"][k]
    assert any("stopped at 1.85 s by the safety layer" in t.get_text() for t in ax.texts)
