"""A plain-numpy implementation of eq. (12), independent of the symbolic graph.

Hand-derived h, J and drift for two constraints, ``numpy.linalg`` for the inverses. It is the
oracle the tests compare the compiled kernels against and the baseline of ``rehabctl bench``;
no controller uses it. Keep it boring and obviously correct rather than fast.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class EllipseRef:
    """Paper 000 eq. (20): h = [((x1-c1)/a)^2 + ((x2-c2)/b)^2 - 1, x3 - z]."""

    center: tuple[float, float]
    semi_axes: tuple[float, float]
    height: float = 0.0

    def h(self, x: NDArray) -> NDArray:
        """h(x) of eq. (20).

        Args:
            x: The point, shape (3,).

        Returns:
            h, shape (2,).
        """
        (c1, c2), (a, b) = self.center, self.semi_axes
        return np.array([((x[0] - c1) / a) ** 2 + ((x[1] - c2) / b) ** 2 - 1.0, x[2] - self.height])

    def jacobian(self, x: NDArray) -> NDArray:
        """The Jacobian ∂h/∂x.

        Args:
            x: The point, shape (3,).

        Returns:
            J, shape (2, 3).
        """
        (c1, c2), (a, b) = self.center, self.semi_axes
        return np.array([[2 * (x[0] - c1) / a**2, 2 * (x[1] - c2) / b**2, 0.0], [0.0, 0.0, 1.0]])

    def drift(self, x: NDArray, v: NDArray) -> NDArray:
        """The drift term of ḧ, (∂²h/∂x²)(v, v) per row (ḧ = J θ̈ + drift): (2v₁²/a² + 2v₂²/b², 0).

        Args:
            x: The point, shape (3,).
            v: The velocity, shape (3,).

        Returns:
            Shape (2,).
        """
        a, b = self.semi_axes
        return np.array([2 * v[0] ** 2 / a**2 + 2 * v[1] ** 2 / b**2, 0.0])

    def curvature_along(self, x: NDArray, e: NDArray) -> NDArray:
        """Rows ∇²h_i e: h₁'s Hessian is diag(2/a², 2/b², 0), h₂ is affine.

        Args:
            x: The point, shape (3,).
            e: The direction, shape (3,).

        Returns:
            Shape (2, 3): row i is ∇²h_i(x) e.
        """
        a, b = self.semi_axes
        return np.array([[2 * e[0] / a**2, 2 * e[1] / b**2, 0.0], [0.0, 0.0, 0.0]])


@dataclass(frozen=True)
class SineQuadraticRef:
    """h_i = Σ_j A_ij sin θ_j + ½ Σ_j B_ij θ_j² − c_i (a smooth nonlinear k×n test case)."""

    A: NDArray
    B: NDArray
    c: NDArray

    def h(self, x: NDArray) -> NDArray:
        """h(x).

        Args:
            x: The point, shape (n,).

        Returns:
            h, shape (k,).
        """
        return self.A @ np.sin(x) + 0.5 * self.B @ (x * x) - self.c

    def jacobian(self, x: NDArray) -> NDArray:
        """The Jacobian ∂h/∂x: A_ij cos θ_j + B_ij θ_j.

        Args:
            x: The point, shape (n,).

        Returns:
            J, shape (k, n).
        """
        return self.A * np.cos(x) + self.B * x

    def drift(self, x: NDArray, v: NDArray) -> NDArray:
        """The drift term of ḧ, (∂²h/∂x²)(v, v) per row (ḧ = J θ̈ + drift): Σ_j (−A_ij sin θ_j + B_ij) v_j².

        Args:
            x: The point, shape (n,).
            v: The velocity, shape (n,).

        Returns:
            Shape (k,).
        """
        return (-self.A * np.sin(x) + self.B) @ (v * v)

    def curvature_along(self, x: NDArray, e: NDArray) -> NDArray:
        """Rows ∇²h_i e: the Hessians are diagonal, diag(−A_i sin θ + B_i).

        Args:
            x: The point, shape (n,).
            e: The direction, shape (n,).

        Returns:
            Shape (k, n): row i is ∇²h_i(x) e.
        """
        return (-self.A * np.sin(x) + self.B) * e


def vcac_input(
    constraint,
    theta: NDArray,
    dtheta: NDArray,
    tau: NDArray,
    gamma: float,
    mass: NDArray,
    damping: NDArray,
    gains: NDArray,
    inverse: str = "dynamic",
    row_threshold: float = 1e-200,
    max_correction: float | None = None,
    speed_onset: float = 0.5,
    speed_damping: float | None = None,
    rules: bool = True,
) -> tuple[NDArray, NDArray]:
    """(u, held) of eq. (12) for a diagonal mass–damper M = diag(m), C = b θ̇, G = 0: the
    correction bounded by B and — with ``rules`` — the escape from critical points and the speed
    rule, whose force ``held`` the step holds with τ (same defaults as the controller:
    B = 20·‖m‖, β = max k_{i,2}); the rules are stated in :mod:`rehabctl.control.vcac`.

    Args:
        constraint: An object with ``h``, ``jacobian``, ``drift`` and ``curvature_along``
            (:class:`EllipseRef`, :class:`SineQuadraticRef`).
        theta: θ, shape (n,).
        dtheta: θ̇, shape (n,).
        tau: The operator's force τ, shape (n,).
        gamma: γ ∈ [0, 1]; 0 returns (τ, 0).
        mass: The diagonal of M, shape (n,).
        damping: b, the diagonal damping, shape (n,).
        gains: The transversal gains k_i, shape (k, 2).
        inverse: ``"dynamic"`` or ``"moore-penrose"``.
        row_threshold: Rows with ‖A_i‖² ≤ this are dropped (eq. 26).
        max_correction: B, the bound on the correction; None for 20·‖m‖.
        speed_onset: The speed rule acts once the curvature term exceeds this share of the
            room B − γ‖τ‖.
        speed_damping: β of the speed rule [1/s]; None for max k_{i,2}.
        rules: Whether the escape and the speed rule act.

    Returns:
        ``(u, held)``: the command to the virtual dynamics and the rules' force, each (n,).
    """
    B = 20.0 * float(np.linalg.norm(mass)) if max_correction is None else float(max_correction)
    beta = float(np.max(gains[:, 1])) if speed_damping is None else float(speed_damping)
    zero = np.zeros(len(theta))
    J, A, need = _transversal(constraint, theta, dtheta, mass, damping, gains)
    if gamma == 0.0:
        return tau.copy(), zero
    rows = _KeptRows.of(J, A, row_threshold, inverse)
    corr = rows.sharp(need[rows.keep] - gamma * (rows.A @ tau))
    norm = float(np.linalg.norm(corr))
    c_s = corr * (B / norm) if norm > B else corr
    held = zero.copy()
    if not rules:
        return tau + c_s, held
    escape = _escape(constraint, theta, need, rows, B, norm)
    if escape is not None:
        held += escape
    t = _speed_rule(constraint, theta, dtheta, tau, gamma, mass, beta, speed_onset, B, rows)
    if t is not None and escape is None:  # the escape takes what the bound leaves
        held += _within(c_s, t, B)
    return tau + c_s + held, held


def _transversal(constraint, theta, dtheta, mass, damping, gains) -> tuple:
    """(J, A = J M⁻¹, need = v − L_f²h): the constraint's Jacobian, its mass-weighted form
    and what the correction must supply for the transversal dynamics v = −k₁h − k₂ḣ."""
    Minv = np.diag(1.0 / mass)
    bias = damping * dtheta
    h = constraint.h(theta)
    J = constraint.jacobian(theta)
    hdot = J @ dtheta
    A = J @ Minv
    lf2h = constraint.drift(theta, dtheta) - A @ bias
    v = -gains[:, 0] * h - gains[:, 1] * hdot
    return J, A, v - lf2h


@dataclass(frozen=True)
class _KeptRows:
    """The rows of A kept by eq. (26) (``keep``), A's and J's kept rows and the inverse's R
    (Jᵀ for the dynamic inverse, Aᵀ for Moore–Penrose, over the kept rows)."""

    keep: NDArray
    A: NDArray
    J: NDArray
    R: NDArray

    @classmethod
    def of(cls, J: NDArray, A: NDArray, row_threshold: float, inverse: str) -> _KeptRows:
        keep = np.sum(A * A, axis=1) > row_threshold  # eq. (26)
        Ak, Jk = A[keep], J[keep]
        return cls(keep, Ak, Jk, Jk.T if inverse == "dynamic" else Ak.T)

    def sharp(self, rhs: NDArray) -> NDArray:
        """R (A R)⁻¹ rhs over the kept rows (zero when none is kept)."""
        R = self.R
        return R @ np.linalg.solve(self.A @ R, rhs) if self.keep.any() else np.zeros(len(R))


def _within(base: NDArray, f: NDArray, B: float) -> NDArray:
    """λf, the largest λ ∈ [0, 1] with ‖base + λf‖ ≤ B."""
    ff, bf = f @ f, base @ f
    if ff == 0.0:
        return f
    lam = (np.sqrt(bf * bf + ff * max(B * B - base @ base, 0.0)) - bf) / ff
    return min(max(lam, 0.0), 1.0) * f


def _escape(constraint, theta, need, rows: _KeptRows, B: float, norm: float) -> NDArray | None:
    """The escape from a critical point (rows dropped): a push along the dropped rows'
    curvature, off the live rows, with what the bound leaves; None when it does not act."""
    keep = rows.keep
    if not (np.isfinite(B) and not keep.all()):
        return None
    n = len(theta)
    e = 1.0 / np.sqrt(np.arange(1.0, n + 1.0))
    e /= np.linalg.norm(e)
    H = constraint.curvature_along(theta, e)
    d = H[~keep & (need != 0.0)].sum(axis=0)
    d = d - rows.sharp(rows.A @ d)  # off the live rows
    if np.linalg.norm(d) > 0.0:  # with what the bound leaves: ‖c + p‖ ≤ ‖c‖ + ‖p‖ = B
        return (B - min(norm, B)) * d / np.linalg.norm(d)
    return None


def _speed_rule(
    constraint, theta, dtheta, tau, gamma, mass, beta, onset, B, rows: _KeptRows
) -> NDArray | None:
    """The speed rule's force −σ (I − A#A) f with f = τ + β M θ̇, or None when σ ≤ 0: σ grows
    from 0 where the curvature term is ``onset`` of the room B − γ‖τ‖ to 1 where it fills it."""
    room = B - gamma * float(np.linalg.norm(tau))
    c_v = float(np.linalg.norm(rows.sharp(constraint.drift(theta, dtheta)[rows.keep])))
    on = onset * room
    if room <= 0.0:
        sigma = 1.0 if c_v > 0.0 else 0.0
    else:
        sigma = (c_v**2 - on**2) / (room**2 - on**2)
    if not sigma > 0.0:  # (σ is NaN without a bound: B = ∞)
        return None
    sigma = min(sigma, 1.0)
    f = tau + beta * (np.diag(mass) @ dtheta)
    return -sigma * (f - rows.sharp(rows.A @ tau + beta * (rows.J @ dtheta)))  # −σ (I − A#A) f


def rk4_step(
    constraint,
    theta: NDArray,
    dtheta: NDArray,
    tau: NDArray,
    dt: float,
    gamma: float,
    mass: NDArray,
    damping: NDArray,
    gains: NDArray,
    **kw,
) -> tuple[NDArray, NDArray]:
    """One RK4 step of M θ̈ + b θ̇ = u(θ, θ̇, τ): the whole law at the first stage, then the
    bounded law re-evaluated per stage on τ + held (held from the first stage).

    Args:
        constraint: As for :func:`vcac_input`.
        theta: θ, shape (n,).
        dtheta: θ̇, shape (n,).
        tau: The operator's force τ, shape (n,), held over the step.
        dt: The step [s].
        gamma: γ ∈ [0, 1].
        mass: The diagonal of M, shape (n,).
        damping: b, the diagonal damping, shape (n,).
        gains: The transversal gains k_i, shape (k, 2).
        **kw: Passed to :func:`vcac_input` (``inverse``, ``max_correction``, ...).

    Returns:
        The new (θ, θ̇), each (n,).
    """

    def law(th, dth, f, rules):
        return vcac_input(constraint, th, dth, f, gamma, mass, damping, gains, rules=rules, **kw)

    def accel(dth, u):
        return (u - damping * dth) / mass

    u1, held = law(theta, dtheta, tau, True)
    tau_h = tau + held

    def f(th, dth):
        return dth, accel(dth, law(th, dth, tau_h, False)[0])

    a1, b1 = dtheta, accel(dtheta, u1)
    a2, b2 = f(theta + 0.5 * dt * a1, dtheta + 0.5 * dt * b1)
    a3, b3 = f(theta + 0.5 * dt * a2, dtheta + 0.5 * dt * b2)
    a4, b4 = f(theta + dt * a3, dtheta + dt * b3)
    return (
        theta + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4),
        dtheta + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4),
    )
