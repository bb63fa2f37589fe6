"""Kinematic constraints from forward kinematics: frame poses and relative poses (paper 000
§III-B, eq. 21–24).

Forward kinematics enters as CasADi functions ``fk(q) -> (p, R)`` (position [m], rotation
matrix, world frame) of a chain's joint vector — e.g. from :mod:`rehabctl.robots.kinematics`,
built from a MuJoCo model — so any robot works. The constrained coordinates are a selection of
θ (``indices``), so two arms can share one θ ∈ R¹⁴.

Orientation charts (DESIGN.md item 6) — any chart valid over the motion gives the same Ω:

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

from ..errors import ParameterError
from .base import Constraint

Chart = Literal["log", "zyx"]
_SMALL = 1e-4  # below this sin²(angle), the series of atan(s/c)/s is exact to ~1e-20


def so3_log(R: ca.SX) -> ca.SX:
    """log(R)^∨ ∈ R³ (axis × angle) as a smooth CasADi expression for angles in [0, π).

    With w = ½(R − Rᵀ)^∨ (‖w‖ = sin ϑ) and c = (tr R − 1)/2 = cos ϑ, log(R)^∨ = (ϑ / sin ϑ) w.
    ϑ/sin ϑ = atan2(s, c)/s is evaluated by its series in t = s²/c² near the identity (no
    square root or arccos there, whose derivatives are singular at ϑ = 0).
    """
    w = 0.5 * ca.vertcat(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    s2 = ca.sumsqr(w)
    small = s2 < _SMALL
    t = s2 / (c * c)
    series = (1.0 - t / 3.0 + t * t / 5.0 - t**3 / 7.0 + t**4 / 9.0) / c
    s2_safe = ca.if_else(small, 1.0, s2)  # keeps the unused branch finite
    s = ca.sqrt(s2_safe)
    exact = ca.atan2(s, c) / s
    return ca.if_else(small, series, exact) * w


def zyx_angles(R: ca.SX) -> ca.SX:
    """Eq. (24) as printed (see the module docstring for its range and signs)."""
    cos_pitch = ca.sqrt(1.0 - R[2, 0] ** 2)
    return ca.vertcat(
        ca.asin(-R[1, 0] / cos_pitch), ca.asin(-R[2, 0]), ca.asin(-R[2, 1] / cos_pitch)
    )


def _check_fk(name: str, fk: ca.Function) -> int:
    if not isinstance(fk, ca.Function) or fk.n_in() != 1 or fk.n_out() != 2:
        raise ParameterError(f"{name!r} must be a casadi.Function q -> (p, R)")
    if fk.size_out(0) not in ((3, 1),) or fk.size_out(1) != (3, 3):
        raise ParameterError(
            f"{name!r} must return p (3,) and R (3, 3), got {fk.size_out(0)}, {fk.size_out(1)}"
        )
    return int(fk.numel_in(0))


def _indices(name: str, idx: Sequence[int], size: int, n: int) -> tuple[int, ...]:
    out = tuple(int(i) for i in idx)
    if len(out) != size or len(set(out)) != size or any(not 0 <= i < n for i in out):
        raise ParameterError(f"{name!r} must be {size} distinct indices in [0, {n}), got {idx}")
    return out


def _theta0(theta0: ArrayLike, n: int) -> NDArray:
    th0 = np.asarray(theta0, dtype=float)
    if th0.shape != (n,):
        raise ParameterError(f"'theta0' must have shape ({n},), got {th0.shape}")
    return th0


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
        o = 3 if position else 0
        if chart == "log":
            R0 = ca.reshape(par[o : o + 9], 3, 3).T
            rows.append(so3_log(ca.mtimes(R0.T, R)))
        else:
            rows.append(zyx_angles(R) - par[o : o + 3])
    return ca.vertcat(*rows)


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


class _PoseBase(Constraint):
    _labels = ("x", "y", "z", "α1", "α2", "α3")

    def _setup(self, n: int, chart: str, position: bool, orientation: bool, params, prefix: str):
        if not (position or orientation):
            raise ParameterError("constrain 'position', 'orientation' or both")
        self.chart = _chart(chart)
        self.position, self.orientation = bool(position), bool(orientation)
        k = 3 * (self.position + self.orientation)
        labels = [
            lab
            for lab, on in zip(self._labels, [position] * 3 + [orientation] * 3, strict=True)
            if on
        ]
        super().__init__(n, k, params, [f"{prefix}{lab}" for lab in labels])

    def snapshot(self, theta: ArrayLike) -> NDArray:
        """Parameters that make h(θ) = 0 at this θ (for ``set_constraint_params``)."""
        p, R = self._pose(np.asarray(theta, dtype=float))
        return _pose_params(p, R, self.chart, self.position, self.orientation)


class FramePose(_PoseBase):
    """Hold one frame's position and/or orientation: h = [p(θ) − p₀; α(R(θ))] (k = 3 or 6).

    Args:
        fk: ``q -> (p, R)`` of the chain; ``indices``: where q sits in θ ∈ Rⁿ.
        theta0: configuration whose pose is the target (the snapshot).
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
        self.fk = fk
        self.indices = _indices("indices", indices, _check_fk("fk", fk), n)
        th0 = _theta0(theta0, n)
        self._n = n
        self.chart, self.position, self.orientation = _chart(chart), position, orientation
        params = _pose_params(*self._pose(th0), self.chart, position, orientation)
        self._setup(n, chart, position, orientation, params, "")

    def _pose(self, theta: NDArray) -> tuple[NDArray, NDArray]:
        p, R = self.fk(theta[list(self.indices)])
        return np.array(p).ravel(), np.array(R)

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        q = ca.vertcat(*[theta[i] for i in self.indices])
        pos, R = self.fk(q)
        return _pose_residual(pos, R, p, self.chart, self.position, self.orientation)


class RelativePose(_PoseBase):
    """Constant relative pose of frame B seen from frame A — a rigid virtual object held by two
    hands (paper 000 eq. 21–24):

        T_AB(θ) = T_A(θ_A)⁻¹ T_B(θ_B),  h = [p_AB(θ) − p₀; α(R_AB(θ)) − α₀]   (k = 6).

    Args:
        fk_a, fk_b: ``q -> (p, R)`` of each chain (e.g. right and left arm).
        indices_a, indices_b: where each chain's joints sit in θ ∈ Rⁿ.
        n: size of θ.
        theta0: configuration whose relative pose is the snapshot (p₀, α₀); re-take it at run
            time with ``controller.set_constraint_params(constraint.snapshot(theta))``.
        chart: ``"log"`` (default) or ``"zyx"`` (as printed).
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
        self.fk_a, self.fk_b = fk_a, fk_b
        self.indices_a = _indices("indices_a", indices_a, _check_fk("fk_a", fk_a), n)
        self.indices_b = _indices("indices_b", indices_b, _check_fk("fk_b", fk_b), n)
        if set(self.indices_a) & set(self.indices_b):
            raise ParameterError("'indices_a' and 'indices_b' must not overlap")
        th0 = _theta0(theta0, n)
        self.chart = _chart(chart)
        params = _pose_params(*self._pose(th0), self.chart, position, orientation)
        self._setup(n, chart, position, orientation, params, "")

    @staticmethod
    def _relative(pa, Ra, pb, Rb):
        return Ra.T @ (pb - pa), Ra.T @ Rb

    def _pose(self, theta: NDArray) -> tuple[NDArray, NDArray]:
        pa, Ra = (np.array(v) for v in self.fk_a(theta[list(self.indices_a)]))
        pb, Rb = (np.array(v) for v in self.fk_b(theta[list(self.indices_b)]))
        p, R = self._relative(pa.ravel(), Ra, pb.ravel(), Rb)
        return p, R

    def relative_pose(self, theta: ArrayLike) -> tuple[NDArray, NDArray]:
        """(p_AB, R_AB) at θ, in frame A."""
        return self._pose(np.asarray(theta, dtype=float))

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        qa = ca.vertcat(*[theta[i] for i in self.indices_a])
        qb = ca.vertcat(*[theta[i] for i in self.indices_b])
        pa, Ra = self.fk_a(qa)
        pb, Rb = self.fk_b(qb)
        rel_p = ca.mtimes(Ra.T, pb - pa)
        rel_R = ca.mtimes(Ra.T, Rb)
        return _pose_residual(rel_p, rel_R, p, self.chart, self.position, self.orientation)
