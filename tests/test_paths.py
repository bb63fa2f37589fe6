"""Paths by demonstration (paper 002 eq. 28–29, arc length of §III).

Tolerances (observed values in brackets):
* arc length: max |‖φ′‖ − 1| ≤ 1e-6, the requested tolerance, on 200k random s [≈1e-7];
* φ′ᵀφ″ = ½ d‖φ′‖²/ds ≤ 3e-3 m⁻¹ (curvature up to ~32 m⁻¹ on the figure-eight) [≤1.3e-3],
  and where ‖φ″‖ > 10 m⁻¹ the angle between them is 90° within 1e-4 rad [≤4e-5];
* clean helix interpolated (λ = 0): φ(s) equals the analytic unit-speed helix to 1e-9 m [6e-11];
* noise → 0 with a 20 Hz smoothing: fit within 1e-7 m of the clean recording [1e-8];
* periodic fit vs SciPy's open smoothing spline on the loop repeated three times (middle
  copy; the open fit's end effects decay over a few hundred samples): 1e-6 m [4e-8];
* save → load: bit-exact.
"""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.interpolate import BSpline, make_smoothing_spline

from rehabctl import paths
from rehabctl.errors import ParameterError

TS = 1e-3


@pytest.fixture(scope="module")
def demo():
    return paths.figure_eight_demonstration(seed=3)


@pytest.fixture(scope="module")
def loop(demo):
    return paths.path_from_demonstration(demo.positions, demo.sample_period, closed=True)


@pytest.fixture(scope="module")
def open_path():
    d = paths.figure_eight_demonstration(seed=4, closed=False, plane="vertical")
    return paths.path_from_demonstration(d.positions, d.sample_period, closed=False)


def helix(n_turns=2.0, r=0.1, c=0.02, duration=6.0):
    """Samples of a helix at non-uniform speed and the analytic arc-length helix."""
    t = np.arange(round(duration / TS) + 1) * TS
    th = 2 * np.pi * n_turns * t / duration + 0.5 * np.sin(2 * np.pi * t / duration)
    pts = np.stack([r * np.cos(th), r * np.sin(th), c * th], axis=1)
    rate = math.hypot(r, c)

    def exact(s):
        a = np.asarray(s) / rate
        return np.stack([r * np.cos(a), r * np.sin(a), c * a], axis=-1)

    return pts, (th[-1] - th[0]) * rate, exact


# ------------------------------------------------------------------ fit (eq. 28–29)
def test_clean_helix_is_reproduced_in_arc_length():
    pts, length, exact = helix()
    path = paths.path_from_demonstration(pts, TS, lam=0.0)
    assert not path.closed
    assert path.length == pytest.approx(length, rel=1e-9)
    s = np.linspace(0.0, path.length, 3001)
    assert np.max(np.linalg.norm(path.position(s) - exact(s), axis=1)) < 1e-9


def test_fit_converges_to_the_known_curve_as_noise_vanishes():
    lam = paths.lam_from_cutoff(20.0, TS)
    errors = []
    for noise in (1e-4, 1e-5, 0.0):
        d = paths.figure_eight_demonstration(seed=5, noise=noise)
        fit = paths.smoothing_fit(d.positions, TS, lam, closed=True)
        errors.append(np.max(np.linalg.norm(fit.curve(d.time) - d.clean, axis=1)))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-7
    # and the arc-length path lies on the curve: distance of curve points to the path
    path = paths.reparameterize(fit.curve, True)
    for q in d.clean[::400]:
        s = path.closest_arc_length(q)
        assert np.linalg.norm(path.position(s) - q) < 1e-7


def test_noisy_recording_is_smoothed_below_the_noise(demo, loop):
    fit = paths.smoothing_fit(demo.positions, TS, paths.lam_from_cutoff(2.0, TS), closed=True)
    err = np.linalg.norm(fit.curve(demo.time) - demo.clean, axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.3 * demo.parameters["noise"] * math.sqrt(3)
    assert loop.metadata["max_deviation_from_fit"] < 1e-6


@pytest.mark.parametrize("closed", [False, True])
def test_fit_minimises_eq29(demo, rng, closed):
    q = demo.positions[::20]  # 400 samples at 20 ms
    ts = 20 * TS
    w = rng.uniform(0.5, 2.0, len(q))
    fit = paths.smoothing_fit(q, ts, 1e-3, weights=w, closed=closed)
    j0 = fit.objective()
    c = fit.curve
    for _ in range(5):
        dc = 1e-4 * rng.standard_normal(c.c.shape)
        if closed:  # keep the perturbation periodic
            n = len(q)
            dc[n:] = dc[: len(dc) - n]
        pert = BSpline(c.t, c.c + dc, c.k, extrapolate=c.extrapolate)
        assert fit.objective(pert) > j0
    assert fit.objective(BSpline(c.t, c.c * 1.001, c.k, extrapolate=c.extrapolate)) > j0


def test_periodic_fit_matches_scipy_on_the_repeated_loop(demo):
    lam = paths.lam_from_cutoff(2.0, TS)
    fit = paths.smoothing_fit(demo.positions, TS, lam, closed=True)
    n = len(demo.positions)
    tiled = make_smoothing_spline(
        np.arange(3 * n) * TS, np.concatenate([demo.positions] * 3), lam=lam
    )
    u = np.arange(n) * TS
    assert np.max(np.abs(fit.curve(u) - tiled(u + n * TS))) < 1e-6


def test_open_fit_is_scipys_smoothing_spline(demo):
    q = demo.positions
    fit = paths.smoothing_fit(q, TS, 0.04, closed=False)
    ref = make_smoothing_spline(np.arange(len(q)) * TS, q, lam=0.04)
    u = np.linspace(0, (len(q) - 1) * TS, 997)
    np.testing.assert_allclose(fit.curve(u), ref(u), rtol=0, atol=1e-14)


def test_lam_from_cutoff_halves_the_cutoff_frequency():
    fc, n = 2.0, 10_000  # 10 s, 20 whole periods: a periodic fit is an exact circulant filter
    t = np.arange(n) * TS
    q = np.stack([np.sin(2 * np.pi * fc * t), np.zeros(n), np.zeros(n)], axis=1)
    fit = paths.smoothing_fit(q, TS, paths.lam_from_cutoff(fc, TS), closed=True)
    gain = np.max(np.abs(fit.curve(t)[:, 0]))
    assert gain == pytest.approx(0.5, abs=0.01)


# ------------------------------------------------------------------ arc length
@pytest.mark.parametrize("which", ["loop", "open_path"])
def test_unit_speed_along_the_whole_path(request, rng, which):
    path = request.getfixturevalue(which)
    s = np.concatenate([rng.uniform(0, path.length, 200_000), [0.0, path.length]])
    speed = np.linalg.norm(path.tangent(s), axis=1)
    assert np.max(np.abs(speed - 1.0)) <= 1e-6
    assert path.speed_error <= 1e-6
    assert path.metadata["speed_error"] <= 1e-6


@pytest.mark.parametrize("which", ["loop", "open_path"])
def test_curvature_is_orthogonal_to_tangent(request, rng, which):
    path = request.getfixturevalue(which)
    s = rng.uniform(0, path.length, 50_000)
    _, d1, d2 = path.evaluate(s)
    dot = np.abs(np.sum(d1 * d2, axis=1))
    kappa = np.linalg.norm(d2, axis=1)
    assert np.max(dot) < 3e-3
    bent = kappa > 10.0
    assert np.count_nonzero(bent) > 100  # the check is not vacuous
    assert np.max(dot[bent] / kappa[bent]) < 1e-4  # angle within 1e-4 rad of 90°


def test_tighter_tolerance_is_met(demo):
    path = paths.path_from_demonstration(
        demo.positions, TS, closed=True, tolerance=1e-8, spacing=5e-3
    )
    assert path.speed_error <= 1e-8


def test_closed_path_is_c2_across_the_seam(loop):
    L = loop.length
    for eps in (1e-7, 1e-9):
        before = loop.evaluate(L - eps)
        after = loop.evaluate(eps)
        for nu, (a, b) in enumerate(zip(before, after, strict=True)):
            # difference over a 2ε step, bounded by the next derivative (|φ‴| < 2e4 m⁻²)
            assert np.linalg.norm(a - b) < 2 * eps * [2.0, 40.0, 2e4][nu]
    s = np.linspace(-2 * L, 2 * L, 1001)
    np.testing.assert_allclose(loop.position(s), loop.position(s + L), atol=1e-12)
    np.testing.assert_allclose(loop.curvature(s), loop.curvature(s + 3 * L), atol=1e-7)


def test_open_path_clamps_outside(open_path):
    L = open_path.length
    np.testing.assert_array_equal(open_path.position(-1.0), open_path.position(0.0))
    np.testing.assert_array_equal(open_path.position(L + 1.0), open_path.position(L))


def test_figure_eight_crosses_itself(loop, demo):
    center = np.array(demo.parameters["center"])
    s = np.linspace(0, loop.length, 20_001)
    d = np.linalg.norm(loop.position(s) - center, axis=1)
    near = s[d < 2e-3]
    branches = near[np.diff(near, prepend=near[0]) > 0.1 * loop.length]
    assert len(branches) == 1  # two separate visits of the centre
    s1, s2 = near[0], branches[0]
    t1, t2 = loop.tangent(s1), loop.tangent(s2)
    assert abs(t1 @ t2) < math.cos(math.radians(30))  # genuinely crossing branches


# ------------------------------------------------------------------ symbolic
@pytest.mark.parametrize("which", ["loop", "open_path"])
def test_casadi_function_is_the_same_spline(request, rng, which):
    path = request.getfixturevalue(which)
    f = path.casadi_function("phi")
    s = np.concatenate([rng.uniform(-0.5, path.length + 0.5, 200), [0.0, path.length]])
    for si in s:
        out = [np.array(o).ravel() for o in f(si)]
        for a, b in zip(out, path.evaluate(si), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.abs(b).max()))
    # usable in an SX graph (as one call node) so that kernels can be generated
    x = ca.SX.sym("s")
    g = ca.Function("g", [x], [ca.vertcat(*f(x))])
    assert g.n_instructions() < 20


# ------------------------------------------------------------------ files
def test_save_load_roundtrip_is_exact(tmp_path, loop, open_path, rng):
    for path in (loop, open_path):
        file = tmp_path / "p.json"
        path.save(file)
        data = json.loads(file.read_text())
        assert data["format"] == "rehabctl.path" and data["version"] == 1
        back = paths.Path.load(file)
        assert back == path
        assert back.length == path.length and back.closed == path.closed
        s = rng.uniform(0, path.length, 1000)
        for a, b in zip(back.evaluate(s), path.evaluate(s), strict=True):
            np.testing.assert_array_equal(a, b)
        assert back.metadata == path.metadata


def test_load_rejects_bad_files(tmp_path, loop):
    data = loop.to_dict()
    for key, value, match in [
        ("version", 99, "version"),
        ("format", "other", "format"),
        ("length", 1.0, "length"),
    ]:
        bad = dict(data, **{key: value})
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(ParameterError, match=match):
            paths.Path.load(tmp_path / "bad.json")
    stretched = dict(data, coefficients=(np.array(data["coefficients"]) * 1.1).tolist())
    with pytest.raises(ParameterError, match="arc length"):
        paths.Path.from_dict(stretched)
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(ParameterError, match="JSON"):
        paths.Path.load(tmp_path / "junk.json")


# ------------------------------------------------------------------ validation and helpers
def test_inputs_are_validated(demo):
    q = demo.positions.copy()
    q[10, 1] = np.nan
    with pytest.raises(ParameterError, match="positions"):
        paths.path_from_demonstration(q, TS)
    with pytest.raises(ParameterError, match="positions"):
        paths.path_from_demonstration(demo.positions[:, :2], TS)
    with pytest.raises(ParameterError, match="weights"):
        paths.smoothing_fit(demo.positions, TS, 0.1, weights=np.zeros(len(q)))
    with pytest.raises(ParameterError, match="lam"):
        paths.smoothing_fit(demo.positions, TS, -1.0)
    with pytest.raises(ParameterError, match="sample_period"):
        paths.smoothing_fit(demo.positions, 0.0, 0.1)
    still = np.tile([0.1, 0.2, 0.3], (50, 1))
    with pytest.raises(ParameterError, match="does not move"):
        paths.path_from_demonstration(still, TS, lam=0.0)
    t = np.arange(200) * TS  # stops dead at t = 0.1 s and turns back: a cusp
    back = np.stack([(t - 0.1) ** 2, np.zeros_like(t), np.zeros_like(t)], axis=1)
    fit = paths.smoothing_fit(back, TS, 0.0)
    with pytest.raises(ParameterError, match="cusp"):
        paths.reparameterize(fit.curve, False, max_segments=4096)


def test_demonstration_generator():
    a = paths.figure_eight_demonstration(seed=7)
    b = paths.figure_eight_demonstration(seed=7)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.positions.shape == (8000, 3)
    ext = np.ptp(a.clean, axis=0)
    assert ext[0] == pytest.approx(0.30, abs=1e-6) and ext[1] == pytest.approx(0.15, abs=1e-6)
    assert ext[2] == 0.0  # horizontal plane
    v = np.linalg.norm(np.diff(a.clean, axis=0), axis=1) / TS
    assert v.max() / v.min() > 2.0  # non-uniform speed
    noise = a.positions - a.clean
    assert np.std(noise) == pytest.approx(5e-4, rel=0.05)
    vert = paths.figure_eight_demonstration(plane="vertical", noise=0.0)
    assert np.ptp(vert.clean[:, 1]) == 0.0 and np.ptp(vert.clean[:, 2]) == pytest.approx(0.15)


@pytest.fixture(scope="module")
def short_helix():
    pts, _, _ = helix(n_turns=1.0, duration=1.0)
    return paths.path_from_demonstration(pts, TS, lam=0.0)


@given(st.floats(-math.pi, math.pi), st.floats(-1, 1), st.floats(-1, 1))
def test_rigid_transform_keeps_arc_length(short_helix, angle, px, py):
    path = short_helix
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    moved = path.transformed(R, (px, py, 0.0))
    assert moved.length == path.length
    assert moved.speed_error < 1e-6
    u = np.linspace(0, path.length, 50)
    np.testing.assert_allclose(moved.position(u), path.position(u) @ R.T + [px, py, 0], atol=1e-12)
