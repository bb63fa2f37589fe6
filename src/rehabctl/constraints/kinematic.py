"""Kinematic constraints from forward kinematics: frame poses and relative poses (paper 000
§III-B, eq. 21–24).

Forward kinematics enters as CasADi functions of a chain's joint vector, so any robot works:

* ``fk(q) -> (p, R)`` (position [m], rotation matrix, world frame), e.g.
  :func:`rehabctl.robots.forward_kinematics`: J and the drift by AD of the whole h;
* ``motion(q, dq) -> (p, R, J, twist, bias)``, e.g. :func:`rehabctl.robots.frame_motion` (from a
  MuJoCo model, O(n) recursion) or :func:`motion_from_fk` (any ``fk``, by AD of the chain):
  J, ḣ and the drift in closed form from the frames' geometric Jacobians, twists and bias
  accelerations (:func:`_relative_motion`, :func:`_pose_derivatives`); only the 3-D chart is
  differentiated. Same numbers to ~1e-15, 3.4× fewer instructions for the 14-DoF relative
  pose with the log chart (1,800 vs 6,150), which is what puts its step under 2 µs.

The constrained coordinates are a selection of θ (``indices``), so two arms can share one
θ ∈ R¹⁴.

Orientation charts (docs/math.md, “Orientation chart”) — any chart valid over the motion gives the same Ω:

* ``"log"`` (default): α(θ) = log(R₀ᵀ R(θ))^∨ ∈ R³, the SO(3) logarithm centred at the snapshot
  R₀. Regular for rotations < π away from R₀, no gimbal lock near the snapshot; α₀ = 0.
* ``"zyx"``: the Tait–Bryan angles of eq. (24) as printed,
  α = (asin(−R₂₁/√(1−R₃₁²)), asin(−R₃₁), asin(−R₃₂/√(1−R₃₁²))), minus the snapshot α₀. Note the
  printed signs of α₁ and α₃ are the negatives of the usual ZYX extraction (ψ = asin(R₂₁/cos ϑ),
  φ = asin(R₃₂/cos ϑ)); either is a valid chart, only on |pitch| < π/2 and |yaw|, |roll| < π/2
  (arcsin's range) — "a half range".
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import vector
from ..errors import ParameterError
from .base import Constraint

Chart = Literal["log", "zyx"]
_SMALL = 1e-4  # below this sin²(angle), the series of atan(s/c)/s is exact to ~1e-20


def so3_log(R: ca.SX) -> ca.SX:
    """log(R)^∨ ∈ R³ (axis × angle) as a smooth CasADi expression for angles in [0, π).

    With w = ½(R − Rᵀ)^∨ (‖w‖ = sin ϑ) and c = (tr R − 1)/2 = cos ϑ, log(R)^∨ = (ϑ / sin ϑ) w.
    ϑ/sin ϑ = atan2(s, c)/s is evaluated by its series in t = s²/c² near the identity (no
    square root or arccos there, whose derivatives are singular at ϑ = 0). At ϑ = π the chart
    is singular (w = 0 for a half turn about any axis): the value is not finite there, which
    the kernels report as an error instead of returning it.

    Args:
        R: A rotation matrix, symbolic (3, 3).

    Returns:
        log(R)^∨, the rotation vector [rad], shape (3, 1).
    """
    w = 0.5 * ca.vertcat(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    s2 = ca.sumsqr(w)
    # near the identity only: sin²ϑ is small near ϑ = π as well, where the series is wrong
    small = ca.logic_and(s2 < _SMALL, c > 0)
    t = s2 / (c * c)
    # Horner form with reciprocal constants (x/3.0 would compile to a division)
    poly = 1.0 + t * (-1.0 / 3.0 + t * (1.0 / 5.0 + t * (-1.0 / 7.0 + t * (1.0 / 9.0))))
    series = poly / c
    s2_safe = ca.if_else(small, 1.0, s2)  # keeps the unused branch finite
    s = ca.sqrt(s2_safe)
    exact = ca.atan2(s, c) / s
    return ca.if_else(small, series, exact) * w


def zyx_angles(R: ca.SX) -> ca.SX:
    """Eq. (24) as printed (see the module docstring for its range and signs).

    Args:
        R: A rotation matrix, symbolic (3, 3).

    Returns:
        (α₁, α₂, α₃) [rad], shape (3, 1).
    """
    cos_pitch = ca.sqrt(1.0 - R[2, 0] ** 2)
    return ca.vertcat(
        ca.asin(-R[1, 0] / cos_pitch), ca.asin(-R[2, 0]), ca.asin(-R[2, 1] / cos_pitch)
    )


def _check_fk(name: str, fk: ca.Function) -> tuple[int, bool]:
    """(chain size, has motion): ``q -> (p, R)`` or ``(q, dq) -> (p, R, J, twist, bias)``."""
    if not isinstance(fk, ca.Function):
        raise ParameterError(f"{name!r} must be a casadi.Function q -> (p, R)")
    if fk.n_in() == 1 and fk.n_out() == 2:
        motion = False
    elif fk.n_in() == 2 and fk.n_out() == 5:
        motion = True
    else:
        raise ParameterError(
            f"{name!r} must be a casadi.Function q -> (p, R) (forward_kinematics) or "
            f"(q, dq) -> (p, R, J, twist, bias) (frame_motion); got {fk.n_in()} inputs, "
            f"{fk.n_out()} outputs"
        )
    n = int(fk.numel_in(0))
    want = [(3, 1), (3, 3)] + ([(6, n), (6, 1), (6, 1)] if motion else [])
    got = [fk.size_out(i) for i in range(fk.n_out())]
    if got != want or (motion and fk.size_in(1) != (n, 1)):
        raise ParameterError(f"{name!r} must return outputs of sizes {want}, got {got}")
    return n, motion


def motion_from_fk(fk: ca.Function) -> ca.Function:
    """``(q, dq) -> (p, R, J, twist, bias)`` from any ``q -> (p, R)`` by AD of the chain alone.

    J = [∂p/∂q; Jω] with column j of Jω = ((∂R/∂q_j) Rᵀ)^∨, twist = J q̇, bias = J̇ q̇ (by
    ``jtimes``). For chains without a MuJoCo model; :func:`rehabctl.robots.frame_motion` gives
    the same from a model by an O(n) recursion at a fraction of the instructions.

    Args:
        fk: Forward kinematics ``q -> (p, R)`` (position [m] (3, 1), rotation (3, 3)) of an
            n-joint chain; a function that already has the motion signature is returned as is.

    Returns:
        A ``casadi.Function`` ``(q, dq) -> (p, R, J, twist, bias)`` with J (6, n), twist and
        bias (6, 1), linear rows first.
    """
    n, motion = _check_fk("fk", fk)
    if motion:
        return fk
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    p, R = fk(q)
    cols = []
    for j in range(n):
        W = ca.mtimes(ca.jacobian(ca.vec(R), q[j]).reshape((3, 3)), R.T)
        cols.append(0.5 * ca.vertcat(W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]))
    J = ca.vertcat(ca.jacobian(p, q), ca.horzcat(*cols))
    twist = ca.mtimes(J, dq)
    return ca.Function(
        f"motion_{fk.name()}",
        [q, dq],
        [p, R, J, twist, ca.jtimes(twist, q, dq)],
        ["q", "dq"],
        ["p", "R", "J", "twist", "bias"],
    )


class _Chain:
    """One forward-kinematics function placed in θ (its joints at ``indices``)."""

    def __init__(self, name: str, fk: ca.Function, indices: Sequence[int], n: int) -> None:
        size, self.has_motion = _check_fk(name, fk)
        self.fk = fk
        self.indices = _indices(name.replace("fk", "indices"), indices, size, n)

    def pose(self, theta: NDArray) -> tuple[NDArray, NDArray]:
        q = theta[list(self.indices)]
        out = self.fk(q, np.zeros_like(q)) if self.has_motion else self.fk(q)
        return np.array(out[0]).ravel(), np.array(out[1])

    def _select(self, x: ca.SX) -> ca.SX:
        return ca.vertcat(*[x[i] for i in self.indices])

    def symbolic_pose(self, theta: ca.SX) -> tuple[ca.SX, ca.SX]:
        q = self._select(theta)
        out = self.fk(q, ca.SX.zeros(q.shape)) if self.has_motion else self.fk(q)
        return out[0], out[1]

    def motion(self, theta: ca.SX, dtheta: ca.SX, n: int):
        """(p, R, J (6×n, zero outside this chain's columns), twist, bias)."""
        p, R, Jq, V, A = self.fk(self._select(theta), self._select(dtheta))
        J = ca.SX.zeros(6, n)
        for j, col in enumerate(self.indices):
            J[:, col] = Jq[:, j]
        return p, R, J, V, A


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    return ca.cross(a, b, 1)


def _relative_motion(frame_a, frame_b):
    """Pose and motion of frame B relative to frame A (``frame_a = None``: the world).

    Each frame is (p, R, J, V, A) — pose, geometric Jacobian placed in θ's columns, twist J θ̇
    and bias acceleration J̇ θ̇ (world frame). Returns (r, R_AB, J_r, ṙ, r̈, (Rot, J_ω), ξ̇, ξ̈)
    with J_ξ = Rot · J_ω, where r = R_Aᵀ(p_B − p_A) and ξ is the rotation of B relative to A in
    B's frame, δR_AB = R_AB [δξ]× (right perturbation). With d = p_B − p_A:

        ṙ = R_Aᵀ(ḋ − ω_A × d),   r̈ = R_Aᵀ(d̈ − α_A × d − 2 ω_A × ḋ + ω_A × (ω_A × d)),
        ξ̇ = R_Bᵀ(ω_B − ω_A),     ξ̈ = R_Bᵀ(α_B − α_A − ω_A × ω_B),

    the last from exp(−[a]×) exp([b]×) = exp([b − a − ½ a × b]×) + O(3) (Baker–Campbell–Hausdorff)
    with a, b the frames' world rotation increments.
    """
    pb, Rb, Jb, Vb, Ab = frame_b
    if frame_a is None:
        RbT = Rb.T
        return (
            pb,
            Rb,
            Jb[:3, :],
            Vb[:3],
            Ab[:3],
            (RbT, Jb[3:, :]),
            ca.mtimes(RbT, Vb[3:]),
            ca.mtimes(RbT, Ab[3:]),
        )
    pa, Ra, Ja, Va, Aa = frame_a
    RaT, RbT = Ra.T, Rb.T
    d, dd, ddd = pb - pa, Vb[:3] - Va[:3], Ab[:3] - Aa[:3]
    wa, wb = Va[3:], Vb[3:]
    r = ca.mtimes(RaT, d)
    rdot = ca.mtimes(RaT, dd - _cross(wa, d))
    rddot = ca.mtimes(
        RaT, ddd - _cross(Aa[3:], d) - 2.0 * _cross(wa, dd) + _cross(wa, _cross(wa, d))
    )
    # [d]× J_Aω column by column (J_A and J_B have disjoint columns, so sums are cheap)
    Jd = ca.horzcat(*[_cross(d, Ja[3:, j]) for j in range(Ja.shape[1])])
    Jr = ca.mtimes(RaT, Jb[:3, :] - Ja[:3, :] + Jd)
    xidot = ca.mtimes(RbT, wb - wa)
    xiddot = ca.mtimes(RbT, Ab[3:] - Aa[3:] - _cross(wa, wb))
    return r, ca.mtimes(RaT, Rb), Jr, rdot, rddot, (RbT, Jb[3:, :] - Ja[3:, :]), xidot, xiddot


def _beta(x: ca.SX) -> ca.SX:
    """β(θ²) = 1/θ² − (1 + cos θ)/(2θ sin θ), the [φ]×² coefficient of J_r⁻¹ (θ ∈ [0, π)).

    Below θ² = 0.01 its series 1/12 + x/720 + x²/30240 + x³/1209600 + x⁴/47900160 (from the
    Bernoulli numbers of (θ/2) cot(θ/2)) is exact to ~1e-20; above, the closed form loses at
    most three digits to cancellation.
    """
    small = x < 1e-2
    series = 1.0 / 12.0 + x * (
        1.0 / 720.0 + x * (1.0 / 30240.0 + x * (1.0 / 1209600.0 + x / 47900160.0))
    )
    xs = ca.if_else(small, 1.0, x)  # keeps the unused branch finite
    th = ca.sqrt(xs)
    exact = 1.0 / xs - (1.0 + ca.cos(th)) / (2.0 * th * ca.sin(th))
    return ca.if_else(small, series, exact)


def _log_chart(Mrel: ca.SX, xidot: ca.SX, xiddot: ca.SX):
    """φ = log(M)^∨ and its motion under the right increment ξ(t) (M exp([ξ]×), ξ(0) = 0).

    φ̇ = J_r⁻¹(φ) ξ̇ with J_r⁻¹(φ) = I + ½[φ]× + β(θ²)[φ]×², and
    φ̈ = J_r⁻¹ ξ̈ + ½ φ̇ × u + 2β′(θ²)(φ·φ̇) φ × (φ × u) + β (φ̇ × (φ × u) + φ × (φ̇ × u)),
    u = ξ̇ (the derivative of J_r⁻¹(φ(t)) u along the motion; the body angular velocity of
    M exp([ξ]×) is ξ̇ with derivative ξ̈ at t = 0). Returns (φ, J_r⁻¹, φ̇, φ̈).
    """
    phi = so3_log(Mrel)
    x = ca.sumsqr(phi)
    xs = ca.SX.sym("x")
    beta_fn = _beta(xs)
    beta, dbeta = ca.substitute([beta_fn, ca.jacobian(beta_fn, xs)], [xs], [x])
    S = ca.skew(phi)
    Jinv = ca.SX.eye(3) + 0.5 * S + beta * (ca.mtimes(phi, phi.T) - x * ca.SX.eye(3))
    u = xidot
    phidot = ca.mtimes(Jinv, u)
    pu = _cross(phi, u)
    phiddot = (
        ca.mtimes(Jinv, xiddot)
        + 0.5 * _cross(phidot, u)
        + 2.0 * dbeta * ca.dot(phi, phidot) * _cross(phi, pu)
        + beta * (_cross(phidot, pu) + _cross(phi, _cross(phidot, u)))
    )
    return phi, Jinv, phidot, phiddot


def _pose_derivatives(motion, par: ca.SX, chart: Chart, position: bool, orientation: bool):
    """(h, J, ḣ, drift) of the pose residual from :func:`_relative_motion`'s output.

    Position rows are r − p₀ with the closed forms above. Orientation rows L(ξ) =
    α(R_AB exp([ξ]×)) − α₀: for the log chart in closed form (:func:`_log_chart`); for ZYX by
    AD in the 3-vector ξ at 0 (exp replaced by I + W + ½W², equal to second order):
    J = L′ J_ξ, ḣ = L′ ξ̇, drift = L′ ξ̈ + ξ̇ᵀ L″ ξ̇. AD through the whole chain instead costs
    about 2.5× the instructions (it differentiates the FK k times).
    """
    r, Rrel, Jr, rdot, rddot, (Rot, Jw), xidot, xiddot = motion
    parts = []
    if position:
        parts.append((r - par[0:3], Jr, rdot, rddot))
    if orientation:
        target = _orientation_target(par, chart, position)
        if chart == "log":
            L, dL, Ldot, Lddot = _log_chart(ca.mtimes(target.T, Rrel), xidot, xiddot)
        else:
            xi = ca.SX.sym("xi", 3)
            W = ca.skew(xi)
            Lx = zyx_angles(ca.mtimes(Rrel, ca.SX.eye(3) + W + 0.5 * ca.mtimes(W, W)))
            dLx = ca.jacobian(Lx, xi)
            second = ca.jtimes(ca.jtimes(Lx, xi, xidot), xi, xidot)
            L, dL, second = ca.substitute([Lx, dLx, second], [xi], [ca.SX.zeros(3)])
            L = L - target
            Ldot, Lddot = ca.mtimes(dL, xidot), ca.mtimes(dL, xiddot) + second
        # J_ξ = Rot · Jw: multiply the 3×3 factors first (27 products, not 3·3·n)
        parts.append((L, ca.mtimes(ca.mtimes(dL, Rot), Jw), Ldot, Lddot))
    return tuple(ca.vertcat(*[q[i] for q in parts]) for i in range(4))


def _indices(name: str, idx: Sequence[int], size: int, n: int) -> tuple[int, ...]:
    out = tuple(int(i) for i in idx)
    if len(out) != size or len(set(out)) != size or any(not 0 <= i < n for i in out):
        raise ParameterError(f"{name!r} must be {size} distinct indices in [0, {n}), got {idx}")
    return out


def _chart(chart: str) -> Chart:
    if chart not in ("log", "zyx"):
        raise ParameterError(f"'chart' must be 'log' or 'zyx', got {chart!r}")
    return chart  # type: ignore[return-value]


def _pose_residual(p: ca.SX, R: ca.SX, par: ca.SX, chart: Chart, position: bool, orientation: bool):
    """[p − p₀; α(R) − α₀] with the parameter layout (p₀, R₀ (row-major) | α₀)."""
    rows = []
    if position:
        rows.append(p - par[0:3])
    if orientation:
        target = _orientation_target(par, chart, position)
        if chart == "log":
            rows.append(so3_log(ca.mtimes(target.T, R)))
        else:
            rows.append(zyx_angles(R) - target)
    return ca.vertcat(*rows)


def _orientation_target(par: ca.SX, chart: Chart, position: bool) -> ca.SX:
    """The orientation part of the parameters (after p₀ when the position is held): R₀ (3×3,
    stored row-major) for the log chart, α₀ (3×1) for ZYX."""
    o = 3 if position else 0
    if chart == "log":
        return ca.reshape(par[o : o + 9], 3, 3).T
    return par[o : o + 3]


def _pose_params(
    p: NDArray, R: NDArray, chart: Chart, position: bool, orientation: bool
) -> NDArray:
    parts = []
    if position:
        parts.append(p)
    if orientation:
        if chart == "log":
            parts.append(R.ravel())
        else:
            cp = np.sqrt(1.0 - R[2, 0] ** 2)
            parts.append(
                np.array([np.arcsin(-R[1, 0] / cp), np.arcsin(-R[2, 0]), np.arcsin(-R[2, 1] / cp)])
            )
    return np.concatenate(parts)


def _compose(poses):
    """The pose the residual sees: a frame's own (one chain), or B in A's frame (two):
    (R_Aᵀ(p_B − p_A), R_Aᵀ R_B). numpy arrays or CasADi expressions."""
    if len(poses) == 1:
        return poses[0]
    (pa, Ra), (pb, Rb) = poses
    return Ra.T @ (pb - pa), Ra.T @ Rb


class _PoseBase(Constraint):
    """h = [p − p₀; α(R) − α₀] of the pose :func:`_compose` makes of one or two chains."""

    _labels = ("x", "y", "z", "α1", "α2", "α3")
    # Pose residuals lose rank at the chains' singularities (J rank-deficient, no zero row):
    # the controllers bound the correction there; the Hessians of two FK chains would cost
    # more than the whole closed-form law.
    has_critical_points = False

    def __init__(
        self,
        chains: Sequence[_Chain],
        n: int,
        theta0: ArrayLike,
        chart: str,
        position: bool,
        orientation: bool,
    ) -> None:
        if not (position or orientation):
            raise ParameterError("constrain 'position', 'orientation' or both")
        self._chains = tuple(chains)
        th0 = vector("theta0", theta0, n)
        self.chart = _chart(chart)
        self.position, self.orientation = bool(position), bool(orientation)
        on = [self.position] * 3 + [self.orientation] * 3
        labels = [lab for lab, keep in zip(self._labels, on, strict=True) if keep]
        super().__init__(n, len(labels), self.snapshot(th0), labels)

    def _pose(self, theta: NDArray) -> tuple[NDArray, NDArray]:
        return _compose([c.pose(theta) for c in self._chains])

    def snapshot(self, theta: ArrayLike) -> NDArray:
        """Parameters that make h(θ) = 0 at this θ (for ``set_constraint_params``)."""
        p, R = self._pose(np.asarray(theta, dtype=float))
        return _pose_params(p, R, self.chart, self.position, self.orientation)

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        pose = _compose([c.symbolic_pose(theta) for c in self._chains])
        return _pose_residual(*pose, p, self.chart, self.position, self.orientation)

    def derivatives(self, theta: ca.SX, dtheta: ca.SX, p: ca.SX):
        if not all(c.has_motion for c in self._chains):
            return super().derivatives(theta, dtheta, p)
        frames = [c.motion(theta, dtheta, self.n) for c in self._chains]
        motion = _relative_motion(*([None] * (2 - len(frames))), *frames)
        return _pose_derivatives(motion, p, self.chart, self.position, self.orientation)


class FramePose(_PoseBase):
    """Hold one frame's position and/or orientation: h = [p(θ) − p₀; α(R(θ))] (k = 3 or 6).

    Args:
        fk: ``q -> (p, R)`` of the chain (or a ``frame_motion`` function, see the module doc);
            ``indices``: where q sits in θ ∈ Rⁿ.
        theta0: configuration whose pose is the target (the snapshot).
        n, chart, position, orientation: As in :class:`RelativePose`.
    """

    def __init__(
        self,
        fk: ca.Function,
        indices: Sequence[int],
        n: int,
        theta0: ArrayLike,
        chart: Chart = "log",
        position: bool = True,
        orientation: bool = True,
    ) -> None:
        super().__init__([_Chain("fk", fk, indices, n)], n, theta0, chart, position, orientation)


class RelativePose(_PoseBase):
    """Constant relative pose of frame B seen from frame A — a rigid virtual object held by two
    hands (paper 000 eq. 21–24):

        T_AB(θ) = T_A(θ_A)⁻¹ T_B(θ_B),  h = [p_AB(θ) − p₀; α(R_AB(θ)) − α₀]   (k = 6).

    Args:
        fk_a, fk_b: ``q -> (p, R)`` of each chain (e.g. right and left arm), or ``frame_motion``
            functions (closed-form derivatives, see the module doc).
        indices_a, indices_b: where each chain's joints sit in θ ∈ Rⁿ.
        n: size of θ.
        theta0: configuration whose relative pose is the snapshot (p₀, α₀); re-take it at run
            time with ``controller.set_constraint_params(constraint.snapshot(theta))``.
        chart: ``"log"`` (default) or ``"zyx"`` (as printed).
        position, orientation: Which rows to hold: the position (3), the orientation (3) or
            both (at least one).
    """

    def __init__(
        self,
        fk_a: ca.Function,
        indices_a: Sequence[int],
        fk_b: ca.Function,
        indices_b: Sequence[int],
        n: int,
        theta0: ArrayLike,
        chart: Chart = "log",
        position: bool = True,
        orientation: bool = True,
    ) -> None:
        a, b = _Chain("fk_a", fk_a, indices_a, n), _Chain("fk_b", fk_b, indices_b, n)
        if set(a.indices) & set(b.indices):
            raise ParameterError("'indices_a' and 'indices_b' must not overlap")
        super().__init__([a, b], n, theta0, chart, position, orientation)

    def relative_pose(self, theta: ArrayLike) -> tuple[NDArray, NDArray]:
        """(p_AB, R_AB) at θ, in frame A.

        Args:
            theta: θ (n).

        Returns:
            The position of frame B in frame A [m], shape (3,), and its rotation, shape (3, 3).
        """
        return self._pose(np.asarray(theta, dtype=float))
