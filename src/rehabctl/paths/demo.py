"""A simulated therapist demonstration: a figure-eight (lemniscate of Gerono) with noise.

The curve (paper 002 Fig. 7 shows a self-intersecting planar path; its size is not printed),
in plane coordinates (a, b) centred at ``center``:

    a(θ) = (W/2) cos θ,    b(θ) = (H/2) sin 2θ,        θ ∈ [0, 2π),

W × H = 0.30 m × 0.15 m by default; the branches cross at the centre (θ = π/2 and 3π/2).
``plane="horizontal"`` puts (a, b) along the base frame's (x, y) at the height of ``center``
(a table-top exercise); ``"vertical"`` along (x, z) (a frontal-plane exercise).

The hand does not move at constant speed: the phase is

    θ(t) = 2π t/P − (ε/2) sin(4π t/P),   θ̇ = (2π/P)(1 − ε cos(4π t/P)) > 0 for ε < 1,

slowest in the two tight turns (θ = 0, π) and fastest through the crossing, as people move
(speed falls with curvature), on top of the speed changes of the lemniscate's geometry. Samples are taken every T_s with isotropic Gaussian noise of standard
deviation σ from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, scalar, vector
from ..errors import ParameterError

Plane = Literal["horizontal", "vertical"]


def gerono(theta: ArrayLike, width: float = 0.30, height: float = 0.15) -> NDArray:
    """Plane coordinates (a, b) = (W/2 cos θ, H/2 sin 2θ) of the lemniscate of Gerono.

    Args:
        theta: Phase θ [rad], any shape.
        width: W, the extent along a [m].
        height: H, the extent along b [m].

    Returns:
        (a, b) [m], shape θ.shape + (2,).
    """
    th = np.asarray(theta, dtype=np.float64)
    return np.stack([0.5 * width * np.cos(th), 0.5 * height * np.sin(2.0 * th)], axis=-1)


@dataclass(frozen=True)
class Demonstration:
    """A recorded (here: simulated) demonstration.

    Attributes:
        time: sample times j·T_s [s], shape (n,).
        positions: recorded positions (with noise) [m], shape (n, 3).
        clean: the noise-free positions at the same times [m], shape (n, 3).
        phase: θ at the sample times, shape (n,).
        sample_period: T_s [s].
        closed: the samples are exactly whole loops (the next sample would be the first).
        parameters: every parameter of the generator (for reports).
    """

    time: NDArray
    positions: NDArray
    clean: NDArray
    phase: NDArray
    sample_period: float
    closed: bool
    parameters: dict[str, Any] = field(default_factory=dict)


def figure_eight_demonstration(
    *,
    width: float = 0.30,
    height: float = 0.15,
    center: ArrayLike = (0.5, 0.0, 0.3),
    plane: Plane = "horizontal",
    period: float = 8.0,
    sample_period: float = 1e-3,
    noise: float = 5e-4,
    speed_variation: float = 0.4,
    closed: bool = True,
    seed: int = 0,
) -> Demonstration:
    """A figure-eight demonstrated once, sampled at T_s with seeded noise (module doc).

    Args:
        width: W of the figure-eight [m].
        height: H of the figure-eight [m].
        center: its centre (the crossing point) in the robot base frame [m].
        plane: ``"horizontal"`` (x–y) or ``"vertical"`` (x–z).
        period: P, duration of the loop [s].
        sample_period: T_s [s] (1 ms: a 1 kHz controller).
        noise: σ of the position noise [m] (0 for a clean recording).
        speed_variation: ε ∈ [0, 1) of the phase law.
        closed: one loop without the end sample (``closed=True``, for a periodic fit), or
            with the end sample at t = P, which coincides with the start (an open recording).
        seed: seed of the noise generator.

    Returns:
        The :class:`Demonstration`: P/T_s samples (one more when not ``closed``), with the
        generator's parameters in ``parameters``.
    """
    w = positive("width", width)
    h = positive("height", height)
    c = vector("center", center, 3)
    if plane not in ("horizontal", "vertical"):
        raise ParameterError(f"'plane' must be 'horizontal' or 'vertical', got {plane!r}")
    P = positive("period", period)
    ts = positive("sample_period", sample_period)
    sigma = scalar("noise", noise, low=0.0)
    eps = scalar("speed_variation", speed_variation, low=0.0, high=1.0, high_open=True)
    n = round(P / ts)
    if abs(n * ts - P) > 1e-9 * P or n < 8:
        raise ParameterError(
            f"'period' ({P} s) must be a whole number (>= 8) of sample periods ({ts} s)"
        )
    t = np.arange(n + (0 if closed else 1)) * ts
    theta = 2.0 * math.pi * t / P - 0.5 * eps * np.sin(4.0 * math.pi * t / P)
    ab = gerono(theta, w, h)
    clean = np.tile(c, (len(t), 1))
    clean[:, 0] += ab[:, 0]
    clean[:, 1 if plane == "horizontal" else 2] += ab[:, 1]
    rng = np.random.default_rng(seed)
    positions = clean + sigma * rng.standard_normal(clean.shape)
    params = {
        "curve": "lemniscate of Gerono",
        "width": w,
        "height": h,
        "center": c.tolist(),
        "plane": plane,
        "period": P,
        "sample_period": ts,
        "noise": sigma,
        "speed_variation": eps,
        "closed": bool(closed),
        "seed": int(seed),
    }
    return Demonstration(t, positions, clean, theta, ts, bool(closed), params)


@dataclass(frozen=True)
class DemoConfig:
    """The simulated therapist recording of the cobot reproduction and its fit (eq. 28–29):
    the figure-eight every layer that needs the built-in exercise path uses (the cobot
    reproduction, the live app, the sessions' built-in exercise)."""

    width: float = 0.30  # m
    height: float = 0.15  # m
    center: tuple[float, float, float] = (0.5, 0.0, 0.3)  # m, Panda base frame
    plane: str = "horizontal"
    period: float = 8.0  # s per loop
    noise: float = 5e-4  # m
    speed_variation: float = 0.4
    cutoff_hz: float = 2.0  # smoothing of eq. (29) via lam_from_cutoff
    seed: int = 0


def build_demonstration(d: DemoConfig) -> Demonstration:
    """The recording of ``d`` (:func:`figure_eight_demonstration`, one closed loop).

    Args:
        d: the recording's parameters.

    Returns:
        The :class:`Demonstration`.
    """
    return figure_eight_demonstration(
        width=d.width,
        height=d.height,
        center=d.center,
        plane=d.plane,  # type: ignore[arg-type]
        period=d.period,
        noise=d.noise,
        speed_variation=d.speed_variation,
        closed=True,
        seed=d.seed,
    )


def build_path(d: DemoConfig):
    """The closed path fitted to ``d``'s recording (eq. 28–29, cut-off ``d.cutoff_hz``).

    Args:
        d: the recording's parameters.

    Returns:
        A closed :class:`rehabctl.paths.Path`.
    """
    from .fit import path_from_demonstration

    demo = build_demonstration(d)
    return path_from_demonstration(
        demo.positions, demo.sample_period, cutoff=d.cutoff_hz, closed=True
    )
