"""Stabilising laws v(η) for the transversal coordinates η_i = (h_i, ḣ_i) (paper 000 eq. 11).

After feedback linearisation each row obeys ḧ_i = v_i; any v that stabilises the origin of
the double integrators stabilises Ω. The default is the linear law v_i = −k_{i,1} h_i −
k_{i,2} ḣ_i (a virtual spring–damper on each transversal coordinate, the restoring field of
paper 000 §III-A), Hurwitz iff k_i ≻ 0.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError


class LinearTransversal:
    """v = −K₁ h − K₂ ḣ with per-row gains k_i = (k_{i,1}, k_{i,2}) ≻ 0.

    Args:
        gains: shape (k, 2), or (2,) for the same gains on every row. Units: k_{i,1} in
            [1/s²], k_{i,2} in [1/s] (h_i in its own units).
        k: number of rows (needed when ``gains`` has shape (2,)).
    """

    def __init__(self, gains: ArrayLike, k: int) -> None:
        g = np.array(gains, dtype=float)
        if g.shape == (2,):
            g = np.tile(g, (k, 1))
        if g.shape != (k, 2):
            raise ParameterError(f"'gains' must have shape ({k}, 2) or (2,), got {g.shape}")
        if not np.all(np.isfinite(g)) or np.any(g <= 0):
            raise ParameterError(
                f"'gains' must be finite and > 0 element-wise (k_i ≻ 0 makes each "
                f"transversal block Hurwitz), got {g.tolist()}"
            )
        self.k = k
        self.gains = g

    @classmethod
    def from_natural_frequency(cls, omega_n: float, zeta: float, k: int) -> LinearTransversal:
        """Gains for the characteristic polynomial s² + 2ζωₙ s + ωₙ² on every row.

        Args:
            omega_n: ωₙ, the natural frequency [rad/s].
            zeta: ζ, the damping ratio.
            k: The number of constraint rows.

        Returns:
            The law with k_i = (ωₙ², 2ζωₙ) for every row.
        """
        return cls([omega_n**2, 2.0 * zeta * omega_n], k)

    @property
    def params(self) -> NDArray:
        return self.gains.ravel()  # [k11, k12, k21, k22, ...]

    def damping_rate(self) -> float:
        """max_i k_{i,2} [1/s]: the fastest rate at which the law damps ḣ.

        Returns:
            The rate [1/s].
        """
        return float(np.max(self.gains[:, 1]))

    def expression(self, h: ca.SX, hdot: ca.SX, p: ca.SX) -> ca.SX:
        """v = −k₁ h − k₂ ḣ per row, as a CasADi expression.

        Args:
            h: The constraint value, (k,).
            hdot: Its rate ḣ, (k,).
            p: The gains as :attr:`params`, (2k,): [k11, k12, k21, k22, ...].

        Returns:
            v, (k,).
        """
        k1 = p[0::2]
        k2 = p[1::2]
        return -k1 * h - k2 * hdot


class NonlinearTransversal:
    """A user law ``fn(h, hdot) -> v`` in CasADi operations (e.g. saturated PD).

    It must stabilise the origin of ḧ = v; this is the user's responsibility (it is
    checked numerically nowhere but in the user's own tests).
    """

    def __init__(self, fn: Callable[[ca.SX, ca.SX], ca.SX], k: int) -> None:
        if not callable(fn):
            raise ParameterError(f"the transversal law must be callable, got {fn!r}")
        h, hd = ca.SX.sym("h", k), ca.SX.sym("hdot", k)
        try:
            v = ca.SX(fn(h, hd))
        except Exception as exc:
            raise ParameterError(
                f"the transversal law could not be evaluated symbolically: {exc}"
            ) from exc
        if v.shape != (k, 1):
            raise ParameterError(
                f"the transversal law must return a length-{k} vector, got {v.shape}"
            )
        self.k = k
        self._f = ca.Function("v", [h, hd], [v])

    @property
    def params(self) -> NDArray:
        return np.zeros(0)

    def damping_rate(self) -> float:
        """max_i −∂v_i/∂ḣ_i at the origin [1/s] (the linearised law's damping); 1/s if the law
        has none there.

        Returns:
            The rate [1/s].
        """
        h, hd = ca.SX.sym("h", self.k), ca.SX.sym("hdot", self.k)
        jac = ca.Function("dv", [h, hd], [ca.jacobian(self._f(h, hd), hd)])
        d = -np.diag(np.array(jac(np.zeros(self.k), np.zeros(self.k)), dtype=float))
        rate = float(np.max(d)) if np.all(np.isfinite(d)) else 0.0
        return rate if rate > 0.0 else 1.0

    def expression(self, h: ca.SX, hdot: ca.SX, p: ca.SX) -> ca.SX:
        """The user's law v = fn(h, ḣ), as a CasADi expression.

        Args:
            h: The constraint value, (k,).
            hdot: Its rate ḣ, (k,).
            p: The law's parameters (empty; unused).

        Returns:
            v, (k,).
        """
        return self._f(h, hdot)


TransversalLaw = LinearTransversal | NonlinearTransversal
