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
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, scalar, vector
from ..errors import ParameterError
from ..kernels import KernelSpec, Port, build
from ..paths import Path
from .operator import BandLimitedNoise, saturate


def ramp(t: NDArray, duration: float) -> NDArray:
    """ρ(t) = ½(1 − cos(π t/T_r)) on [0, T_r], 1 after (C¹ start).

    Args:
        t: Times [s], any shape (t < 0 gives 0).
        duration: T_r, the ramp's duration [s].

    Returns:
        ρ(t), the same shape as ``t``, in [0, 1].
    """
    tt = np.clip(np.asarray(t, dtype=np.float64) / duration, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(math.pi * tt))


def ramp_integral(t: NDArray, duration: float) -> NDArray:
    """∫₀ᵗ ρ: t/2 − T_r/(2π) sin(π t/T_r) on [0, T_r], t − T_r/2 after.

    Args:
        t: Times [s], any shape, t ≥ 0.
        duration: T_r, the ramp's duration [s].

    Returns:
        ∫₀ᵗ ρ [s], the same shape as ``t``.
    """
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
        every signal): the same continuous-time patient for a time-step convergence study.

        Args:
            dt: The new sample step [s].

        Returns:
            A new plan sampled every ``dt`` from 0 to the last sample time of this one.
        """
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

    def plan(
        self,
        path: Path,
        s0: float,
        duration: float,
        dt: float,
        seed: int,
        *,
        travel: float | None = None,
        bias: ArrayLike | None = None,
    ) -> PatientPlan:
        """Sample the intent and the noise of one trial (seeded by ``seed``).

        Args:
            path: The demonstrated path φ.
            s0: s₀, the arc length where the hand starts [m].
            duration: The trial's duration [s], at least two steps.
            dt: The sample step [s].
            seed: Seeds the deviation and force-noise streams (module doc).
            travel: D [m]: the intent stops after this arc length (a discrete movement: one
                lap is D = L). The progress then decelerates with the mirrored start ramp,
                σ(t) = s₀ + v (R(t) − R(t − D/v)), R = ∫ρ (zero for t < 0), so it comes to
                rest at s₀ + D at t = D/v + T_r; deviation and bias fade out with the same
                envelope e(t) = ρ(t)(1 − ρ(t − D/v)) (the hand arrives on the path). Needs
                D ≥ v T_r. ``None``: the intent never stops (the reproductions' trials).
            bias: b [m] (3): a constant offset of the intent, projected on the plane normal
                to the path, d_b(t) = e(t)(I − t̂t̂ᵀ) b (a systematic error, e.g. a hand that
                sags under the arm's weight). ``None``: no bias.

        Returns:
            The trial's plan, round(duration/dt) samples.
        """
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
        if travel is None:
            sigma = s0 + self.speed * ramp_integral(t, self.ramp_time)
            sigma_dot = self.speed * rho
            envelope = rho
        else:
            D = scalar("travel", travel, low=self.speed * self.ramp_time)
            t_stop = D / self.speed
            late = np.maximum(t - t_stop, 0.0)
            sigma = s0 + self.speed * (
                ramp_integral(t, self.ramp_time) - ramp_integral(late, self.ramp_time)
            )
            rho_stop = np.where(t > t_stop, ramp(late, self.ramp_time), 0.0)
            sigma_dot = self.speed * (rho - rho_stop)
            envelope = rho * (1.0 - rho_stop)
        phi, d1, _ = path.evaluate(sigma)
        streams = np.random.SeedSequence(int(seed)).generate_state(2)
        xi = BandLimitedNoise(self.deviation_std, self.deviation_cutoff_hz, 2).sample(
            steps, h, 3, int(streams[0])
        )
        if bias is not None:
            xi = xi + vector("bias", bias, 3)
        tn = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
        dev = envelope[:, None] * (xi - tn * np.sum(tn * xi, axis=1, keepdims=True))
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
        """F at sample k (numpy; the loop uses :meth:`kernel`).

        Args:
            plan: The trial's plan.
            k: The sample index.
            x: The grip point, shape (3,) [m].
            x_dot: Its velocity, shape (3,) [m/s].

        Returns:
            F = sat(drive_k − K_h x − B_h ẋ), shape (3,) [N], ‖F‖ ≤ F_max.
        """
        f = plan.drive[k] - self.stiffness * np.asarray(x) - self.damping * np.asarray(x_dot)
        n = float(np.linalg.norm(f))
        return f * (self.max_force / n) if n > self.max_force else f

    def describe(self) -> dict:
        """The model and its parameters, with units, for an output's metadata.

        Returns:
            A JSON-ready dict.
        """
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


# ----------------------------------------------------------------------------- virtual patients
class PlanOperator:
    """The patient of :class:`PatientModel` as an operator for the compiled loops of
    :mod:`rehabctl.sim.virtual` (VCAC): F = sat_{F_max}(drive − K_h x − B_h ẋ).

    The per-step "noise" input carries (drive (3), K_h, B_h, F_max), so one compiled rollout
    serves any plan and any patient impedance (effort and strength change per repetition
    without recompiling). Build the per-step input with :meth:`inputs`.
    """

    dim = 3
    noise_dim = 6

    def expression(self, t: ca.SX, x: ca.SX, xdot: ca.SX, w: ca.SX) -> ca.SX:
        """The force as a CasADi expression.

        Args:
            t: Time [s] (unused: the plan carries the time dependence).
            x: The grip point, (3,) [m].
            xdot: Its velocity, (3,) [m/s].
            w: The per-step input (drive (3) [N], K_h [N/m], B_h [N·s/m], F_max [N]).

        Returns:
            F = sat_{F_max}(drive − K_h x − B_h ẋ), (3,) [N].
        """
        return saturate(w[0:3] - w[3] * x - w[4] * xdot, w[5])

    @staticmethod
    def inputs(plan: PatientPlan, model: PatientModel) -> NDArray:
        """The per-step inputs of a plan for the compiled loops.

        Args:
            plan: The trial's plan.
            model: The patient model giving K_h, B_h and F_max.

        Returns:
            An array of shape (steps, 6): the plan's drive [N] and the model's K_h [N/m],
            B_h [N·s/m], F_max [N].
        """
        w = np.empty((plan.steps, 6))
        w[:, :3] = plan.drive
        w[:, 3], w[:, 4], w[:, 5] = model.stiffness, model.damping, model.max_force
        return w

    def noise_sequence(self, steps: int, dt: float, seed: int) -> NDArray:
        """Not available: the inputs come from a plan (:meth:`inputs`).

        Args:
            steps: Unused.
            dt: Unused.
            seed: Unused.

        Returns:
            Nothing: it always raises.

        Raises:
            ParameterError: Always.
        """
        raise ParameterError("PlanOperator needs its inputs from a plan: pass noise=inputs(...)")

    def kernel(self):
        """Compiled ``(t, x, xdot, noise) -> force`` (the interface of
        :meth:`rehabctl.sim.operator.ImpedanceOperator.kernel`)."""
        ts, xs, vs, ws = ca.SX.sym("t"), ca.SX.sym("x", 3), ca.SX.sym("v", 3), ca.SX.sym("n", 6)
        spec = KernelSpec(
            "operator",
            ca.Function(
                "operator", [ts, xs, vs, ws, ca.SX.sym("p", 0)], [self.expression(ts, xs, vs, ws)]
            ),
            (Port("t", 1), Port("x", 3), Port("xdot", 3), Port("noise", 6)),
            (Port("force", 3),),
            0,
            doc="simulated patient force from a plan",
        )
        return build([spec], np.zeros(0))["operator"]

    def describe(self) -> dict:
        """The operator's model, for an output's metadata.

        Returns:
            A JSON-ready dict.
        """
        return {"model": "F = sat_Fmax(drive - K_h x - B_h xdot) (rehabctl.sim.patient)"}


@dataclass(frozen=True)
class Impairment:
    """A patient's motor deficit, scaled by the deficit level D (D = 1 at the first session).

    * biased intent: the intent is offset by D·b (``bias``, m, projected on the path's normal
      plane; default 2 cm down: the hand sags under the arm's weight);
    * noisy intent: the random deviation has D·σ_d per axis (``deviation_std``);
    * weak force: F_max = ``strength`` · F_max,healthy (constant over the therapy);
    * slow movement: the own pace is v = v_healthy (1 − (1 − ``speed_factor``) D).

    ``residual`` is D_res, the part of the deficit practice cannot remove.
    """

    bias: tuple[float, float, float] = (0.0, 0.0, -0.02)
    deviation_std: float = 0.015
    strength: float = 0.5
    speed_factor: float = 0.7
    residual: float = 0.2

    def __post_init__(self) -> None:
        vector("bias", self.bias, 3)
        scalar("deviation_std", self.deviation_std, low=0.0)
        scalar("strength", self.strength, low=0.0, low_open=True, high=1.0)
        scalar("speed_factor", self.speed_factor, low=0.0, low_open=True, high=1.0)
        scalar("residual", self.residual, low=0.0, high=1.0)


@dataclass(frozen=True)
class MotorLearning:
    """Between repetitions: practice reduces the deficit, assistance reduces effort.

    After a repetition with normalised error ê = e/e_ref (``error_reference`` e_ref [m], e the
    RMS deviation from the path) and active participation P ∈ [0, 1] (the patient's share of
    the work along the path):

    * effort (slacking, the error-based form of Emken et al. 2007, J. Neurophysiol. 97:
      "motor adaptation as a greedy optimisation of error and effort": the human's own
      contribution decays with a forgetting factor unless errors sustain it),
      ε⁺ = clip(f_ε ε + g_ε ê, ε_min, 1): assistance that removes errors lowers effort;
    * deficit (use-dependent learning: practice helps in proportion to the patient's active
      share — the "guidance hypothesis"),
      D⁺ = D_res + (D − D_res)(1 − η ε P).

    Effort scales the patient's impedance (K_h, B_h → ε K_h, ε B_h): a slacking patient pulls
    less towards where they mean to go. Defaults, fixed before any cohort was run: η = 0.03
    (a fully active patient removes ~80 % of the removable deficit in 50 repetitions),
    f_ε = 0.8 (the human forgetting factor of Emken et al.'s fits is of this order),
    g_ε = 0.4 (an error at e_ref sustains full effort: ε* = g_ε ê/(1 − f_ε) = 2 ≥ 1),
    ε_min = 0.3, e_ref = 5 mm.
    """

    rate: float = 0.03
    effort_forgetting: float = 0.8
    effort_gain: float = 0.4
    min_effort: float = 0.3
    error_reference: float = 0.005

    def __post_init__(self) -> None:
        scalar("rate", self.rate, low=0.0, high=1.0)
        scalar("effort_forgetting", self.effort_forgetting, low=0.0, high=1.0)
        scalar("effort_gain", self.effort_gain, low=0.0)
        scalar("min_effort", self.min_effort, low=0.0, low_open=True, high=1.0)
        positive("error_reference", self.error_reference)


@dataclass
class VirtualPatient:
    """A seeded virtual patient: a healthy :class:`PatientModel` with an :class:`Impairment`
    and a :class:`MotorLearning` law; state (deficit D, effort ε) changes with practice.

    :meth:`model` and :meth:`bias` give the patient of the next repetition; :meth:`practice`
    updates the state from that repetition's error and participation. ``seed`` seeds every
    repetition's noise: repetition ``k`` of the course uses ``repetition_seed(k)``.
    """

    seed: int
    healthy: PatientModel = field(default_factory=PatientModel)
    impairment: Impairment = field(default_factory=Impairment)
    learning: MotorLearning = field(default_factory=MotorLearning)
    deficit: float = 1.0
    effort: float = 1.0
    repetitions_done: int = 0

    def model(self) -> PatientModel:
        """The patient model of the next repetition (module doc of :class:`Impairment`).

        Returns:
            The healthy model with the current deficit and effort applied.
        """
        h, imp, D, e = self.healthy, self.impairment, self.deficit, self.effort
        return PatientModel(
            speed=h.speed * (1.0 - (1.0 - imp.speed_factor) * D),
            ramp_time=h.ramp_time,
            stiffness=e * h.stiffness,
            damping=e * h.damping,
            max_force=imp.strength * h.max_force,
            deviation_std=D * imp.deviation_std,
            deviation_cutoff_hz=h.deviation_cutoff_hz,
            force_noise=h.force_noise,
        )

    def bias(self) -> NDArray:
        """The intent's bias of the next repetition, D·b.

        Returns:
            Shape (3,) [m].
        """
        return self.deficit * np.asarray(self.impairment.bias, dtype=np.float64)

    def repetition_seed(self, k: int | None = None) -> int:
        """Noise seed of repetition k, from (seed, k) only.

        Args:
            k: The repetition's index; None for the next one.

        Returns:
            The seed, an unsigned 32-bit integer.
        """
        k = self.repetitions_done if k is None else int(k)
        return int(np.random.SeedSequence([int(self.seed), k]).generate_state(1)[0])

    def practice(self, error: float, participation: float) -> None:
        """Update effort and deficit after a repetition (:class:`MotorLearning`). Non-finite
        inputs are a ParameterError (nothing changes).

        Args:
            error: e, the repetition's RMS deviation from the path [m], ≥ 0.
            participation: P, the patient's share of the work along the path, in [0, 1].
        """
        e = scalar("error", error, low=0.0)
        p = scalar("participation", participation, low=0.0, high=1.0)
        lrn, imp = self.learning, self.impairment
        e_hat = e / lrn.error_reference
        eff = lrn.effort_forgetting * self.effort + lrn.effort_gain * e_hat
        new_effort = float(min(1.0, max(lrn.min_effort, eff)))
        d_res = imp.residual
        self.deficit = float(d_res + (self.deficit - d_res) * (1.0 - lrn.rate * self.effort * p))
        self.effort = new_effort
        self.repetitions_done += 1

    def state(self) -> dict:
        """The state that practice changes.

        Returns:
            ``{"deficit": D, "effort": ε, "repetitions_done": int}``.
        """
        return {
            "deficit": self.deficit,
            "effort": self.effort,
            "repetitions_done": self.repetitions_done,
        }

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`state`.

        Args:
            state: A dict with ``deficit`` and ``effort`` (each in [0, 1]) and
                ``repetitions_done``.
        """
        self.deficit = scalar("deficit", state["deficit"], low=0.0, high=1.0)
        self.effort = scalar("effort", state["effort"], low=0.0, high=1.0)
        self.repetitions_done = int(state["repetitions_done"])

    def describe(self) -> dict:
        """The patient's seed, models and state, for an output's metadata.

        Returns:
            A JSON-ready dict.
        """
        return {
            "seed": self.seed,
            "healthy": self.healthy.describe(),
            "impairment": asdict(self.impairment),
            "learning": asdict(self.learning),
            "state": self.state(),
        }

    @classmethod
    def sample(cls, seed: int, healthy: PatientModel | None = None) -> VirtualPatient:
        """A patient of a cohort, drawn from ``seed`` (parameters uniform within stated ranges:
        sag 1–3 cm down and up to 1 cm sideways, σ_d 1–2 cm, strength 0.3–0.7, own pace
        0.5–0.9 of healthy, residual deficit 0.1–0.3, learning rate η 0.02–0.04).

        Args:
            seed: Seeds the draw and the patient's repetition noise.
            healthy: The healthy model; None for the default :class:`PatientModel`.

        Returns:
            A new patient at deficit 1 and full effort.
        """
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5EED]))
        bias = (
            float(rng.uniform(-0.01, 0.01)),
            float(rng.uniform(-0.01, 0.01)),
            float(-rng.uniform(0.01, 0.03)),
        )
        imp = Impairment(
            bias=bias,
            deviation_std=float(rng.uniform(0.01, 0.02)),
            strength=float(rng.uniform(0.3, 0.7)),
            speed_factor=float(rng.uniform(0.5, 0.9)),
            residual=float(rng.uniform(0.1, 0.3)),
        )
        lrn = MotorLearning(rate=float(rng.uniform(0.02, 0.04)))
        return cls(int(seed), healthy or PatientModel(), imp, lrn)
