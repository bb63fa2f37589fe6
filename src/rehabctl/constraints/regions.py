"""Regions (inequalities) as equality constraints on functions that vanish on a whole set.

Paper 000 eq. (28) models an interval a ≤ x ≤ b by a smooth "bump" function that is zero on
[a, b] and positive outside; h = b(x) = 0 then holds exactly on the region, and inside it
∇h = 0, so the controller leaves the motion alone (u = τ) and only acts outside.

Two profiles (docs/math.md, “Region functions”):

* ``"exp"`` — as printed: e^{ℓ/(x−a)} below a, e^{−ℓ/(x−b)} above b. C^∞, but it tends to 1
  far from the interval, so ∇h → 0 there: the pull fades with distance and far away the
  rows are masked (no pull at all). Use it near the region only.
* ``"cubic"`` (default) — ((a−x)/ℓ)³ below a, ((x−b)/ℓ)³ above b. Only C², which is what the
  controller needs (h, ∇h and the drift are continuous), and the gradient grows with distance,
  so the region attracts from anywhere.

ℓ (``scale``) is a length that sets the units; h is dimensionless. Each region's
``expression(theta, p)`` is :meth:`rehabctl.constraints.base.Constraint.expression` (symbolic θ,
the parameters as packed by the constructor, h of shape (k, 1)); its docstring gives the formula.
"""

from __future__ import annotations

from typing import Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._validate import positive, vector
from ..errors import ParameterError
from .base import Constraint

Profile = Literal["cubic", "exp"]


class _Region(Constraint):
    """A bump-function constraint: ∇h = 0 only where h = 0 (inside the region), or — for the
    exp profile — asymptotically far outside it, where no local information helps; so no
    critical point with h ≠ 0 to escape (:meth:`Constraint.curvature_along`)."""

    has_critical_points = False


# Below this distance from the edge (in units of ℓ) the exp profile is < e^{-700} ≈ 1e-304,
# i.e. zero in float64; evaluating it closer would give 0·inf = NaN in its derivatives.
_EXP_CUTOFF = 1.0 / 700.0


def outside_profile(d: ca.SX, scale: ca.SX, profile: Profile) -> ca.SX:
    """φ(d) for the distance d ≥ 0 outside a region edge (0 for d ≤ 0), C² at d = 0.

    Args:
        d: Signed distance past the edge (positive outside), symbolic, in the units of
            ``scale``.
        scale: ℓ, the length that makes d/ℓ dimensionless.
        profile: ``"cubic"`` ((d/ℓ)³) or ``"exp"`` (e^{−ℓ/d}, exactly 0 below d = ℓ/700).

    Returns:
        φ(d), dimensionless, symbolic.
    """
    if profile == "cubic":
        return ca.if_else(d > 0, (d / scale) ** 3, 0.0)
    if profile == "exp":
        live = d > _EXP_CUTOFF * scale
        d_safe = ca.if_else(live, d, scale)  # keeps the dead branch finite
        return ca.if_else(live, ca.exp(-scale / d_safe), 0.0)
    raise ParameterError(f"'profile' must be 'cubic' or 'exp', got {profile!r}")


def interval_function(
    x: ca.SX, lower: ca.SX, upper: ca.SX, scale: ca.SX, profile: Profile
) -> ca.SX:
    """b(x) of eq. (28): 0 on [lower, upper], φ(lower − x) below, φ(x − upper) above.

    Args:
        x: The coordinate, symbolic.
        lower: Lower end of the interval (units of x).
        upper: Upper end of the interval (units of x).
        scale: ℓ, the length of :func:`outside_profile` (units of x).
        profile: ``"cubic"`` or ``"exp"`` (:func:`outside_profile`).

    Returns:
        b(x), dimensionless, symbolic.
    """
    return outside_profile(lower - x, scale, profile) + outside_profile(x - upper, scale, profile)


def _check_profile(profile: str) -> Profile:
    if profile not in ("cubic", "exp"):
        raise ParameterError(f"'profile' must be 'cubic' or 'exp', got {profile!r}")
    return profile  # type: ignore[return-value]


class Interval(_Region):
    """Keep coordinate ``index`` of θ ∈ Rⁿ within [lower, upper] (k = 1), eq. (28)."""

    def __init__(
        self,
        index: int,
        lower: float,
        upper: float,
        n: int,
        profile: Profile = "cubic",
        scale: float = 1.0,
    ) -> None:
        if not isinstance(n, int | np.integer) or n < 1:
            raise ParameterError(f"'n' must be a positive integer, got {n!r}")
        if not isinstance(index, int | np.integer) or not 0 <= index < n:
            raise ParameterError(f"'index' must be an integer in [0, {n}), got {index!r}")
        lo, hi = vector("lower", lower, 1)[0], vector("upper", upper, 1)[0]
        if lo >= hi:
            raise ParameterError(f"'lower' must be < 'upper', got {lo} >= {hi}")
        self.index = int(index)
        self.profile = _check_profile(profile)
        super().__init__(n, 1, [lo, hi, positive("scale", scale)], [f"interval x{index + 1}"])

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        """h = b(θ_index) of eq. (28); ``p`` = (lower, upper, scale)."""
        return interval_function(theta[self.index], p[0], p[1], p[2], self.profile)


class Box(_Region):
    """Keep θ inside the box lower ≤ θ ≤ upper: one bump row per coordinate (k = n).

    Use ±inf in ``lower``/``upper`` for unbounded coordinates: they get no row (k is the
    number of bounded coordinates).
    """

    def __init__(
        self,
        lower: ArrayLike,
        upper: ArrayLike,
        profile: Profile = "cubic",
        scale: float = 1.0,
    ) -> None:
        lo = vector("lower", lower, finite=False)
        hi = vector("upper", upper, lo.shape[0], finite=False)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo >= hi):
            raise ParameterError("'lower' must be < 'upper' element-wise (and not NaN)")
        bounded = np.isfinite(lo) | np.isfinite(hi)
        if not bounded.any():
            raise ParameterError("Box needs at least one finite bound")
        self.indices = tuple(int(i) for i in np.flatnonzero(bounded))
        self.profile = _check_profile(profile)
        # An infinite bound becomes a very far finite one, so the dead branch stays exact zero.
        lo_f = np.where(np.isfinite(lo), lo, -1e300)[bounded]
        hi_f = np.where(np.isfinite(hi), hi, 1e300)[bounded]
        super().__init__(
            lo.shape[0],
            len(self.indices),
            np.concatenate([lo_f, hi_f, [positive("scale", scale)]]),
            [f"box x{i + 1}" for i in self.indices],
        )

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        """One bump row b(θᵢ) per bounded coordinate i; ``p`` = (lowers, uppers, scale)."""
        k = self.k
        rows = [
            interval_function(theta[i], p[j], p[k + j], p[2 * k], self.profile)
            for j, i in enumerate(self.indices)
        ]
        return ca.vertcat(*rows)


class Segment(_Region):
    """A straight point-to-point segment in R³ (paper 000 §V-C.4), k = 3.

        h₁ = n̂₁ᵀ(θ − p₀),  h₂ = n̂₂ᵀ(θ − p₀),  h₃ = b(t̂ᵀ(θ − p₀)) with b zero on [0, L],

    where t̂ is the unit direction from ``start`` to ``end``, L their distance, and (n̂₁, n̂₂)
    complete a right-handed orthonormal frame. The normal convention — which a straight line
    lacks (no Frenet frame) — is fixed a priori: n̂₁ is ``normal_hint`` with its t̂ component
    removed (default: the world axis least aligned with t̂), n̂₂ = t̂ × n̂₁.
    """

    def __init__(
        self,
        start: ArrayLike,
        end: ArrayLike,
        normal_hint: ArrayLike | None = None,
        profile: Profile = "cubic",
        scale: float = 1.0,
    ) -> None:
        p0, p1 = vector("start", start, 3), vector("end", end, 3)
        length = float(np.linalg.norm(p1 - p0))
        if length < 1e-9:
            raise ParameterError("'start' and 'end' must be distinct points")
        t = (p1 - p0) / length
        hint = (
            np.eye(3)[int(np.argmin(np.abs(t)))]
            if normal_hint is None
            else vector("normal_hint", normal_hint, 3)
        )
        n1 = hint - hint.dot(t) * t
        if np.linalg.norm(n1) < 1e-9:
            raise ParameterError("'normal_hint' must not be parallel to the segment")
        n1 /= np.linalg.norm(n1)
        n2 = np.cross(t, n1)
        self.start, self.end, self.length = p0, p1, length
        self.tangent, self.normals = t, (n1, n2)
        self.profile = _check_profile(profile)
        super().__init__(
            3,
            3,
            np.concatenate([p0, t, n1, n2, [length, positive("scale", scale)]]),
            ["normal 1", "normal 2", "end bounds"],
        )

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        """(n̂₁ᵀd, n̂₂ᵀd, b(t̂ᵀd)) with d = θ − p₀ and b zero on [0, L]."""
        p0, t, n1, n2, length, scale = p[0:3], p[3:6], p[6:9], p[9:12], p[12], p[13]
        d = theta - p0
        s = ca.dot(t, d)
        return ca.vertcat(
            ca.dot(n1, d), ca.dot(n2, d), interval_function(s, 0.0, length, scale, self.profile)
        )
