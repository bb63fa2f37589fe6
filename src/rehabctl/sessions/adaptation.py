"""Assist-as-needed: the assistance adapts between repetitions from the patient's performance.

The update has the form of Emken & Reinkensmeyer (2005, IEEE TNSRE 13(1): "Robot-enhanced
motor learning: accelerating internal model formation during locomotion by transient dynamic
amplification"; the same error-based learning law with forgetting they and Emken et al. 2007
identified in human motor adaptation):

    a_{i+1} = f · a_i + g · ê_i,

applied to the *normalised* assistance a = (p − p_lo)/(p_hi − p_lo) ∈ [0, 1] of each
adaptable parameter p within the therapist's bounds [p_lo, p_hi], and clipped to [0, 1], so p
never leaves its bounds. ê_i = e_i / e_ref is the repetition's error over the error the
therapist accepts. The schedule (:class:`~rehabctl.sessions.exercises.Schedule`) per parameter:

==============  ========================  ========================  ===========  =========
parameter       error e                   e_ref (default)           f (default)  g
==============  ========================  ========================  ===========  =========
fixture ``chi``  RMS deviation [m]        5 mm                      0.7          0.15
fixture         speed deficit             0.2 (20 % slower than     0.7          0.15
``f_assist``    max(0, 1 − v/v_target)    the target speed)
VCAC ``gamma``  RMS deviation [m]         5 mm                      0.7          0.15
==============  ========================  ========================  ===========  =========

Why these defaults: a constant error settles the assistance at a* = g ê/(1 − f) = ê/2, i.e.
half the range when the error equals the accepted one and the full range at twice it; f = 0.7
forgets faster than the human's own learning (f_h ≈ 0.8 and above in Emken et al.'s fits), so
the robot withdraws before the patient can rely on it (the recommendation of their analysis of
slacking), and 1/(1 − f) ≈ 3.3 repetitions is the time constant of the withdrawal.

A non-finite error (NaN or inf: e.g. a repetition too short to measure) leaves that parameter
unchanged and produces an ``adaptation`` event saying so.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from ..errors import ParameterError
from .exercises import Exercise, Schedule


@dataclass(frozen=True)
class Update:
    """The result of one adaptation step."""

    assistance: dict[str, float]  # the parameters for the next repetition
    errors: dict[str, float]  # normalised error ê per parameter (NaN when unusable)
    events: list[dict]  # kind "adaptation" entries for what was left unchanged


def error_of(schedule: Schedule, measures: Mapping[str, float], target_speed: float) -> float:
    """e of a schedule from a repetition's measures (non-finite when not measurable).

    Args:
        schedule: the parameter's schedule; its ``error`` names the measure.
        measures: the repetition's measures (:func:`~rehabctl.sessions.measures.compute`).
        target_speed: the exercise's target speed [m/s] (for the speed deficit).

    Returns:
        The RMS deviation [m], or the speed deficit max(0, 1 − v/v_target) [-]; NaN when
        the measure is missing or (speed) not finite.
    """
    if schedule.error == "rms_deviation_m":
        value = measures.get("rms_deviation_m")
        return math.nan if value is None else float(value)
    v = measures.get("progress_speed_m_per_s")
    if v is None or not math.isfinite(float(v)):
        return math.nan
    return max(0.0, 1.0 - float(v) / target_speed)


def normalise(value: float, bounds: tuple[float, float]) -> float:
    """A parameter value as the normalised assistance a = (p − p_lo)/(p_hi − p_lo).

    Args:
        value: the parameter value p.
        bounds: its bounds (p_lo, p_hi).

    Returns:
        a (not clipped); 0 when the bounds are equal.
    """
    lo, hi = bounds
    return 0.0 if hi == lo else (value - lo) / (hi - lo)


def denormalise(a: float, bounds: tuple[float, float]) -> float:
    """The inverse of :func:`normalise`: p = p_lo + a (p_hi − p_lo).

    Args:
        a: the normalised assistance.
        bounds: the parameter's bounds (p_lo, p_hi).

    Returns:
        The parameter value p.
    """
    lo, hi = bounds
    return lo + a * (hi - lo)


class AssistAsNeeded:
    """The adaptation law of the module doc for one exercise's adaptable parameters."""

    def __init__(self, exercise: Exercise) -> None:
        if not isinstance(exercise, Exercise):
            raise ParameterError(f"'exercise' must be an Exercise, got {exercise!r}")
        self.exercise = exercise

    def update(self, assistance: Mapping[str, float], measures: Mapping[str, float]) -> Update:
        """The assistance for the next repetition from the current one and the measures of the
        repetition just done.

        Args:
            assistance: the current value of every adaptable parameter (name → value).
            measures: the measures of the repetition just done
                (:func:`~rehabctl.sessions.measures.compute`).

        Returns:
            The next values (within the bounds), the normalised errors, and an
            ``adaptation`` event for each parameter left unchanged (non-finite error).

        Raises:
            ParameterError: ``assistance`` lacks an adaptable parameter.
        """
        ex = self.exercise
        new, errs, events = {}, {}, []
        for name, bounds in ex.bounds.items():
            if name not in assistance:
                raise ParameterError(f"'assistance' lacks {name!r}")
            current = float(assistance[name])
            sched = ex.schedules[name]
            e = error_of(sched, measures, ex.speed)
            if not math.isfinite(e) or not math.isfinite(current):
                new[name] = current
                errs[name] = math.nan
                events.append(
                    {
                        "kind": "adaptation",
                        "message": f"{name} unchanged at {current:g}: the error "
                        f"({sched.error}) is not finite",
                        "data": {"parameter": name, "value": current, "error": sched.error},
                    }
                )
                continue
            e_hat = e / sched.reference
            a = sched.forgetting * normalise(current, bounds) + sched.gain * e_hat
            new[name] = denormalise(min(1.0, max(0.0, a)), bounds)
            errs[name] = e_hat
        return Update(new, errs, events)

    def level(self, assistance: Mapping[str, float]) -> float:
        """Mean normalised assistance over the adaptable parameters (a summary for figures).

        Args:
            assistance: the value of every adaptable parameter (name → value).

        Returns:
            The mean of :func:`normalise` over the parameters, ∈ [0, 1] within the bounds
            (1 = every parameter at its most assistive bound); NaN if none is adaptable.
        """
        ex = self.exercise
        vals = [normalise(float(assistance[k]), b) for k, b in ex.bounds.items()]
        return float(sum(vals) / len(vals)) if vals else math.nan
