"""The guiding virtual fixture (paper 002 eq. 5–8, 17, 24–27) against independent numpy math.

Tolerances (observed values in brackets):
* ZOH vs the closed-form solution of m s̈ + b ṡ = F over 2 s of 1 ms steps: 1e-12 m [~1e-15];
  RK4 (local error O(dt⁵)): 1e-10 [~1e-14];
* barrier and tangential spring vs eq. (24)–(26) in numpy: 1e-9 relative [~1e-15];
* saturated force magnitude = max_force to 1e-9 relative;
* potential vs the numerical integral of the force (scipy.integrate.quad): 1e-9 J;
  gradient of U vs F by central differences (h = 1e-7 m): 1e-5 N;
* assist force shifts the steady proxy velocity by F_a/b: 1e-9 m/s (ZOH is exact; the
  transient e^{−bt/m} is below 1e-13 after 10 s);
* compiled vs interpreted kernels: 1e-12.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.interpolate import BSpline

from rehabctl import paths
from rehabctl.control.fixture import FixtureOutput, GuidingFixture, saturation_radius
from rehabctl.errors import NonFiniteInputError, ParameterError

DT = 1e-3
M, B, CHI, DELTA, KAPPA, FMAX = 5.0, 15.0, 500.0, 0.02, 2000.0, 50.0


def line_path(length=2.0, start=(0.1, -0.2, 0.3), direction=(1.0, 2.0, 2.0)):
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    p0 = np.asarray(start, float)
    curve = BSpline([0.0, 0.0, 1.0, 1.0], np.stack([p0, p0 + length * u]), 1)
    return paths.reparameterize(curve, False), p0, u


@pytest.fixture(scope="module")
def line():
    return line_path()


@pytest.fixture(scope="module")
def loop():
    d = paths.figure_eight_demonstration(seed=11)
    return paths.path_from_demonstration(d.positions, d.sample_period, closed=True)


_CACHE: dict = {}


def fixture_on(path, integrator="zoh", backend="auto", **kw) -> GuidingFixture:
    """One compiled fixture per (path, integrator, backend); parameters reset on each use."""
    key = (id(path), integrator, backend)
    if key not in _CACHE:
        _CACHE[key] = GuidingFixture(
            path, M, B, CHI, DELTA, KAPPA, integrator=integrator, backend=backend
        )
    f = _CACHE[key]
    f.f_assist = 0.0
    f.force_range = 1000.0
    base = dict(mass=M, damping=B, chi=CHI, delta=DELTA, kappa=KAPPA, max_force=FMAX)
    base["max_tangential_force"] = FMAX
    for name, value in {**base, **kw}.items():
        setattr(f, name, value)
    f.reset(0.0, 0.0)
    return f


def closed_form(s0, v0, force, m, b, t):
    """s(t), ṡ(t) of m s̈ + b ṡ = F (constant F)."""
    a, v = b / m, force / b
    return s0 + v * t + (v0 - v) * (1 - math.exp(-a * t)) / a, v + (v0 - v) * math.exp(-a * t)


def oracle(xt, t, chi=CHI, delta=DELTA, kappa=KAPPA):
    """Eq. (24)–(26) as printed (no saturation), in plain numpy."""
    t = t / np.linalg.norm(t)
    x_par = np.outer(t, t) @ xt
    x_perp = xt - x_par
    z2 = x_perp @ x_perp
    return kappa * x_par + chi * delta**2 / (delta**2 - z2) * x_perp


# ------------------------------------------------------------------ proxy dynamics (eq. 7–8)
@pytest.mark.parametrize(("integrator", "tol"), [("zoh", 1e-12), ("rk4", 1e-10)])
def test_step_matches_closed_form_for_constant_force(line, integrator, tol):
    path, _p0, u = line
    f = fixture_on(path, integrator)
    f.reset(0.3, -0.05)
    force = 4.0 * u + np.array([2.0, -1.0, 0.0]) - (np.array([2.0, -1.0, 0.0]) @ u) * u
    for k in range(1, 2001):
        out = f.step(path.position(f.s), force, DT)
        s, v = closed_form(0.3, -0.05, 4.0, M, B, k * DT)
        assert f.s == pytest.approx(s, abs=tol) and f.s_dot == pytest.approx(v, abs=tol)
    assert out.tangential_force == pytest.approx(4.0, abs=1e-12)  # eq. (8): only F_∥ acts


def test_zoh_is_exact_for_any_step_length(line):
    path, _, u = line
    f = fixture_on(path, mass=0.01, damping=3.0)  # admittance limit m → 0: b dt/m = 150
    f.reset(1.0, 0.0)
    f.step(path.position(1.0), 1.5 * u, 0.5)
    s, v = closed_form(1.0, 0.0, 1.5, 0.01, 3.0, 0.5)
    assert f.s == pytest.approx(s, abs=1e-12) and f.s_dot == pytest.approx(v, abs=1e-12)


def test_reference_follows_eq5(loop):
    f = fixture_on(loop)
    f.f_assist = 3.0
    f.reset(0.2, 0.05)
    outs = [f.step(loop.position(f.s), np.zeros(3), DT) for _ in range(400)]
    xd = np.array([o.x_d for o in outs])
    s = np.array([o.s for o in outs])
    s_dot = np.array([o.s_dot for o in outs])
    phi, d1, d2 = loop.evaluate(s)
    np.testing.assert_allclose(xd, phi, atol=1e-12)
    np.testing.assert_allclose([o.xd_dot for o in outs], d1 * s_dot[:, None], atol=1e-12)
    s_ddot = (3.0 - B * s_dot) / M
    np.testing.assert_allclose([o.s_ddot for o in outs], s_ddot, atol=1e-10)
    expected = d2 * s_dot[:, None] ** 2 + d1 * s_ddot[:, None]
    np.testing.assert_allclose([o.xd_ddot for o in outs], expected, atol=1e-9)
    # and ẋ_d is the time derivative of x_d (central differences, O(dt²) ≈ 1e-7)
    fd = (xd[2:] - xd[:-2]) / (2 * DT)
    np.testing.assert_allclose(fd, [o.xd_dot for o in outs[1:-1]], atol=1e-5)


@pytest.mark.parametrize("f_assist", [1.0, -1.0, 2.5])
def test_assist_force_shifts_steady_velocity_by_f_over_b(loop, f_assist):
    f = fixture_on(loop)
    push = 3.0  # a constant tangential human force
    steady = {}
    for fa in (0.0, f_assist):
        f.f_assist = fa
        f.reset(0.1, 0.0)
        for _ in range(10_000):
            f.step(loop.position(f.s), push * loop.tangent(f.s), DT)
        steady[fa] = f.s_dot
    assert steady[0.0] == pytest.approx(push / B, abs=1e-9)
    assert steady[f_assist] - steady[0.0] == pytest.approx(f_assist / B, abs=1e-9)


def test_open_path_ends_clamp_and_zero_velocity(line):
    path, _, u = line
    f = fixture_on(path)
    f.reset(path.length - 0.01, 0.5)
    for _ in range(200):
        out = f.step(path.position(f.s), 20.0 * u, DT)
    assert f.s == path.length and f.s_dot == 0.0 and out.at_end
    assert out.s_ddot == 0.0 and np.all(out.xd_ddot == 0.0)  # resting against the end
    out = f.step(path.position(f.s), -20.0 * u, DT)  # pulling back frees it
    assert f.s < path.length and f.s_dot < 0.0 and not out.at_end
    f.reset(0.0, 0.0)
    f.step(path.position(0.0), -5.0 * u, DT)
    assert f.state == (0.0, 0.0)


def test_closed_path_wraps_and_counts_laps(loop):
    f = fixture_on(loop)
    f.f_assist = 10.0  # steady 0.67 m/s: three seam crossings in 3 s
    s0 = loop.length - 0.05
    f.reset(s0, 0.5)
    prev = f.step(loop.position(f.s), np.zeros(3), DT).copy()
    for _ in range(2999):
        out = f.step(loop.position(f.s), np.zeros(3), DT)
        assert 0.0 <= out.s <= loop.length
        assert np.linalg.norm(out.x_d - prev.x_d) < 1.01 * max(out.s_dot, prev.s_dot) * DT
        prev = out.copy()
    unwrapped, _ = closed_form(s0, 0.5, 10.0, M, B, 3000 * DT)
    assert f.laps == 3
    assert f.s + f.laps * loop.length == pytest.approx(unwrapped, abs=1e-9)


def test_figure_eight_crossing_is_passed_on_its_branch(loop):
    """The proxy is driven through both crossings by the human force along the path; the
    reference never jumps to the other branch (parameterisation by s, not nearest point)."""
    f = fixture_on(loop)
    center = np.array([0.5, 0.0, 0.3])
    f.reset(0.0, 0.1)
    tangents, near = [], 0
    out = FixtureOutput()
    for _ in range(12_000):
        x = f.reference()[0]
        f.step(x, 3.0 * loop.tangent(f.s), DT, out)
        tangents.append(out.tangent.copy())
        near += np.linalg.norm(out.x_d - center) < 5e-3
    t = np.array(tangents)
    turn = np.arccos(np.clip(np.sum(t[1:] * t[:-1], axis=1), -1, 1))
    assert near > 10  # the centre was crossed
    assert np.max(turn) < 0.2 * DT * 40  # ≤ |φ″| ṡ dt with |φ″| < 40 m⁻¹, ṡ ≤ 0.2 m/s
    assert f.laps >= 1


# ------------------------------------------------------------------ elastic force (eq. 24–27)
def random_offsets(rng, path, n, zmax):
    for _ in range(n):
        s = rng.uniform(0, path.length)
        phi, d1, _ = path.evaluate(s)
        t = d1 / np.linalg.norm(d1)
        nrm = np.cross(t, rng.standard_normal(3))
        nrm /= np.linalg.norm(nrm)
        xt = rng.uniform(0, zmax) * nrm + rng.uniform(-0.01, 0.01) * t
        yield s, phi, t, xt


def test_barrier_matches_eq26(loop, rng):
    f = fixture_on(loop)
    zs = f.saturation_radius
    for s, phi, t, xt in random_offsets(rng, loop, 300, 0.999 * zs):
        el = f.elastic(phi + xt, s)
        ref = oracle(xt, t)
        np.testing.assert_allclose(el.force, ref, rtol=1e-9, atol=1e-12)
        assert not (el.barrier_saturated or el.breached or el.tangential_saturated)
        x_perp = xt - (t @ xt) * t
        assert el.normal_deviation == pytest.approx(np.linalg.norm(x_perp), rel=1e-12, abs=1e-15)


def test_saturation_radius():
    for chi, delta, fmax in [(100, 0.01, 50), (2500, 0.03, 10), (500, 0.02, 1e4)]:
        zs = saturation_radius(chi, delta, fmax)
        assert 0 < zs < delta
        assert chi * delta**2 * zs / (delta**2 - zs**2) == pytest.approx(fmax, rel=1e-12)


def test_barrier_saturates_near_and_beyond_delta_with_flags(loop, rng):
    f = fixture_on(loop)
    zs = f.saturation_radius
    for z in [zs * (1 + 1e-9), 0.5 * (zs + DELTA), DELTA * (1 + 1e-9), 1.5 * DELTA, 10.0, 1e6]:
        for s, phi, t, _xt in random_offsets(rng, loop, 5, 0.0):
            nrm = np.cross(t, rng.standard_normal(3))
            nrm /= np.linalg.norm(nrm)
            el = f.elastic(phi + z * nrm, s)
            f_perp = el.force - (t @ el.force) * t
            assert np.linalg.norm(f_perp) == pytest.approx(FMAX, rel=1e-9)
            assert f_perp @ nrm > 0  # along x̃_⊥: a restoring −F_el, never a negative stiffness
            assert el.barrier_saturated
            assert el.breached == (z > DELTA)
    f.max_force = 20.0  # run-time change, no recompilation
    assert f.saturation_radius < zs
    s, phi, t, _ = next(random_offsets(rng, loop, 1, 0.0))
    nrm = np.cross(t, [0.0, 0.0, 1.0])
    nrm /= np.linalg.norm(nrm)
    assert np.linalg.norm(f.elastic(phi + 0.019 * nrm, s).force) == pytest.approx(20.0)


def test_tangential_spring_saturates(line):
    path, _p0, u = line
    f = fixture_on(path, max_tangential_force=5.0)
    el = f.elastic(path.position(1.0) + 0.01 * u, 1.0)
    np.testing.assert_allclose(el.force, 5.0 * u, atol=1e-12)  # κ·0.01 = 20 N > 5 N
    assert el.tangential_saturated and not el.barrier_saturated


def test_potential_is_the_integral_of_the_force(loop, rng):
    f = fixture_on(loop)
    s, phi, t, _ = next(random_offsets(rng, loop, 1, 0.0))
    nrm = np.cross(t, rng.standard_normal(3))
    nrm /= np.linalg.norm(nrm)

    def f_perp(z):
        return f.elastic(phi + z * nrm, s).force @ nrm

    zs = f.saturation_radius
    for z in [0.3 * DELTA, 0.99 * zs, 1.2 * DELTA]:
        integral, _ = quad(f_perp, 0.0, z, points=[zs] if z > zs else None, epsabs=1e-13)
        el = f.elastic(phi + z * nrm, s)
        assert el.potential_normal == pytest.approx(integral, abs=1e-9)
        assert el.potential_tangential == pytest.approx(0.0, abs=1e-20)
    z = 0.7 * zs  # eq. (27) as printed inside the saturation radius
    eq27 = 0.5 * CHI * DELTA**2 * math.log(DELTA**2 / (DELTA**2 - z**2))
    assert f.potential(phi + z * nrm, s) == pytest.approx(eq27, rel=1e-12)
    # the force is the gradient of U in every direction (−∇U restores), saturated or not
    for radius in (0.5 * zs, 1.5 * DELTA):
        x = phi + radius * nrm + 0.003 * t
        grad = np.zeros(3)
        for i in range(3):
            e = np.zeros(3)
            e[i] = 1e-7
            grad[i] = (f.potential(x + e, s) - f.potential(x - e, s)) / 2e-7
        np.testing.assert_allclose(grad, f.elastic(x, s).force, atol=1e-5)


finite = st.floats(allow_nan=False, allow_infinity=False)
vec3 = st.lists(finite, min_size=3, max_size=3).map(np.array)


@example(np.array([0.0, 1.79575898e308, 1.79575898e308]), np.zeros(3), 1.0, 0.0, 0.0, False)
@given(vec3, vec3, st.floats(1e-6, 1.0), st.floats(0, 1), st.floats(-10, 10), st.booleans())
def test_never_nan_for_any_finite_input(loop, x, force, dt, frac, s_dot, near):
    path = loop
    f = fixture_on(path)
    f.reset(frac * path.length, s_dot)
    if near:  # also probe the neighbourhood of the path and of the barrier
        x = path.position(f.s) + np.clip(x, -1, 1) * DELTA
    out = f.step(x, force, dt)
    for arr in (out.x_d, out.xd_dot, out.xd_ddot, out.elastic_force, out.tangent):
        assert np.all(np.isfinite(arr))
    assert np.all(np.isfinite(f.state)) and 0.0 <= f.s <= path.length
    t = out.tangent
    f_perp = out.elastic_force - (t @ out.elastic_force) * t
    assert np.linalg.norm(f_perp) <= FMAX * (1 + 1e-9)
    assert abs(t @ out.elastic_force) <= FMAX * (1 + 1e-9)
    assert out.safety_event == (out.barrier_saturated or out.breached or out.force_clipped)
    if np.max(np.abs(force)) > 2000.0:  # then ‖F‖ > force_range = 1000 N
        assert out.force_clipped and abs(out.tangential_force) <= 1000.0 * (1 + 1e-9)


# ------------------------------------------------------------------ storage function (eq. 17)
def test_storage_function_and_its_missing_term(loop, rng):
    f = fixture_on(loop)
    M_A = np.array([[3.0, 0.2, 0.0], [0.2, 2.0, 0.1], [0.0, 0.1, 4.0]])
    for s, phi, _t, xt in random_offsets(rng, loop, 20, 0.9 * f.saturation_radius):
        s_dot = rng.uniform(-0.3, 0.3)
        x_dot = rng.standard_normal(3) * 0.1
        st_ = f.storage(phi + xt, x_dot, M_A, state=(s, s_dot))
        el = f.elastic(phi + xt, s)
        e_dot = x_dot - loop.tangent(s) * s_dot
        assert st_.proxy_kinetic == pytest.approx(0.5 * M * s_dot**2, rel=1e-12)
        assert st_.error_kinetic == pytest.approx(0.5 * e_dot @ M_A @ e_dot, rel=1e-12)
        assert st_.total == pytest.approx(
            st_.proxy_kinetic + st_.error_kinetic + el.potential, rel=1e-12
        )
        # ∂U/∂s at fixed x = −F_elᵀφ′ (through x̃) + the curvature term the paper omits
        h = 1e-6
        dU = (f.potential(phi + xt, s + h) - f.potential(phi + xt, s - h)) / (2 * h)
        expected = dU * s_dot + el.force @ loop.tangent(s) * s_dot
        assert st_.curvature_power == pytest.approx(expected, abs=1e-6)


def test_curvature_term_vanishes_on_a_straight_path(line):
    path, _, _u = line
    f = fixture_on(path)
    x = path.position(1.0) + np.array([0.003, -0.004, 0.002])
    st_ = f.storage(x, np.ones(3) * 0.1, np.eye(3), state=(1.0, 0.2))
    assert st_.curvature_power == pytest.approx(0.0, abs=1e-12)


# ------------------------------------------------------------------ validation
def test_bad_inputs_raise_naming_the_argument_and_change_nothing(loop):
    f = fixture_on(loop)
    f.reset(0.4, 0.1)
    x = loop.position(0.4)
    for args, err, name in [
        ((np.array([np.nan, 0, 0]), np.zeros(3), DT), NonFiniteInputError, "'x'"),
        ((x, np.array([0, np.inf, 0]), DT), NonFiniteInputError, "'force'"),
        ((x, np.zeros(3), float("nan")), ParameterError, "'dt'"),
        ((x, np.zeros(3), 0.0), ParameterError, "'dt'"),
        ((x, np.zeros(3), -1e-3), ParameterError, "'dt'"),
        ((x[:2], np.zeros(3), DT), ParameterError, "'x'"),
    ]:
        with pytest.raises(err, match=name):
            f.step(*args)
        assert f.state == (0.4, 0.1) and f.laps == 0
    for name, value in [
        ("mass", 0.0), ("damping", -1.0), ("chi", float("nan")), ("delta", 0.0),
        ("kappa", -1.0), ("max_force", float("inf")), ("f_assist", 5000.0),
    ]:  # fmt: skip
        before = getattr(f, name)
        with pytest.raises(ParameterError, match=name):
            setattr(f, name, value)
        assert getattr(f, name) == before
    with pytest.raises(ParameterError, match="'path'"):
        GuidingFixture("not a path", M, B, CHI, DELTA, KAPPA)
    with pytest.raises(ParameterError, match="'s'"):
        fixture_on(line_path()[0]).reset(10.0)


def test_compiled_and_interpreted_kernels_agree(loop, rng):
    fc = fixture_on(loop)
    fi = fixture_on(loop, backend="interpreted")
    for f in (fc, fi):
        f.f_assist = 1.0
        f.reset(0.3, 0.05)
    for _ in range(50):
        x = loop.position(fc.s) + rng.normal(0, 0.01, 3)
        force = rng.normal(0, 5, 3)
        a = fc.step(x, force, DT)
        b = fi.step(x, force, DT)
        np.testing.assert_allclose(a._buf, b._buf, rtol=1e-12, atol=1e-12)
    assert fc.backend == "compiled" and fi.backend == "interpreted"


def test_export_c(tmp_path, line):
    f = fixture_on(line[0])
    c, h = f.export_c(tmp_path, "fx")
    header = h.read_text()
    assert "fx_step" in header and "FX_STEP_IN_FORCE" in header and "max_force" in header
    assert c.stat().st_size > 1000
