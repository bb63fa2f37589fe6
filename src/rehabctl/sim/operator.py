"""Simulated operators: the person in the loop, as a documented, seeded model.

The hand is an impedance (stiffness K_h, damping B_h) pulled towards an *intent* point that
moves along the task, plus band-limited force noise, with the total force saturated:

    F(t) = sat_{F_max}( K_h (p*(t) − x) + B_h (v*(t) − ẋ) + n(t) ),

where sat scales the vector so that ‖F‖ ≤ F_max, and n(t) is Gaussian white noise through a
Butterworth low-pass (cut-off f_c), scaled so that each axis has standard deviation σ.

Orders of magnitude: human arm endpoint stiffness in a posture is a few hundred N/m
(Mussa-Ivaldi et al. 1985; Gomi & Kawato 1997); the defaults (300 N/m, 30 N·s/m, 2 N noise
below 2 Hz, 60 N saturation) are stated in every output and never tuned per figure.

The force law is a CasADi graph (so a whole virtual trial can run in one compiled rollout);
the noise is data, drawn up front from a seeded generator.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, field

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from .._validate import positive, scalar, vector
from ..errors import ParameterError


def saturate(f: ca.SX, fmax) -> ca.SX:
    """sat_{fmax}(f): f scaled so that ‖f‖ ≤ fmax.

    Args:
        f: The force, a CasADi vector [N].
        fmax: The bound on ‖f‖ [N] (a number or a CasADi scalar).

    Returns:
        The saturated force, the shape of ``f`` [N].
    """
    norm = ca.norm_2(f)
    return ca.if_else(norm > fmax, fmax / norm, 1.0) * f


class Intent(ABC):
    """Where the person wants the hand to be: p*(t), v*(t) in R^d as CasADi expressions."""

    dim: int

    @abstractmethod
    def expression(self, t: ca.SX) -> tuple[ca.SX, ca.SX]:
        """(p*(t), v*(t)), as the intent's class docstring states them.

        Args:
            t: Time [s], a CasADi scalar.

        Returns:
            The intent point (dim,) [m] and its velocity (dim,) [m/s], as CasADi expressions.
        """

    @abstractmethod
    def describe(self) -> dict:
        """The intent's kind and parameters, with units, for the outputs.

        Returns:
            A JSON-ready dict.
        """

    def __call__(self, t: float) -> tuple[NDArray, NDArray]:
        if not hasattr(self, "_f"):
            ts = ca.SX.sym("t")
            p, v = self.expression(ts)
            self._f = ca.Function("intent", [ts], [p, v])
        p, v = self._f(t)
        return np.array(p).ravel(), np.array(v).ravel()


class EllipseIntent(Intent):
    """An intent point going round an ellipse in the plane x₃ = height at constant angular rate.

    p*(t) = c + R(ψ)(a cos φ(t), b sin φ(t)),  φ(t) = φ₀ + 2π t / T  (counter-clockwise).
    """

    def __init__(
        self,
        center: ArrayLike,
        semi_axes: ArrayLike,
        period: float,
        phase: float = np.pi,
        height: float = 0.0,
        angle: float = 0.0,
    ) -> None:
        self.center = vector("center", center, 2)
        self.semi_axes = vector("semi_axes", semi_axes, 2)
        if np.any(self.semi_axes <= 0):
            raise ParameterError(f"'semi_axes' must be > 0, got {self.semi_axes}")
        self.period = positive("period", period)
        self.phase = scalar("phase", phase)
        self.height = scalar("height", height)
        self.angle = scalar("angle", angle)
        self.dim = 3

    def expression(self, t: ca.SX) -> tuple[ca.SX, ca.SX]:
        w = 2 * np.pi / self.period
        phi = self.phase + w * t
        a, b = self.semi_axes
        cs, sn = np.cos(self.angle), np.sin(self.angle)
        u, v = a * ca.cos(phi), b * ca.sin(phi)
        du, dv = -a * w * ca.sin(phi), b * w * ca.cos(phi)
        p = ca.vertcat(
            self.center[0] + cs * u - sn * v, self.center[1] + sn * u + cs * v, self.height
        )
        vel = ca.vertcat(cs * du - sn * dv, sn * du + cs * dv, 0.0)
        return p, vel

    def describe(self) -> dict:
        return {
            "kind": "ellipse",
            "center_m": self.center.tolist(),
            "semi_axes_m": self.semi_axes.tolist(),
            "angle_rad": self.angle,
            "height_m": self.height,
            "period_s": self.period,
            "start_phase_rad": self.phase,
            "direction": "counter-clockwise",
        }


@dataclass(frozen=True)
class BandLimitedNoise:
    """Gaussian noise through an order-``order`` Butterworth low-pass at ``cutoff_hz``.

    Scaled so that the stationary standard deviation per axis is ``std`` (the filter's noise
    gain √Σh² is computed from its impulse response, not measured on the sample).
    """

    std: float = 2.0  # N
    cutoff_hz: float = 2.0
    order: int = 2

    def sample(self, steps: int, dt: float, dim: int, seed: int) -> NDArray:
        """A seeded noise sequence (the filter's start-up transient discarded).

        Args:
            steps: The number of samples.
            dt: The sample step [s]; ``cutoff_hz`` must be below the Nyquist frequency 1/(2 dt).
            dim: The number of independent axes.
            seed: Seeds the Gaussian generator.

        Returns:
            An array of shape (steps, dim), standard deviation ``std`` per axis (zeros when
            ``std`` is 0).
        """
        if self.std == 0.0:
            return np.zeros((steps, dim))
        nyq = 0.5 / dt
        if not 0 < self.cutoff_hz < nyq:
            raise ParameterError(f"'cutoff_hz' must be in (0, {nyq}) Hz for dt = {dt}")
        sos = signal.butter(self.order, self.cutoff_hz / nyq, output="sos")
        impulse = signal.sosfilt(sos, np.r_[1.0, np.zeros(int(20 / (self.cutoff_hz * dt)))])
        gain = float(np.sqrt(np.sum(impulse**2)))
        rng = np.random.default_rng(seed)
        warm = int(5 / (self.cutoff_hz * dt))  # discard the filter's start-up transient
        white = rng.normal(scale=self.std / gain, size=(steps + warm, dim))
        return np.ascontiguousarray(signal.sosfilt(sos, white, axis=0)[warm:])


@dataclass
class ImpedanceOperator:
    """The hand as an impedance towards a moving intent (module docstring has the model).

    Args:
        intent: the moving target p*(t), v*(t).
        stiffness: K_h [N/m].
        damping: B_h [N·s/m].
        max_force: F_max [N], the saturation of ‖F‖.
        noise: band-limited force noise.
    """

    intent: Intent
    stiffness: float = 300.0
    damping: float = 30.0
    max_force: float = 60.0
    noise: BandLimitedNoise = field(default_factory=BandLimitedNoise)

    def __post_init__(self) -> None:
        self.stiffness = scalar("stiffness", self.stiffness, low=0.0)
        self.damping = scalar("damping", self.damping, low=0.0)
        self.max_force = positive("max_force", self.max_force)

    @property
    def dim(self) -> int:
        return self.intent.dim

    @property
    def noise_dim(self) -> int:
        return self.intent.dim

    def expression(self, t: ca.SX, x: ca.SX, xdot: ca.SX, noise: ca.SX) -> ca.SX:
        """F(t, x, ẋ, n) as a CasADi expression.

        Args:
            t: Time [s].
            x: The hand's position, (dim,) [m].
            xdot: Its velocity, (dim,) [m/s].
            noise: The force noise n, (dim,) [N].

        Returns:
            The saturated force F, (dim,) [N].
        """
        p, v = self.intent.expression(t)
        f = self.stiffness * (p - x) + self.damping * (v - xdot) + noise
        return saturate(f, self.max_force)

    def force(self, t: float, x: ArrayLike, xdot: ArrayLike, noise: ArrayLike) -> NDArray:
        """Numeric F (for loops that run outside a compiled rollout).

        Args:
            t: Time [s].
            x: The hand's position, shape (dim,) [m].
            xdot: Its velocity, shape (dim,) [m/s].
            noise: The force noise n, shape (dim,) [N].

        Returns:
            The saturated force F, shape (dim,) [N].
        """
        if not hasattr(self, "_f"):
            d = self.dim
            ts, xs, vs, ns = ca.SX.sym("t"), ca.SX.sym("x", d), ca.SX.sym("v", d), ca.SX.sym("n", d)
            self._f = ca.Function("operator", [ts, xs, vs, ns], [self.expression(ts, xs, vs, ns)])
        return np.array(self._f(t, x, xdot, noise)).ravel()

    def kernel(self):
        """A compiled kernel ``(t, x, xdot, noise) -> force`` for loops stepped from Python."""
        from ..kernels import KernelSpec, Port, build

        d = self.dim
        ts, xs, vs, ns = ca.SX.sym("t"), ca.SX.sym("x", d), ca.SX.sym("v", d), ca.SX.sym("n", d)
        p = ca.SX.sym("p", 0)
        spec = KernelSpec(
            "operator",
            ca.Function("operator", [ts, xs, vs, ns, p], [self.expression(ts, xs, vs, ns)]),
            (Port("t", 1), Port("x", d), Port("xdot", d), Port("noise", d)),
            (Port("force", d),),
            0,
            doc="simulated operator force",
        )
        return build([spec], np.zeros(0))["operator"]

    def noise_sequence(self, steps: int, dt: float, seed: int) -> NDArray:
        """The force noise n of a trial, from :attr:`noise`.

        Args:
            steps: The number of samples.
            dt: The sample step [s].
            seed: Seeds the noise.

        Returns:
            An array of shape (steps, dim) [N].
        """
        return self.noise.sample(steps, dt, self.dim, seed)

    def describe(self) -> dict:
        """The model, its parameters with units, and the intent's, for the outputs.

        Returns:
            A JSON-ready dict.
        """
        return {
            "model": "F = sat_Fmax(K_h (p* - x) + B_h (v* - xdot) + n), n = Butterworth-filtered "
            "Gaussian noise",
            "stiffness_N_per_m": self.stiffness,
            "damping_Ns_per_m": self.damping,
            "max_force_N": self.max_force,
            "noise": asdict(self.noise),
            "intent": self.intent.describe(),
        }
