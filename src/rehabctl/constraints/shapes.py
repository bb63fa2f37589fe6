"""Equality constraints of common shapes: affine sets, planes, spheres, circles, ellipses.

Each shape's ``expression(theta, p)`` is :meth:`rehabctl.constraints.base.Constraint.expression`
(symbolic θ, the parameters as packed by the constructor, h of shape (k, 1)); its docstring gives
the formula.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._validate import positive, positive_vector, scalar, vector
from ..errors import ParameterError
from .base import Constraint


def _unit(name: str, value: ArrayLike, size: int) -> np.ndarray:
    v = vector(name, value, size)
    norm = float(np.linalg.norm(v))
    if norm < 1e-12:
        raise ParameterError(f"{name!r} must be a non-zero vector, got {v}")
    return v / norm


class Affine(Constraint):
    """h(θ) = A θ − b with A (k×n) of full row rank: a point, a line, a plane, … in Rⁿ."""

    has_critical_points = False  # ∇h = A has full row rank everywhere

    def __init__(self, A: ArrayLike, b: ArrayLike) -> None:
        A_ = np.array(A, dtype=float)
        if A_.ndim == 1:
            A_ = A_.reshape(1, -1)
        if A_.ndim != 2 or not np.all(np.isfinite(A_)):
            raise ParameterError(f"'A' must be a finite 2-D array (k, n), got shape {A_.shape}")
        k, n = A_.shape
        b_ = vector("b", b, k)
        if k > n:
            raise ParameterError(f"a constraint needs k <= n rows, got k = {k} > n = {n}")
        if np.linalg.matrix_rank(A_) < k:
            raise ParameterError(f"'A' must have full row rank {k} (independent rows)")
        self._shape = (k, n)
        super().__init__(n, k, np.concatenate([A_.ravel(), b_]))

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        """h = A θ − b, with A unpacked row-major from ``p``."""
        k, n = self._shape
        A = ca.reshape(p[: k * n], n, k).T  # row-major storage
        return ca.mtimes(A, theta) - p[k * n :]


class Plane(Constraint):
    """h(θ) = n̂ᵀ(θ − point): a hyperplane through ``point`` with normal ``normal`` (k = 1).

    h is the signed distance (‖n̂‖ = 1).
    """

    has_critical_points = False  # ∇h = n̂ everywhere

    def __init__(self, point: ArrayLike, normal: ArrayLike) -> None:
        q = vector("point", point)
        nrm = _unit("normal", normal, q.shape[0])
        super().__init__(q.shape[0], 1, np.concatenate([q, nrm]), ["plane"])

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        """h = n̂ᵀ(θ − point), the signed distance [m] to the plane."""
        q, nrm = p[: self.n], p[self.n :]
        return ca.dot(nrm, theta - q)


class Sphere(Constraint):
    """h(θ) = (‖θ − c‖² − r²)/(2r): a sphere (circle for n = 2) of radius r, k = 1.

    Scaled so that ∇h is the unit outward normal on the surface and h ≈ the signed distance
    near it. (‖θ − c‖ − r would not be smooth at the centre.)
    """

    def __init__(self, center: ArrayLike, radius: float) -> None:
        c = vector("center", center)
        r = positive("radius", radius)
        super().__init__(c.shape[0], 1, np.concatenate([c, [r]]), ["sphere"])

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        """h = (‖θ − c‖² − r²)/(2r)."""
        c, r = p[: self.n], p[self.n]
        return (ca.sumsqr(theta - c) - r**2) / (2 * r)


class Ellipse(Constraint):
    """The elliptical path of paper 000 eq. (20), in the plane x₃ = ``plane_height``.

        h₁ = ((x₁ − x₁c)/a)² + ((x₂ − x₂c)/b)² − 1,    h₂ = x₃ − plane_height.

    Args:
        center: (x₁c, x₂c) [m].
        semi_axes: (a, b) > 0 along x₁ and x₂ [m] (before ``angle``).
        plane_height: x₃ of the plane [m] (only for ``dim = 3``).
        angle: rotation of the ellipse about x₃ [rad]; the paper's target ellipse is the
            constraint ellipse turned by 90°.
        dim: 3 (paper: θ ∈ R³, k = 2) or 2 (θ ∈ R², k = 1).
    """

    def __init__(
        self,
        center: ArrayLike,
        semi_axes: ArrayLike,
        plane_height: float = 0.0,
        angle: float = 0.0,
        dim: int = 3,
    ) -> None:
        c = vector("center", center, 2)
        ax = positive_vector("semi_axes", semi_axes, 2)
        z = scalar("plane_height", plane_height)
        phi = scalar("angle", angle)
        if dim not in (2, 3):
            raise ParameterError(f"'dim' must be 2 or 3, got {dim!r}")
        self.center, self.semi_axes, self.plane_height, self.angle = c, ax, z, phi
        params = np.concatenate([c, ax, [np.cos(phi), np.sin(phi)], [z] if dim == 3 else []])
        names = ["h1 (ellipse)", "h2 (plane)"] if dim == 3 else ["h1 (ellipse)"]
        super().__init__(dim, dim - 1, params, names)

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        """(h₁, h₂) of eq. (20) (h₁ alone for ``dim = 2``), in the ellipse's rotated axes."""
        c, ax, cs, sn = p[0:2], p[2:4], p[4], p[5]
        d = theta[0:2] - c
        u = cs * d[0] + sn * d[1]  # coordinates in the ellipse's own axes
        w = -sn * d[0] + cs * d[1]
        h1 = (u / ax[0]) ** 2 + (w / ax[1]) ** 2 - 1.0
        return h1 if self.n == 2 else ca.vertcat(h1, theta[2] - p[6])

    def distance(self, x: ArrayLike) -> np.ndarray:
        """Exact Euclidean distance [m] from each row of ``x`` to the ellipse.

        The closest point of a planar curve to a point in 3-D is the closest point to the
        point's projection on the curve's plane, so d = √(d_plane² + (x₃ − plane_height)²).
        d_plane is found as in Eberly, "Distance from a point to an ellipse" (2013): in the
        ellipse's axes, with semi-axes e₀ ≥ e₁ and the point in the first quadrant (y₀, y₁),
        the closest point is (e₀²y₀/(t + e₀²), e₁²y₁/(t + e₁²)) where t is the root of the
        monotone F(t) = (e₀y₀/(t + e₀²))² + (e₁y₁/(t + e₁²))² − 1, bracketed and found by
        bisection to machine precision; the cases y₁ = 0 (inside: the closest point leaves
        the axis) and y₀ = 0 are closed-form. (SciPy has no vectorised point–ellipse
        distance; this is a few numpy lines.) A first-order estimate |h₁|/‖∇h₁‖ is wrong by
        O(d²) and undefined at the centre.

        Args:
            x: Points [m], shape (N, dim), finite.

        Returns:
            The distances [m], shape (N,).
        """
        pts = np.asarray(x, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != self.n or not np.all(np.isfinite(pts)):
            raise ParameterError(f"'x' must be a finite array of shape (N, {self.n})")
        cs, sn = np.cos(self.angle), np.sin(self.angle)
        d = pts[:, :2] - self.center
        u, w = cs * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + cs * d[:, 1]
        a, b = self.semi_axes
        if a >= b:
            e0, e1, y0, y1 = a, b, np.abs(u), np.abs(w)
        else:
            e0, e1, y0, y1 = b, a, np.abs(w), np.abs(u)
        dist = np.empty(len(pts))
        # general case y0 > 0, y1 > 0: bisection on s = t/e1² (Eberly's scaled form)
        gen = (y0 > 0) & (y1 > 0)
        z0, z1 = y0[gen] / e0, y1[gen] / e1
        r0 = (e0 / e1) ** 2
        n0 = r0 * z0
        g = z0**2 + z1**2 - 1.0
        lo = z1 - 1.0
        hi = np.where(g < 0, 0.0, np.hypot(n0, z1) - 1.0)
        for _ in range(64):  # the bracket (width < 10) halves each pass: 64 reach rounding
            s = 0.5 * (lo + hi)
            f = (n0 / (s + r0)) ** 2 + (z1 / (s + 1.0)) ** 2 - 1.0
            lo = np.where(f > 0, s, lo)
            hi = np.where(f > 0, hi, s)
        s = 0.5 * (lo + hi)
        x0, x1 = r0 * y0[gen] / (s + r0), y1[gen] / (s + 1.0)
        dist[gen] = np.where(g == 0.0, 0.0, np.hypot(x0 - y0[gen], x1 - y1[gen]))
        # y0 = 0: the closest point is the vertex on the e1 axis
        ax1 = (y0 == 0) & (y1 > 0)
        dist[ax1] = np.abs(y1[ax1] - e1)
        # y1 = 0: inside near the centre the closest point leaves the axis
        ax0 = y1 == 0
        num, den = e0 * y0[ax0], e0**2 - e1**2
        inner = num < den
        xde = np.where(inner, num / np.where(den > 0, den, 1.0), 1.0)
        dist[ax0] = np.where(
            inner,
            np.hypot(e0 * xde - y0[ax0], e1 * np.sqrt(np.clip(1.0 - xde**2, 0.0, None))),
            np.abs(y0[ax0] - e0),
        )
        if self.n == 3:
            dist = np.hypot(dist, pts[:, 2] - self.plane_height)
        return dist

    def points(self, count: int = 200) -> np.ndarray:
        """``count`` points on the ellipse, for plots and operators.

        Args:
            count: Number of points, evenly spaced in the ellipse's angle parameter over
                [0, 2π] (first and last coincide).

        Returns:
            The points [m], shape (count, dim); for ``dim = 3`` at x₃ = ``plane_height``.
        """
        t = np.linspace(0.0, 2 * np.pi, count)
        u, w = self.semi_axes[0] * np.cos(t), self.semi_axes[1] * np.sin(t)
        cs, sn = np.cos(self.angle), np.sin(self.angle)
        xy = self.center + np.stack([cs * u - sn * w, sn * u + cs * w], axis=1)
        if self.n == 2:
            return xy
        return np.column_stack([xy, np.full(count, self.plane_height)])


class Circle(Constraint):
    """A circle of radius r about ``center`` in the plane with normal ``normal`` (θ ∈ R³, k = 2).

    h₁ = (‖P(θ − c)‖² − r²)/(2r),   h₂ = n̂ᵀ(θ − c),   P = I − n̂n̂ᵀ.
    """

    def __init__(self, center: ArrayLike, radius: float, normal: ArrayLike = (0, 0, 1)) -> None:
        c = vector("center", center, 3)
        r = positive("radius", radius)
        nrm = _unit("normal", normal, 3)
        super().__init__(3, 2, np.concatenate([c, [r], nrm]), ["h1 (circle)", "h2 (plane)"])

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        """(h₁, h₂): the scaled in-plane circle residual and the distance [m] to the plane."""
        c, r, nrm = p[0:3], p[3], p[4:7]
        d = theta - c
        dn = ca.dot(nrm, d)
        inplane = d - dn * nrm
        return ca.vertcat((ca.sumsqr(inplane) - r**2) / (2 * r), dn)
