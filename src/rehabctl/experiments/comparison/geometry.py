"""The tasks' geometry: per tick, the deviation from a task's constraint set and the split of
the operator's force into its part normal to the set and the tangential rest.

Each geometry (:class:`CurveGeometry`, :class:`SphereGeometry`, :class:`LineGeometry`,
:class:`PoseGeometry`) is the exact set, independent of how a method represents it.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from ...constraints.base import Constraint


class CurveGeometry:
    """Distance to a curve and its unit tangent at the closest point: the closest of the
    polyline through ``points`` (a k-d tree finds the nearest vertex, then the two segments at
    it are projected on; error ≤ κΔs²/8, 0.1 µm for the ellipse's 5000 points)."""

    def __init__(self, points: NDArray, closed: bool) -> None:
        self.points = np.asarray(points, dtype=float)
        self.closed = closed
        self.tree = cKDTree(self.points)

    def _segments(self, idx: NDArray) -> tuple[NDArray, NDArray]:
        n = len(self.points)
        if self.closed:
            return (idx - 1) % n, (idx + 1) % n
        return np.maximum(idx - 1, 0), np.minimum(idx + 1, n - 1)

    def project(self, x: NDArray) -> tuple[NDArray, NDArray]:
        """Distance to the curve and the unit tangent of the closest segment.

        Args:
            x: Points [m], shape (m, 3).

        Returns:
            The distances [m], shape (m,), and the unit tangents, shape (m, 3).
        """
        _, idx = self.tree.query(x)
        prev, nxt = self._segments(idx)
        best_d = np.full(len(x), np.inf)
        best_t = np.zeros((len(x), 3))
        for a, b in ((prev, idx), (idx, nxt)):
            pa, pb = self.points[a], self.points[b]
            seg = pb - pa
            ll = np.maximum(np.sum(seg * seg, axis=1), 1e-300)
            lam = np.clip(np.sum((x - pa) * seg, axis=1) / ll, 0.0, 1.0)
            d = np.linalg.norm(x - (pa + lam[:, None] * seg), axis=1)
            better = d < best_d
            best_d = np.where(better, d, best_d)
            best_t = np.where(better[:, None], seg / np.sqrt(ll)[:, None], best_t)
        return best_d, best_t

    def decompose(self, x: NDArray, f: NDArray) -> tuple[NDArray, NDArray]:
        """(‖f_⊥‖, |f_∥|): f across and along the curve at the closest point.

        Args:
            x: Positions [m], shape (m, 3).
            f: Forces at those positions [N], shape (m, 3).

        Returns:
            ‖f_⊥‖ and |f_∥|, each shape (m,) [N].
        """
        _, t = self.project(x)
        along = np.sum(f * t, axis=1)
        return np.linalg.norm(f - along[:, None] * t, axis=1), np.abs(along)

    def deviation(self, x: NDArray) -> NDArray:
        """Distance to the curve.

        Args:
            x: Positions [m], shape (m, 3).

        Returns:
            The distances [m], shape (m,).
        """
        return self.project(x)[0]


class SphereGeometry:
    def __init__(self, center, radius: float) -> None:
        self.center, self.radius = np.asarray(center, dtype=float), float(radius)

    def deviation(self, x: NDArray) -> NDArray:
        """Distance to the sphere, |‖x − c‖ − r|.

        Args:
            x: Positions [m], shape (m, 3).

        Returns:
            The distances [m], shape (m,).
        """
        return np.abs(np.linalg.norm(x - self.center, axis=1) - self.radius)

    def decompose(self, x: NDArray, f: NDArray) -> tuple[NDArray, NDArray]:
        """(|f_n|, ‖f_t‖): f along the radial normal and in the tangent plane.

        Args:
            x: Positions [m], shape (m, 3).
            f: Forces at those positions [N], shape (m, 3).

        Returns:
            |f_n| and ‖f_t‖, each shape (m,) [N].
        """
        n = x - self.center
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        across = np.sum(f * n, axis=1)
        return np.abs(across), np.linalg.norm(f - across[:, None] * n, axis=1)


class LineGeometry:
    def __init__(self, start, end) -> None:
        self.start = np.asarray(start, dtype=float)
        t = np.asarray(end, dtype=float) - self.start
        self.tangent = t / np.linalg.norm(t)

    def deviation(self, x: NDArray) -> NDArray:
        """Distance to the line through the rail.

        Args:
            x: Positions [m], shape (m, 3).

        Returns:
            The distances [m], shape (m,).
        """
        r = x - self.start
        return np.linalg.norm(r - np.outer(r @ self.tangent, self.tangent), axis=1)

    def decompose(self, x: NDArray, f: NDArray) -> tuple[NDArray, NDArray]:
        """(‖f_⊥‖, |f_∥|): f across and along the line.

        Args:
            x: Positions [m], shape (m, 3).
            f: Forces at those positions [N], shape (m, 3).

        Returns:
            ‖f_⊥‖ and |f_∥|, each shape (m,) [N].
        """
        along = f @ self.tangent
        return np.linalg.norm(f - np.outer(along, self.tangent), axis=1), np.abs(along)

    def normal_velocity(self, v: NDArray) -> NDArray:
        """The part of v across the line.

        Args:
            v: Velocities [m/s], shape (m, 3).

        Returns:
            v minus its component along the rail [m/s], shape (m, 3).
        """
        return v - np.outer(v @ self.tangent, self.tangent)


class PoseGeometry:
    """The relative pose (14-D): deviation = ‖position part of h‖ [m] (``rotation``: the
    orientation part [rad]); forces are joint torques split by N of paper 000 eq. (25)."""

    stride = 10

    def __init__(self, constraint: Constraint) -> None:
        self.constraint = constraint
        th = ca.SX.sym("theta", constraint.n)
        p = ca.SX.sym("p", constraint.n_params)
        h = ca.SX(constraint.expression(th, p))
        self._f = ca.Function("hJ", [th, p], [h, ca.jacobian(h, th)])
        self.params = constraint.params

    def _eval(self, x: NDArray) -> tuple[NDArray, NDArray]:
        m = len(x)
        k, n = self.constraint.k, self.constraint.n
        h, J = self._f.map(m)(x.T, np.tile(self.params, (m, 1)).T)
        return np.array(h).T, np.array(J).reshape(k, m, n).transpose(1, 0, 2)

    def deviation(self, x: NDArray) -> NDArray:
        """‖position part of h‖ per tick.

        Args:
            x: Joint configurations θ [rad], shape (m, n).

        Returns:
            The position deviations [m], shape (m,).
        """
        h, _ = self._eval(x)
        return np.linalg.norm(h[:, 0:3], axis=1)

    def rotation(self, x: NDArray) -> NDArray:
        """‖orientation part of h‖ per tick.

        Args:
            x: Joint configurations θ [rad], shape (m, n).

        Returns:
            The orientation deviations [rad], shape (m,).
        """
        h, _ = self._eval(x)
        return np.linalg.norm(h[:, 3:6], axis=1)

    def decompose(self, x: NDArray, f: NDArray) -> tuple[NDArray, NDArray]:
        """N τ and the tangential rest per tick, every ``stride``-th tick (statistics only: a
        pseudo-inverse per tick at 1 kHz would dominate the study's time).

        Args:
            x: Joint configurations θ [rad], shape (m, n).
            f: Joint torques [N·m], shape (m, n).

        Returns:
            ‖N τ‖ (eq. 25, rows of J normalised) and the norm of τ's part outside the row space
            of J, each shape (⌈m/stride⌉,).
        """
        x, f = x[:: self.stride], f[:: self.stride]
        _, J = self._eval(x)
        across = np.empty(len(x))
        along = np.empty(len(x))
        for i in range(len(x)):
            Ji = J[i]
            rows = Ji / np.maximum(np.linalg.norm(Ji, axis=1, keepdims=True), 1e-12)
            across[i] = np.linalg.norm(rows @ f[i])  # N τ of eq. (25)
            along[i] = np.linalg.norm(f[i] - np.linalg.pinv(Ji) @ (Ji @ f[i]))
        return across, along
