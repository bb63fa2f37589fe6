"""Movement measures of one repetition, computed from its recorded time series.

A repetition's series is a table of columns sampled at a constant rate (names as in every
rehabctl Parquet file, vectors as ``name_1 … name_3``; SI units):

=================  ===============================================================
``t``              time [s], uniform step
``x_1..3``         grip (hand) position [m]
``v_1..3``         grip velocity [m/s] (optional: else from ``x`` by a quintic spline)
``s``              progress along the path [m], unwrapped (the fixture's proxy, or the
                   projection of the VCAC point), starting where the repetition starts
``s_dot``          speed of the progressing object along the path [m/s]
``f_h_1..3``       the patient's force on the handle [N]
``f_robot_1..3``   the force the controller renders on the hand besides the patient's
                   own [N] (fixture: −F_el; VCAC: u − τ, the correction of eq. 12)
``f_patient_path`` the patient's force along the path on the progressing object [N]
``f_robot_path``   the controller's force along the path on it [N] (0 for the fixture:
                   its proxy is driven by the patient and the assist only, eq. 7)
``f_assist_path``  the virtual assist/resist force F_a on the proxy [N] (0 for VCAC)
``safety_event``   1 where the controller flagged a safety event, else 0
=================  ===============================================================

Measures (:func:`compute`; the references are in docs/sessions.md):

* deviation from the path, RMS and max [m]: Euclidean distance from x to the reference
  curve (a dense polyline; each sample projected on the nearest segments, so the error is
  O(h² κ) for vertex spacing h, < 1e-7 m at the built-in spacing);
* completion time [s]: first t with s(t) − s(0) ≥ D − ``completion_tolerance`` (D the
  distance to travel, one lap), NaN if never reached (``completed`` = False);
* mean speed [m/s]: mean ‖ẋ‖ up to completion (or the end), and progress speed
  (s(T_c) − s(0))/T_c;
* SPARC (Balasubramanian et al. 2015, J. NeuroEng. Rehabil. 12:112): spectral arc length of
  the normalised Fourier magnitude spectrum V̂(ω) of the speed profile ‖ẋ(t)‖ (zero-padded to
  2^(⌈log₂N⌉+4) points), over [0, ω_c] with ω_c = min{ω_c^max, the last frequency where
  V̂ ≥ V̄}, ω_c^max = 10 Hz, V̄ = 0.05:  SPARC = −∫₀^ω_c √((1/ω_c)² + (dV̂/dω)²) dω;
* LDLJ, log dimensionless jerk, as its authors compute it (Balasubramanian et al. 2015,
  and their published reference code): from the velocity vector v (N samples at fs),
  LDLJ = −ln( (T³ / v_peak²) ∫ ‖d²v/dt²‖² dt ) with T = N/fs, v_peak = max ‖v‖, the jerk by
  second differences (v[k+1] − 2v[k] + v[k−1])·fs² and the integral as their sum of squares
  times 1/fs (:func:`ldlj`). For a sampled minimum-jerk reach of n = T·fs intervals it is
  −ln(1024/5) + 2/n + O(1/n²); :func:`ldlj_spline` is a variant for noise-free data only;
* active participation: with along-path powers P = f·ṡ of the patient (f_patient_path),
  the controller (f_robot_path) and the assist (f_assist_path), and W⁺ = ∫ max(P, 0) dt the
  work each does to carry the exercise forward, participation = W_h⁺ / (W_h⁺ + W_r⁺ + W_a⁺)
  ∈ [0, 1] (1: the patient alone moves it along; NaN if nobody did any work);
* assistance: mean ‖f_robot‖ [N] (the guidance force on the hand) and |F_a| [N];
* time in the channel: fraction of samples with deviation ≤ the channel radius;
* safety events: number of rising edges of ``safety_event``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import fft
from scipy.interpolate import make_interp_spline
from scipy.spatial import cKDTree

from .._validate import positive, scalar
from ..errors import ParameterError

#: every key :func:`compute` returns, with its unit (for tables and exports)
MEASURES = {
    "rms_deviation_m": "m",
    "max_deviation_m": "m",
    "completion_time_s": "s",
    "completed": "",
    "mean_speed_m_per_s": "m/s",
    "progress_speed_m_per_s": "m/s",
    "sparc": "",
    "ldlj": "",
    "participation": "",
    "work_patient_J": "J",
    "work_robot_J": "J",
    "work_assist_J": "J",
    "assist_force_mean_N": "N",
    "assist_force_along_path_N": "N",
    "time_in_channel": "",
    "safety_events": "",
    "duration_s": "s",
}


class Reference:
    """The path a repetition follows, as a dense polyline.

    Args:
        points: vertices (M ≥ 2, 3) [m].
        closed: the last vertex joins the first.
    """

    def __init__(self, points: ArrayLike, closed: bool) -> None:
        p = np.array(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2 or not np.all(np.isfinite(p)):
            raise ParameterError("'points' must be a finite array of shape (M >= 2, 3)")
        self.points, self.closed = p, bool(closed)
        a = np.vstack([p, p[:1]]) if self.closed else p
        self._seg_a, self._seg_b = a[:-1], a[1:]
        self._tree = cKDTree(p)

    @property
    def length(self) -> float:
        return float(np.sum(np.linalg.norm(self._seg_b - self._seg_a, axis=1)))

    def nearest(self, x: ArrayLike) -> NDArray:
        """Index of the nearest vertex of each row of x (N, 3).

        Args:
            x: points (N, 3) or one point (3,) [m].

        Returns:
            Vertex indices (N,).
        """
        _, idx = self._tree.query(np.atleast_2d(np.asarray(x, dtype=np.float64)))
        return np.asarray(idx)

    def distance(self, x: ArrayLike, k: int = 4) -> NDArray:
        """Distance of each row of x (N, 3) to the polyline: the k nearest vertices' adjacent
        segments, each sample projected on them (clamped to the segment).

        Args:
            x: points (N, 3) or one point (3,) [m].
            k: how many nearest vertices' segments to search (at most the vertex count).

        Returns:
            Distances (N,) [m].
        """
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        m = len(self.points)
        n_seg = len(self._seg_a)
        k = min(k, m)
        _, idx = self._tree.query(x, k=k)
        idx = np.asarray(idx).reshape(len(x), k)
        cand = np.concatenate([idx, idx - 1], axis=1)  # segment i joins vertex i and i + 1
        if self.closed:
            cand %= n_seg
        else:
            cand = np.clip(cand, 0, n_seg - 1)
        a, b = self._seg_a[cand], self._seg_b[cand]  # (N, 2k, 3)
        ab = b - a
        den = np.maximum(np.sum(ab * ab, axis=2), 1e-300)
        u = np.clip(np.sum((x[:, None, :] - a) * ab, axis=2) / den, 0.0, 1.0)
        proj = a + u[..., None] * ab
        return np.min(np.linalg.norm(x[:, None, :] - proj, axis=2), axis=1)


def _uniform_rate(t: NDArray) -> float:
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or len(t) < 8 or not np.all(np.isfinite(t)):
        raise ParameterError("'t' must be a finite 1-D array of at least 8 samples")
    dt = np.diff(t)
    h = float(np.mean(dt))
    if not h > 0 or np.max(np.abs(dt - h)) > 1e-6 * h + 1e-12:
        raise ParameterError("'t' must be uniformly sampled and increasing")
    return 1.0 / h


def sparc(
    speed: ArrayLike, fs: float, padlevel: int = 4, fc: float = 10.0, amp_th: float = 0.05
) -> float:
    """SPARC of a speed profile sampled at ``fs`` [Hz] (module doc; the algorithm of
    Balasubramanian et al. 2015 with their defaults).

    Args:
        speed: the speed profile (N,) [m/s].
        fs: sample rate [Hz], > 0.
        padlevel: zero-padding: the FFT has 2^(⌈log₂N⌉ + padlevel) points.
        fc: the highest frequency considered, ω_c^max [Hz].
        amp_th: the amplitude threshold V̄ on the normalised spectrum.

    Returns:
        SPARC [-] (closer to 0 is smoother); NaN for a profile without motion, shorter than
        4 samples or not finite.
    """
    v = np.asarray(speed, dtype=np.float64)
    fs = positive("fs", fs)
    if v.ndim != 1 or len(v) < 4 or not np.all(np.isfinite(v)):
        return math.nan
    nfft = int(2 ** (math.ceil(math.log2(len(v))) + padlevel))
    mag = np.abs(fft.rfft(v, nfft))
    peak = float(np.max(mag))
    if not peak > 0.0:
        return math.nan
    mag /= peak
    f = np.arange(len(mag)) * (fs / nfft)
    sel = f <= fc
    f, mag = f[sel], mag[sel]
    above = np.nonzero(mag >= amp_th)[0]
    if len(above) < 2:
        return math.nan
    f, mag = f[above[0] : above[-1] + 1], mag[above[0] : above[-1] + 1]
    span = f[-1] - f[0]
    return float(-np.sum(np.sqrt((np.diff(f) / span) ** 2 + np.diff(mag) ** 2)))


def _velocity(t: ArrayLike, velocity: ArrayLike) -> tuple[NDArray, NDArray, float]:
    t = np.asarray(t, dtype=np.float64)
    fs = _uniform_rate(t)
    v = np.asarray(velocity, dtype=np.float64)
    if v.ndim == 1:
        v = v[:, None]
    if v.ndim != 2 or v.shape[0] != len(t):
        raise ParameterError(
            f"'velocity' must have one row per sample of 't' ({len(t)}), got shape {v.shape}"
        )
    return t, v, fs


def ldlj(t: ArrayLike, velocity: ArrayLike) -> float:
    """LDLJ of a movement from its velocity, as the metric's authors compute it.

    Balasubramanian, Melendez-Calderon, Roby-Brami & Burdet 2015 and their reference code:
    T = N/fs (N samples), v_peak = max ‖v‖, jerk ≈ (v[k+1] − 2v[k] + v[k−1])·fs² at the N − 2
    interior samples, ∫‖jerk‖² dt ≈ Σ‖jerk‖²/fs, LDLJ = −ln(T³/v_peak² · ∫‖jerk‖² dt).
    Values are comparable with published ones; on smooth data the discretisation biases the
    value by about +2/n for n = T·fs (+0.02 for a 1 s minimum-jerk reach at 100 Hz).

    Args:
        t: sample times (N ≥ 8,) [s], uniform step.
        velocity: velocity (N, d) or speed (N,) [m/s]; the metric is the same for any d.

    Returns:
        LDLJ [-] (higher is smoother); NaN for a non-finite velocity or no motion.
    """
    _, v, fs = _velocity(t, velocity)
    if not np.all(np.isfinite(v)):
        return math.nan
    v_peak = float(np.max(np.linalg.norm(v, axis=1)))
    if not v_peak > 0.0:
        return math.nan
    T = len(v) / fs
    jerk = np.diff(v, n=2, axis=0) * fs**2
    integral = float(np.sum(jerk * jerk)) / fs
    if not integral > 0.0:
        return math.nan
    return float(-math.log(T**3 / v_peak**2 * integral))


def ldlj_spline(t: ArrayLike, velocity: ArrayLike, oversample: int = 8) -> float:
    """LDLJ with the jerk from the quintic interpolating spline of the velocity.

    Kept for one reason: on noise-free, simulated data it estimates the continuous-time
    LDLJ without the sampling bias of :func:`ldlj` (exact for polynomial motions of degree
    ≤ 6 such as a minimum-jerk reach; T = (N − 1)/fs, the span of the interpolant; the
    integral by the trapezoid rule on a grid ``oversample`` times finer). It is not the
    published metric: an interpolating spline's second derivative amplifies measurement
    noise about 3× more than second differences do, so on recorded data it reads lower
    than :func:`ldlj` and cannot be compared with published values.

    Args:
        t: sample times (N ≥ 8,) [s], uniform step.
        velocity: velocity (N, d) or speed (N,) [m/s].
        oversample: refinement of the integration grid (≥ 1).

    Returns:
        LDLJ [-]; NaN for a non-finite velocity or no motion.
    """
    t, v, _ = _velocity(t, velocity)
    if isinstance(oversample, bool) or not isinstance(oversample, int) or oversample < 1:
        raise ParameterError(f"'oversample' must be an integer >= 1, got {oversample!r}")
    if not np.all(np.isfinite(v)):
        return math.nan
    v_peak = float(np.max(np.linalg.norm(v, axis=1)))
    if not v_peak > 0.0:
        return math.nan
    T = float(t[-1] - t[0])
    jerk = make_interp_spline(t, v, k=5).derivative(2)
    tf = np.linspace(t[0], t[-1], oversample * (len(t) - 1) + 1)
    integral = float(np.trapezoid(np.sum(jerk(tf) ** 2, axis=1), tf))
    if not integral > 0.0:
        return math.nan
    return float(-math.log(T**3 / v_peak**2 * integral))


def completion_time(t: ArrayLike, s: ArrayLike, travel: float, tolerance: float) -> float:
    """First time the progress s − s(0) reaches ``travel − tolerance`` (linear interpolation
    between samples).

    Args:
        t: sample times (N,) [s].
        s: progress along the path (N,) [m], unwrapped.
        travel: the distance to cover [m], > 0.
        tolerance: how close to ``travel`` counts as done [m], >= 0.

    Returns:
        The completion time [s], counted from t[0]; NaN if never reached.
    """
    t, s = np.asarray(t, dtype=np.float64), np.asarray(s, dtype=np.float64)
    goal = scalar("travel", travel, low=0.0, low_open=True) - scalar(
        "tolerance", tolerance, low=0.0
    )
    prog = s - s[0]
    hit = np.nonzero(prog >= goal)[0]
    if len(hit) == 0:
        return math.nan
    i = int(hit[0])
    if i == 0:
        return float(t[0])
    f = (goal - prog[i - 1]) / (prog[i] - prog[i - 1])
    return float(t[i - 1] + f * (t[i] - t[i - 1]) - t[0])


def positive_work(power: ArrayLike, dt: float) -> float:
    """W⁺ = ∫ max(P, 0) dt (rectangle rule on the samples) [J].

    Args:
        power: power samples P (N,) [W].
        dt: sample step [s].

    Returns:
        W⁺ [J].
    """
    p = np.asarray(power, dtype=np.float64)
    return float(np.sum(np.maximum(p, 0.0)) * dt)


def participation(
    s_dot: ArrayLike, f_patient: ArrayLike, f_robot: ArrayLike, f_assist: ArrayLike, dt: float
) -> dict[str, float]:
    """The patient's share of the work along the path (module doc) and the three works.

    Args:
        s_dot: speed of the progressing object along the path (N,) [m/s].
        f_patient: the patient's force along the path (N,) [N].
        f_robot: the controller's force along the path (N,) [N].
        f_assist: the virtual assist/resist force along the path (N,) [N].
        dt: sample step [s].

    Returns:
        ``participation`` (W_h⁺ over the sum; NaN if nobody did any work) and
        ``work_patient_J``, ``work_robot_J``, ``work_assist_J`` (W⁺ of each) [J].
    """
    sd = np.asarray(s_dot, dtype=np.float64)
    w_h = positive_work(np.asarray(f_patient) * sd, dt)
    w_r = positive_work(np.asarray(f_robot) * sd, dt)
    w_a = positive_work(np.asarray(f_assist) * sd, dt)
    total = w_h + w_r + w_a
    return {
        "participation": w_h / total if total > 0.0 else math.nan,
        "work_patient_J": w_h,
        "work_robot_J": w_r,
        "work_assist_J": w_a,
    }


def _vector(series: Mapping[str, NDArray], name: str) -> NDArray | None:
    keys = [f"{name}_{i}" for i in (1, 2, 3)]
    if not all(k in series for k in keys):
        return None
    return np.column_stack([np.asarray(series[k], dtype=np.float64) for k in keys])


def _column(series: Mapping[str, NDArray], name: str, n: int) -> NDArray:
    return np.asarray(series[name], dtype=np.float64) if name in series else np.zeros(n)


def compute(
    series: Mapping[str, ArrayLike],
    reference: Reference,
    *,
    channel: float,
    travel: float,
    completion_tolerance: float = 0.005,
) -> dict[str, float]:
    """Every measure of the module doc from a repetition's ``series``.

    Args:
        series: the repetition's columns (module doc; ``t`` and ``x_1..3`` required, ``t``
            uniformly sampled, at least 8 samples).
        reference: the path.
        channel: radius of the channel [m] (time in the channel).
        travel: the distance the repetition should cover along the path [m] (one lap: L).
        completion_tolerance: how close to ``travel`` counts as done [m].

    Returns:
        Every measure of :data:`MEASURES`, by name (completion time NaN without an ``s``
        column).

    Raises:
        ParameterError: ``t`` or ``x_1..3`` missing, ``t`` not uniform, or ``x`` / ``v``
            with another number of rows than ``t``.
    """
    if "t" not in series:
        raise ParameterError("the series needs a 't' column")
    t = np.asarray(series["t"], dtype=np.float64)
    fs = _uniform_rate(t)
    dt = 1.0 / fs
    n = len(t)
    x = _vector(series, "x")
    if x is None:
        raise ParameterError("the series needs the grip position columns 'x_1', 'x_2', 'x_3'")
    v = _vector(series, "v")
    if v is None:
        v = make_interp_spline(t, x, k=5).derivative(1)(t)
    for name, arr in (("x", x), ("v", v)):
        if arr.shape[0] != n:
            raise ParameterError(f"column {name!r} has {arr.shape[0]} rows, 't' has {n}")
    dev = reference.distance(x)
    speed = np.linalg.norm(v, axis=1)
    s = _column(series, "s", n)
    tc = completion_time(t, s, travel, completion_tolerance) if "s" in series else math.nan
    end = n if not math.isfinite(tc) else max(2, int(np.searchsorted(t - t[0], tc)) + 1)
    T_end = float(t[end - 1] - t[0])
    parts = participation(
        _column(series, "s_dot", n),
        _column(series, "f_patient_path", n),
        _column(series, "f_robot_path", n),
        _column(series, "f_assist_path", n),
        dt,
    )
    f_robot = _vector(series, "f_robot")
    events = _column(series, "safety_event", n) > 0.5
    out = {
        "rms_deviation_m": float(np.sqrt(np.mean(dev**2))),
        "max_deviation_m": float(np.max(dev)),
        "completion_time_s": tc,
        "completed": bool(math.isfinite(tc)),
        "mean_speed_m_per_s": float(np.mean(speed[:end])),
        "progress_speed_m_per_s": float((s[end - 1] - s[0]) / T_end) if T_end > 0 else math.nan,
        "sparc": sparc(speed, fs),
        "ldlj": ldlj(t, v),
        **parts,
        "assist_force_mean_N": float(np.mean(np.linalg.norm(f_robot, axis=1)))
        if f_robot is not None
        else 0.0,
        "assist_force_along_path_N": float(np.mean(np.abs(_column(series, "f_assist_path", n)))),
        "time_in_channel": float(np.mean(dev <= scalar("channel", channel, low=0.0))),
        "safety_events": int(np.sum(events[1:] & ~events[:-1]) + int(events[0])),
        "duration_s": float(t[-1] - t[0]),
    }
    return out
