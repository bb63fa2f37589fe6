"""The virtual constraints controller (paper 000 eq. 12) — the properties of docs/math.md, “Objective 1”.

Tolerances: kernel vs numpy oracle 1e-10 (both evaluate the same closed-form expressions in
float64; observed ~1e-15); invariance 1e-9 over 10 s (RK4 local error O(dt⁵) on a smooth closed
loop, observed ~1e-11); closed-form error dynamics 1e-7 (RK4 global error O(dt⁴) ≈ 1e-12 · C).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.linalg import expm

import rehabctl as rc
from rehabctl import constraints
from rehabctl.bench import reference
from rehabctl.bench.cases import ellipse, sine14
from rehabctl.kernels import codegen

CENTER, AXES = (0.0, -0.45), (0.15, 0.20)
M3, B3 = np.full(3, 10.0), np.full(3, 15.0)
GAINS = np.tile([25.0, 10.0], (2, 1))  # ωn = 5 rad/s, ζ = 1
DT = 1e-3


def make(strength=1.0, inverse="dynamic", mass=M3, damping=B3, **kw):
    """The law as printed (no bound, hence no escape and no speed rule) unless ``kw`` says
    otherwise: the paper's properties are tested on it; the defaults in tests/test_hardening.py
    and in the oracle tests below."""
    kw.setdefault("max_correction", math.inf)
    return rc.VirtualConstraintController(
        rc.MassDamper(mass, damping),
        constraints.Ellipse(CENTER, AXES),
        GAINS,
        strength,
        inverse,
        **kw,
    )


REF = reference.EllipseRef(CENTER, AXES)
coord = st.floats(-0.6, 0.6, allow_nan=False)
state = st.tuples(
    st.lists(coord, min_size=3, max_size=3),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.lists(st.floats(-100, 100), min_size=3, max_size=3),
).map(lambda t: tuple(np.array(v) for v in t))

CTRL = {}


def ctrl(strength=1.0, inverse="dynamic", mass_key="iso", bounded=False):
    key = (inverse, mass_key, bounded)
    if key not in CTRL:
        mass = M3 if mass_key == "iso" else np.array([10.0, 1.0, 4.0])
        kw = {"max_correction": None} if bounded else {}  # None: the default bound
        CTRL[key] = make(strength, inverse, mass=mass, **kw)
    c = CTRL[key]
    c.strength = strength
    return c


# ------------------------------------------------------------------ Objective 1 (as it holds)
@given(state)
def test_gamma_zero_gives_u_equal_tau_exactly(s):
    th, dth, tau = s
    for inv in ("dynamic", "moore-penrose"):
        u = ctrl(0.0, inv).input(th, dth, tau)
        assert np.array_equal(u, tau)


@pytest.mark.parametrize("gamma", [0.3, 1.0])
def test_flat_region_gives_u_equal_tau(gamma, rng):
    box = constraints.Box([-0.2, -0.2, -0.2], [0.2, 0.2, 0.2])
    c = rc.VirtualConstraintController(rc.MassDamper(M3, B3), box, (25.0, 10.0), gamma)
    for _ in range(50):
        th = rng.uniform(-0.2, 0.2, 3)
        dth, tau = rng.normal(size=3), rng.uniform(-100, 100, 3)
        t = c.evaluate(th, dth, tau)
        assert np.array_equal(t.u, tau)
        assert t.masked_rows == 3
    # and outside the region the controller acts
    assert not np.array_equal(c.input([0.3, 0, 0], [0, 0, 0], [0, 0, 0]), np.zeros(3))


def test_on_regular_level_set_A_is_not_zero():
    """The paper's proof says A = 0 on Ω; for the ellipse it is not (docs/math.md, “Objective 1”)."""
    th = np.array([-0.15, -0.45, 0.0])  # on Ω
    assert np.max(np.abs(REF.h(th))) < 1e-15
    t = ctrl(1.0).evaluate(th, np.zeros(3), np.array([10.0, 0.0, 0.0]))
    assert np.linalg.norm(REF.jacobian(th) / 10.0) > 0.1  # A = J M⁻¹ ≠ 0
    np.testing.assert_allclose(t.removed, [-10.0, 0.0, 0.0], atol=1e-12)  # γ·transversal part gone
    np.testing.assert_allclose(t.u, [0.0, 0.0, 0.0], atol=1e-12)


# ------------------------------------------------------------------ oracle agreement
@pytest.mark.parametrize("bounded", [False, True], ids=["as-printed", "defaults"])
@pytest.mark.parametrize("inverse", ["dynamic", "moore-penrose"])
@pytest.mark.parametrize("gamma", [0.0, 0.3, 0.7, 1.0])
@given(s=state)
def test_law_matches_numpy_oracle(inverse, gamma, bounded, s):
    """The kernel's law against the numpy oracle — as printed, and with the defaults (bound
    B = 20·‖m‖ = 216 N, escape, speed rule), whose rules the oracle implements on its own."""
    th, dth, tau = s
    mass = np.array([10.0, 1.0, 4.0])
    u = ctrl(gamma, inverse, "aniso", bounded).input(th, dth, tau)
    kw = {} if bounded else {"max_correction": math.inf}
    ref, _ = reference.vcac_input(REF, th, dth, tau, gamma, mass, B3, GAINS, inverse, **kw)
    np.testing.assert_allclose(u, ref, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("make_case", [ellipse, sine14], ids=["ellipse", "sine14"])
@pytest.mark.parametrize("inverse", ["dynamic", "moore-penrose"])
def test_step_matches_numpy_oracle(make_case, inverse):
    case = make_case(inverse=inverse)
    c = case.controller
    th, dth = case.theta.copy(), case.dtheta.copy()
    kw = dict(gamma=1.0, mass=case.mass, damping=case.damping, gains=case.gains, inverse=inverse)
    for _ in range(100):
        a = c.step(th, dth, case.tau, DT)
        b = reference.rk4_step(case.reference, th, dth, case.tau, DT, **kw)  # defaults both
        np.testing.assert_allclose(a[0], b[0], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(a[1], b[1], rtol=1e-10, atol=1e-10)
        th, dth = a


def test_interpreted_backend_agrees_with_compiled(rng, monkeypatch):
    # an explicit interpreted backend is the caller's choice: no "no compiler" warning (that
    # one is for the automatic fallback, tests/test_kernels.py), even when none was given yet
    monkeypatch.setattr(codegen, "_warned", False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", rc.CompilerUnavailableWarning)
        ci = make(0.7, backend="interpreted")
    cc = make(0.7)
    assert ci.backend == "interpreted" and cc.backend == "compiled"
    th, dth = np.array([-0.2, -0.45, 0.01]), np.zeros(3)
    for _ in range(20):
        tau = rng.uniform(-50, 50, 3)
        np.testing.assert_allclose(ci.input(th, dth, tau), cc.input(th, dth, tau), atol=1e-12)
        a, b = ci.step(th, dth, tau, DT), cc.step(th, dth, tau, DT)
        np.testing.assert_allclose(a[0], b[0], atol=1e-14)
        th, dth = b


# ------------------------------------------------------------------ Objective 3: invariance
@pytest.mark.parametrize(
    "hold, tol",
    [
        # a new uniform ±100 N force every step (white): speeds stay < 0.3 m/s
        (1, 1e-9),
        # held for 50 ms: the point reaches ~2 m/s on an ellipse of 0.15 m, the centripetal
        # terms RK4 truncates grow like speed⁴; observed 1.9e-9, bound 1e-8
        (50, 1e-8),
    ],
)
def test_gamma_one_keeps_trajectory_on_constraint_under_random_forces(hold, tol, rng):
    c = ctrl(1.0)
    th, dth = np.array([-0.15, -0.45, 0.0]), np.zeros(3)  # on Ω, at rest
    worst = 0.0
    tau = np.zeros(3)
    for i in range(10_000):  # 10 s at 1 kHz
        if i % hold == 0:
            tau = rng.uniform(-100.0, 100.0, 3)
        th, dth = c.step(th, dth, tau, DT)
        worst = max(worst, float(np.max(np.abs(REF.h(th)))))
    assert worst < tol
    # the operator still moved the point along the ellipse (tangent motion is free)
    assert np.linalg.norm(th - np.array([-0.15, -0.45, 0.0])) > 0.02


def test_zoh_integrator_drifts_rk4_does_not(rng):
    """docs/math.md, “Discrete time decides invariance”: holding u over the step lets h drift by O(dt²) per step."""
    worst = {}
    for integ in ("zoh", "rk4"):
        c = make(1.0, integrator=integ)
        r = np.random.default_rng(3)
        th, dth = np.array([-0.15, -0.45, 0.0]), np.zeros(3)
        w = 0.0
        for _ in range(2000):
            th, dth = c.step(th, dth, r.uniform(-100, 100, 3), DT)
            w = max(w, float(np.max(np.abs(REF.h(th)))))
        worst[integ] = w
    assert worst["rk4"] < 1e-9
    assert worst["zoh"] > 100 * worst["rk4"]


# ------------------------------------------------------------------ Objective 2 and eq. (16–17)
def closed_form(e0, de0, k1, k2, t):
    A = np.array([[0.0, 1.0], [-k1, -k2]])
    return np.array([(expm(A * ti) @ np.array([e0, de0]))[0] for ti in t])


@pytest.mark.parametrize("gamma, forced", [(0.3, False), (0.7, False), (1.0, False), (1.0, True)])
def test_error_follows_closed_form_linear_dynamics(gamma, forced, rng):
    """ë = v = −k₁e − k₂ė for γ > 0, τ = 0 and for γ = 1 with any τ (eq. 17 and 19)."""
    c = ctrl(gamma)
    th, dth = np.array([-0.20, -0.45, 0.05]), np.array([0.02, -0.05, 0.1])
    e0, de0 = REF.h(th), REF.jacobian(th) @ dth
    t = np.arange(1, 3001) * DT
    hs = np.empty((len(t), 2))
    for i in range(len(t)):
        tau = rng.uniform(-100, 100, 3) if forced else np.zeros(3)
        th, dth = c.step(th, dth, tau, DT)
        hs[i] = REF.h(th)
    for row in range(2):
        expect = closed_form(e0[row], de0[row], *GAINS[row], t)
        np.testing.assert_allclose(hs[:, row], expect, atol=1e-7)
    assert np.max(np.abs(hs[-1])) < 1e-3 * max(np.max(np.abs(e0)), 1.0)  # attracted


@pytest.mark.parametrize("gamma", [0.0, 0.3, 0.7])
@given(s=state)
def test_instantaneous_error_dynamics_eq16(gamma, s):
    """ë = (1−γ)Aτ + v for γ > 0 (and = L_f²h + Aτ for γ = 0), at any state off Ω."""
    th, dth, tau = s
    J = REF.jacobian(th)
    A = J / M3
    if np.min(np.sum(A * A, axis=1)) < 1e-6:  # near a critical point rows get masked
        return
    u = ctrl(gamma).input(th, dth, tau)
    acc = (u - B3 * dth) / M3
    e_dd = J @ acc + REF.drift(th, dth)
    v = -GAINS[:, 0] * REF.h(th) - GAINS[:, 1] * (J @ dth)
    lf2h = REF.drift(th, dth) - A @ (B3 * dth)
    expect = (1 - gamma) * A @ tau + (v if gamma > 0 else lf2h)
    np.testing.assert_allclose(e_dd, expect, rtol=1e-9, atol=1e-8)


def test_forced_partial_constraint_is_resisted_not_rigid(rng):
    """0 < γ < 1: a steady transversal push holds the state off Ω at (1−γ)Aτ = −v."""
    c = ctrl(0.7)
    th, dth = np.array([-0.15, -0.45, 0.0]), np.zeros(3)
    tau = np.array([0.0, 0.0, -20.0])  # push down, transversal to the plane x3 = 0
    for _ in range(5000):
        th, dth = c.step(th, dth, tau, DT)
    # steady state of ë = (1−γ)τ₃/m + v:  k₁ x₃ = (1−γ) τ₃/m
    assert th[2] == pytest.approx((1 - 0.7) * (-20.0) / 10.0 / 25.0, rel=1e-3)


# ------------------------------------------------------------------ work done by the correction
def test_dynamic_inverse_is_workless_on_tangent_motion_moore_penrose_is_not(rng):
    dyn, mp = ctrl(1.0, "dynamic", "aniso"), ctrl(1.0, "moore-penrose", "aniso")
    worst_dyn, worst_mp = 0.0, 0.0
    for _ in range(200):
        th = rng.uniform(-0.5, 0.5, 3)
        J = REF.jacobian(th)
        tangent = np.linalg.svd(J)[2][-1]  # J · tangent = 0
        tau = rng.uniform(-50, 50, 3)
        for c, name in ((dyn, "dyn"), (mp, "mp")):
            t = c.evaluate(th, np.zeros(3), tau)
            power = abs(float(tangent @ (t.u - tau))) / max(np.linalg.norm(t.u - tau), 1e-12)
            if name == "dyn":
                worst_dyn = max(worst_dyn, power)
            else:
                worst_mp = max(worst_mp, power)
    assert worst_dyn < 1e-10  # correction ⟂ every tangent direction
    assert worst_mp > 0.1  # Moore–Penrose with anisotropic M pushes along Ω


def test_moore_penrose_equals_dynamic_for_isotropic_mass(rng):
    a, b = ctrl(0.7, "dynamic"), ctrl(0.7, "moore-penrose")
    for _ in range(20):
        th, dth, tau = rng.uniform(-0.5, 0.5, 3), rng.normal(size=3), rng.uniform(-50, 50, 3)
        np.testing.assert_allclose(a.input(th, dth, tau), b.input(th, dth, tau), atol=1e-10)


def test_restoring_force_independent_of_gamma(rng):
    """Paper 000 §IV-A: the restoring term A#(v − L_f²h) is a function of the state only."""
    th, dth = np.array([-0.2, -0.45, 0.02]), np.array([0.05, 0.0, 0.0])
    tau = rng.uniform(-20, 20, 3)
    r = [ctrl(g).evaluate(th, dth, tau).restoring for g in (0.3, 0.7, 1.0)]
    np.testing.assert_allclose(r[0], r[1], atol=1e-12)
    np.testing.assert_allclose(r[0], r[2], atol=1e-12)
    t0 = ctrl(0.0).evaluate(th, dth, tau)
    assert np.array_equal(t0.u, tau) and np.array_equal(t0.restoring, np.zeros(3))


# ------------------------------------------------------------------ critical points, saturation
def test_ellipse_centre_is_safe():
    """At the centre ∇h₁ = 0 with h₁ = −1 (docs/hardening.md §2): the row is masked and the escape
    pushes at the bound; 1 µm off it the row is live, its correction (≈ 250/‖J₁‖ ≈ 2.8e6 N
    unbounded) saturated at 50 N along ∇h₁ (outward). Finite and bounded everywhere."""
    c = make(1.0, max_correction=50.0)
    centre = np.array([0.0, -0.45, 0.0])
    t = c.evaluate(centre, np.zeros(3), np.zeros(3))
    assert t.masked_rows == 1 and t.escaping
    assert np.all(np.isfinite(t.u)) and np.linalg.norm(t.u) == pytest.approx(50.0, rel=1e-12)
    assert t.u[2] == 0.0  # the escape stays off the live plane row
    near = centre + np.array([1e-6, 0.0, 0.0])
    t = c.evaluate(near, np.zeros(3), np.zeros(3))
    assert t.masked_rows == 0 and t.saturated and not t.escaping
    np.testing.assert_allclose(t.u, [50.0, 0.0, 0.0], rtol=1e-12, atol=1e-9)  # along +x
    th, dth = near.copy(), np.zeros(3)
    for _ in range(3000):
        th, dth = c.step(th, dth, np.zeros(3), DT)
        u = c.last_step_info["u"]
        assert np.all(np.isfinite(u)) and np.linalg.norm(u) <= 50.0 * (1 + 1e-12)
    assert abs(REF.h(th)[0]) < 1e-3  # left the centre and reached the ellipse


def test_correction_never_exceeds_limit(rng):
    c = make(1.0, max_correction=30.0)
    for _ in range(500):
        th, dth, tau = rng.uniform(-1, 1, 3), rng.normal(scale=3, size=3), rng.uniform(-1e3, 1e3, 3)
        t = c.evaluate(th, dth, tau)
        assert np.linalg.norm(t.u - tau) <= 30.0 * (1 + 1e-12)


# ------------------------------------------------------------------ run-time parameters and errors
def test_strength_validation_keeps_previous_value():
    c = make(0.3)
    for bad in (np.nan, -0.1, 1.5, np.inf, "x"):
        with pytest.raises(ValueError, match="strength"):
            c.strength = bad
        assert c.strength == 0.3
    c.strength = 1.0
    assert c.strength == 1.0


@pytest.mark.parametrize("arg", ["theta", "dtheta", "tau"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_inputs_named_and_no_effect(arg, bad):
    c = make(1.0)
    good = {"theta": np.array([-0.2, -0.45, 0.0]), "dtheta": np.zeros(3), "tau": np.ones(3)}
    ref = c.step(good["theta"], good["dtheta"], good["tau"], DT)
    ref_u = c.last_step_info["u"]
    x = dict(good)
    x[arg] = x[arg].copy()
    x[arg][1] = bad
    with pytest.raises(rc.NonFiniteInputError, match=arg):
        c.step(x["theta"], x["dtheta"], x["tau"], DT)
    with pytest.raises(ValueError, match=arg):
        c.input(x["theta"], x["dtheta"], x["tau"])
    np.testing.assert_array_equal(c.last_step_info["u"], ref_u)  # outputs untouched
    np.testing.assert_array_equal(c.step(good["theta"], good["dtheta"], good["tau"], DT)[0], ref[0])


def test_shape_and_dt_errors():
    c = make(1.0)
    with pytest.raises(rc.ParameterError, match="theta"):
        c.step([0.0, 0.0], np.zeros(3), np.zeros(3), DT)
    with pytest.raises(rc.ParameterError, match="tau"):
        c.step(np.zeros(3), np.zeros(3), 5.0, DT)
    for bad in (0.0, -1e-3, np.nan):
        with pytest.raises(rc.ParameterError, match="dt"):
            c.step(np.zeros(3), np.zeros(3), np.zeros(3), bad)
    # lists and int arrays are converted
    th, _ = c.step([0, -0.3, 0], [0, 0, 0], np.array([1, 2, 3]), DT)
    assert th.shape == (3,)


@pytest.mark.parametrize(
    "kw, words",
    [
        (dict(inverse="pinv"), "inverse"),
        (dict(integrator="euler"), "integrator"),
        (dict(max_correction=0.0), "max_correction"),
        (dict(row_threshold=-1.0), "row_threshold"),
        (dict(strength=2.0), "strength"),
    ],
)
def test_bad_configuration(kw, words):
    base = dict(strength=1.0)
    base.update(kw)
    with pytest.raises(rc.ParameterError, match=words):
        make(**base)


def test_bad_gains_and_mismatched_sizes():
    with pytest.raises(rc.ParameterError, match="gains"):
        rc.VirtualConstraintController(
            rc.MassDamper(M3, B3), constraints.Ellipse(CENTER, AXES), (25.0, -1.0)
        )
    with pytest.raises(rc.ParameterError, match="gains"):
        rc.VirtualConstraintController(
            rc.MassDamper(M3, B3), constraints.Ellipse(CENTER, AXES), np.ones((3, 2))
        )
    with pytest.raises(rc.ParameterError, match="n = 2"):
        rc.VirtualConstraintController(
            rc.MassDamper([1.0, 1.0], [1.0, 1.0]), constraints.Ellipse(CENTER, AXES), (1.0, 1.0)
        )


def test_runtime_parameter_changes_without_recompiling():
    c = make(1.0)
    lib = c._lib.path
    c.gains = [[100.0, 20.0], [100.0, 20.0]]
    np.testing.assert_allclose(c.gains, [[100.0, 20.0], [100.0, 20.0]])
    moved = constraints.Ellipse((0.1, -0.45), AXES)
    c.set_constraint_params(moved.params)
    assert c.h([0.25, -0.45, 0.0])[0] == pytest.approx(0.0, abs=1e-14)
    assert c._lib.path == lib
    with pytest.raises(rc.ParameterError):
        c.set_constraint_params([1.0, 2.0])


def test_nonlinear_transversal_law():
    import casadi as ca

    sat = lambda h, hd: -20.0 * ca.tanh(h) - 8.0 * hd  # noqa: E731
    c = rc.VirtualConstraintController(
        rc.MassDamper(M3, B3), constraints.Ellipse(CENTER, AXES), sat
    )
    th, dth = np.array([-0.25, -0.45, 0.05]), np.zeros(3)
    for _ in range(4000):
        th, dth = c.step(th, dth, np.zeros(3), DT)
    assert np.max(np.abs(REF.h(th))) < 1e-4
    with pytest.raises(rc.ParameterError):
        c.gains  # noqa: B018


def test_virtual_bounds_in_the_loop():
    dyn = rc.MassDamper(M3, B3, bounds=rc.VirtualBounds([-1, -1, -0.01], [1, 1, 1]))
    c = rc.VirtualConstraintController(dyn, constraints.Ellipse(CENTER, AXES), GAINS, 0.0)
    th, dth = np.array([-0.15, -0.45, 0.0]), np.zeros(3)
    for _ in range(2000):
        th, dth = c.step(th, dth, np.array([0.0, 0.0, -50.0]), DT)
    assert th[2] == -0.01 and dth[2] == 0.0 and c.last_step_info["at_bound"]


def test_table_one_joint_space_case_stays_on_constraint(rng):
    case = sine14()
    c = case.controller
    th, dth = case.theta.copy(), np.zeros(14)
    worst = 0.0
    for _ in range(1000):
        th, dth = c.step(th, dth, rng.uniform(-5, 5, 14), DT)
        worst = max(worst, float(np.max(np.abs(case.reference.h(th)))))
    assert worst < 1e-9
    assert np.linalg.norm(th - case.theta) > 0.05


def test_rigid_body_dynamics_two_link_arm(rng):
    """VCAC on a 2-link planar arm M(θ)θ̈ + C + G = u: the hand kept on a circle (γ = 1)."""
    import casadi as ca

    m1, m2, l1, l2, g0 = 1.0, 0.8, 0.4, 0.35, 9.81
    lc1, lc2, I1, I2 = l1 / 2, l2 / 2, m1 * l1**2 / 12, m2 * l2**2 / 12

    def M(th):
        c2 = ca.cos(th[1])
        a = I1 + I2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
        b = I2 + m2 * (lc2**2 + l1 * lc2 * c2)
        return ca.vertcat(ca.horzcat(a, b), ca.horzcat(b, I2 + m2 * lc2**2))

    def bias(th, dth):
        hh = m2 * l1 * lc2 * ca.sin(th[1])
        C = ca.vertcat(-hh * (2 * dth[0] * dth[1] + dth[1] ** 2), hh * dth[0] ** 2)
        G = ca.vertcat(
            (m1 * lc1 + m2 * l1) * g0 * ca.cos(th[0]) + m2 * lc2 * g0 * ca.cos(th[0] + th[1]),
            m2 * lc2 * g0 * ca.cos(th[0] + th[1]),
        )
        return C + G + 0.5 * dth  # plus a little virtual damping

    arm = rc.RigidBody(2, M, bias)
    # the hand on a circle of radius 0.5 m about the shoulder: k = 1 (1 DoF left, the swing)
    hand = lambda th: ca.vertcat(  # noqa: E731
        l1 * ca.cos(th[0]) + l2 * ca.cos(th[0] + th[1]),
        l1 * ca.sin(th[0]) + l2 * ca.sin(th[0] + th[1]),
    )
    circle = constraints.Implicit(lambda th: ca.sumsqr(hand(th)) - 0.5**2, n=2)
    c = rc.VirtualConstraintController(arm, circle, (100.0, 20.0), 1.0)
    th0 = np.array([0.3, 0.0])
    # start on the circle: solve the elbow angle for |hand| = 0.5
    th0[1] = np.arccos((0.5**2 - l1**2 - l2**2) / (2 * l1 * l2))
    assert abs(circle.h(th0)[0]) < 1e-12
    th, dth, worst = th0.copy(), np.zeros(2), 0.0
    for _ in range(2000):  # 2 s of gravity plus random shoulder/elbow torques
        th, dth = c.step(th, dth, rng.uniform(-2, 2, 2), 1e-3)
        worst = max(worst, abs(float(circle.h(th)[0])))
    assert worst < 1e-9
    assert abs(th[0] - th0[0]) > 0.05  # it swung under gravity, along the circle
