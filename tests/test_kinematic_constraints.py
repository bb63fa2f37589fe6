"""Frame and relative-pose constraints (paper 000 eq. 21–24) on hand-built chains."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import rehabctl as rc
from rehabctl import constraints


def rot(axis: str, a):
    c, s = ca.cos(a), ca.sin(a)
    if axis == "z":
        return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    if axis == "y":
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def chain(base, links=(0.3, 0.25, 0.1), axes="zyxzyxz"):
    """A 7-joint spatial chain: rotations about the given axes, link offsets along x."""
    q = ca.SX.sym("q", 7)
    R = ca.SX.eye(3)
    p = ca.DM(base)
    for i, ax in enumerate(axes):
        R = ca.mtimes(R, rot(ax, q[i]))
        if i in (2, 4, 6):
            p = p + ca.mtimes(R, ca.DM([links[(i - 2) // 2], 0, 0]))
    return ca.Function("fk", [q], [p, R])


def test_so3_log_matches_scipy_and_is_smooth_at_identity(rng):
    Rs = ca.SX.sym("R", 3, 3)
    f = ca.Function("log", [Rs], [constraints.so3_log(Rs)])
    for _ in range(100):
        rv = Rotation.random(random_state=rng.integers(1e9)).as_rotvec()
        rv *= min(1.0, 3.0 / np.linalg.norm(rv))  # angle < 3 rad
        Rm = Rotation.from_rotvec(rv).as_matrix()
        np.testing.assert_allclose(np.array(f(Rm)).ravel(), rv, atol=1e-12)
    for ang in (0.0, 1e-9, 1e-5, 9e-3, 1.1e-2):  # across the series/exact switch
        rv = ang * np.array([0.6, 0.0, 0.8])
        np.testing.assert_allclose(
            np.array(f(Rotation.from_rotvec(rv).as_matrix())).ravel(), rv, atol=1e-15
        )
    for ang in (np.pi - 0.1, np.pi - 1e-3, np.pi - 1e-6):  # sin² is small near π too
        rv = ang * np.array([0.6, 0.0, 0.8])
        got = np.array(f(Rotation.from_rotvec(rv).as_matrix())).ravel()
        np.testing.assert_allclose(got, rv, atol=1e-9 / (np.pi - ang))  # conditioning ~1/sin
    assert not np.all(np.isfinite(np.array(f(np.diag([1.0, -1.0, -1.0])))))  # singular at π
    # derivatives at the identity are finite (the chart is regular at the snapshot)
    q = ca.SX.sym("q", 3)
    R = ca.mtimes([rot("z", q[0]), rot("y", q[1]), rot("x", q[2])])
    h = constraints.so3_log(R)
    J = ca.jacobian(h, q)
    H = ca.jacobian(ca.vec(J), q)
    vals = ca.Function("d", [q], [J, H])(np.zeros(3))
    assert all(np.all(np.isfinite(np.array(v))) for v in vals)
    np.testing.assert_allclose(np.array(vals[0]), np.eye(3)[:, [2, 1, 0]], atol=1e-14)


def make_pair():
    fa, fb = chain([0.0, -0.2, 0.0]), chain([0.0, 0.2, 0.0])
    return fa, fb


@pytest.mark.parametrize("chart", ["log", "zyx"])
def test_relative_pose_zero_at_snapshot_and_invariant_to_common_motion(chart, rng):
    fa, fb = make_pair()
    th0 = rng.uniform(-0.4, 0.4, 14)
    c = constraints.RelativePose(fa, range(7), fb, range(7, 14), 14, th0, chart=chart)
    assert (c.n, c.k) == (14, 6)
    np.testing.assert_allclose(c.h(th0), 0.0, atol=1e-13)
    th = th0 + rng.normal(scale=0.1, size=14)
    assert np.linalg.norm(c.h(th)) > 1e-3
    np.testing.assert_allclose(c.snapshot(th), c.with_params(c.snapshot(th)).params)
    assert np.max(np.abs(c.with_params(c.snapshot(th)).h(th))) < 1e-12


def test_log_and_zyx_charts_define_the_same_set(rng):
    fa, fb = make_pair()
    th0 = rng.uniform(-0.3, 0.3, 14)
    lg = constraints.RelativePose(fa, range(7), fb, range(7, 14), 14, th0, chart="log")
    zy = constraints.RelativePose(fa, range(7), fb, range(7, 14), 14, th0, chart="zyx")
    # move only the first arm's last joint: both charts see a change, of equal rank
    for _ in range(10):
        th = th0 + rng.normal(scale=0.05, size=14)
        assert (np.linalg.norm(lg.h(th)) > 1e-6) == (np.linalg.norm(zy.h(th)) > 1e-6)
        assert np.linalg.matrix_rank(lg.jacobian(th)) == np.linalg.matrix_rank(zy.jacobian(th)) == 6


def test_relative_pose_vcac_keeps_object_rigid(rng):
    """γ = 1 on the 14-DoF Table I dynamics holds the relative pose under random torques."""
    from rehabctl.experiments.vcac_bimanual import TABLE_I_DAMPING, TABLE_I_INERTIA

    fa, fb = make_pair()
    th0 = rng.uniform(-0.3, 0.3, 14)
    c = constraints.RelativePose(fa, range(7), fb, range(7, 14), 14, th0)
    ctrl = rc.VirtualConstraintController(
        rc.MassDamper(np.tile(TABLE_I_INERTIA, 2), np.tile(TABLE_I_DAMPING, 2)),
        c,
        (400.0, 40.0),
        1.0,
        max_correction=500.0,
    )
    th, dth = th0.copy(), np.zeros(14)
    worst = 0.0
    for i in range(500):
        if i % 50 == 0:  # a new random push every 50 ms
            tau = rng.uniform(-2, 2, 14)
        th, dth = ctrl.step(th, dth, tau, 1e-3)
        worst = max(worst, float(np.max(np.abs(c.h(th)))))
    assert worst < 1e-9
    assert np.linalg.norm(th - th0) > 0.05  # the pair moved as one object


def test_frame_pose_and_validation(rng):
    fa, _ = make_pair()
    th0 = rng.uniform(-0.3, 0.3, 7)
    fp = constraints.FramePose(fa, range(7), 7, th0, position=True, orientation=False)
    assert fp.k == 3 and fp.row_names == ("x", "y", "z")
    np.testing.assert_allclose(fp.h(th0), 0.0, atol=1e-14)
    with pytest.raises(rc.ParameterError, match="indices_b"):
        constraints.RelativePose(fa, range(7), fa, range(3, 10), 14, np.zeros(14))
    with pytest.raises(rc.ParameterError, match="chart"):
        constraints.FramePose(fa, range(7), 7, th0, chart="euler")
    with pytest.raises(rc.ParameterError, match="'position', 'orientation' or both"):
        constraints.FramePose(fa, range(7), 7, th0, position=False, orientation=False)
    with pytest.raises(rc.ParameterError, match="fk"):
        q = ca.SX.sym("q", 7)
        constraints.FramePose(ca.Function("f", [q], [q[0]]), range(7), 7, th0)


# ----------------------------------------------------------------------------- closed-form derivatives
def _rotation_angle(c, th):
    """Angle [rad] of the relative rotation from the snapshot."""
    _, R = c.relative_pose(th)
    R0 = np.asarray(c.params[3:12]).reshape(3, 3)
    return float(np.linalg.norm(Rotation.from_matrix(R0.T @ R).as_rotvec()))


def _ad_derivatives(c, th, dth):
    """The default AD route (Constraint.derivatives) on the same constraint."""
    ths, dths = ca.SX.sym("th", c.n), ca.SX.sym("dth", c.n)
    p = ca.SX.sym("p", c.n_params)
    f = ca.Function("ad", [ths, dths, p], list(constraints.Constraint.derivatives(c, ths, dths, p)))
    return [np.array(x) for x in f(th, dth, c.params)]


def _geo_derivatives(c, th, dth):
    return [c.h(th)[:, None], c.jacobian(th), c.hdot(th, dth)[:, None], c.drift(th, dth)[:, None]]


@pytest.mark.parametrize("chart", ["log", "zyx"])
@pytest.mark.parametrize("rows", [(True, True), (True, False), (False, True)])
def test_relative_pose_closed_form_derivatives_equal_ad(chart, rows, rng):
    """With motion functions, (h, J, ḣ, drift) come from geometric Jacobians, bias accelerations
    and a closed-form log chart; they must equal AD of h to rounding (1e-12; measured ~1e-14),
    on every branch of the chart: relative rotations from 0 to 2.5 rad, across the series
    switches of so3_log (θ = 0.01) and β (θ = 0.1)."""
    fa, fb = make_pair()
    ma, mb = constraints.motion_from_fk(fa), constraints.motion_from_fk(fb)
    th0 = rng.uniform(-0.4, 0.4, 14)
    kw = dict(chart=chart, position=rows[0], orientation=rows[1])
    geo = constraints.RelativePose(ma, range(7), mb, range(7, 14), 14, th0, **kw)
    ad = constraints.RelativePose(fa, range(7), fb, range(7, 14), 14, th0, **kw)
    np.testing.assert_array_equal(geo.params, ad.params)
    direction = rng.normal(size=14)
    direction /= np.linalg.norm(direction)
    angles = []
    for scale in (0.0, 1e-7, 1e-3, 0.02, 0.08, 0.3, 1.2):
        th = th0 + scale * direction
        dth = rng.normal(scale=1.5, size=14)
        if chart == "log" and rows == (True, True):
            angles.append(_rotation_angle(geo, th))
        for a, b in zip(_geo_derivatives(geo, th, dth), _ad_derivatives(ad, th, dth), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    if chart == "log" and rows == (True, True):  # the sweep really crossed both switches
        assert min(a for a in angles if a > 0) < 0.01 and any(0.01 < a < 0.1 for a in angles)
        assert max(angles) > 0.1


@pytest.mark.parametrize("chart", ["log", "zyx"])
def test_frame_pose_closed_form_derivatives_equal_ad(chart, rng):
    fa, _ = make_pair()
    th0 = rng.uniform(-0.4, 0.4, 7)
    geo = constraints.FramePose(constraints.motion_from_fk(fa), range(7), 7, th0, chart=chart)
    ad = constraints.FramePose(fa, range(7), 7, th0, chart=chart)
    for scale in (0.0, 1e-6, 0.05, 0.5):
        th, dth = th0 + scale * rng.normal(size=7), rng.normal(size=7)
        for a, b in zip(_geo_derivatives(geo, th, dth), _ad_derivatives(ad, th, dth), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_motion_from_fk_is_the_geometric_motion(rng):
    """J = [∂p/∂q; Jω] with Jω q̇ = ω, ω from Ṙ Rᵀ by finite differences (to 1e-7)."""
    fa, _ = make_pair()
    f = constraints.motion_from_fk(fa)
    assert constraints.motion_from_fk(f) is f  # already a motion function
    q, dq = rng.uniform(-1, 1, 7), rng.normal(size=7)
    _, R, J, twist, bias = (np.array(x) for x in f(q, dq))
    eps = 1e-6
    Rp, Rm = (np.array(fa(q + s * eps * dq)[1]) for s in (1, -1))
    W = (Rp - Rm) / (2 * eps) @ R.T
    omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(twist.ravel()[3:], omega, atol=1e-7)
    np.testing.assert_allclose(twist.ravel(), J @ dq, atol=1e-14)
    Jp, Jm = (np.array(f(q + s * eps * dq, dq)[2]) for s in (1, -1))
    np.testing.assert_allclose(bias.ravel(), (Jp - Jm) / (2 * eps) @ dq, atol=1e-6)


def test_fk_signature_errors_name_both_forms():
    q, dq = ca.SX.sym("q", 7), ca.SX.sym("dq", 7)
    bad = ca.Function("f", [q, dq], [q[:3], ca.SX.eye(3)])
    with pytest.raises(rc.ParameterError, match=r"frame_motion.*2 inputs, 2 outputs"):
        constraints.FramePose(bad, range(7), 7, np.zeros(7))
    R = ca.SX.eye(3)
    wrong_j = ca.Function("m", [q, dq], [q[:3], R, ca.SX.zeros(6, 6), q[:6], q[:6]])
    with pytest.raises(rc.ParameterError, match=r"sizes"):
        constraints.FramePose(wrong_j, range(7), 7, np.zeros(7))


def test_stack_keeps_each_parts_closed_form_and_derivative_error_reports_it(rng):
    """A relative pose (closed form) stacked with a joint interval (AD) is one constraint whose
    derivatives equal AD of the stacked h; derivative_error is the check users run on their
    own overrides."""
    fa, fb = make_pair()
    th0 = rng.uniform(-0.4, 0.4, 14)
    rel = constraints.RelativePose(
        constraints.motion_from_fk(fa),
        range(7),
        constraints.motion_from_fk(fb),
        range(7, 14),
        14,
        th0,
    )
    both = rel & constraints.Interval(3, -0.2, 0.2, 14)
    assert both.k == 7
    th, dth = th0 + 0.1 * rng.normal(size=14), rng.normal(size=14)
    err = both.derivative_error(th, dth)
    assert set(err) == {"h", "J", "hdot", "drift"} and max(err.values()) < 1e-12
    assert max(rel.derivative_error(th, dth).values()) < 1e-12

    class Wrong(constraints.Implicit):  # an override with a wrong drift is caught
        def derivatives(self, theta, dtheta, p):
            h, J, hdot, drift = super().derivatives(theta, dtheta, p)
            return h, J, hdot, 2 * drift

    w = Wrong(lambda x: ca.sin(x[0]) * x[1], 2)
    assert w.derivative_error([0.3, 0.5], [1.0, 1.0])["drift"] > 0.1
