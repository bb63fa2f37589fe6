"""The comparison baselines (rehabctl.control.baselines) against independent numpy oracles.

Tolerances (observed in brackets):
* penalty force vs −Jᵀ(JJᵀ)⁻¹(Kh + Bḣ) with the ellipse's hand-written h and J: 1e-9 N
  [~1e-14] (same closed form in float64);
* nearest-point force vs a closest point from scipy's bounded scalar minimisation over the
  same spline: 1e-5 N [~1e-9]: the oracle's point is accurate to ~1e-9 m (xatol), times
  K = 250 N/m, plus the Newton search's own tolerance;
* tunnel force vs a brute-force polyline projection in numpy: 1e-9 N [~1e-14];
* proxy force vs the GuidingFixture's own elastic kernel plus K_D(θ̇ − φ′ṡ): 1e-9 N;
* steps: the ZOH step vs the exact mass–damper solution with the force held, 1e-12 m; the RK4
  step vs a numpy RK4 with the oracle force, 1e-12 m [~1e-17];
* fuzzed inputs: every output finite and ‖F_c‖ ≤ max_correction·(1 + 1e-12).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

import rehabctl as rc
from rehabctl import constraints, paths
from rehabctl.bench import reference
from rehabctl.control import GuidingFixture
from rehabctl.control import baselines as bl
from rehabctl.errors import NonFiniteInputError, ParameterError

CENTER, AXES = (0.0, -0.45), (0.15, 0.20)
K, B, DT = 250.0, 100.0, 1e-3
DYN = rc.MassDamper([10.0] * 3, [15.0] * 3)
REF = reference.EllipseRef(CENTER, AXES)


def _ellipse_path():
    pts = constraints.Ellipse(CENTER, AXES).points(2001)[:-1]
    return paths.path_from_demonstration(pts, 1e-3, closed=True, cutoff=20.0)


PATH = _ellipse_path()
_CACHE: dict = {}


def ctrl(name: str, integrator: str = "rk4"):
    key = (name, integrator)
    if key not in _CACHE:
        kw = dict(integrator=integrator)
        if name == "penalty":
            c = bl.PenaltySpring(DYN, constraints.Ellipse(CENTER, AXES), K, B, **kw)
        elif name == "nearest":
            c = bl.NearestPointFixture(DYN, bl.PathParameterization(PATH), K, B, **kw)
        elif name == "sphere":
            c = bl.NearestPointFixture(DYN, bl.SphereParameterization((0, 0, 0), 0.2), K, B, **kw)
        elif name == "tunnel":
            c = bl.TunnelFixture(DYN, PATH, 0.02, K, B, inner_stiffness=30.0, samples=64, **kw)
        elif name == "proxy":
            fx = GuidingFixture(PATH, 5.0, 15.0, chi=250.0, delta=0.02, kappa=250.0)
            c = bl.ProxyFixture(DYN, fx, B, **kw)
        elif name == "admittance":
            c = bl.PlainAdmittance(DYN, **kw)
        _CACHE[key] = c
    return _CACHE[key]


coord = st.floats(-0.3, 0.3)
states = st.tuples(
    st.tuples(coord, st.floats(-0.75, -0.15), st.floats(-0.05, 0.05)),
    st.tuples(*[st.floats(-0.5, 0.5)] * 3),
    st.tuples(*[st.floats(-50, 50)] * 3),
).map(lambda t: tuple(np.array(v, dtype=float) for v in t))


# ----------------------------------------------------------------------------- oracles
def penalty_oracle(x, v):
    h, J = REF.h(x), REF.jacobian(x)
    return -J.T @ np.linalg.solve(J @ J.T, K * h + B * (J @ v))


def oracle_defined(x) -> bool:
    """JJᵀ invertible: false only near the ellipse's centre, where ∇h₁ = 0 and the oracle's
    closed form is undefined (hypothesis drew the centre itself); the fuzz test below covers
    the law's outputs there (finite, bounded)."""
    J = REF.jacobian(x)
    return np.linalg.cond(J @ J.T) < 1e12


def closest_on_path(path, x, s0):
    """argmin_s ‖φ(s) − x‖ near s0 by scipy's bounded Brent search (an independent method)."""
    L = path.length
    res = minimize_scalar(
        lambda s: float(np.sum((path.position(s) - x) ** 2)),
        bounds=(s0 - 0.02, s0 + 0.02),
        method="bounded",
        options={"xatol": 1e-12},
    )
    return float(np.mod(res.x, L))


def nearest_oracle(x, v, s):
    p, t = PATH.position(s), PATH.tangent(s)
    t = t / np.linalg.norm(t)
    vn = v - t * (t @ v)
    return -K * (x - p) - B * vn


def tunnel_oracle(x, v, c: bl.TunnelFixture):
    q = c._q
    best = (np.inf, None, None)
    for j in range(len(q) - 1):
        d = q[j + 1] - q[j]
        lam = np.clip(d @ (x - q[j]) / (d @ d), 0.0, 1.0)
        p = q[j] + lam * d
        e = float(np.sum((x - p) ** 2))
        if e < best[0]:
            best = (e, p, d / np.linalg.norm(d))
    _, p, t = best
    dist = np.linalg.norm(x - p)
    n = (x - p) / dist
    rho, kin = c.radius, c.inner_stiffness
    f = kin * dist if dist <= rho else kin * rho + c.stiffness * (dist - rho)
    return -f * n - c.damping * (v - t * (t @ v))


# ----------------------------------------------------------------------------- laws
@given(states)
def test_penalty_law_matches_the_oracle(s):
    x, v, tau = s
    assume(oracle_defined(x))
    terms = ctrl("penalty").evaluate(x, v, tau)
    expect = penalty_oracle(x, v)
    scale = np.linalg.norm(expect)
    if scale > 200.0:  # saturated at max_correction: same direction, bounded length
        assert terms.saturated
        np.testing.assert_allclose(terms.force, expect * 200.0 / scale, atol=1e-9)
    else:
        np.testing.assert_allclose(terms.force, expect, atol=1e-9)
    np.testing.assert_allclose(terms.u, tau + terms.force, atol=1e-12)


@settings(max_examples=25)
@given(states)
def test_nearest_point_law_matches_a_scipy_closest_point(s):
    x, v, tau = s
    c = ctrl("nearest")
    s_global = PATH.closest_arc_length(x)
    terms = c.evaluate(x, v, tau, z=[s_global])
    s_star = closest_on_path(PATH, x, s_global)
    ds = (terms.z_next[0] - s_star + 0.5 * PATH.length) % PATH.length - 0.5 * PATH.length
    assert abs(ds) < 1e-7
    assert 1 <= terms.info["iterations"] <= c.iterations
    expect = nearest_oracle(x, v, s_star)
    if np.linalg.norm(expect) < 199.0:
        np.testing.assert_allclose(terms.force, expect, atol=1e-5)


def test_nearest_point_warm_start_converges_from_a_cold_guess_and_counts_iterations():
    c = ctrl("nearest")
    x = np.array([0.16, -0.40, 0.0])
    s_star = PATH.closest_arc_length(x)
    warm = c.evaluate(x, np.zeros(3), np.zeros(3), z=[s_star])
    cold = c.evaluate(x, np.zeros(3), np.zeros(3), z=[s_star + 0.08])
    assert warm.info["iterations"] == 1  # converged start: one iteration confirms it
    assert cold.info["iterations"] > 1
    assert abs(cold.z_next[0] - s_star) < 1e-9
    np.testing.assert_allclose(cold.force, warm.force, atol=1e-6)


def test_nearest_point_on_the_sphere_is_the_radial_projection():
    c = ctrl("sphere")
    x, v = np.array([0.1, 0.12, 0.15]), np.array([0.05, -0.02, 0.1])
    c.reset(x)
    terms = c.evaluate(x, v, np.zeros(3))
    p = 0.2 * x / np.linalg.norm(x)
    n = x / np.linalg.norm(x)
    expect = -K * (x - p) - B * n * (n @ v)
    np.testing.assert_allclose(terms.force, expect, atol=1e-9)
    # a guess 0.3 rad away converges in a few iterations to the same point
    far = c.evaluate(x, v, np.zeros(3), z=c.z + 0.3)
    assert 1 < far.info["iterations"] <= c.iterations
    np.testing.assert_allclose(far.force, expect, atol=1e-9)


@given(states)
def test_tunnel_law_matches_a_brute_force_polyline(s):
    x, v, tau = s
    c = ctrl("tunnel")
    terms = c.evaluate(x, v, tau)
    expect = tunnel_oracle(x, v, c)
    if np.linalg.norm(expect) < 199.0:
        np.testing.assert_allclose(terms.force, expect, atol=1e-9)


def test_tunnel_profile_is_continuous_at_the_wall():
    """f(d) is continuous at d = ρ (the slope switches from K_in to K)."""
    c = ctrl("tunnel")
    q = c._q  # the sampled path: the wall lies 2 cm from this polyline
    mid = 0.5 * (q[10] + q[11])
    t = (q[11] - q[10]) / np.linalg.norm(q[11] - q[10])
    n = np.cross(t, [0.0, 0.0, 1.0])
    f = [
        np.linalg.norm(c.evaluate(mid + d * n, np.zeros(3), np.zeros(3)).force)
        for d in (0.02 - 1e-9, 0.02 + 1e-9)
    ]
    assert abs(f[1] - f[0]) < 1e-5  # slope K: 250 N/m × 2e-9 m
    assert f[0] == pytest.approx(30.0 * 0.02, rel=1e-6)  # K_in ρ


def test_proxy_force_is_the_fixture_elastic_force_and_error_damping():
    c = ctrl("proxy")
    fx = c.fixture
    x, v = np.array([0.16, -0.44, 0.005]), np.array([0.02, 0.1, 0.0])
    tau = np.array([1.0, 3.0, 0.0])
    s = PATH.closest_arc_length(x)
    z = np.array([s, 0.05])
    terms = c.evaluate(x, v, tau, z=z)
    el = fx.elastic(x, s).force
    _, d1, _ = fx.reference(s)
    np.testing.assert_allclose(terms.force, -el - B * (v - d1 * 0.05), atol=1e-9)
    # the proxy advances by the fixture's own exact step
    fx.reset(*z)
    out = fx.step(x, tau, DT)
    np.testing.assert_allclose(terms.z_next, fx.state, atol=1e-12)
    assert out.s == pytest.approx(s)


# ----------------------------------------------------------------------------- integration
def test_zoh_step_is_the_exact_mass_damper_with_the_force_held():
    c = ctrl("penalty", "zoh")
    x, v, tau = np.array([0.16, -0.45, 0.01]), np.array([0.0, 0.1, 0.0]), np.array([1.0, 2, 0])
    u = tau + penalty_oracle(x, v)
    th, dth = c.step(x, v, tau, DT)
    m, b = 10.0, 15.0
    a = b / m
    E = np.exp(-a * DT)
    phi = (1 - E) / a
    np.testing.assert_allclose(th, x + phi * v + (DT - phi) * u / b, atol=1e-12)
    np.testing.assert_allclose(dth, E * v + (1 - E) * u / b, atol=1e-12)


def test_rk4_step_reevaluates_the_law_at_every_stage():
    c = ctrl("penalty", "rk4")
    x, v, tau = np.array([0.16, -0.45, 0.01]), np.array([0.0, 0.1, 0.0]), np.array([1.0, 2, 0])

    def f(th, dth):
        return dth, (tau + penalty_oracle(th, dth) - 15.0 * dth) / 10.0

    a1, b1 = f(x, v)
    a2, b2 = f(x + DT / 2 * a1, v + DT / 2 * b1)
    a3, b3 = f(x + DT / 2 * a2, v + DT / 2 * b2)
    a4, b4 = f(x + DT * a3, v + DT * b3)
    th, dth = c.step(x, v, tau, DT)
    np.testing.assert_allclose(th, x + DT / 6 * (a1 + 2 * a2 + 2 * a3 + a4), atol=1e-12)
    np.testing.assert_allclose(dth, v + DT / 6 * (b1 + 2 * b2 + 2 * b3 + b4), atol=1e-12)


def test_plain_admittance_is_the_virtual_dynamics():
    c = ctrl("admittance")
    x, v, tau = np.array([0.1, -0.4, 0.0]), np.array([0.2, 0.0, -0.1]), np.array([5.0, -3.0, 1.0])
    assert np.all(c.evaluate(x, v, tau).force == 0.0)
    th, dth = ctrl("admittance", "zoh").step(x, v, tau, DT)
    ref = DYN.step(x, v, tau, DT)
    np.testing.assert_allclose(th, ref[0], atol=1e-15)
    np.testing.assert_allclose(dth, ref[1], atol=1e-15)


def test_step_fills_out_in_place_and_keeps_the_internal_state():
    c = ctrl("nearest")
    x = np.array([0.15, -0.45, 0.0])
    c.reset(x)
    out = (np.zeros(3), np.zeros(3))
    res = c.step(x, np.zeros(3), np.array([0.0, 5.0, 0.0]), DT, out=out)
    assert res is out
    assert c.z.shape == (1,)
    assert c.last_step_info["iterations"] >= 1


# ----------------------------------------------------------------------------- robustness
wild = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
huge_force = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@pytest.mark.parametrize("name", ["penalty", "nearest", "sphere", "tunnel", "proxy", "admittance"])
@settings(max_examples=25)
@given(
    st.tuples(*[wild] * 3).map(np.array),
    st.tuples(*[wild] * 3).map(np.array),
    st.tuples(*[huge_force] * 3).map(np.array),
)
def test_never_non_finite_and_never_beyond_the_force_bound(name, x, v, tau):
    c = ctrl(name)
    z = c.initial_state(np.clip(x, -1.0, 1.0))
    terms = c.evaluate(x, v, tau, z=z)
    assert np.all(np.isfinite(terms.force)) and np.all(np.isfinite(terms.z_next))
    assert np.linalg.norm(terms.force) <= c.max_correction * (1 + 1e-12)
    c.reset(np.clip(x, -1.0, 1.0), z)
    th, dth = c.step(x, v, tau, DT)
    assert np.all(np.isfinite(th)) and np.all(np.isfinite(dth))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_inputs_raise_naming_the_argument(bad):
    c = ctrl("tunnel")
    x = np.array([0.15, -0.45, 0.0])
    with pytest.raises(NonFiniteInputError, match="tau"):
        c.step(x, np.zeros(3), np.array([0.0, bad, 0.0]), DT)
    with pytest.raises(NonFiniteInputError, match="theta"):
        c.evaluate(np.array([bad, 0.0, 0.0]), np.zeros(3), np.zeros(3))


def test_bad_parameters_are_one_line_errors_naming_them():
    with pytest.raises(ParameterError, match="stiffness"):
        bl.PenaltySpring(DYN, constraints.Ellipse(CENTER, AXES), -1.0, B)
    with pytest.raises(ParameterError, match="iterations"):
        bl.NearestPointFixture(DYN, bl.PathParameterization(PATH), K, B, iterations=0)
    with pytest.raises(ParameterError, match="samples"):
        bl.TunnelFixture(DYN, PATH, 0.02, K, B, samples=2)
    with pytest.raises(ParameterError, match="integrator"):
        bl.PlainAdmittance(DYN, integrator="euler")
    with pytest.raises(ParameterError, match="radius"):
        ctrl("tunnel").radius = 0.0
    with pytest.raises(ParameterError, match="dt"):
        ctrl("tunnel").step(np.zeros(3), np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(ParameterError, match="chi"):
        ctrl("proxy").set_fixture_param("chi", -5.0)


def test_run_time_parameters_change_the_law_without_recompiling():
    c = ctrl("tunnel")
    x = np.array([0.20, -0.45, 0.0])  # 5 cm outside the ellipse: outside the tube
    f0 = c.evaluate(x, np.zeros(3), np.zeros(3)).force
    old = c.stiffness
    try:
        c.stiffness = 2 * old
        f1 = c.evaluate(x, np.zeros(3), np.zeros(3)).force
    finally:
        c.stiffness = old
    d = np.linalg.norm(x - PATH.position(PATH.closest_arc_length(x)))
    assert np.linalg.norm(f1) - np.linalg.norm(f0) == pytest.approx(old * (d - 0.02), rel=1e-3)


def test_vcac_tick_is_the_controller_step():
    ctrl_v = rc.VirtualConstraintController(
        DYN, constraints.Ellipse(CENTER, AXES), (25.0, 10.0), 0.7, max_correction=200.0
    )
    tick = bl.VCACTick(ctrl_v, 0.7)
    f = tick.step_function()
    x, v, tau = np.array([0.16, -0.45, 0.01]), np.array([0.0, 0.1, 0.0]), np.array([1.0, 2, 0])
    th1, dth1, _, u, info = f(x, v, np.zeros(0), tau, DT, tick.params)
    ref = ctrl_v.step(x, v, tau, DT)
    np.testing.assert_allclose(np.array(th1).ravel(), ref[0], atol=1e-15)
    np.testing.assert_allclose(np.array(dth1).ravel(), ref[1], atol=1e-15)
    np.testing.assert_allclose(np.array(u).ravel(), ctrl_v.last_step_info["u"], atol=1e-15)
    assert tick.step_info_names[-2:] == ("saturated", "at_bound")
    assert np.array(info).size == len(tick.step_info_names)
