"""Movement measures against values computed by hand on synthetic signals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from rehabctl.errors import ParameterError
from rehabctl.sessions import measures as ms

# ----------------------------------------------------------------------------- references
# Minimum-jerk reach of amplitude A over T: v(t) = (A/T) p(t/T), p(τ) = 30 τ²(1 − τ)².
# Its Fourier transform in closed form (repeated integration by parts, p, p′ vanish at both
# ends; p″(0) = p″(1) = 60, p‴(0) = −360, p‴(1) = 360, p⁗ = 720), for T = 1, A = 1:
#   V(ω) = 60(1 − e^{−iω})/(iω)³ − 360(1 + e^{−iω})/(iω)⁴ + 720(1 − e^{−iω})/(iω)⁵, V(0) = 1.


def min_jerk_spectrum(f: np.ndarray) -> np.ndarray:
    w = 2 * np.pi * np.asarray(f, dtype=complex)
    iw, e = 1j * w, np.exp(-1j * w)
    return 60 * (1 - e) / iw**3 - 360 * (1 + e) / iw**4 + 720 * (1 - e) / iw**5


def sparc_from_spectrum(mag, f_max: float = 10.0, threshold: float = 0.05) -> float:
    """SPARC by its continuous definition from a normalised magnitude spectrum given as a
    function (no FFT): cut-off where it last crosses the threshold below f_max, arc length of
    the curve (f/f_c, |V̂|) by a 200 001-point polyline."""
    # the closed forms cancel catastrophically near f = 0: start at 0.02 Hz after the exact
    # V̂(0) = 1 (the curve drops by < 1e-3 on [0, 0.02] Hz: one chord is exact to 1e-9)
    grid = np.linspace(0.02, f_max, 20001)
    above = np.nonzero(mag(grid) >= threshold)[0]
    last = above[-1]
    fc = brentq(lambda f: mag(f) - threshold, grid[last], grid[last + 1])
    f = np.r_[0.0, np.linspace(0.02, fc, 200001)]
    m = np.r_[1.0, mag(f[1:])]
    return float(-np.sum(np.hypot(np.diff(f) / fc, np.diff(m))))


def sparc_on_the_algorithms_grid(mag, n: int, fs: float) -> float:
    """The published algorithm's discretisation (frequency grid k·fs/nfft, nfft =
    2^(⌈log₂n⌉+4); points from the first to the last ≥ 0.05 at f ≤ 10 Hz; chords normalised
    by that band) applied to the closed-form spectrum: an oracle for the FFT, the padding and
    the normalisation."""
    nfft = 2 ** (math.ceil(math.log2(n)) + 4)
    f = np.arange(nfft // 2 + 1) * fs / nfft
    f = f[f <= 10.0]
    m = np.r_[1.0, mag(f[1:])]
    idx = np.nonzero(m >= 0.05)[0]
    f, m = f[idx[0] : idx[-1] + 1], m[idx[0] : idx[-1] + 1]
    return float(-np.sum(np.hypot(np.diff(f) / (f[-1] - f[0]), np.diff(m))))


def min_jerk(T: float, A: float, fs: float):
    n = round(T * fs)  # sample intervals: N = n + 1 samples, v = 0 at both ends
    t = np.arange(n + 1) / fs
    tau = t / T
    v = (A / T) * 30 * tau**2 * (1 - tau) ** 2
    return t, v


# LDLJ of the continuous reach: v_peak = (A/T)·30/16, v″ = (A/T³)·60 q(τ), q = 1 − 6τ + 6τ²,
# ∫₀¹ q² dτ = 1/5, so ∫₀ᵀ v″² dt = 720 A²/T⁵ and T³/v_peak² · 720 A²/T⁵ = 1024/5 for any A, T.
LDLJ_MIN_JERK = -math.log(1024 / 5)


def second_difference_sum(n: int) -> float:
    """(1/n) Σ_{k=1}^{n−1} g(k/n)² / 3600 in closed form, g the second difference of the
    sampled minimum-jerk speed divided by dt² and by A/T³.

    The central second difference of the quartic p(τ) = 30τ²(1 − τ)² is exact up to its
    fourth derivative: g = p″ + p⁗/(12n²) = 60(q + ε), ε = 1/n². Euler–Maclaurin is finite
    for the quartic f = (q + ε)² (B₂ = 1/6, B₄ = −1/30, the end samples removed):
    (1/n) Σ₁ⁿ⁻¹ f(k/n) = ∫f − (f(0) + f(1))/(2n) + (f′(1) − f′(0))/(12n²)
    − (f‴(1) − f‴(0))/(720n⁴), with ∫f = 1/5 + ε² (∫q = 0), f(0) = f(1) = (1 + ε)²,
    f′(1) − f′(0) = 24(1 + ε), f‴ = 6 q′ q″ = 72 q′ so f‴(1) − f‴(0) = 864.
    """
    e = 1.0 / n**2
    return 0.2 + e**2 - (1 + e) ** 2 / n + 2 * (1 + e) / n**2 - 1.2 / n**4


def peak_factor(n: int) -> float:
    """max_k p(k/n) / p(1/2): 1 if the midpoint is a sample (n even), else the samples next
    to it, τ = 1/2 ± 1/(2n), where τ(1 − τ) = (1 − 1/n²)/4."""
    return 1.0 if n % 2 == 0 else (1 - 1 / n**2) ** 2


def ldlj_sampled_min_jerk(n: int) -> float:
    """The authors' LDLJ of a minimum-jerk reach sampled with n intervals, by hand: T = N/fs
    = (n + 1)·dt, Σ‖Δ²v/dt²‖²·dt = (A²/T⁵)·3600·second_difference_sum(n), so
    LDLJ = −ln( (1 + 1/n)³ · 1024 · second_difference_sum(n) / peak_factor(n)² )."""
    return -math.log((1 + 1 / n) ** 3 * 1024 * second_difference_sum(n) / peak_factor(n) ** 2)


# ----------------------------------------------------------------------------- smoothness
@pytest.mark.parametrize(("T", "fs"), [(0.8, 100.0), (1.0, 1000.0), (2.5, 100.0)])
def test_sparc_of_a_minimum_jerk_reach_matches_its_closed_form_spectrum(T, fs):
    _, v = min_jerk(T, 0.25, fs)

    def mag(f):  # the reach's spectrum at frequency f [Hz]: V(fT), normalised
        return np.abs(min_jerk_spectrum(np.asarray(f) * T))

    # the continuous definition gives −1.408 for every duration and amplitude; the published
    # algorithm's frequency grid and "last bin above the threshold" rule give −1.402 (the
    # value often quoted as ≈ −1.6 is not what this algorithm yields for a minimum-jerk reach)
    assert sparc_from_spectrum(lambda f: np.abs(min_jerk_spectrum(f))) == pytest.approx(
        -1.408, abs=1e-3
    )
    oracle = sparc_on_the_algorithms_grid(mag, len(v), fs)
    assert oracle == pytest.approx(-1.402, abs=2e-3)
    # FFT of the sampled reach vs its exact transform on the same grid (aliasing at
    # f ≤ 10 Hz and the discrete end samples leave < 1e-4)
    assert ms.sparc(v, fs) == pytest.approx(oracle, abs=1e-4)
    assert ms.sparc(v, fs) == pytest.approx(sparc_from_spectrum(mag), abs=1e-2)


@pytest.mark.parametrize(
    ("T", "fs"), [(1.0, 100.0), (0.8, 100.0), (0.33, 100.0), (1.0, 1000.0), (2.5, 100.0)]
)
def test_ldlj_of_a_sampled_minimum_jerk_reach_equals_its_closed_form(T, fs):
    t, v = min_jerk(T, 0.25, fs)
    n = round(T * fs)
    vel = np.column_stack([v * np.cos(0.3), v * np.sin(0.3), np.zeros_like(v)])  # straight
    got = ms.ldlj(t, vel)
    # the sampled sequence by hand (exact: only floating-point rounding is left)
    assert got == pytest.approx(ldlj_sampled_min_jerk(n), abs=1e-10)
    # against the continuous −ln(1024/5): T = N/fs counts one interval more than the motion
    # (+3/n in ln T³) and the second differences exist only at the n − 1 interior samples,
    # leaving out the two half-weight end samples where v″² is largest (the integral loses
    # (f(0) + f(1))/(2n)/∫f = 5/n): LDLJ = −ln(1024/5) − ln(1 + 3/n) − ln(1 − 5/n) + … =
    # −ln(1024/5) + 2/n + O(1/n²); the O(1/n²) remainder is 4/n² for n even, ≈ 0 for n odd
    assert got - LDLJ_MIN_JERK == pytest.approx(2 / n, abs=5 / n**2)
    # speed or velocity vector: the same for a straight reach
    assert ms.ldlj(t, v) == pytest.approx(got, abs=1e-12)
    # the spline variant reproduces the quartic exactly; its v_peak is the sampled one and
    # the trapezoid rule on the 8× grid (step h = 1/(8n) in τ) adds (h²/12)(f′(1) − f′(0))
    # = 10h² relative to ∫f = 1/5 (the h⁴ term, 6h⁴, is < 1e-8)
    h = 1 / (8 * n)
    assert ms.ldlj_spline(t, vel) == pytest.approx(
        LDLJ_MIN_JERK + 2 * math.log(peak_factor(n)) - math.log(1 + 10 * h**2), abs=1e-7
    )


def test_ldlj_equals_the_authors_published_example():
    # the example in the reference code's documentation: a Gaussian speed profile
    # exp(−5t²), t = −1 … 0.99 s at 100 Hz, has LDLJ −5.81636 (quoted to 5 decimals)
    t = np.arange(-1.0, 1.0 - 1e-9, 0.01)
    assert len(t) == 200
    assert ms.ldlj(t, np.exp(-5 * t**2)) == pytest.approx(-5.81636, abs=5e-6)


@pytest.mark.parametrize(("fs", "T1", "rest"), [(1000.0, 0.5, 0.3), (100.0, 0.37, 0.2)])
def test_stop_and_go_is_less_smooth_by_both_measures(fs, T1, rest):
    # two minimum-jerk sub-movements (T₁, A/2 each, in different directions) with a stop
    A = 0.25
    n, R = round(T1 * fs), round(rest * fs)
    _, v1 = min_jerk(T1, A / 2, fs)
    u1, u2 = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.6, 0.8])
    vel = np.vstack([np.outer(v1, u1), np.zeros((R - 1, 3)), np.outer(v1, u2)])
    v = np.linalg.norm(vel, axis=1)
    N = len(v)  # 2(n + 1) + R − 1: the second reach starts R intervals after the first ends
    t = np.arange(N) / fs
    # LDLJ by hand, sampled: each sub-movement's interior second differences as for one
    # reach, (A/2)²/T₁⁵ · 3600 · second_difference_sum(n), plus, where v″ jumps from 0 to
    # 60 (A/2)/T₁³ at a sub-movement's end next to the stop, one more second difference,
    # v₁(dt)/dt² = ((A/2)/T₁³)·30(1 − 1/n)²: (A/2)²/T₁⁵ · 900(1 − 1/n)⁴/n each, twice.
    # With T = N·dt, v_peak = 1.875 (A/2)/T₁ · peak_factor(n):
    # LDLJ = −ln( (N/n)³ (2048 S(n) + 512 (1 − 1/n)⁴/n) / peak_factor(n)² )
    s_n = second_difference_sum(n)
    expected = -math.log(
        (N / n) ** 3 * (2048 * s_n + 512 * (1 - 1 / n) ** 4 / n) / peak_factor(n) ** 2
    )
    assert ms.ldlj(t, vel) == pytest.approx(expected, abs=1e-10)
    # continuous: ∫ v″² doubles over T = 2T₁ + rest: −ln(((2T₁ + rest)/T₁)³ · 2 · 1024/5);
    # sampled, (N/n)³ = ((2T₁ + rest)/T₁)³(1 + 3/(2n + R) + …) and the bracket is
    # 2048/5 (1 − 3.75/n + …), so the difference is 3.75/n − 3/(2n + R) + O(1/n²)
    # (the remainder is 2.3/n² and −1.7/n² for these two cases)
    continuous = -math.log(((2 * T1 + rest) / T1) ** 3 * 2 * 1024 / 5)
    assert ms.ldlj(t, vel) - continuous == pytest.approx(3.75 / n - 3 / (2 * n + R), abs=3 / n**2)
    assert ms.ldlj(t, vel) < LDLJ_MIN_JERK - 3.0
    # SPARC by hand: the spectrum of two shifted copies is V₁(ω)(1 + e^{−iω(T₁ + rest)})
    shift = (n + R) / fs  # start of the second reach: T₁ + rest

    def mag(f):
        z = min_jerk_spectrum(np.asarray(f) * T1) * (
            1 + np.exp(-2j * np.pi * np.asarray(f) * shift)
        )
        return np.abs(z) / 2.0

    got = ms.sparc(v, fs)
    assert got == pytest.approx(sparc_on_the_algorithms_grid(mag, len(v), fs), abs=1e-3)
    assert got == pytest.approx(sparc_from_spectrum(mag), abs=0.15)  # the algorithm's grid
    assert got < -1.403 - 1.0  # clearly less smooth than one reach


def test_noise_makes_a_reach_less_smooth(rng):
    # 10 % (of the peak speed) Gaussian noise below 6 Hz, inside SPARC's 10 Hz band
    from scipy import signal

    fs = 100.0
    t, v = min_jerk(1.5, 0.25, fs)
    sos = signal.butter(2, 6.0 / (fs / 2), output="sos")
    n = signal.sosfiltfilt(sos, rng.normal(size=len(t) + 200))[100:-100]
    noisy = np.abs(v + 0.1 * v.max() * n / n.std())
    vel, vel_n = (np.column_stack([a, 0 * a, 0 * a]) for a in (v, noisy))
    # margins far above the algorithms' resolution (1e-3): SPARC −1.40 → −1.7, LDLJ −5.31 → −10.3
    assert ms.sparc(noisy, fs) < ms.sparc(v, fs) - 0.2
    assert ms.ldlj(t, vel_n) < ms.ldlj(t, vel) - 3.0


def test_the_spline_variant_amplifies_white_noise_more_than_second_differences(rng):
    # 1 s reach at 100 Hz, white velocity noise of 0.1 % of the peak speed on each axis.
    # Second differences pass white noise's jerk energy with gain ∫₀^π (2 sin(ω/2))⁴ dω
    # = 6π, an interpolating spline's second derivative closer to ∫₀^π ω⁴ dω = π⁵/5 (3.2×
    # more; the quintic spline reaches 2.5× on long records, ≈ 3.5× on a 101-sample reach
    # with its end conditions): LDLJ −5.30 → −7.6, the spline's −5.32 → −8.6
    t, v = min_jerk(1.0, 0.25, 100.0)
    vel = np.outer(v, [np.cos(0.3), np.sin(0.3), 0.0])
    noisy = vel + 1e-3 * v.max() * rng.normal(size=vel.shape)
    assert ms.ldlj(t, noisy) < ms.ldlj(t, vel) - 1.5
    assert ms.ldlj_spline(t, noisy) < ms.ldlj(t, noisy) - 0.6


def test_ldlj_rejects_a_velocity_that_does_not_match_t():
    t = np.arange(100) / 100.0
    with pytest.raises(ParameterError, match="'velocity'"):
        ms.ldlj(t, np.ones((99, 3)))
    with pytest.raises(ParameterError, match="'velocity'"):
        ms.ldlj_spline(t, np.ones((100, 3, 1)))
    with pytest.raises(ParameterError, match="'oversample'"):
        ms.ldlj_spline(t, np.ones((100, 3)), oversample=0)
    assert math.isnan(ms.ldlj(t, np.full((100, 3), np.nan)))


def test_smoothness_of_no_motion_is_nan():
    assert math.isnan(ms.sparc(np.zeros(100), 100.0))
    t = np.arange(100) / 100.0
    assert math.isnan(ms.ldlj(t, np.zeros((100, 3))))


# ----------------------------------------------------------------------------- geometry
def test_distance_to_a_circle_polyline_is_exact_to_the_stated_order(rng):
    R, M = 0.1, 5000
    a = np.linspace(0, 2 * np.pi, M, endpoint=False)
    ref = ms.Reference(np.column_stack([R * np.cos(a), R * np.sin(a), np.zeros(M)]), True)
    th = rng.uniform(0, 2 * np.pi, 200)
    r = rng.uniform(0.05, 0.15, 200)
    z = rng.uniform(-0.02, 0.02, 200)
    x = np.column_stack([r * np.cos(th), r * np.sin(th), z])
    expected = np.hypot(r - R, z)
    # chord sagitta h²/(8R) with h = 2πR/M: 2e-8 m
    assert np.max(np.abs(ref.distance(x) - expected)) < 5e-8
    assert ref.length == pytest.approx(2 * np.pi * R, rel=1e-6)


def test_completion_time_interpolates_and_is_nan_when_not_reached():
    t = np.arange(0, 10, 0.01)
    s = 0.1 * t
    assert ms.completion_time(t, s, 0.5, 0.005) == pytest.approx(4.95, abs=1e-9)
    assert math.isnan(ms.completion_time(t, s, 2.0, 0.0))


def test_participation_is_the_patients_share_of_positive_work():
    n = 1000
    sd = np.full(n, 0.1)
    out = ms.participation(sd, np.full(n, 3.0), np.full(n, 1.0), np.full(n, -2.0), 1e-3)
    # resisting (negative) work does not count as help: 3/(3 + 1 + 0)
    assert out["participation"] == pytest.approx(0.75)
    assert out["work_patient_J"] == pytest.approx(3.0 * 0.1 * 1.0)
    assert out["work_assist_J"] == 0.0
    assert math.isnan(ms.participation(sd * 0, sd, sd, sd, 1e-3)["participation"])


def series_of(t, x, **cols):
    out = {"t": t}
    for i in range(3):
        out[f"x_{i + 1}"] = x[:, i]
    out.update(cols)
    return out


def test_compute_on_a_circle_lap():
    fs, R, v0 = 100.0, 0.1, 0.1
    L = 2 * np.pi * R
    T = L / v0 + 2.0
    t = np.arange(0, T, 1 / fs)
    s = np.minimum(v0 * t, L)
    off = 0.004 * np.sin(2 * np.pi * t / 3.0)  # radial wobble, ±4 mm
    x = np.column_stack([(R + off) * np.cos(s / R), (R + off) * np.sin(s / R), 0 * t])
    a = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    ref = ms.Reference(np.column_stack([R * np.cos(a), R * np.sin(a), 0 * a]), True)
    sd = np.gradient(s, t)
    m = ms.compute(
        series_of(
            t,
            x,
            s=s,
            s_dot=sd,
            f_patient_path=np.full(len(t), 2.0),
            safety_event=(np.abs(off) > 0.0039).astype(float),
        ),
        ref,
        channel=0.0021,  # not a sampled value of |off| (those sit on the boundary)
        travel=L,
    )
    assert m["max_deviation_m"] == pytest.approx(0.004, abs=2e-6)
    assert m["rms_deviation_m"] == pytest.approx(np.sqrt(np.mean(off**2)), abs=1e-7)
    assert m["completion_time_s"] == pytest.approx((L - 0.005) / v0, abs=1e-6)
    assert m["completed"]
    assert m["time_in_channel"] == pytest.approx(np.mean(np.abs(off) <= 0.0021))
    assert m["participation"] == 1.0
    assert m["safety_events"] == int(np.sum(np.diff((np.abs(off) > 0.0039).astype(int)) == 1))


def test_compute_rejects_bad_series():
    ref = ms.Reference(np.eye(3), False)
    with pytest.raises(ParameterError, match="'t'"):
        ms.compute({"x_1": np.zeros(10)}, ref, channel=0.01, travel=1.0)
    t = np.arange(20) * 0.01
    with pytest.raises(ParameterError, match="x_1"):
        ms.compute({"t": t}, ref, channel=0.01, travel=1.0)
    with pytest.raises(ParameterError, match="uniformly"):
        ms.compute({"t": t**2}, ref, channel=0.01, travel=1.0)
