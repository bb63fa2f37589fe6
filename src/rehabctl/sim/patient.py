"""A simulated patient following a demonstrated path: a documented, seeded operator model.

The patient's hand is an impedance (stiffness K_h, damping B_h) pulled towards an *intent*
point, plus band-limited force noise, with the total force saturated (the pattern of
:mod:`rehabctl.sim.operator`):

    F(t) = sat_{F_max}( K_h (p*(t) − x) + B_h (v*(t) − ẋ) + n(t) ),

x, ẋ the handle's grip point. The intent is the exercise as the patient means to do it, with
an imperfect execution:

    p*(t) = φ(σ(t)) + d(t),    v*(t) = φ′(σ(t)) σ̇(t) + ḋ(t)

* progress: σ moves ahead along the demonstrated path φ (arc length, increasing s) at the
  stated speed v, started smoothly: σ̇(t) = v ρ(t), ρ(t) = ½(1 − cos(π t / T_r)) for t < T_r,
  1 after; σ(0) = s₀ (where the hand starts). The intent has its own time law — the patient
  moves at their pace, and the proxy (eq. 7) must be pushed to keep up;
* tendency to deviate: d(t) = ρ(t) (I − t̂t̂ᵀ) ξ(t), t̂ = φ′(σ(t)), where ξ is 3-D Gaussian noise
  through a Butterworth low-pass (cut-off f_d, order 2) with standard deviation σ_d per axis:
  slow, random drifts off the path in the normal plane (in and out of the exercise plane);
* n(t): force noise (tremor, grip ripple), Butterworth-filtered Gaussian, σ_n per axis below
  f_n;
* sat scales the vector so that ‖F‖ ≤ F_max.

Defaults (chosen once, stated in every output, never tuned per figure): K_h = 300 N/m,
B_h = 30 N·s/m, n: 2 N below 2 Hz, F_max = 60 N (the defaults of
:class:`rehabctl.sim.operator.ImpedanceOperator`: arm endpoint stiffness in posture is a few
hundred N/m, Mussa-Ivaldi et al. 1985, Gomi & Kawato 1997); v = 0.1 m/s (the therapist's
demonstration: 0.91 m in 8 s), T_r = 1 s; σ_d = 15 mm per axis below 0.5 Hz (a patient whose
unguided path wanders by ~2 cm, of the order of the channel radii δ = 1–3 cm of the paper).

Randomness: the deviation ξ and the force noise n are drawn from two independent streams of
``numpy.random.SeedSequence(seed)``; the same seed gives the same patient in every condition
(common random numbers across χ, δ, m, b, F_a).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .._validate import positive, scalar
from ..errors import ParameterError
from ..kernels import KernelSpec, Port, build
from ..paths import Path
from .operator import BandLimitedNoise, saturate


def ramp(t: NDArray, duration: float) -> NDArray:
    """ρ(t) = ½(1 − cos(π t/T_r)) on [0, T_r], 1 after (C¹ start)."""
    tt = np.clip(np.asarray(t, dtype=np.float64) / duration, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(math.pi * tt))


def ramp_integral(t: NDArray, duration: float) -> NDArray:
    """∫₀ᵗ ρ: t/2 − T_r/(2π) sin(π t/T_r) on [0, T_r], t − T_r/2 after."""
    t = np.asarray(t, dtype=np.float64)
    inside = t / 2.0 - duration / (2.0 * math.pi) * np.sin(
        math.pi * np.minimum(t, duration) / duration
    )
    return np.where(t < duration, inside, t - duration / 2.0)


@dataclass(frozen=True)
class PatientPlan:
    """The patient's intent and noise for one trial, sampled every ``dt`` (arrays (steps, 3)).

    ``drive[k] = K_h p*_k + B_h v*_k + n_k`` so that F_k = sat(drive_k − K_h x − B_h ẋ).
    """

    t: NDArray
    progress: NDArray  # σ(t) [m], unwrapped
    intent: NDArray  # p*(t)
    intent_velocity: NDArray  # v*(t)
    deviation: NDArray  # d(t)
    noise: NDArray  # n(t)
    drive: NDArray
    dt: float
    seed: int

    @property
    def steps(self) -> int:
        return len(self.t)

    def resampled(self, dt: float) -> PatientPlan:
        """The same plan on a grid of step ``dt`` over the same span (linear interpolation of
        every signal): the same continuous-time patient for a time-step convergence study."""
        h = positive("dt", dt)
        t = np.arange(round(self.t[-1] / h) + 1) * h

        def f(a: NDArray) -> NDArray:
            return np.stack([np.interp(t, self.t, a[:, i]) for i in range(a.shape[1])], axis=1)

        return PatientPlan(
            t,
            np.interp(t, self.t, self.progress),
            f(self.intent),
            f(self.intent_velocity),
            f(self.deviation),
            f(self.noise),
            f(self.drive),
            h,
            self.seed,
        )


@dataclass(frozen=True)
class PatientModel:
    """The patient of the module doc.

    Attributes:
        speed: v, intended speed along the path [m/s].
        ramp_time: T_r, smooth start of the progress and the deviation [s].
        stiffness: K_h [N/m].
        damping: B_h [N·s/m].
        max_force: F_max, saturation of ‖F‖ [N].
        deviation_std: σ_d per axis [m].
        deviation_cutoff_hz: f_d [Hz].
        force_noise: n(t).
    """

    speed: float = 0.1
    ramp_time: float = 1.0
    stiffness: float = 300.0
    damping: float = 30.0
    max_force: float = 60.0
    deviation_std: float = 0.015
    deviation_cutoff_hz: float = 0.5
    force_noise: BandLimitedNoise = field(default_factory=BandLimitedNoise)

    def __post_init__(self) -> None:
        positive("speed", self.speed)
        positive("ramp_time", self.ramp_time)
        scalar("stiffness", self.stiffness, low=0.0)
        scalar("damping", self.damping, low=0.0)
        positive("max_force", self.max_force)
        scalar("deviation_std", self.deviation_std, low=0.0)
        positive("deviation_cutoff_hz", self.deviation_cutoff_hz)
        if not isinstance(self.force_noise, BandLimitedNoise):
            raise ParameterError("'force_noise' must be a BandLimitedNoise")

    def plan(self, path: Path, s0: float, duration: float, dt: float, seed: int) -> PatientPlan:
        """Sample the intent and the noise of one trial of ``duration`` [s] from arc length
        ``s0`` on ``path`` (the demonstrated path), seeded by ``seed``."""
        if not isinstance(path, Path):
            raise ParameterError(f"'path' must be a rehabctl.paths.Path, got {path!r}")
        T = positive("duration", duration)
        h = positive("dt", dt)
        s0 = scalar("s0", s0)
        steps = round(T / h)
        if steps < 2:
            raise ParameterError(f"'duration' ({T} s) must be at least two steps of {h} s")
        t = np.arange(steps) * h
        rho = ramp(t, self.ramp_time)
        sigma = s0 + self.speed * ramp_integral(t, self.ramp_time)
        sigma_dot = self.speed * rho
        phi, d1, _ = path.evaluate(sigma)
        streams = np.random.SeedSequence(int(seed)).generate_state(2)
        xi = BandLimitedNoise(self.deviation_std, self.deviation_cutoff_hz, 2).sample(
            steps, h, 3, int(streams[0])
        )
        tn = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
        dev = rho[:, None] * (xi - tn * np.sum(tn * xi, axis=1, keepdims=True))
        dev_dot = np.gradient(dev, h, axis=0)
        p_star = phi + dev
        v_star = d1 * sigma_dot[:, None] + dev_dot
        noise = self.force_noise.sample(steps, h, 3, int(streams[1]))
        drive = self.stiffness * p_star + self.damping * v_star + noise
        return PatientPlan(t, sigma, p_star, v_star, dev, noise, drive, h, int(seed))

    def kernel(self):
        """Compiled ``(drive, x, x_dot) -> force``: F = sat(drive − K_h x − B_h ẋ)."""
        drive, x, xd = ca.SX.sym("drive", 3), ca.SX.sym("x", 3), ca.SX.sym("x_dot", 3)
        p = ca.SX.sym("p", 3)
        force = saturate(drive - p[0] * x - p[1] * xd, p[2])
        spec = KernelSpec(
            "patient",
            ca.Function("patient", [drive, x, xd, p], [force]),
            (Port("drive", 3), Port("x", 3), Port("x_dot", 3)),
            (Port("force", 3),),
            3,
            doc="simulated patient: saturated impedance towards the intent",
        )
        return build([spec], np.array([self.stiffness, self.damping, self.max_force]))["patient"]

    def force(self, plan: PatientPlan, k: int, x: NDArray, x_dot: NDArray) -> NDArray:
        """F at sample k (numpy; the loop uses :meth:`kernel`)."""
        f = plan.drive[k] - self.stiffness * np.asarray(x) - self.damping * np.asarray(x_dot)
        n = float(np.linalg.norm(f))
        return f * (self.max_force / n) if n > self.max_force else f

    def describe(self) -> dict:
        return {
            "model": "F = sat_Fmax(K_h (p* - x) + B_h (v* - xdot) + n); p* = phi(sigma(t)) + d(t), "
            "sigma' = v rho(t), d = rho (I - t t^T) xi, xi and n Butterworth-filtered Gaussian "
            "noise (rehabctl.sim.patient)",
            "speed_m_per_s": self.speed,
            "ramp_time_s": self.ramp_time,
            "stiffness_N_per_m": self.stiffness,
            "damping_Ns_per_m": self.damping,
            "max_force_N": self.max_force,
            "deviation": {
                "std_m_per_axis": self.deviation_std,
                "cutoff_hz": self.deviation_cutoff_hz,
                "order": 2,
                "plane": "normal to the path at the intent point",
            },
            "force_noise": asdict(self.force_noise),
            "direction": "increasing arc length (the demonstrated direction)",
        }
