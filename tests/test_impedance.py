"""Cartesian impedance (paper 002 eq. 9–15, 30–32, corrected) against MuJoCo and numpy.

Oracle: M(q), b(q, q̇), J(q) and J̇(q, q̇) from MuJoCo (mj_fullM, qfrc_bias, mj_jacSite,
mj_jacDot) and the law written again in numpy; the orientation error from SciPy's rotation
vector. Tolerances (observed values in brackets):

* kernel τ vs the numpy law: 1e-9 relative to ‖τ‖ [~1e-13];
* closed loop: with τ applied and a force F_h at the grip, MuJoCo's grip acceleration satisfies
  M_A x̃̈ + (K_D + C_A) x̃̇ + F_el = F_h to 1e-8 N [~1e-12] (joint damping set to 0, so the model
  is exactly the controller's); the orientation loop ω̇ = −K_o e_o − D_o ω (F_h = 0) to 1e-8;
* the null-space torque produces no task acceleration: ‖J M⁻¹ τ_r‖ ≤ 1e-9 ‖M⁻¹τ_r‖ [~1e-14];
* handle compensation at static equilibrium: the recovered force equals the applied one to
  1e-8 N and the torque about the grip to 1e-9 N·m [~1e-12];
* compiled vs interpreted kernels: 1e-10 relative.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rehabctl.control.impedance import (
    CartesianImpedance,
    ImpedanceGains,
    joint_range_objective,
)
from rehabctl.errors import NonFiniteInputError, ParameterError
from rehabctl.robots import panda

R_DOWN = np.diag([1.0, -1.0, -1.0])
Q_NEAR = np.array([0.12, 0.38, -0.14, -1.76, 0.06, 2.14, -0.04])  # grip near (0.65, 0, 0.3)


@pytest.fixture(scope="module")
def robot():
    r = panda()
    r.model.dof_damping[:] = 0.0  # the controller's model has no joint friction either
    return r


@pytest.fixture(scope="module")
def imp(robot):
    """Torque limits lifted: the tests of the law's algebra must not hit saturation."""
    return wide(robot)


def wide(robot, gains=None, backend="auto"):
    return CartesianImpedance(
        robot.fk(jacobian=True),
        robot.fk(robot.sensor_site),
        np.full(7, 1e6),
        robot.joint_ranges,
        R_DOWN,
        gains,
        handle_mass=0.2,
        backend=backend,
    )


def mujoco_terms(robot, q, dq):
    """M, b, J (6×n), J̇q̇ (6) and the grip position/rotation from MuJoCo."""
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = q
    d.qvel[:] = dq
    mujoco.mj_forward(m, d)
    site = m.site(robot.ee_site).id
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    J = np.zeros((6, m.nv))
    mujoco.mj_jacSite(m, d, J[:3], J[3:], site)
    Jd = np.zeros((6, m.nv))
    body = int(m.site_bodyid[site])
    mujoco.mj_jacDot(m, d, Jd[:3], Jd[3:], d.site_xpos[site], body)
    return (
        M,
        d.qfrc_bias.copy(),
        J,
        Jd @ dq,
        d.site_xpos[site].copy(),
        d.site_xmat[site].reshape(3, 3).copy(),
    )


def oracle_tau(robot, imp, q, dq, ref, a_prev=None, rate=0.0):
    """The law of the module doc in numpy (independent of the CasADi graph)."""
    M, b, J, jdqd, _, R = mujoco_terms(robot, q, dq)
    xd_dot, xd_ddot, f_el = ref
    g = imp.gains
    K_D = g.damping * np.eye(3)
    Minv = np.linalg.inv(M)
    A = J @ Minv @ J.T
    App = A[:3, :3]
    M_A = np.linalg.inv(App)
    v = J @ dq
    xe_dot = v[:3] - xd_dot
    Adot = np.zeros((3, 3)) if a_prev is None else (App - a_prev.reshape(3, 3, order="F")) * rate
    coriolis = -0.5 * Adot @ M_A @ xe_dot
    a_p = xd_ddot - App @ (K_D @ xe_dot + f_el) - coriolis
    e_o = Rotation.from_matrix(R @ R_DOWN.T).as_rotvec()
    w0 = g.orientation_frequency
    a_o = -(w0**2) * e_o - 2 * g.orientation_zeta * w0 * v[3:]
    r = robot.joint_ranges
    mid, span = r.mean(axis=1), r[:, 1] - r[:, 0]
    tau0 = -g.nullspace_gain * (q - mid) / (7 * span**2) - g.nullspace_damping * dq
    a = np.r_[a_p, a_o] - jdqd
    tau = J.T @ np.linalg.solve(A, a - J @ Minv @ tau0) + b + tau0
    return tau, M, b, J, jdqd, M_A, App


def random_state(rng, scale=0.3):
    q = Q_NEAR + scale * rng.uniform(-1, 1, 7)
    dq = rng.normal(0, 0.4, 7)
    ref = (
        rng.normal(0, 0.1, 3),
        rng.normal(0, 0.5, 3),
        rng.normal(0, 5.0, 3),
    )
    return q, dq, ref


def test_torque_matches_numpy_oracle(robot, imp, rng):
    for _ in range(20):
        q, dq, ref = random_state(rng)
        tau_ref, M, b, *_ = oracle_tau(robot, imp, q, dq, ref)
        imp.reset()
        tau = imp.torque(q, dq, M, b, *ref, 1e-3).copy()
        assert imp.info()["saturated"] == 0.0
        np.testing.assert_allclose(tau, tau_ref, rtol=0, atol=1e-9 * np.linalg.norm(tau_ref))


def test_closed_loop_is_eq_15(robot, imp, rng):
    """Apply τ in MuJoCo with a force at the grip: the grip acceleration realises eq. (15)."""
    m = robot.model
    handle = m.body(robot.handle_body).id
    dt = 1e-3
    for _ in range(10):
        q, dq, ref = random_state(rng)
        F_h = rng.normal(0, 10.0, 3)
        # previous M_A⁻¹ from the configuration one step back, as in the loop
        _, _, Jp, *_ = mujoco_terms(robot, q - dt * dq, dq)
        Mp = mujoco_terms(robot, q - dt * dq, dq)[0]
        a_prev = (Jp[:3] @ np.linalg.solve(Mp, Jp[:3].T)).ravel(order="F")
        tau_ref, M, b, J, jdqd, M_A, App = oracle_tau(robot, imp, q, dq, ref, a_prev, 1 / dt)
        imp.reset()
        imp.torque(q - dt * dq, dq, Mp, b, *ref, dt)  # loads a_prev from q − dt q̇
        tau = imp.torque(q, dq, M, b, *ref, dt).copy()
        np.testing.assert_allclose(tau, tau_ref, atol=1e-9 * np.linalg.norm(tau_ref))
        np.testing.assert_allclose(imp.cartesian_inertia.reshape(3, 3), M_A, rtol=1e-10, atol=1e-12)
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, dq, tau  # no actuator ctrlrange
        d.xfrc_applied[handle, :3] = F_h
        mujoco.mj_forward(m, d)
        acc = J @ d.qacc + jdqd  # grip linear and angular acceleration
        xd_dot, xd_ddot, f_el = ref
        xe_dot = (J @ dq)[:3] - xd_dot
        Adot = (App - a_prev.reshape(3, 3, order="F")) / dt
        C_A = 0.5 * (-M_A @ Adot @ M_A)  # ½ Ṁ_A
        lhs = M_A @ (acc[:3] - xd_ddot) + (40.0 * np.eye(3) + C_A) @ xe_dot + f_el
        np.testing.assert_allclose(lhs, F_h, atol=1e-8)


def test_orientation_loop(robot, imp, rng):
    m = robot.model
    g = imp.gains
    for _ in range(5):
        q, dq, ref = random_state(rng)
        _, M, b, J, jdqd, *_ = oracle_tau(robot, imp, q, dq, ref)
        imp.reset()
        tau = imp.torque(q, dq, M, b, *ref, 1e-3).copy()
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, dq, tau  # no actuator ctrlrange
        mujoco.mj_forward(m, d)
        R = d.site_xmat[m.site(robot.ee_site).id].reshape(3, 3)
        e_o = Rotation.from_matrix(R @ R_DOWN.T).as_rotvec()
        w = g.orientation_frequency
        expected = -(w**2) * e_o - 2 * g.orientation_zeta * w * (J @ dq)[3:]
        np.testing.assert_allclose((J @ d.qacc + jdqd)[3:], expected, atol=1e-8 * w**2)
        assert imp.info()["orientation_error"] == pytest.approx(np.linalg.norm(e_o), rel=1e-9)


def test_nullspace_torque_is_dynamically_consistent_and_descends_w(robot, rng):
    with_ns = wide(robot)
    without = wide(robot, ImpedanceGains(nullspace_gain=0.0, nullspace_damping=0.0))
    for _ in range(10):
        q, _, ref = random_state(rng)
        dq = np.zeros(7)
        _, M, b, J, *_ = oracle_tau(robot, with_ns, q, dq, ref)
        t1 = with_ns.torque(q, dq, M, b, *ref, 1e-3).copy()
        t0 = without.torque(q, dq, M, b, *ref, 1e-3).copy()
        tau_r = t1 - t0
        acc_r = np.linalg.solve(M, tau_r)
        assert np.linalg.norm(J @ acc_r) <= 1e-9 * np.linalg.norm(acc_r)
        r = robot.joint_ranges
        grad = (q - r.mean(axis=1)) / (7 * (r[:, 1] - r[:, 0]) ** 2)
        assert grad @ acc_r < 0.0  # the null-space motion starts downhill on w
        assert with_ns.info()["w"] == pytest.approx(joint_range_objective(q, r), rel=1e-12)


def test_w_has_the_square():
    r = np.array([[-1.0, 1.0], [0.0, 4.0]])
    assert joint_range_objective([0.0, 2.0], r) == 0.0
    assert joint_range_objective([1.0, 0.0], r) == pytest.approx((0.5**2 + 0.5**2) / 4)
    assert joint_range_objective([-1.0, 4.0], r) == joint_range_objective([1.0, 0.0], r)


def test_saturation_flags_and_stays_finite(robot, rng):
    imp = CartesianImpedance.from_robot(robot, R_DOWN)  # the URDF limits
    np.testing.assert_array_equal(imp.torque_limits, [87, 87, 87, 87, 12, 12, 12])
    q, dq, (xd_dot, xd_ddot, _) = random_state(rng)
    M, b = mujoco_terms(robot, q, dq)[:2]
    tau = imp.torque(q, dq, M, b, xd_dot, xd_ddot, np.array([1e5, -1e5, 1e5]), 1e-3)
    assert np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= robot.torque_limits)
    assert imp.info()["saturated"] == 1.0 and imp.info()["torque_ratio"] > 1.0
    assert imp.saturated_steps == 1


def test_handle_compensation_recovers_the_operator_wrench(robot, imp, rng):
    """Static equilibrium with a force at the grip: sense() gives it back."""
    m = robot.model
    site = m.site(robot.ee_site).id
    handle = m.body(robot.handle_body).id
    for _ in range(5):
        q = Q_NEAR + 0.3 * rng.uniform(-1, 1, 7)
        f = rng.normal(0, 10.0, 3)
        d = mujoco.MjData(m)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        J = np.zeros((6, m.nv))
        mujoco.mj_jacSite(m, d, J[:3], J[3:], site)
        d.ctrl[:] = d.qfrc_bias - J[:3].T @ f  # holding torques: q̈ = 0
        d.xfrc_applied[handle, :3] = f
        mujoco.mj_forward(m, d)
        assert np.abs(d.qacc).max() < 1e-9
        out = imp.sense(q, np.zeros(7), robot.sensor_wrench(d))
        np.testing.assert_allclose(out.force, f, atol=1e-8)
        np.testing.assert_allclose(out.torque, 0.0, atol=1e-9)
        np.testing.assert_allclose(out.x, d.site_xpos[site], atol=1e-12)


def test_compiled_equals_interpreted(robot, imp, rng):
    slow = wide(robot, backend="interpreted")
    q, dq, ref = random_state(rng)
    _, M, b, *_ = oracle_tau(robot, imp, q, dq, ref)
    imp.reset()
    a = imp.torque(q, dq, M, b, *ref, 1e-3).copy()
    c = slow.torque(q, dq, M, b, *ref, 1e-3).copy()
    np.testing.assert_allclose(a, c, rtol=1e-10, atol=1e-10)
    w = rng.normal(0, 5, 6)
    np.testing.assert_allclose(imp.sense(q, dq, w).force, slow.sense(q, dq, w).force, atol=1e-12)


def test_errors_name_the_argument(robot, imp):
    with pytest.raises(ParameterError, match="orientation"):
        CartesianImpedance.from_robot(robot, np.eye(3) * 2.0)
    with pytest.raises(ParameterError, match="damping"):
        ImpedanceGains(damping=-1.0)
    with pytest.raises(ParameterError, match="damping"):
        ImpedanceGains(damping=((1.0, 2.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
    z3, z7 = np.zeros(3), np.zeros(7)
    M = np.eye(7)
    with pytest.raises(ParameterError, match="dt"):
        imp.torque(Q_NEAR, z7, M, z7, z3, z3, z3, 0.0)
    q = Q_NEAR.copy()
    q[2] = np.nan
    with pytest.raises(NonFiniteInputError, match="'q'"):
        imp.torque(q, z7, M, z7, z3, z3, z3, 1e-3)
    with pytest.raises(NonFiniteInputError, match="'wrench'"):
        imp.sense(Q_NEAR, z7, [0, 0, np.inf, 0, 0, 0])
