"""Mass–damper and rigid-body virtual dynamics, as symbolic CasADi graphs.

All dynamics share one interface: given symbols θ, θ̇ and the parameter vector ``p`` they
return the inertia matrix ``M(θ)``, its inverse, and the bias ``C(θ, θ̇) + G(θ)``, so that the
state equation of paper 000 eq. (4) reads

    ẋ = f(x) + g(x) u,   f = [θ̇; −M⁻¹(C + G)],   g = [0; +M⁻¹].

(The paper prints g = [0; −M⁻¹]; from M θ̈ + C + G = u the sign is +M⁻¹.)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive_vector, runtime_vector, time_step
from ..errors import ParameterError
from .bounds import VirtualBounds


@dataclass(frozen=True)
class DynamicsTerms:
    """Symbolic terms of M θ̈ + bias = u at one (θ, θ̇)."""

    M: ca.SX
    Minv: ca.SX
    bias: ca.SX  # C(θ, θ̇) + G(θ)

    def acceleration(self, u: ca.SX) -> ca.SX:
        """θ̈ = M⁻¹(u − C − G) for a symbolic input.

        Args:
            u: The input u [n].

        Returns:
            θ̈.
        """
        return ca.mtimes(self.Minv, u - self.bias)


class VirtualDynamics(ABC):
    """Second-order virtual dynamics M(θ)θ̈ + C(θ,θ̇) + G(θ) = u with n degrees of freedom.

    Numeric values enter the generated kernels through a parameter vector (``params``), so one
    compiled kernel serves every choice of masses and dampings of the same structure.
    """

    n: int
    bounds: VirtualBounds

    @property
    @abstractmethod
    def params(self) -> NDArray:
        """The numeric parameter vector fed to the symbolic graph (read-only)."""

    @abstractmethod
    def terms(self, theta: ca.SX, dtheta: ca.SX, p: ca.SX) -> DynamicsTerms:
        """M, M⁻¹ and C + G at symbolic (θ, θ̇) with parameters p.

        Args:
            theta: Symbolic θ [n].
            dtheta: Symbolic θ̇ [n].
            p: The dynamics' parameters (symbolic).

        Returns:
            The terms of M θ̈ + C + G = u.
        """

    def zoh_step(
        self, theta: ca.SX, dtheta: ca.SX, u: ca.SX, dt: ca.SX, p: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        """One step with u held: semi-implicit Euler unless a subclass knows the exact map.

        Args:
            theta: Symbolic θ [n].
            dtheta: Symbolic θ̇ [n].
            u: The input, held over the step.
            dt: The step [s].
            p: The dynamics' parameters.

        Returns:
            (θ⁺, θ̇⁺), before the bounds.
        """
        acc = self.terms(theta, dtheta, p).acceleration(u)
        dtheta_next = dtheta + dt * acc
        return theta + dt * dtheta_next, dtheta_next

    @property
    def n_params(self) -> int:
        return int(self.params.shape[0])

    # Convenience numeric evaluation (not for real-time loops: use a controller's kernel).
    @cached_property
    def _numeric(self) -> ca.Function:
        th, dth, u = ca.SX.sym("theta", self.n), ca.SX.sym("dtheta", self.n), ca.SX.sym("u", self.n)
        dt = ca.SX.sym("dt")
        p = ca.SX.sym("p", self.n_params)
        t = self.terms(th, dth, p)
        th1, dth1 = self.zoh_step(th, dth, u, dt, p)
        lo, hi = ca.DM(self.bounds.lower), ca.DM(self.bounds.upper)
        th1, dth1 = VirtualBounds.apply(th1, dth1, lo, hi)  # the rule the kernels use
        return ca.Function(
            "dynamics", [th, dth, u, dt, p], [t.M, t.bias, t.acceleration(u), th1, dth1]
        )

    def mass_matrix(self, theta: ArrayLike) -> NDArray:
        """M(θ), numerically.

        Args:
            theta: θ [n].

        Returns:
            M, shape (n, n).
        """
        th = runtime_vector("theta", theta, self.n)
        return np.array(self._numeric(th, np.zeros(self.n), np.zeros(self.n), 0.0, self.params)[0])

    def acceleration(self, theta: ArrayLike, dtheta: ArrayLike, u: ArrayLike) -> NDArray:
        """θ̈ = M⁻¹(u − C − G), numerically.

        Args:
            theta: θ [n].
            dtheta: θ̇ [n].
            u: The input [n].

        Returns:
            θ̈ [n].
        """
        th = runtime_vector("theta", theta, self.n)
        dth = runtime_vector("dtheta", dtheta, self.n)
        uu = runtime_vector("u", u, self.n)
        return np.array(self._numeric(th, dth, uu, 0.0, self.params)[2]).ravel()

    def step(
        self, theta: ArrayLike, dtheta: ArrayLike, u: ArrayLike, dt: float
    ) -> tuple[NDArray, NDArray]:
        """Advance (θ, θ̇) by dt with u held (exact for the mass–damper), then apply bounds.

        Args:
            theta: θ [n].
            dtheta: θ̇ [n].
            u: The input [n], held over the step.
            dt: The step [s].

        Returns:
            (θ⁺, θ̇⁺) within the virtual bounds.
        """
        th = runtime_vector("theta", theta, self.n)
        dth = runtime_vector("dtheta", dtheta, self.n)
        uu = runtime_vector("u", u, self.n)
        h = time_step(dt)
        out = self._numeric(th, dth, uu, h, self.params)
        return np.array(out[3]).ravel(), np.array(out[4]).ravel()


class MassDamper(VirtualDynamics):
    """Independent mass–dampers ``m_i θ̈_i + b_i θ̇_i = u_i`` (paper 000 eq. 2).

    Args:
        mass: m_i > 0 for each DoF [kg, or kg·m² for a rotational DoF].
        damping: b_i > 0 for each DoF [N·s/m, or N·m·s/rad].
        bounds: optional hard virtual bounds on θ.

    With u held over a step of length h, the exact (zero-order-hold) map is, per DoF with
    α = b/m and φ = (1 − e^{−αh})/α:

        θ̇⁺ = e^{−αh} θ̇ + (1 − e^{−αh}) u/b,    θ⁺ = θ + φ θ̇ + (h − φ) u/b.
    """

    def __init__(
        self, mass: ArrayLike, damping: ArrayLike, bounds: VirtualBounds | None = None
    ) -> None:
        m = positive_vector("mass", mass)
        b = positive_vector("damping", damping)
        if b.shape != m.shape:
            if b.shape[0] == 1:
                b = np.full_like(m, b[0])
            else:
                raise ParameterError(
                    f"'damping' must have the length of 'mass' ({m.shape[0]}), got {b.shape[0]}"
                )
        self.n = int(m.shape[0])
        self.mass = m
        self.damping = b
        self.bounds = bounds if bounds is not None else VirtualBounds.unbounded(self.n)
        if self.bounds.n != self.n:
            raise ParameterError(
                f"'bounds' must have n = {self.n} coordinates, got {self.bounds.n}"
            )
        # (m, b) and their quotients, so the kernels multiply instead of divide (a division costs
        # ~10 multiplications of throughput, and there are 4n of them per law evaluation)
        self._params = np.concatenate([m, b, 1.0 / m, b / m, m / b, 1.0 / b])
        self._params.setflags(write=False)

    def __repr__(self) -> str:
        return f"MassDamper(mass={self.mass.tolist()}, damping={self.damping.tolist()})"

    @property
    def params(self) -> NDArray:
        return self._params

    def terms(self, theta: ca.SX, dtheta: ca.SX, p: ca.SX) -> DynamicsTerms:
        """M = diag(m), C + G = b ⊙ θ̇ (eq. 2).

        Args:
            theta: θ (unused: the terms do not depend on it).
            dtheta: θ̇, which the damping multiplies.
            p: (m, b, 1/m, b/m, m/b, 1/b) of this model.

        Returns:
            Diagonal M and M⁻¹, and the damping force as the bias.
        """
        n = self.n
        m, b, minv = p[:n], p[n : 2 * n], p[2 * n : 3 * n]
        return DynamicsTerms(M=ca.diag(m), Minv=ca.diag(minv), bias=b * dtheta)

    def zoh_step(
        self, theta: ca.SX, dtheta: ca.SX, u: ca.SX, dt: ca.SX, p: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        """The exact step of m θ̈ + b θ̇ = u with u held, per coordinate.

        Args:
            theta: Start position.
            dtheta: Start velocity.
            u: Input held over the step.
            dt: Duration [s].
            p: The six parameter blocks of this model (α = b/m and its inverse among them).

        Returns:
            Position and velocity after the step (before the bounds).
        """
        n = self.n
        alpha, inv_alpha, inv_b = p[3 * n : 4 * n], p[4 * n : 5 * n], p[5 * n : 6 * n]
        decay = ca.exp(-alpha * dt)
        phi = (1.0 - decay) * inv_alpha
        v_ss = u * inv_b  # steady-state velocity under constant u
        return theta + phi * dtheta + (dt - phi) * v_ss, decay * dtheta + (1.0 - decay) * v_ss


SymbolicMatrix = Callable[[ca.SX], ca.SX]
SymbolicBias = Callable[[ca.SX, ca.SX], ca.SX]


class RigidBody(VirtualDynamics):
    """General virtual dynamics ``M(θ) θ̈ + C(θ, θ̇) + G(θ) = u`` (paper 000 eq. 3).

    Args:
        n: number of DoFs.
        mass_matrix: ``M(theta) -> SX (n×n)``, symmetric positive definite, in CasADi ops.
        bias: ``bias(theta, dtheta) -> SX (n)``, the sum C(θ, θ̇) + G(θ) (include any virtual
            damping here). ``None`` means zero.
        bounds: optional hard virtual bounds on θ.

    M⁻¹ is formed symbolically by an LDLᵀ factorisation (M is SPD by assumption), which is
    cheaper than the general QR that ``casadi.solve`` uses for SX.
    """

    def __init__(
        self,
        n: int,
        mass_matrix: SymbolicMatrix,
        bias: SymbolicBias | None = None,
        bounds: VirtualBounds | None = None,
    ) -> None:
        if not isinstance(n, int | np.integer) or n < 1:
            raise ParameterError(f"'n' must be a positive integer, got {n!r}")
        self.n = int(n)
        th, dth = ca.SX.sym("theta", self.n), ca.SX.sym("dtheta", self.n)
        M = ca.SX(mass_matrix(th))
        if M.shape != (self.n, self.n):
            raise ParameterError(f"'mass_matrix' must return shape ({n}, {n}), got {M.shape}")
        B = ca.SX.zeros(self.n) if bias is None else ca.SX(bias(th, dth))
        if B.shape != (self.n, 1):
            raise ParameterError(f"'bias' must return a length-{n} vector, got shape {B.shape}")
        self._fM = ca.Function("M", [th], [M])
        self._fB = ca.Function("bias", [th, dth], [B])
        self.bounds = bounds if bounds is not None else VirtualBounds.unbounded(self.n)
        if self.bounds.n != self.n:
            raise ParameterError(
                f"'bounds' must have n = {self.n} coordinates, got {self.bounds.n}"
            )
        self._params = np.zeros(0)
        self._params.setflags(write=False)

    @property
    def params(self) -> NDArray:
        return self._params

    def terms(self, theta: ca.SX, dtheta: ca.SX, p: ca.SX) -> DynamicsTerms:
        """M(θ), M⁻¹ and C(θ, θ̇) + G(θ) of the rigid body (eq. 3).

        Args:
            theta: The configuration the inertia and gravity are evaluated at.
            dtheta: The velocity of the Coriolis and centrifugal terms.
            p: The model's parameters (if any).

        Returns:
            M, its inverse (by a symbolic LDLᵀ solve) and the bias.
        """
        M = self._fM(theta)
        return DynamicsTerms(
            M=M, Minv=spd_solve(M, ca.SX.eye(self.n)), bias=self._fB(theta, dtheta)
        )


def smax(a, b) -> ca.SX:
    """max(a, b) as a compare and select.

    C99 ``fmax`` (what ``ca.fmax`` generates) is a libm call that gcc does not inline (it must
    honour NaN), ~1.5 ns each in a kernel; the select is one instruction and gives the same
    value for every non-NaN input.

    Args:
        a: A CasADi expression or number.
        b: Another.

    Returns:
        The larger.
    """
    return ca.if_else(a > b, a, b)


def smin(a, b) -> ca.SX:
    """min(a, b) as a compare and select (see :func:`smax`).

    Args:
        a: A CasADi expression or number.
        b: Another.

    Returns:
        The smaller.
    """
    return ca.if_else(a < b, a, b)


def reciprocal(x: ca.SX) -> ca.SX:
    """1/x for reuse in products.

    CasADi rewrites x·(1/y) as x/y on the fly, which turns one division and k
    multiplications into k divisions; the (finite) cap keeps the reciprocal a value of its own.

    Args:
        x: A CasADi expression.

    Returns:
        min(1/x, 1e300).
    """
    return smin(1.0 / x, 1e300)


def spd_solve(
    G: ca.SX, B: ca.SX, pivot_floor: float = 1e-300, relative_floor: float = 0.0
) -> ca.SX:
    """G⁻¹B for symmetric positive definite G, by a symbolic LDLᵀ factorisation.

    ``casadi.solve`` on SX uses a general QR (≈5× more instructions at 6×6); LDLᵀ needs no
    square roots and one division per pivot. Pivots are floored at ``pivot_floor`` so that a
    numerically singular G gives large but finite values, never NaN; callers bound the result
    (see the controller's force saturation). ``relative_floor`` ε > 0 also floors pivot j at
    ε·G_jj: a row whose part independent of the earlier rows is below √ε of its size (nearly
    dependent rows, a rank-deficient G) then gives values bounded by |B|/(ε G_jj) instead of
    |B|/pivot_floor, which keeps them far from overflow.

    Args:
        G: The symmetric positive definite matrix (k×k).
        B: The right-hand side (k×m).
        pivot_floor: The absolute floor of every pivot.
        relative_floor: ε of the relative floor (0: none).

    Returns:
        G⁻¹B (k×m).
    """
    k = G.shape[0]
    L = [[ca.SX(0) for _ in range(k)] for _ in range(k)]
    dinv = [ca.SX(0)] * k
    d = [ca.SX(0)] * k
    for j in range(k):
        s = G[j, j] - sum((L[j][i] * L[j][i] * d[i] for i in range(j)), ca.SX(0))
        floor = pivot_floor if not relative_floor else smax(relative_floor * G[j, j], pivot_floor)
        d[j] = smax(s, floor)
        dinv[j] = reciprocal(d[j])
        for r in range(j + 1, k):
            t = G[r, j] - sum((L[r][i] * L[j][i] * d[i] for i in range(j)), ca.SX(0))
            L[r][j] = t * dinv[j]
    cols = []
    for c in range(B.shape[1]):
        y = [ca.SX(0)] * k  # L y = b (unit lower triangular)
        for r in range(k):
            y[r] = B[r, c] - sum((L[r][i] * y[i] for i in range(r)), ca.SX(0))
        x = [ca.SX(0)] * k  # D Lᵀ x = y
        for r in reversed(range(k)):
            x[r] = y[r] * dinv[r] - sum((L[i][r] * x[i] for i in range(r + 1, k)), ca.SX(0))
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols)
