"""Hard virtual bounds on the virtual position θ."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import vector
from ..errors import ParameterError


@dataclass(frozen=True, init=False)
class VirtualBounds:
    """Per-coordinate limits ``lower ≤ θ ≤ upper`` (±inf for none).

    Applied after each integration step: θ is clamped into the box and the velocity component
    that points out of the box is removed (an inelastic stop). Used e.g. to keep the virtual
    joints of an exoskeleton inside the physical joint range (paper 000, Fig. 8).
    """

    lower: NDArray
    upper: NDArray

    def __init__(self, lower: ArrayLike, upper: ArrayLike) -> None:
        lo = vector("lower", lower, finite=False)
        hi = vector("upper", upper, lo.shape[0], finite=False)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise ParameterError("'lower' and 'upper' must not contain NaN")
        if np.any(lo > hi):
            bad = np.flatnonzero(lo > hi).tolist()
            raise ParameterError(f"'lower' must be <= 'upper' element-wise; violated at {bad}")
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def unbounded(cls, n: int) -> VirtualBounds:
        """No bound on any coordinate (every limit ±inf).

        Args:
            n: Number of coordinates of θ.

        Returns:
            The bounds, lower = −inf and upper = +inf, shape (n,) each.
        """
        return cls(np.full(n, -np.inf), np.full(n, np.inf))

    @property
    def n(self) -> int:
        return int(self.lower.shape[0])

    @staticmethod
    def apply(theta: ca.SX, dtheta: ca.SX, lower: ca.SX, upper: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Symbolic clamp of (θ, θ̇) into [lower, upper] with the outward velocity removed.

        Args:
            theta: Symbolic θ (n), in the units of the bounds.
            dtheta: Symbolic θ̇ (n).
            lower: Symbolic lower bounds (n).
            upper: Symbolic upper bounds (n).

        Returns:
            (θ clamped into the box, θ̇ with the components that point out of the box at a bound
            set to 0), each (n, 1).
        """
        th = ca.fmin(ca.fmax(theta, lower), upper)
        at_hi = th >= upper
        at_lo = th <= lower
        blocked = ca.logic_or(ca.logic_and(at_hi, dtheta > 0), ca.logic_and(at_lo, dtheta < 0))
        dth = ca.if_else(blocked, 0.0, dtheta)
        return th, dth
