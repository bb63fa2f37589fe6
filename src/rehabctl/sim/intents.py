"""More intents for the simulated operators (the pattern of :mod:`rehabctl.sim.operator`):
where the person wants the hand to be, p*(t) and v*(t), as CasADi expressions.

* :class:`LineIntent` — along a straight line at constant speed, pushed off it sideways: the
  stiff-contact task (the hand slides along a rigid rail while pressing into it).
* :class:`SphereIntent` — round a tilted great circle of a sphere, in and out of the surface:
  the 2-D-manifold task (tracing a loop on a dome while pressing and lifting).
* :class:`Ramped` — any intent with a smooth start (a time warp).

Both start smoothly (a C¹ ramp ρ(t) = ½(1 − cos(πt/T_r)) on [0, T_r]) and state their
parameters in :meth:`describe`. :func:`sample` evaluates any intent on a time grid.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, scalar, vector
from ..errors import ParameterError
from .operator import Intent


def _ramp(t: ca.SX, duration: float) -> tuple[ca.SX, ca.SX]:
    """(ρ(t), ρ̇(t)): ½(1 − cos(πt/T)) on [0, T], 1 after."""
    x = ca.fmin(ca.fmax(t / duration, 0.0), 1.0)
    inside = ca.logic_and(t > 0, t < duration)
    rho = 0.5 * (1.0 - ca.cos(math.pi * x))
    drho = ca.if_else(inside, 0.5 * math.pi / duration * ca.sin(math.pi * x), 0.0)
    return rho, drho


def _unit(name: str, value: ArrayLike) -> NDArray:
    v = vector(name, value, 3)
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise ParameterError(f"{name!r} must be a non-zero vector")
    return v / n


class LineIntent(Intent):
    """p*(t) = p₀ + v t t̂ + ρ(t) o n̂ (the offset o along n̂ ⊥ t̂ fades in over T_r).

    Args:
        start: p₀ [m], shape (3,).
        direction: t̂, shape (3,) (normalised).
        normal: n̂, shape (3,) (made orthogonal to t̂, normalised).
        speed: v [m/s] along t̂.
        offset: o [m] along n̂.
        ramp: T_r [s].
    """

    def __init__(
        self,
        start: ArrayLike,
        direction: ArrayLike,
        normal: ArrayLike,
        speed: float,
        offset: float,
        ramp: float = 0.5,
    ) -> None:
        self.start = vector("start", start, 3)
        self.direction = _unit("direction", direction)
        nrm = vector("normal", normal, 3)
        nrm = nrm - nrm.dot(self.direction) * self.direction
        self.normal = _unit("normal", nrm)
        self.speed = scalar("speed", speed, low=0.0)
        self.offset = scalar("offset", offset)
        self.ramp = positive("ramp", ramp)
        self.dim = 3

    def expression(self, t: ca.SX) -> tuple[ca.SX, ca.SX]:
        rho, drho = _ramp(t, self.ramp)
        t0, n0 = ca.DM(self.direction), ca.DM(self.normal)
        p = ca.DM(self.start) + self.speed * t * t0 + rho * self.offset * n0
        v = self.speed * t0 + drho * self.offset * n0
        return p, v

    def describe(self) -> dict:
        return {
            "kind": "line",
            "start_m": self.start.tolist(),
            "direction": self.direction.tolist(),
            "normal": self.normal.tolist(),
            "speed_m_per_s": self.speed,
            "offset_m": self.offset,
            "ramp_s": self.ramp,
        }


class SphereIntent(Intent):
    """Round a great circle tilted by α about the x axis, at radius r + ρ(t) a sin(2ωt):

        ŝ(t) = R_x(α) (cos ωt, sin ωt, 0),   p*(t) = c + (r + ρ(t) a sin 2ωt) ŝ(t),

    ω = 2π/T; the hand presses into and lifts off the surface twice per loop.
    """

    def __init__(
        self,
        center: ArrayLike,
        radius: float,
        tilt: float,
        period: float,
        amplitude: float,
        ramp: float = 1.0,
    ) -> None:
        self.center = vector("center", center, 3)
        self.radius = positive("radius", radius)
        self.tilt = scalar("tilt", tilt)
        self.period = positive("period", period)
        self.amplitude = scalar("amplitude", amplitude)
        self.ramp = positive("ramp", ramp)
        self.dim = 3

    def direction(self, t):
        """ŝ(t) = R_x(α) (cos ωt, sin ωt, 0) and its time derivative.

        Args:
            t: Time [s], a CasADi scalar.

        Returns:
            (ŝ(t), dŝ/dt), each (3,) as CasADi expressions; dŝ/dt in [1/s].
        """
        w = 2 * math.pi / self.period
        ca_, sa = math.cos(self.tilt), math.sin(self.tilt)
        c, s = ca.cos(w * t), ca.sin(w * t)
        return ca.vertcat(c, ca_ * s, sa * s), w * ca.vertcat(-s, ca_ * c, sa * c)

    def expression(self, t: ca.SX) -> tuple[ca.SX, ca.SX]:
        w = 2 * math.pi / self.period
        rho, drho = _ramp(t, self.ramp)
        shat, dshat = self.direction(t)
        radial = self.radius + rho * self.amplitude * ca.sin(2 * w * t)
        dradial = self.amplitude * (drho * ca.sin(2 * w * t) + rho * 2 * w * ca.cos(2 * w * t))
        return ca.DM(self.center) + radial * shat, dradial * shat + radial * dshat

    def describe(self) -> dict:
        return {
            "kind": "sphere loop",
            "center_m": self.center.tolist(),
            "radius_m": self.radius,
            "tilt_rad": self.tilt,
            "period_s": self.period,
            "radial_amplitude_m": self.amplitude,
            "ramp_s": self.ramp,
        }


class Ramped(Intent):
    """Any intent started smoothly: p*(t) = p_b(σ(t)), v*(t) = v_b(σ(t)) ρ(t) with the time
    warp σ̇ = ρ(t), σ(0) = 0 (``ramp`` T_r), so the intent starts at rest and reaches the base
    intent's pace after T_r (no force step when the hand starts at rest)."""

    def __init__(self, base: Intent, ramp: float = 1.0) -> None:
        if not isinstance(base, Intent):
            raise ParameterError(f"'base' must be an Intent, got {base!r}")
        self.base = base
        self.ramp = positive("ramp", ramp)
        self.dim = base.dim

    def expression(self, t: ca.SX) -> tuple[ca.SX, ca.SX]:
        T = self.ramp
        rho, _ = _ramp(t, T)
        inside = t / 2.0 - T / (2.0 * math.pi) * ca.sin(math.pi * ca.fmin(t, T) / T)
        sigma = ca.if_else(t < T, inside, t - T / 2.0)
        p, v = self.base.expression(sigma)
        return p, v * rho

    def describe(self) -> dict:
        """The base intent's parameters and the smooth start T_r [s].

        Returns:
            A JSON-ready dict.
        """
        return {**self.base.describe(), "smooth_start_s": self.ramp}


def sample(intent: Intent, t: NDArray) -> tuple[NDArray, NDArray]:
    """(p*(t), v*(t)) on the grid ``t``.

    Args:
        intent: The intent to evaluate.
        t: The times [s], shape (steps,).

    Returns:
        (p*, v*), each of shape (len(t), dim), in [m] and [m/s].
    """
    ts = ca.SX.sym("t")
    p, v = intent.expression(ts)
    f = ca.Function("intent", [ts], [ca.vertcat(p, v)]).map(len(t))
    out = np.array(f(np.asarray(t, dtype=float).reshape(1, -1))).T
    return out[:, : intent.dim].copy(), out[:, intent.dim :].copy()
