"""``rehabctl soak`` target ``cobot``: paper 002's controller on the Panda in MuJoCo, behind the
torque safety layer, with adversarial sensor data.

Per cycle: the F/T reading is the fuzz scenario's wrench (smooth forces, NaN, ±inf, 1e9,
spikes, sign flips, frozen sample ids, out of range, …; it need not match the physics — a
broken sensor does not), the joint readings are the simulator's plus adversarial offsets,
stop and reset requests come and go; the guard feeds the fixture + Cartesian impedance
(:class:`~rehabctl.control.impedance.FixtureImpedanceController`) with the guarded values, its
torque goes through the limiter to MuJoCo. The physical force on the handle is a smooth push
of at most 20 N. Every run starts at rest on the demonstrated figure-eight and is checked with
:func:`rehabctl.safety.torque_fuzz.check_torque`.
"""

from __future__ import annotations

import numpy as np

from ..control.impedance import CartesianImpedance, FixtureImpedanceController
from ..errors import RehabctlError
from ..safety import presets
from ..safety.events import N_KERNEL_KINDS
from ..safety.torque import TorqueSafetyFilter
from ..safety.torque_fuzz import TorqueScenario, TorqueTarget
from ..sim.panda import ControllerModel, PandaSim, inverse_kinematics


def _cobot_parts():
    """The parts of :func:`cobot_target`: the simulated Panda and the controller's model of it,
    the fixture + impedance controller, the torque safety configuration and filter, and the
    start posture (the path's start in the demonstrated orientation).

    Returns:
        ``(sim, model, controller, config, filter, q0)``.
    """
    from ..control.fixture import GuidingFixture
    from ..experiments import cobot_fixture as cf
    from ..robots import panda

    cfg = cf.default_config()
    robot = panda()
    path = cf.build_path(cfg.demo)
    R_d = np.array(cf.ORIENTATION)
    imp = CartesianImpedance.from_robot(robot, R_d, cfg.gains)
    fx = GuidingFixture(path, 5.0, 15.0, 500.0, 0.03, cfg.kappa, max_force=cfg.max_force)
    ctl = FixtureImpedanceController(fx, imp)
    sim, model = PandaSim(robot), ControllerModel(robot)
    lo, hi = np.array(robot.joint_ranges).T
    config = presets.panda_torque(lo, hi)
    safe = TorqueSafetyFilter(config, event_capacity=10)
    q0 = inverse_kinematics(robot, path.position(0.0), R_d)
    return sim, model, ctl, config, safe, q0


def cobot_target() -> TorqueTarget:
    """The cobot-fixture reproduction's controller (sweep condition χ = 500 N/m, δ = 0.03 m,
    m = 5 kg, b = 15 N·s/m) on the Panda, behind :func:`rehabctl.safety.presets.panda_torque`.

    Each fuzz trial runs the simulated Panda with the scenario's corrupted readings through
    the torque layer's guard and limit kernels, under a 20 N push of random direction and
    frequency (0.1–1 Hz).

    Returns:
        The fuzz target ``"cobot"``.
    """
    sim, model, ctl, config, safe, q0 = _cobot_parts()
    n, k = sim.robot.n, N_KERNEL_KINDS
    dt = sim.dt

    def runner(sc: TorqueScenario, rng: np.random.Generator):
        N = sc.steps
        sim.reset(q0)
        ctl.reset(sim.data.qpos[sim._q].copy())
        safe.reset(sim.data.qpos[sim._q].copy(), sim.data.ctrl[sim._a].copy())
        s0 = safe.state
        f_dir = rng.normal(size=3)
        push = 20.0 * f_dir / np.linalg.norm(f_dir)
        freq = rng.uniform(0.1, 1.0)
        out = {key: np.zeros((N, n)) for key in ("tau", "desired", "tau_p", "bias", "q", "dq")}
        out["used"], out["run"] = np.zeros((N, 1)), np.zeros((N, 1))
        out["flags"] = np.zeros((N, 2 * k))
        out["trace"] = np.zeros((N, s0.shape[0]))
        idle, nan = np.zeros(n), np.full(n, np.nan)
        kg, kl = safe._k_guard, safe._k_limit  # the kernels themselves: no event log here,
        g, lim = kg.outputs, kl.outputs  # the flags are checked from ``out``
        state = s0.copy()
        for i in range(N):
            sim.begin_tick()
            q_read, dq_read = sim.q + sc.q_offset[i], sim.dq + sc.dq_offset[i]
            out["q"][i], out["dq"][i] = q_read, dq_read
            status = kg.call(
                state, sc.wrench[i], sc.sample_id[i], q_read, dq_read, sc.stop[i], sc.reset[i]
            )
            if status:
                raise RuntimeError(f"guard kernel failed with status {status}")
            state[:] = g["state"]
            fl_g = g["flags"].copy()
            M, b = model.update(g["q"], g["dq"])
            running = g["run"][0] > 0.5
            tau_p = idle
            if running:
                try:
                    tau_p = ctl.step(g["q"], g["dq"], g["wrench"], M, b, dt)
                except RehabctlError:
                    tau_p = nan
            status = kl.call(state, tau_p, b)
            if status:
                raise RuntimeError(f"limit kernel failed with status {status}")
            state[:] = lim["state"]
            fl_l = lim["flags"]
            out["flags"][i, :k] = np.maximum(fl_g[:k], fl_l[:k])
            out["flags"][i, k:] = fl_g[k:] + fl_l[k:]
            out["tau"][i], out["desired"][i] = lim["tau"], lim["desired"]
            out["tau_p"][i], out["bias"][i] = tau_p, b
            out["used"][i], out["run"][i] = lim["used"], g["run"]
            out["trace"][i] = state
            sim.end_tick(lim["tau"], push * np.sin(2 * np.pi * freq * i * dt))
        return out, s0, out["q"], out["dq"]

    return TorqueTarget("cobot", config, runner)
