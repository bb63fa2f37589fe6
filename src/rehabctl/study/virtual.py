"""Virtual participants: a test device that lets a whole study run without people. Never
data: what a virtual study shows is what the model's assumptions imply.

A virtual participant is a virtual patient of the sessions layer
(:class:`rehabctl.sim.patient.VirtualPatient`, drawn from the participant's seed: impairment,
motor learning and slacking across every repetition of the study, so the order of the
conditions matters) plus an :class:`AnswerModel` that rates each questionnaire item from what
was measured in the condition's repetitions (medians over them):

    ê = RMS deviation / e_ref,   f̂ = mean hand force / F_ref,
    p̂ = peak guidance force / P_ref,   v̂ = progress speed / v_ref,

each clipped to [1e-3, 1e3], and a latent load per construct in log units,

    physical_demand = ln f̂                 mental_demand = ln ê
    temporal_demand = ln v̂                 performance   = −ln ê   (success)
    effort          = ½ ln f̂ + ½ ln ê      frustration   = ½ ln p̂ + ½ ln ê

The rating of an item of construct c and polarity π is the scale's value nearest to
low + (high − low)·σ(π·(g_c (z_c + b_c) + ε)), σ the logistic function, with the
participant's sensitivity g_c = exp(N(0, s_g²)) and bias b_c ~ N(0, s_b²) per construct
(drawn once from the seed) and ε ~ N(0, s_ε²) per answer (seeded by the participant and the
condition). At the references a construct sits mid-scale.

Settings (protocol key ``virtual``; defaults fixed before any study was simulated, never
tuned to a result): ``error_ref_m`` 0.005 (the accepted error of the sessions layer's
assist-as-needed), ``force_ref_N`` 5, ``peak_force_ref_N`` 20, ``speed_ref_m_per_s`` 0.1
(the exercises' target speed), ``sensitivity_sd`` 0.3, ``bias_sd`` 0.5, ``rating_noise``
0.3.

Limits: one latent per construct and equal weights are an assumption, not a psychometric
model; people judge conditions relative to each other (anchoring) and to expectations,
which this model does not; the movement model is a patient's (deficit, weak force), paper
002's participants were healthy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np

from ..engine import task_seed
from ..errors import ParameterError
from ..sim.patient import VirtualPatient
from .questionnaire import CONSTRUCTS, Questionnaire

DEFAULTS = {
    "error_ref_m": 0.005,
    "force_ref_N": 5.0,
    "peak_force_ref_N": 20.0,
    "speed_ref_m_per_s": 0.1,
    "sensitivity_sd": 0.3,
    "bias_sd": 0.5,
    "rating_noise": 0.3,
}
#: construct → {feature: weight} of the latent load (module doc)
WEIGHTS = {
    "physical_demand": {"force": 1.0},
    "mental_demand": {"error": 1.0},
    "temporal_demand": {"speed": 1.0},
    "performance": {"error": -1.0},
    "effort": {"force": 0.5, "error": 0.5},
    "frustration": {"peak": 0.5, "error": 0.5},
}
#: feature → (measure, setting of its reference)
FEATURES = {
    "error": ("rms_deviation_m", "error_ref_m"),
    "force": ("mean_hand_force_N", "force_ref_N"),
    "peak": ("peak_guidance_force_N", "peak_force_ref_N"),
    "speed": ("progress_speed_m_per_s", "speed_ref_m_per_s"),
}


def _median(measures: list[Mapping], key: str) -> float:
    vals = [m.get(key) for m in measures]
    a = np.array([float(v) for v in vals if v is not None], dtype=float)
    a = a[np.isfinite(a)]
    return float(np.median(a)) if len(a) else math.nan


@dataclass(frozen=True)
class AnswerModel:
    """The rating model of the module doc for one participant."""

    seed: int
    settings: dict
    sensitivity: dict
    bias: dict

    @staticmethod
    def check_settings(settings: Mapping) -> None:
        """Check the protocol's ``virtual`` settings (module doc).

        Args:
            settings: setting name → value; names of :data:`DEFAULTS` only.

        Raises:
            ParameterError: an unknown name, or a value that is not a finite number > 0
                (>= 0 for ``sensitivity_sd``, ``bias_sd`` and ``rating_noise``).
        """
        for k, v in settings.items():
            if k not in DEFAULTS:
                raise ParameterError(
                    f"unknown 'virtual' setting {k!r}; known: {', '.join(DEFAULTS)}"
                )
            ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            low_ok = ok and (v >= 0 if k.endswith("_sd") or k == "rating_noise" else v > 0)
            if not low_ok:
                raise ParameterError(f"'virtual' setting {k!r} must be a number > 0, got {v!r}")

    @classmethod
    def sample(cls, seed: int, settings: Mapping | None = None) -> AnswerModel:
        """Draw a participant's sensitivity and bias per construct from ``seed``.

        Args:
            seed: the participant's seed.
            settings: the protocol's ``virtual`` settings; missing ones take
                :data:`DEFAULTS`.

        Returns:
            The model.

        Raises:
            ParameterError: bad settings (:meth:`check_settings`).
        """
        cls.check_settings(settings or {})
        st = {**DEFAULTS, **dict(settings or {})}
        rng = np.random.default_rng(task_seed(int(seed), "answer-model"))
        draws = rng.standard_normal((len(CONSTRUCTS), 2))
        sens = {
            c: float(math.exp(st["sensitivity_sd"] * d[0]))
            for c, d in zip(CONSTRUCTS, draws, strict=True)
        }
        bias = {c: float(st["bias_sd"] * d[1]) for c, d in zip(CONSTRUCTS, draws, strict=True)}
        return cls(int(seed), st, sens, bias)

    def features(self, measures: list[Mapping]) -> dict[str, float]:
        """The normalised features (module doc) from the condition's repetitions.

        Args:
            measures: the measures of each of the condition's repetitions.

        Returns:
            ``error``, ``force``, ``peak`` and ``speed``: the median over the repetitions
            over its reference, clipped to [1e-3, 1e3]; 1 where not measured.
        """
        out = {}
        for name, (key, ref) in FEATURES.items():
            v = _median(measures, key) / self.settings[ref]
            out[name] = float(np.clip(v, 1e-3, 1e3)) if math.isfinite(v) else 1.0
        return out

    def latent(self, construct: str, features: Mapping[str, float]) -> float:
        """The latent load z_c of a construct (module doc).

        Args:
            construct: a construct of :data:`WEIGHTS`.
            features: the normalised features (:meth:`features`).

        Returns:
            The weighted sum of the features' logarithms.
        """
        return float(sum(w * math.log(features[f]) for f, w in WEIGHTS[construct].items()))

    def answer(
        self, questionnaire: Questionnaire, measures: list[Mapping], key: str
    ) -> dict[str, float]:
        """Ratings of every item (module doc).

        Args:
            questionnaire: the questionnaire; every item needs a ``construct``.
            measures: the measures of each of the condition's repetitions.
            key: seeds the answer noise with the model's seed (the condition's id: one
                noise draw per participant and condition).

        Returns:
            Item key → rating on the scale.

        Raises:
            ParameterError: an item without a construct.
        """
        for it in questionnaire.items:
            if it.construct is None:
                raise ParameterError(
                    f"questionnaire item {it.key!r} has no 'construct': a virtual participant "
                    "cannot answer it"
                )
        feats = self.features(measures)
        rng = np.random.default_rng(task_seed(self.seed, f"answers/{key}"))
        noise = rng.standard_normal(len(questionnaire.items)) * self.settings["rating_noise"]
        out = {}
        for it, eps in zip(questionnaire.items, noise, strict=True):
            c = it.construct
            z = self.sensitivity[c] * (self.latent(c, feats) + self.bias[c]) + eps
            out[it.key] = questionnaire.scale.snap(1.0 / (1.0 + math.exp(-it.polarity * z)))
        return out

    def describe(self) -> dict:
        """The model as data, stored with a virtual participant.

        Returns:
            ``seed``, ``settings``, ``sensitivity`` and ``bias``.
        """
        return asdict(self)


@dataclass
class VirtualParticipant:
    """Movement (the sessions layer's virtual patient) and answers (:class:`AnswerModel`),
    both from one seed."""

    seed: int
    patient: VirtualPatient
    answers: AnswerModel

    @classmethod
    def sample(cls, seed: int, settings: Mapping | None = None) -> VirtualParticipant:
        """Draw a virtual participant: its patient and answer model from one seed.

        Args:
            seed: the participant's seed.
            settings: the protocol's ``virtual`` settings (:meth:`AnswerModel.sample`).

        Returns:
            The participant.
        """
        return cls(int(seed), VirtualPatient.sample(int(seed)), AnswerModel.sample(seed, settings))

    def describe(self) -> dict:
        """The participant as data, stored with its enrolment.

        Returns:
            ``virtual``, ``seed``, the patient's and answer model's descriptions and a
            note that it is a test device.
        """
        return {
            "virtual": True,
            "seed": self.seed,
            "patient": self.patient.describe(),
            "answer_model": self.answers.describe(),
            "note": "a test device (rehabctl.study.virtual), never data",
        }
