"""The live app's fixed choices and its live parameters: :class:`LiveMode`, :data:`MODES`,
:data:`PARAMETERS` (names, closed ranges, defaults, units) and :func:`check_parameter`,
:class:`LiveConfig` (stated in every recording's metrics.json) and the safety filter's limits
(:func:`safety_config`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from ..control.impedance import ImpedanceGains
from ..errors import ParameterError
from ..safety import SafetyConfig, presets
from .coupling import DAMPING_RANGE, MAX_FORCE_RANGE, STIFFNESS_RANGE


class LiveMode(IntEnum):
    FREE = 0  # admittance, γ = 0 (also used while teaching)
    VCAC = 1  # admittance on a constraint, γ ∈ [0, 1]
    EXERCISE = 2  # guiding fixture on a path


MODES = {"free": LiveMode.FREE, "vcac": LiveMode.VCAC, "exercise": LiveMode.EXERCISE}

#: name → (low, high, default, unit, what); ranges are closed intervals
PARAMETERS: dict[str, tuple[float, float, float, str, str]] = {
    "gamma": (0.0, 1.0, 1.0, "", "constraint strength γ"),
    "omega_n": (0.5, 20.0, 5.0, "rad/s", "restoring field ωₙ (v = −ωₙ²h − 2ζωₙḣ)"),
    "zeta": (0.1, 3.0, 1.0, "", "restoring field damping ratio ζ"),
    "chi": (10.0, 5000.0, 500.0, "N/m", "barrier stiffness χ"),
    "delta": (0.005, 0.1, 0.03, "m", "channel radius δ"),
    "proxy_mass": (0.2, 50.0, 5.0, "kg", "proxy mass m"),
    "proxy_damping": (0.5, 200.0, 15.0, "N·s/m", "proxy damping b"),
    "assist": (-10.0, 10.0, 0.0, "N", "assist (+) / resist (−) force F_a"),
    "coupling_stiffness": (*STIFFNESS_RANGE, 300.0, "N/m", "hand coupling stiffness K_c"),
    "coupling_damping": (*DAMPING_RANGE, 30.0, "N·s/m", "hand coupling damping B_c"),
    "coupling_max_force": (*MAX_FORCE_RANGE, 60.0, "N", "hand force saturation F_max"),
}


def check_parameter(name: str, value: object) -> float:
    """``value`` as a float if ``name`` is a known parameter and the value is finite and in
    range.

    Args:
        name: a key of :data:`PARAMETERS`.
        value: the value, in the parameter's unit.

    Returns:
        The value as a float.

    Raises:
        ParameterError: unknown name, not a number, not finite or out of range (naming both).
    """
    if name not in PARAMETERS:
        raise ParameterError(f"unknown parameter {name!r}; known: {', '.join(PARAMETERS)}")
    lo, hi, _, unit, what = PARAMETERS[name]
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{name!r} ({what}) must be a number, got {value!r}") from None
    if not math.isfinite(v) or not lo <= v <= hi:
        u = f" {unit}" if unit else ""
        raise ParameterError(f"{name!r} ({what}) must be in [{lo:g}, {hi:g}]{u}, got {value!r}")
    return v


@dataclass(frozen=True)
class LiveConfig:
    """Fixed choices of a live session (stated in every recording's metrics.json)."""

    vcac_mass: float = 10.0  # kg, paper 000 §III-A
    vcac_damping: float = 15.0  # N·s/m
    max_correction: float = 200.0  # N, bound on ‖u − τ‖ (as the ellipse reproduction)
    ellipse_axes: tuple[float, float] = (0.12, 0.18)  # m (a along x, b along y)
    radius: float = 0.12  # m, circle and sphere
    tracking_stiffness: float = 3000.0  # N/m, K_t of the admittance family's tracking
    tracking_damping: float = 150.0  # N·s/m, K_D of the admittance family's tracking
    kappa: float = 1000.0  # N/m, fixture tangential spring (as the cobot reproduction)
    fixture_max_force: float = 50.0  # N, barrier saturation (as the cobot reproduction)
    workspace_half: tuple[float, float, float] = (0.35, 0.35, 0.3)  # m, safety box around C
    watchdog_timeout: float = 1.0  # s without a heartbeat from the UI → controlled stop
    fixture_gains: ImpedanceGains = field(default_factory=ImpedanceGains)


def safety_config(center: NDArray, cfg: LiveConfig, dt: float) -> SafetyConfig:
    """The safety filter's limits (task space, m and N), stated, not tuned: the ellipse
    reproduction's (0.5 m/s, 5 m/s², 2500 m/s³; ±500 N range, 100 N rated, 5 N per cycle), a
    box of ±workspace_half around the constraints' centre, readings within 0.2 m / 1 m/s of the
    command (the fixture's channel plus the barrier's saturation fit in it), soft start 0.5 s
    with 100 N·s/m.

    Args:
        center: the constraints' centre [m].
        cfg: the live configuration (``workspace_half``, ``max_correction``).
        dt: the control period [s].

    Returns:
        The safety filter's configuration.
    """
    half = np.asarray(cfg.workspace_half)
    return presets.cartesian_robot(
        dt,
        center - half,
        center + half,
        cfg.max_correction,
        soft_start_time=0.5,
        soft_start_damping=100.0,
        tracking_tolerance=0.2,
        velocity_tolerance=1.0,
    )
