"""Paths by demonstration: smoothing B-spline fit (paper 002 eq. 28–29) and arc length.

Step 1 — smoothing spline in time (eq. 28–29). The therapist's samples q_j ∈ R³, recorded at
period T_s, are approximated by the curve φ(u) that minimises

    J = Σ_j w_j ‖φ(u_j*) − q_j‖² + λ ∫ ‖d²φ/du²‖² du                          (29)

Mapping to the implementation (faithful, no rescaling):

* u is time in seconds and u_j* = j·T_s is the sample's time stamp (the paper leaves u_j*
  undefined; time is what it calls the natural parameter of kinesthetic teaching, §III).
* Both terms of J are sums over the three coordinates, so J decouples: each coordinate is the
  scalar smoothing spline Σ_j w_j (φ_c(u_j) − q_{j,c})² + λ ∫ φ_c″² du with the same λ and
  w_j. Its minimiser over all functions with a square-integrable second derivative is a cubic
  spline with knots at the samples (natural for an open path, periodic for a closed one), so
  the fit is exact, not an approximation of eq. (29).
* Open paths use :func:`scipy.interpolate.make_smoothing_spline` (which minimises exactly this
  functional, weights not squared). SciPy has no periodic smoothing spline with this
  functional (FITPACK's ``splprep(per=1)`` minimises a different, constrained criterion), so
  closed paths solve the same normal equations in the periodic cubic B-spline basis with knots
  at the samples: (AᵀWA + λ/T_s³ G) c = AᵀW q, A the circulant collocation matrix
  (1/6, 4/6, 1/6) and G the exact Gram matrix of the basis' second derivatives (stencil
  1/6, 0, −3/2, 8/3, −3/2, 0, 1/6, scaled by 1/T_s³).
* Units: with w dimensionless, λ is in s³. Because the data term is a sum over samples, the
  same λ smooths less at a higher sampling rate. For unit weights and uniform sampling,
  Σ_j ≈ (1/T_s)∫dt and the minimiser acts as the zero-phase filter H(ω) = 1/(1 + λT_s ω⁴):
  :func:`lam_from_cutoff` gives the λ whose half-gain frequency is f_c, λ = 1/(T_s (2π f_c)⁴).
  λ = 0 interpolates the samples.

Step 2 — arc length (§III, below eq. 4). s(u) = ∫ ‖φ′(τ)‖ dτ is integrated with 8-point
Gauss–Legendre on every knot interval (the integrand is the square root of a quartic there),
inverted by safeguarded Newton to machine precision on a uniform grid s_j = jL/M, and the
points φ(u(s_j)) are interpolated by a quintic B-spline in s (not-a-knot for open paths,
periodic for closed ones). M is doubled until max |‖φ′(s)‖ − 1|, measured at 16 points per
piece, is below ``tolerance``. The interpolant deviates from the smoothing fit by far less than
the recording noise (reported as ``max_deviation_from_fit``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import BSpline, make_interp_spline, make_smoothing_spline
from scipy.sparse.linalg import spsolve

from .._validate import positive, scalar
from ..errors import ParameterError
from .path import MAX_SPEED_ERROR, Path, _breakpoints, _trimmed, speed_error

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


def lam_from_cutoff(cutoff: float, sample_period: float) -> float:
    """λ [s³] of eq. (29) whose smoothing halves a sinusoid of frequency ``cutoff`` [Hz].

    λ = 1/(T_s (2π f_c)⁴), for unit weights and uniform sampling (see the module doc).

    Args:
        cutoff: f_c, the half-gain frequency [Hz], > 0.
        sample_period: T_s [s], > 0.

    Returns:
        λ [s³].
    """
    fc = positive("cutoff", cutoff)
    ts = positive("sample_period", sample_period)
    return 1.0 / (ts * (2.0 * math.pi * fc) ** 4)


def _samples(positions: ArrayLike, minimum: int) -> NDArray:
    q = np.array(positions, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 3:
        raise ParameterError(f"'positions' must have shape (n, 3), got {q.shape}")
    if q.shape[0] < minimum:
        raise ParameterError(f"'positions' needs at least {minimum} samples, got {q.shape[0]}")
    if not np.all(np.isfinite(q)):
        bad = int(np.argmax(~np.all(np.isfinite(q), axis=1)))
        raise ParameterError(f"'positions' must be finite (sample {bad} is {q[bad]})")
    return q


def _weights(weights: ArrayLike | None, n: int) -> NDArray:
    if weights is None:
        return np.ones(n)
    w = np.array(weights, dtype=np.float64)
    if w.shape != (n,):
        raise ParameterError(f"'weights' must have shape ({n},), got {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w <= 0.0):
        raise ParameterError("'weights' must be finite and > 0 (w_j > 0 in eq. 29)")
    return w


@dataclass(frozen=True)
class SmoothingFit:
    """The minimiser φ(u) of eq. (29), u = time [s] from 0, and the data it was fitted to.

    Attributes:
        curve: φ as a vector :class:`~scipy.interpolate.BSpline` (cubic, knots at the samples);
            periodic with period n·T_s for a closed fit.
        closed: periodic fit.
        lam: λ [s³].
        sample_period: T_s [s].
        samples: q_j, shape (n, 3) [m].
        weights: w_j, shape (n,).
    """

    curve: BSpline
    closed: bool
    lam: float
    sample_period: float
    samples: NDArray
    weights: NDArray

    @property
    def times(self) -> NDArray:
        """u_j* = j·T_s [s]."""
        return np.arange(len(self.samples)) * self.sample_period

    @property
    def residuals(self) -> NDArray:
        """φ(u_j*) − q_j, shape (n, 3) [m]."""
        return self.curve(self.times) - self.samples

    @property
    def rms_residual(self) -> float:
        return float(np.sqrt(np.mean(np.sum(self.residuals**2, axis=1))))

    @property
    def max_residual(self) -> float:
        return float(np.max(np.linalg.norm(self.residuals, axis=1)))

    def objective(self, curve: BSpline | None = None) -> float:
        """J of eq. (29) for ``curve`` (default: the fit).

        φ″ is piecewise linear, so the 2-point Gauss rule per knot interval integrates ‖φ″‖²
        exactly.

        Args:
            curve: A cubic vector (3) B-spline in u [s] to evaluate against this fit's samples,
                weights and λ; ``None`` for the fit's own curve.

        Returns:
            J = Σ w_j ‖φ(u_j*) − q_j‖² + λ ∫ ‖φ″‖² du [m²].
        """
        f = self.curve if curve is None else curve
        r = f(self.times) - self.samples
        data = float(np.sum(self.weights * np.sum(r**2, axis=1)))
        br = _breakpoints(f)
        h = np.diff(br)
        g = np.array([-1.0, 1.0]) / math.sqrt(3.0)
        u = (br[:-1, None] + 0.5 * h[:, None] * (g + 1.0)).ravel()
        dd = f.derivative(2)(u).reshape(len(h), 2, 3)
        rough = float(np.sum(0.5 * h[:, None, None] * dd**2))
        return data + self.lam * rough


def smoothing_fit(
    positions: ArrayLike,
    sample_period: float,
    lam: float,
    weights: ArrayLike | None = None,
    closed: bool = False,
) -> SmoothingFit:
    """Fit eq. (29) to samples recorded at ``sample_period`` [s] (see the module doc).

    Args:
        positions: q_j, shape (n, 3) [m]; for ``closed``, exactly one period: the sample after
            the last one would be the first one again (time n·T_s).
        sample_period: T_s [s].
        lam: λ ≥ 0 [s³] (:func:`lam_from_cutoff` gives one from a cutoff frequency).
        weights: w_j > 0, shape (n,) (default 1).
        closed: periodic fit (a loop) instead of a natural spline with free ends.

    Returns:
        The :class:`SmoothingFit`: the cubic φ(u), u = time [s] from 0, with the data it was
        fitted to.
    """
    q = _samples(positions, 8 if closed else 5)
    ts = positive("sample_period", sample_period)
    lam = scalar("lam", lam, low=0.0)
    w = _weights(weights, len(q))
    n = len(q)
    if not closed:
        curve = make_smoothing_spline(np.arange(n) * ts, q, w=w, lam=lam)
        t, c, k = _trimmed(curve)
        return SmoothingFit(BSpline(t, c, k), False, lam, ts, q, w)
    idx = np.arange(n)
    A = sp.csr_matrix(
        (
            np.tile([1 / 6, 4 / 6, 1 / 6], n),
            (np.repeat(idx, 3), (np.repeat(idx, 3) + np.tile([-1, 0, 1], n)) % n),
        ),
        shape=(n, n),
    )
    stencil = np.array([1 / 6, 0.0, -3 / 2, 8 / 3, -3 / 2, 0.0, 1 / 6])
    offs = np.arange(-3, 4)
    G = sp.csr_matrix(
        (np.tile(stencil, n), (np.repeat(idx, 7), (np.repeat(idx, 7) + np.tile(offs, n)) % n)),
        shape=(n, n),
    )
    AtW = A.T @ sp.diags(w)
    normal = (AtW @ A + (lam / ts**3) * G).tocsc()
    cp = np.asarray(spsolve(normal, np.asarray(AtW @ q)), dtype=float).reshape(n, 3)
    knots = ts * np.arange(-3, n + 4, dtype=float)
    coef = cp[(np.arange(n + 3) - 1) % n]  # basis i is centred at knot i − 1
    return SmoothingFit(BSpline(knots, coef, 3, extrapolate="periodic"), True, lam, ts, q, w)


# ----------------------------------------------------------------------------- arc length
class _ArcLength:
    """s(u) of a curve on its base interval and its inverse u(s) (module doc, step 2)."""

    def __init__(self, curve: BSpline) -> None:
        self.curve = curve
        self.d1 = curve.derivative(1)
        self.br = _breakpoints(curve)
        h = np.diff(self.br)
        u = self.br[:-1, None] + 0.5 * h[:, None] * (_GL_X + 1.0)
        v = np.linalg.norm(self.d1(u.ravel()), axis=1).reshape(u.shape)
        self.seg = 0.5 * h * (v @ _GL_W)
        self.S = np.concatenate([[0.0], np.cumsum(self.seg)])
        self.length = float(self.S[-1])
        if not self.length >= 1e-6:
            raise ParameterError(
                f"the recording does not move (path length {self.length:.3g} m < 1 µm)"
            )
        mean_speed = self.length / (self.br[-1] - self.br[0])
        if not np.all(np.isfinite(v)) or v.min() <= 1e-8 * mean_speed:
            raise ParameterError(
                "the fitted curve stops (zero speed): arc length cannot parameterise it; "
                "remove pauses from the recording or smooth more (larger 'lam')"
            )
        self.min_speed = float(v.min())

    def s_of_u(self, u: NDArray, i: NDArray) -> NDArray:
        a = self.br[i]
        du = u - a
        uq = a[:, None] + 0.5 * du[:, None] * (_GL_X + 1.0)
        v = np.linalg.norm(self.d1(uq.ravel()), axis=1).reshape(uq.shape)
        return self.S[i] + 0.5 * du * (v @ _GL_W)

    def u_of_s(self, s: NDArray) -> NDArray:
        s = np.asarray(s, dtype=float)
        i = np.clip(np.searchsorted(self.S, s, side="right") - 1, 0, len(self.br) - 2)
        lo, hi = self.br[i].copy(), self.br[i + 1].copy()
        u = lo + (hi - lo) * np.clip((s - self.S[i]) / self.seg[i], 0.0, 1.0)
        tol = 4.0 * np.finfo(float).eps * max(self.length, 1.0)
        for _ in range(60):  # Newton, kept inside the bracket [lo, hi] (bisection fallback)
            r = self.s_of_u(u, i) - s
            if np.all(np.abs(r) <= tol):
                break
            hi = np.where(r > 0, u, hi)
            lo = np.where(r <= 0, u, lo)
            un = u - r / np.linalg.norm(self.d1(u), axis=1)
            u = np.where((un > lo) & (un < hi), un, 0.5 * (lo + hi))
        return u


def reparameterize(
    curve: BSpline,
    closed: bool,
    *,
    tolerance: float = 1e-6,
    spacing: float = 2e-3,
    degree: int = 5,
    max_segments: int = 2**16,
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """The arc-length :class:`~rehabctl.paths.Path` of a curve φ(u) (module doc, step 2).

    Args:
        curve: φ(u) on its base interval, a vector (3) :class:`~scipy.interpolate.BSpline`;
            periodic (``extrapolate='periodic'``) when ``closed``.
        closed: the curve is one period of a loop.
        tolerance: required max |‖φ′(s)‖ − 1|.
        spacing: initial arc-length spacing of the interpolation nodes [m].
        degree: degree of the arc-length spline (5: quintic, φ″ is C²).
        max_segments: give up (ParameterError) beyond this many pieces.
        metadata: stored with the path (``speed_error``, ``nodes``,
            ``max_deviation_from_fit`` and ``min_speed`` are added).

    Returns:
        The path φ(s), s ∈ [0, L] the arc length [m], interpolating the curve at the nodes.
    """
    if not isinstance(curve, BSpline) or np.shape(curve(0.0)) != (3,):
        raise ParameterError("'curve' must be a vector-valued (3) scipy BSpline")
    tol = scalar("tolerance", tolerance, low=1e-13, high=MAX_SPEED_ERROR)
    h0 = positive("spacing", spacing)
    if not isinstance(degree, int) or degree < 3:
        raise ParameterError(f"'degree' must be an integer >= 3, got {degree!r}")
    arc = _ArcLength(curve)
    L = arc.length
    m = max(2 * degree + 2, math.ceil(L / h0))
    while True:
        s = np.linspace(0.0, L, m + 1)  # s[-1] == L exactly (numpy sets the end point)
        pts = curve(arc.u_of_s(s))
        if closed:
            pts[-1] = pts[0]
        spl = make_interp_spline(s, pts, k=degree, bc_type="periodic" if closed else None)
        t, c, k = _trimmed(spl)
        err = speed_error(spl.derivative(1), s)
        if err <= tol:
            break
        if 2 * m > max_segments:
            raise ParameterError(
                f"arc-length 'tolerance' {tol:g} not reached with {m} segments "
                f"(max |‖φ′‖ − 1| = {err:.3g}); the curve may have a cusp or a near stop "
                "(increase 'lam', or relax 'tolerance')"
            )
        m *= 2
    mid = 0.5 * (s[:-1] + s[1:])
    dev = float(np.max(np.linalg.norm(spl(mid) - curve(arc.u_of_s(mid)), axis=1)))
    meta = dict(metadata or {})
    meta.update(
        {
            "speed_error": err,
            "nodes": int(m) + 1,
            "max_deviation_from_fit": dev,
            "min_speed": arc.min_speed,
        }
    )
    return Path(t, c, k, closed, meta)


def path_from_demonstration(
    positions: ArrayLike,
    sample_period: float,
    *,
    lam: float | None = None,
    cutoff: float = 2.0,
    weights: ArrayLike | None = None,
    closed: bool = False,
    tolerance: float = 1e-6,
    spacing: float = 2e-3,
) -> Path:
    """Recorded samples → arc-length path: :func:`smoothing_fit` then :func:`reparameterize`.

    Args:
        positions: q_j, shape (n, 3) [m], sampled every ``sample_period`` [s]. For ``closed``,
            one loop (the sample after the last would be the first).
        sample_period: T_s [s].
        lam: λ of eq. (29) [s³]; if ``None``, λ = :func:`lam_from_cutoff` (``cutoff``, T_s).
        cutoff: half-gain frequency of the smoothing [Hz], used when ``lam`` is ``None``
            (2 Hz keeps the shape of movements slower than ~1 Hz and removes noise/tremor).
        weights: w_j > 0 of eq. (29).
        closed: fit a loop (periodic path).
        tolerance: max |‖φ′(s)‖ − 1| of the result.
        spacing: initial node spacing of the arc-length spline [m].

    Returns:
        The arc-length :class:`~rehabctl.paths.Path`; its metadata records the fit: λ, T_s,
        number of samples, residuals, arc-length error and segments.
    """
    ts = positive("sample_period", sample_period)
    lam_value = lam_from_cutoff(cutoff, ts) if lam is None else scalar("lam", lam, low=0.0)
    fit = smoothing_fit(positions, ts, lam_value, weights, closed)
    meta: dict[str, Any] = {
        "source": "demonstration",
        "sample_period": ts,
        "n_samples": len(fit.samples),
        "lam": lam_value,
        "cutoff_hz": None if lam is not None else float(cutoff),
        "weighted": weights is not None,
        "rms_residual": fit.rms_residual,
        "max_residual": fit.max_residual,
    }
    return reparameterize(fit.curve, closed, tolerance=tolerance, spacing=spacing, metadata=meta)
