"""An arc-length parameterised 3-D path φ(s), s ∈ [0, L] (paper 002 §III, eq. 4–5).

A :class:`Path` is a vector B-spline (SciPy's :class:`scipy.interpolate.BSpline`) whose parameter
is the arc length s [m], so that ‖φ′(s)‖ = 1 (to the tolerance stored in
:attr:`Path.speed_error`). Then

* φ′(s) is the unit tangent (eq. 8 uses it to project the measured force),
* φ″(s) is the curvature vector, orthogonal to φ′ (differentiate ‖φ′‖² = 1), ‖φ″‖ = 1/ρ,
* the reference of eq. (5) and its derivatives follow from (s, ṡ, s̈):
  x_d = φ(s), ẋ_d = φ′ṡ, ẍ_d = φ″ṡ² + φ′s̈.

Open paths clamp s to [0, L]; closed paths are periodic in s with period L (the spline is
C^{k−1} across the seam as everywhere else). Self-intersecting paths (the figure-eight of
Fig. 7) need no special care: the point on the path is chosen by the parameter s, never by the
nearest point, so the crossing is passed on the branch the parameter is on.

The same spline is available symbolically (:meth:`Path.casadi_function`) as CasADi B-spline
nodes with exactly the stored knots and coefficients, so a controller step using the path can
be compiled to C (see :mod:`rehabctl.kernels`) and evaluates the very curve that numpy does.

File format (:meth:`Path.save` / :meth:`Path.load`): one JSON object ::

    {"format": "rehabctl.path", "version": 1,
     "closed": false, "degree": 5, "length": L,
     "knots": [...], "coefficients": [[x, y, z], ...],
     "units": {"s": "m", "position": "m"}, "metadata": {...}}

The spline itself is stored (knots and control points), not a dense table: it is the exact
object the controller evaluates and compiles (a loaded path generates the same C code), it is
compact (a few hundred to a few thousand control points), and it needs no re-fitting or
interpolation rule on load. JSON is text (diffable, readable from any language); Python
writes floats as their shortest round-trip representation, so save → load is bit-exact.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import BSpline

from .._validate import runtime_vector
from ..errors import ParameterError

FORMAT = "rehabctl.path"
VERSION = 1
#: A path whose ‖φ′‖ deviates from 1 by more than this is rejected (not arc-length).
MAX_SPEED_ERROR = 1e-3


def _trimmed(spl: BSpline) -> tuple[NDArray, NDArray, int]:
    """(knots, coefficients, degree) without SciPy's trailing coefficient padding."""
    n = len(spl.t) - spl.k - 1
    return np.asarray(spl.t, dtype=float), np.asarray(spl.c[:n], dtype=float), int(spl.k)


def _breakpoints(spl: BSpline) -> NDArray:
    """The distinct knots of the base interval [t[k], t[n]] of ``spl``."""
    k, n = spl.k, len(spl.t) - spl.k - 1
    return np.unique(spl.t[k : n + 1])


def speed_error(derivative: BSpline, breakpoints: NDArray, per_segment: int = 16) -> float:
    """max |‖φ′‖ − 1| of ``derivative`` = φ′ at ``breakpoints`` and ``per_segment`` points
    inside every interval between them.

    Args:
        derivative: φ′ as a B-spline.
        breakpoints: The knots between the pieces.
        per_segment: Points checked inside every interval.

    Returns:
        The largest deviation of the speed from 1.
    """
    q = (np.arange(per_segment) + 0.5) / per_segment
    inner = breakpoints[:-1, None] + np.diff(breakpoints)[:, None] * q
    s = np.concatenate([breakpoints, inner.ravel()])
    return float(np.max(np.abs(np.linalg.norm(derivative(s), axis=-1) - 1.0)))


class Path:
    """An arc-length parameterised B-spline curve φ: [0, L] → R³.

    Args:
        knots: knot vector t (non-decreasing, finite) with t[degree] = 0; the base interval
            [t[degree], t[n]] is [0, L], n = number of control points. Closed paths use the
            periodically extended knots of a periodic spline.
        coefficients: control points, shape (n, 3) [m].
        degree: spline degree k ≥ 3 (so that φ″ is continuous).
        closed: periodic path (s wraps modulo L) or open (s clamped to [0, L]).
        metadata: JSON-serialisable information (recording, fit parameters, …).

    Usually built by :func:`rehabctl.paths.path_from_demonstration` or loaded with
    :meth:`load`. Raises :class:`~rehabctl.errors.ParameterError` if the spline is not
    arc-length parameterised (max |‖φ′‖ − 1| > 1e-3) or malformed.
    """

    def __init__(
        self,
        knots: ArrayLike,
        coefficients: ArrayLike,
        degree: int,
        closed: bool,
        metadata: Mapping[str, Any] | None = None,
    ) -> None:
        if not isinstance(degree, int | np.integer) or isinstance(degree, bool) or degree < 3:
            raise ParameterError(f"'degree' must be an integer >= 3, got {degree!r}")
        k = int(degree)
        t = np.array(knots, dtype=np.float64)
        c = np.array(coefficients, dtype=np.float64)
        if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
            raise ParameterError("'knots' must be a finite, non-decreasing 1-D array")
        if c.ndim != 2 or c.shape[1] != 3 or not np.all(np.isfinite(c)):
            raise ParameterError(
                f"'coefficients' must be a finite array of shape (n, 3), got shape {c.shape}"
            )
        n = c.shape[0]
        if len(t) != n + k + 1 or n < k + 1:
            raise ParameterError(
                f"'knots' must have len(coefficients) + degree + 1 = {n + k + 1} entries "
                f"(and at least degree + 1 coefficients), got {len(t)}"
            )
        if t[k] != 0.0:
            raise ParameterError(f"the path must start at s = 0 (knots[degree] = 0), got {t[k]}")
        length = float(t[n])
        if not length > 0.0:
            raise ParameterError(f"the path length must be > 0 m, got {length}")
        closed = bool(closed)
        if closed:
            h = np.diff(t)
            if not (
                np.allclose(c[:k], c[n - k :], rtol=0, atol=1e-12 * max(1.0, np.abs(c).max()))
                and np.allclose(h[:k], h[n - k : n], rtol=1e-9, atol=0)
            ):
                raise ParameterError(
                    "a closed path needs a periodic spline: the first `degree` control points "
                    "and knot spacings must repeat at the end"
                )
        self._t, self._c, self._k = t, c, k
        self._t.setflags(write=False)
        self._c.setflags(write=False)
        self._closed = closed
        self._length = length
        extrapolate: bool | str = "periodic" if closed else True
        self._spl = BSpline(t, c, k, extrapolate=extrapolate)
        self._d1 = self._spl.derivative(1)
        self._d2 = self._spl.derivative(2)
        try:
            meta = json.loads(json.dumps(dict(metadata or {}), allow_nan=False))
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"'metadata' must be JSON-serialisable and finite: {exc}") from exc
        self._metadata: dict[str, Any] = meta
        self.speed_error = self.measure_speed_error()
        if not self.speed_error <= MAX_SPEED_ERROR:
            raise ParameterError(
                f"the spline is not parameterised by arc length: max |‖φ′(s)‖ − 1| = "
                f"{self.speed_error:.3g} > {MAX_SPEED_ERROR}"
            )

    # ------------------------------------------------------------------ properties
    @property
    def length(self) -> float:
        """L [m], the arc length of the whole path (one period for a closed path)."""
        return self._length

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def degree(self) -> int:
        return self._k

    @property
    def knots(self) -> NDArray:
        """Knot vector (read-only view)."""
        return self._t

    @property
    def coefficients(self) -> NDArray:
        """Control points, shape (n, 3) (read-only view)."""
        return self._c

    @property
    def metadata(self) -> dict[str, Any]:
        """Information stored with the path (a copy)."""
        return json.loads(json.dumps(self._metadata))

    @property
    def n_segments(self) -> int:
        """Number of polynomial pieces on [0, L]."""
        return len(_breakpoints(self._spl)) - 1

    # ------------------------------------------------------------------ evaluation
    def wrap(self, s: ArrayLike) -> NDArray:
        """s mapped into [0, L]: modulo L for a closed path, clamped for an open one.

        Args:
            s: Arc length(s) [m].

        Returns:
            The wrapped arc lengths, same shape.
        """
        s = np.asarray(s, dtype=np.float64)
        if self._closed:
            return np.mod(s, self._length)
        return np.clip(s, 0.0, self._length)

    def _check(self, s: ArrayLike) -> NDArray:
        arr = np.asarray(s, dtype=np.float64)
        if not np.all(np.isfinite(arr)):
            raise ParameterError(f"'s' must be finite, got {s!r}")
        return self.wrap(arr)

    def position(self, s: ArrayLike) -> NDArray:
        """φ(s), the point of the path at arc length s.

        Args:
            s: Arc length(s) [m] (wrapped or clamped, as in :meth:`wrap`).

        Returns:
            φ(s) [m], shape s.shape + (3,).
        """
        return self._spl(self._check(s))

    __call__ = position

    def tangent(self, s: ArrayLike) -> NDArray:
        """φ′(s), the unit tangent (‖φ′‖ = 1 ± speed_error).

        Args:
            s: Arc length(s) [m] (wrapped or clamped, as in :meth:`wrap`).

        Returns:
            φ′(s), shape s.shape + (3,).
        """
        return self._d1(self._check(s))

    def curvature(self, s: ArrayLike) -> NDArray:
        """φ″(s), the curvature vector (⟂ φ′, norm 1/ρ).

        Args:
            s: Arc length(s) [m] (wrapped or clamped, as in :meth:`wrap`).

        Returns:
            φ″(s) [1/m], shape s.shape + (3,).
        """
        return self._d2(self._check(s))

    def evaluate(self, s: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """(φ, φ′, φ″) at s (vectorised).

        Args:
            s: Arc length(s) [m] (wrapped or clamped, as in :meth:`wrap`).

        Returns:
            φ(s), φ′(s) and φ″(s), each shape s.shape + (3,).
        """
        w = self._check(s)
        return self._spl(w), self._d1(w), self._d2(w)

    def sample(self, n: int) -> tuple[NDArray, NDArray]:
        """Points evenly spaced in arc length (the end point included).

        Args:
            n: The number of points.

        Returns:
            (s [m], φ(s) [m]), shapes (n,) and (n, 3).
        """
        if not isinstance(n, int | np.integer) or n < 2:
            raise ParameterError(f"'n' must be an integer >= 2, got {n!r}")
        s = np.linspace(0.0, self._length, int(n))
        return s, self._spl(s)

    def measure_speed_error(self, per_segment: int = 16) -> float:
        """max |‖φ′(s)‖ − 1| at the knots and ``per_segment`` points inside every piece.

        Args:
            per_segment: Points checked inside every piece.

        Returns:
            The largest deviation of the speed from 1.
        """
        return speed_error(self._d1, _breakpoints(self._spl), per_segment)

    def closest_arc_length(self, x: ArrayLike, samples_per_metre: float = 2000.0) -> float:
        """s* = argmin_s ‖x − φ(s)‖ (eq. 1), by dense search and Newton refinement.

        For *initialising* a fixture from the robot's position only (a global search, not for
        real-time loops — the proxy of eq. 7 tracks s without it). Where several points are
        equally close (the crossing of a figure-eight) the smallest such s is returned.

        Args:
            x: The point [m], shape (3,).
            samples_per_metre: Density of the dense search [1/m] (at least 16 samples in all).

        Returns:
            s* [m], in [0, L].
        """
        p = runtime_vector("x", x, 3)
        n = max(16, math.ceil(self._length * samples_per_metre))
        s = np.linspace(0.0, self._length, n + 1)
        d2 = np.sum((self._spl(s) - p) ** 2, axis=1)
        si = float(s[int(np.argmin(d2))])
        h = self._length / n
        for _ in range(20):  # Newton on g(s) = φ′ᵀ(φ − x) = 0, kept in the bracket ±h
            r = self._spl(si) - p
            g = float(self._d1(si) @ r)
            dg = float(self._d2(si) @ r + self._d1(si) @ self._d1(si))
            if dg <= 0.0:
                break
            step = float(np.clip(-g / dg, -h, h))
            si = float(self.wrap(si + step))
            if abs(step) < 1e-15 * max(1.0, self._length):
                break
        return si

    def transformed(self, rotation: ArrayLike | None = None, translation: ArrayLike = (0, 0, 0)):
        """The path moved rigidly: x ↦ R x + p (B-splines are affine invariant; s unchanged).

        For placing a recorded exercise in the workspace (paper 002 §II).

        Args:
            rotation: R, a proper 3×3 rotation matrix; ``None`` for the identity.
            translation: p [m], shape (3,).

        Returns:
            A new :class:`Path` with the same knots, degree, closure and metadata.
        """
        R = np.eye(3) if rotation is None else np.array(rotation, dtype=np.float64)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9):
            raise ParameterError("'rotation' must be a 3×3 rotation matrix")
        if np.linalg.det(R) < 0:
            raise ParameterError("'rotation' must be a proper rotation (det = +1)")
        p = runtime_vector("translation", translation, 3)
        return Path(self._t, self._c @ R.T + p, self._k, self._closed, self._metadata)

    # ------------------------------------------------------------------ symbolic
    def casadi_function(self, name: str = "path") -> ca.Function:
        """CasADi ``name(s) -> (phi[3], dphi[3], ddphi[3])``, the same spline as B-spline nodes.

        s is wrapped (closed) or clamped (open) inside, as in :meth:`wrap`. The function is
        marked ``never_inline``: called from an SX graph it stays one call node, and code
        generation emits a de Boor evaluation with a binary knot search (cost independent of
        the number of segments apart from log₂ n in the search).

        Args:
            name: The function's name (and its C symbol's).

        Returns:
            The CasADi function.
        """
        if not name.isidentifier():
            raise ParameterError(f"'name' must be an identifier, got {name!r}")
        return self._casadi(name)

    def _casadi(self, name: str) -> ca.Function:
        cache = self.__dict__.setdefault("_casadi_cache", {})
        if name not in cache:
            s = ca.MX.sym("s")
            L = self._length
            sw = s - L * ca.floor(s / L) if self._closed else ca.fmin(ca.fmax(s, 0.0), L)
            outs = []
            for spl in (self._spl, self._d1, self._d2):
                t, c, k = _trimmed(spl)
                outs.append(
                    ca.bspline(
                        sw, ca.DM(c.ravel()), [t.tolist()], [k], 3, {"lookup_mode": "binary"}
                    )
                )
            cache[name] = ca.Function(
                name, [s], outs, ["s"], ["phi", "dphi", "ddphi"], {"never_inline": True}
            )
        return cache[name]

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the file format (see the module doc).

        Returns:
            The path's knots, coefficients, degree, closure and metadata.
        """
        return {
            "format": FORMAT,
            "version": VERSION,
            "closed": self._closed,
            "degree": self._k,
            "length": self._length,
            "knots": self._t.tolist(),
            "coefficients": self._c.tolist(),
            "units": {"s": "m", "position": "m"},
            "metadata": self.metadata,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Path:
        """Inverse of :meth:`to_dict`; checks the format, version and consistency.

        Args:
            data: The JSON object.

        Returns:
            The path.

        Raises:
            ParameterError: When the object is not a path document or is inconsistent.
        """
        if not isinstance(data, Mapping) or data.get("format") != FORMAT:
            raise ParameterError(f"not a {FORMAT!r} document (missing or wrong 'format')")
        version = data.get("version")
        if version != VERSION:
            raise ParameterError(
                f"unsupported path file 'version' {version!r} (expected {VERSION})"
            )
        for key in ("closed", "degree", "length", "knots", "coefficients"):
            if key not in data:
                raise ParameterError(f"path document lacks the field {key!r}")
        path = cls(
            data["knots"],
            data["coefficients"],
            data["degree"],
            data["closed"],
            data.get("metadata"),
        )
        if path.length != float(data["length"]):
            raise ParameterError(
                f"'length' {data['length']!r} does not match the knots (L = {path.length!r})"
            )
        return path

    def save(self, file: str | os.PathLike) -> None:
        """Write the path as JSON (see the module doc for the format).

        Args:
            file: The file to write.
        """
        with open(file, "w", encoding="utf-8") as fh:
            json.dump(self.to_dict(), fh, allow_nan=False)
            fh.write("\n")

    @classmethod
    def load(cls, file: str | os.PathLike) -> Path:
        """Read a path written by :meth:`save`.

        Args:
            file: The JSON file.

        Returns:
            The path.
        """
        with open(file, encoding="utf-8") as fh:
            try:
                data = json.load(fh)
            except json.JSONDecodeError as exc:
                raise ParameterError(f"{os.fspath(file)!r} is not valid JSON: {exc}") from exc
        return cls.from_dict(data)

    # ------------------------------------------------------------------ misc
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Path):
            return NotImplemented
        return (
            self._closed == other._closed
            and self._k == other._k
            and np.array_equal(self._t, other._t)
            and np.array_equal(self._c, other._c)
            and self._metadata == other._metadata
        )

    __hash__ = None  # type: ignore[assignment]  # mutable-looking value object

    def __repr__(self) -> str:
        kind = "closed" if self._closed else "open"
        return (
            f"Path({kind}, L={self._length:.6g} m, degree={self._k}, "
            f"segments={self.n_segments}, speed_error={self.speed_error:.2g})"
        )
