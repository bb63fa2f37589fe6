"""What a placement search is about: the placement of an exercise path, the index fields it is
scored on, the objective, the search options and the results."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive
from ..errors import ParameterError
from .maps import INDEX_FIELDS, PayloadMap

INDICES = tuple(INDEX_FIELDS)

INTERPOLATIONS = ("corner-min", "linear")

#: the score of a placement with infeasible points is −PENALTY·(1 + infeasible fraction)
PENALTY = 1e6

#: [m] a point counts as on a single-layer map within this distance of the layer
FLAT_TOL = 1e-6

#: "the optimiser's π ≥ the grid's" holds to this relative tolerance (the Nelder–Mead polish
#: stops within ~1e-9 of an optimum the grid may hit exactly)
BEATS_TOL = 1e-6

#: runner-ups are looked for among this many best grid placements per orientation
MAX_RUNNER_UP_CANDIDATES = 3000


def path_points(points: ArrayLike) -> NDArray:
    """``points`` checked as a finite (N, 3) array with N ≥ 2 [m].

    Args:
        points: The exercise path's points.

    Returns:
        A float64 copy.

    Raises:
        ParameterError: When the shape or the values are wrong.
    """
    try:
        P = np.array(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"'points' must be an (N, 3) array of numbers: {exc}") from exc
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2:
        raise ParameterError(f"'points' must have shape (N, 3) with N >= 2, got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ParameterError("'points' must be finite (no NaN or inf)")
    return P


@dataclass(frozen=True)
class Placement:
    """A rigid placement of the path: shift (dx, dy) [m], turn ψ [rad] about the centroid's
    vertical, handle orientation name."""

    dx: float
    dy: float
    psi: float
    orientation: str

    def apply(self, points: NDArray, centroid: NDArray) -> NDArray:
        """φ_k(j) of the module doc: the path shifted by (dx, dy) and turned by ψ about its centroid.

        Args:
            points: The path's points [m], (N, 3).
            centroid: The centroid the rotation is about [m].

        Returns:
            The placed points, shape (N, 3).
        """
        return transform(points, centroid, np.array([[self.dx, self.dy, self.psi]]))[0]

    def as_dict(self) -> dict[str, Any]:
        """The placement as JSON values.

        Returns:
            Every field (orientation, dx, dy [m], ψ [rad]) and ``psi_deg``.
        """
        d = asdict(self)
        d["psi_deg"] = math.degrees(self.psi)
        return d


def transform(points: NDArray, centroid: NDArray, x: NDArray) -> NDArray:
    """Placed paths for several placements at once.

    Args:
        points: The path's points [m], (N, 3).
        centroid: The centroid the rotation is about [m].
        x: Placements, rows of (dx, dy, ψ), (S, 3).

    Returns:
        The placed paths, shape (S, N, 3).
    """
    rel = points - centroid  # (N, 3)
    c, s = np.cos(x[:, 2]), np.sin(x[:, 2])  # (S,)
    out = np.empty((x.shape[0], points.shape[0], 3))
    out[:, :, 0] = centroid[0] + c[:, None] * rel[:, 0] - s[:, None] * rel[:, 1] + x[:, 0:1]
    out[:, :, 1] = centroid[1] + s[:, None] * rel[:, 0] + c[:, None] * rel[:, 1] + x[:, 1:2]
    out[:, :, 2] = points[:, 2]
    return out


class IndexField:
    """An index of a :class:`PayloadMap` at arbitrary points, from the corners of the grid cell
    the point lies in.

    ``interpolation="corner-min"`` (default) takes the smallest corner value (corners with a
    non-zero multilinear weight): a conservative estimate. ``"linear"`` is multilinear
    interpolation. Why the default is conservative: F_z,max is a minimum over joints and, for a
    redundant arm, depends on the IK branch, so it has kinks and steps between grid points
    (measured on the horizontal-handle layer at 3 cm spacing: 295 N next to 125 N where the
    binding joint changes from 2 to 5); linear interpolation across such a cell overestimates,
    and an optimiser finds exactly those cells — with ``"linear"`` the figure-eight's optimum
    was 142 N interpolated against 113 N re-computed by IK at every path point.

    Along an axis with a single grid value the point must lie on it (within ``flat_tol`` =
    1 µm: a path fitted in a horizontal plane wanders by ~1e-8 m). A point
    outside the grid, or whose interpolation cell has a corner without a value (module doc),
    is infeasible.
    """

    def __init__(
        self,
        pmap: PayloadMap,
        index: str = "payload",
        include_at_limit: bool = False,
        interpolation: str = "corner-min",
    ):
        if index not in INDICES:
            raise ParameterError(f"'index' must be one of {INDICES}, got {index!r}")
        if interpolation not in INTERPOLATIONS:
            raise ParameterError(
                f"'interpolation' must be one of {INTERPOLATIONS}, got {interpolation!r}"
            )
        self.map = pmap
        self.index = index
        self.interpolation = interpolation
        values = pmap.index(index)
        ok = pmap.feasible(include_at_limit) & np.isfinite(values)
        self._values = np.where(ok, values, 0.0)
        self._ok = ok
        self._axes = pmap.grid.axes()

    def __call__(self, pts: ArrayLike) -> tuple[NDArray, NDArray]:
        """(values, feasible) at points of shape (..., 3); values are 0 where infeasible."""
        P = np.asarray(pts, dtype=np.float64)
        shape = P.shape[:-1]
        P = P.reshape(-1, 3)
        m = P.shape[0]
        idx, frac, inside = [], [], np.ones(m, dtype=bool)
        for k, ax in enumerate(self._axes):
            u = P[:, k]
            if ax.size == 1:
                inside &= np.abs(u - ax[0]) <= FLAT_TOL
                idx.append(np.zeros(m, dtype=np.int64))
                frac.append(np.zeros(m))
                continue
            h = (ax[-1] - ax[0]) / (ax.size - 1)
            t = (u - ax[0]) / h
            inside &= (t >= -1e-9) & (t <= ax.size - 1 + 1e-9)
            i0 = np.clip(np.floor(t).astype(np.int64), 0, ax.size - 2)
            idx.append(i0)
            frac.append(np.clip(t - i0, 0.0, 1.0))
        linear = self.interpolation == "linear"
        val = np.zeros(m) if linear else np.full(m, np.inf)
        feas = inside.copy()
        for corner in range(8):
            bits = [(corner >> k) & 1 for k in range(3)]
            w = np.ones(m)
            ii = []
            skip = False
            for k, b in enumerate(bits):
                if self._axes[k].size == 1 and b:
                    skip = True
                    break
                w = w * (frac[k] if b else 1.0 - frac[k])
                ii.append(np.minimum(idx[k] + b, self._axes[k].size - 1))
            if skip:
                continue
            v = self._values[ii[0], ii[1], ii[2]]
            ok = self._ok[ii[0], ii[1], ii[2]]
            used = w > 1e-12
            feas &= ok | ~used
            if linear:
                val += w * v
            else:
                val = np.where(used, np.minimum(val, v), val)
        return np.where(feas, val, 0.0).reshape(shape), feas.reshape(shape)


class PlacementObjective:
    """π(dx, dy, ψ) of one orientation (module doc), vectorised over placements."""

    def __init__(self, points: ArrayLike, field_: IndexField, orientation: str):
        self.points = path_points(points)
        self.centroid = self.points.mean(axis=0)
        self.field = field_
        self.orientation = orientation
        self.evaluations = 0  #: placements scored so far

    def scores(self, x: ArrayLike) -> NDArray:
        """Score per placement row: π if every point is feasible, else the penalty.

        Args:
            x: Placements, rows of (dx, dy, ψ).

        Returns:
            The scores, shape (S,).
        """
        X = np.atleast_2d(np.asarray(x, dtype=np.float64))
        self.evaluations += X.shape[0]
        v, ok = self.field(transform(self.points, self.centroid, X))
        n_bad = np.sum(~ok, axis=1)
        pi = np.min(np.where(ok, v, np.inf), axis=1)
        return np.where(n_bad == 0, pi, -PENALTY * (1.0 + n_bad / ok.shape[1]))

    def pi(self, x: ArrayLike) -> float | None:
        """π of one placement.

        Args:
            x: One placement (dx, dy, ψ).

        Returns:
            π, or None if a point is infeasible.
        """
        s = float(self.scores(np.asarray(x, dtype=np.float64).reshape(1, 3))[0])
        return s if s > -PENALTY else None


@dataclass(frozen=True)
class SearchOptions:
    """Search settings of :func:`optimise_placement` (m, rad)."""

    grid_step: float = 0.05  #: brute-force step in Δx, Δy [m]
    grid_angle: float = math.radians(15.0)  #: brute-force step in ψ [rad]
    psi_range: tuple[float, float] = (-math.pi, math.pi)
    popsize: int = 30
    maxiter: int = 300
    tol: float = 1e-8
    seed: int = 0
    polish: bool = True
    runner_ups: int = 5
    separation: float = 0.10  #: [m] Hausdorff distance between runner-up placed paths

    def __post_init__(self) -> None:
        positive("grid_step", self.grid_step)
        positive("grid_angle", self.grid_angle)
        if not self.psi_range[0] < self.psi_range[1]:
            raise ParameterError(f"'psi_range' must be (low, high), got {self.psi_range!r}")
        positive("separation", self.separation)
        for name in ("popsize", "maxiter", "runner_ups"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ParameterError(f"{name!r} must be an integer >= 1, got {v!r}")


@dataclass
class OrientationResult:
    """Search result of one orientation (π in the index's unit: N, or 1 for manipulability)."""

    orientation: str
    best: Placement | None  #: the optimiser's placement (None: no feasible placement found)
    pi: float | None  #: its π (interpolated field)
    grid_best: Placement | None
    grid_pi: float | None  #: best brute-force grid π
    grid_evaluated: int
    grid_feasible: int
    grid_near_optimal: int  #: grid placements with π ≥ 99 % of the optimiser's π
    optimiser_evaluations: int
    beats_grid: bool  #: pi ≥ grid_pi (True when neither found a feasible placement)
    bounds: list[tuple[float, float]]
    grid_landscape: NDArray = field(repr=False)  #: (nx, ny) max over ψ of grid scores
    grid_axes: tuple[NDArray, NDArray] = field(repr=False)

    def as_dict(self) -> dict[str, Any]:
        """The orientation's search result as JSON values.

        Returns:
            The best placement and π of the optimiser and of the brute-force grid, the grid's
            counts, the optimiser's evaluations, whether it beat the grid, and the bounds.
        """
        return {
            "orientation": self.orientation,
            "best": self.best.as_dict() if self.best else None,
            "pi": self.pi,
            "grid_best": self.grid_best.as_dict() if self.grid_best else None,
            "grid_pi": self.grid_pi,
            "grid_evaluated": self.grid_evaluated,
            "grid_feasible": self.grid_feasible,
            "grid_near_optimal": self.grid_near_optimal,
            "optimiser_evaluations": self.optimiser_evaluations,
            "beats_grid": self.beats_grid,
            "bounds": self.bounds,
        }


@dataclass
class PlacementResult:
    """:func:`optimise_placement` over all orientations."""

    index: str
    interpolation: str
    centroid: NDArray
    per_orientation: dict[str, OrientationResult]
    best: Placement | None
    pi_opt: float | None
    runner_ups: list[tuple[Placement, float]]  #: distinct good grid placements, best first
    options: SearchOptions

    @property
    def beats_grid(self) -> bool:
        return all(r.beats_grid for r in self.per_orientation.values())

    def as_dict(self) -> dict[str, Any]:
        """The search's result as JSON values (``placement.json``).

        Returns:
            The index and interpolation, the centroid, π_opt and the best placement over all
            orientations, the result per orientation, the runner-ups and the search options.
        """
        return {
            "index": self.index,
            "interpolation": self.interpolation,
            "centroid": self.centroid.tolist(),
            "pi_opt": self.pi_opt,
            "best": self.best.as_dict() if self.best else None,
            "beats_grid": self.beats_grid,
            "per_orientation": {k: v.as_dict() for k, v in self.per_orientation.items()},
            "runner_ups": [{**p.as_dict(), "pi": v} for p, v in self.runner_ups],
            "options": asdict(self.options),
        }
