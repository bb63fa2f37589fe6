"""Optimal placement of an exercise path in the workspace (paper 002 §II, π_opt = max_j π_j).

An exercise is a discretised path φ_k, k = 1…N (points in the robot base frame, evenly spaced
along the path, so their mean c is the path's centre of gravity). A placement j = (Δx, Δy, ψ, o)
moves it rigidly — turned by ψ about the vertical through c, shifted by (Δx, Δy), height kept —

    φ_k(j) = c + R_z(ψ)(φ_k − c) + (Δx, Δy, 0),

and the handle is held at the constant orientation o (down / horizontal / up). It is ranked by
the smallest index along the path, π_j = min_k P(φ_k(j)), and the best placement is
π_opt = max_j π_j (the paper's eq. after Fig. 2). P is the payload index F_z,max (default), eq.
(3) as printed, or the manipulability √det(JJᵀ) of the authors' earlier work.

How P is evaluated. From a :class:`~.maps.PayloadMap` of the orientation, from the corners of
the grid cell each point lies in (:class:`IndexField`: the smallest corner value by default, a
conservative estimate; multilinear interpolation on request): a point has a value only if every
corner with a non-zero weight has one (status OK, or AT_LIMIT if asked), otherwise the point is
infeasible — an estimate never bridges an unreachable corner. A placement with an infeasible
point has no π; for the optimiser it scores −P_pen·(1 + fraction of infeasible points), so the
search is still pulled towards feasibility. The final answer is re-evaluated without
interpolation (:func:`evaluate_path`: IK at every path point, warm-started along the path) and
both numbers are reported.

Search (:func:`optimise_placement`), per orientation:

* a brute-force grid over (Δx, Δy, ψ) (steps ``grid_step`` m and ``grid_angle`` rad), which also
  gives the runner-ups (the best placements whose placed paths are at least ``separation``
  apart);
* SciPy's ``differential_evolution`` (seeded, Latin-hypercube start, vectorised evaluation)
  over the continuous box, then a Nelder–Mead polish from its best point;
* the check: the optimiser's π must be ≥ every brute-force grid value (to ``BEATS_TOL``
  relative; it is reported, not forced: the grid does not seed the optimiser).

Each orientation's search is one task (:func:`search_orientation`), run on a
:mod:`rehabctl.engine` executor if one is given (the searches are seeded, so the result does
not depend on where they run).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import differential_evolution, minimize

from .._validate import positive
from ..engine import Executor, Task
from ..errors import ParameterError
from .arm import as_arm
from .maps import INDEX_FIELDS, LayerSolver, PayloadMap
from .payload import Status, has_value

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
    """``points`` checked as a finite (N, 3) array with N ≥ 2 [m]."""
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
        """φ_k(j) of the module doc, shape (N, 3)."""
        return transform(points, centroid, np.array([[self.dx, self.dy, self.psi]]))[0]

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["psi_deg"] = math.degrees(self.psi)
        return d


def transform(points: NDArray, centroid: NDArray, x: NDArray) -> NDArray:
    """Placed paths for placements ``x`` = rows of (dx, dy, ψ): shape (S, N, 3)."""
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
        """Score per placement row (dx, dy, ψ): π if every point is feasible, else the
        penalty. Shape (S,)."""
        X = np.atleast_2d(np.asarray(x, dtype=np.float64))
        self.evaluations += X.shape[0]
        v, ok = self.field(transform(self.points, self.centroid, X))
        n_bad = np.sum(~ok, axis=1)
        pi = np.min(np.where(ok, v, np.inf), axis=1)
        return np.where(n_bad == 0, pi, -PENALTY * (1.0 + n_bad / ok.shape[1]))

    def pi(self, x: ArrayLike) -> float | None:
        """π of one placement, or None if a point is infeasible."""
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


def _bounds(obj: PlacementObjective, pmap: PayloadMap) -> list[tuple[float, float]]:
    """Shifts that keep the centroid inside the map's x–y box."""
    x, y, _ = pmap.grid.axes()
    c = obj.centroid
    return [(x[0] - c[0], x[-1] - c[0]), (y[0] - c[1], y[-1] - c[1])]


def _axis(lo: float, hi: float, step: float) -> NDArray:
    n = max(1, math.floor((hi - lo) / step + 1e-9) + 1)
    return lo + step * np.arange(n)


def _search(obj: PlacementObjective, pmap: PayloadMap, o: SearchOptions) -> tuple:
    (xl, xh), (yl, yh) = _bounds(obj, pmap)
    gx, gy = _axis(xl, xh, o.grid_step), _axis(yl, yh, o.grid_step)
    gpsi = _axis(o.psi_range[0], o.psi_range[1] - 1e-12, o.grid_angle)
    X, Y, S = np.meshgrid(gx, gy, gpsi, indexing="ij")
    cand = np.column_stack([X.ravel(), Y.ravel(), S.ravel()])
    scores = np.concatenate(
        [obj.scores(c) for c in np.array_split(cand, max(1, len(cand) // 2000))]
    )
    land = scores.reshape(X.shape).max(axis=2)
    bounds = [(xl, xh), (yl, yh), tuple(o.psi_range)]
    return cand, scores, land, (gx, gy), bounds


def _optimise(obj: PlacementObjective, bounds, o: SearchOptions) -> tuple[NDArray, float, int]:
    before = obj.evaluations

    def neg(x: NDArray) -> NDArray:  # vectorised: x has shape (3, S)
        return -obj.scores(np.asarray(x).T)

    res = differential_evolution(
        neg,
        bounds,
        popsize=o.popsize,
        maxiter=o.maxiter,
        tol=o.tol,
        rng=np.random.default_rng(o.seed),
        polish=False,
        init="latinhypercube",
        vectorized=True,
        updating="deferred",
    )
    x, f = np.asarray(res.x), float(res.fun)
    if o.polish and -f > -PENALTY:
        lo = np.array([b[0] for b in bounds])
        hi = np.array([b[1] for b in bounds])

        def neg1(v: NDArray) -> float:
            return float(-obj.scores(np.clip(v, lo, hi).reshape(1, 3))[0])

        pol = minimize(
            neg1,
            x,
            method="Nelder-Mead",
            options={"xatol": 1e-6, "fatol": 1e-9, "initial_simplex": _simplex(x, lo, hi)},
        )
        if pol.fun < f:
            x, f = np.clip(pol.x, lo, hi), float(pol.fun)
    return x, -f, obj.evaluations - before


def _simplex(x: NDArray, lo: NDArray, hi: NDArray) -> NDArray:
    step = np.array([0.01, 0.01, math.radians(2.0)])
    pts = [x]
    for k in range(3):
        v = x.copy()
        v[k] = v[k] + step[k] if v[k] + step[k] <= hi[k] else v[k] - step[k]
        pts.append(v)
    return np.array(pts)


def _runner_ups(
    cands: Sequence[tuple[NDArray, NDArray, str]],
    points: NDArray,
    centroid: NDArray,
    o: SearchOptions,
) -> list[tuple[Placement, float]]:
    """Best distinct grid placements over all orientations, best first (greedy): a placement
    is kept if, for its orientation, its placed path is at least ``separation`` away
    (Hausdorff distance between the point sets, so a path's symmetries — the figure-eight is
    the same curve turned by 180° — do not count as different placements) from every kept one.
    """
    rows = []
    for cand, scores, name in cands:
        good = np.flatnonzero(scores > -PENALTY)
        for k in good[np.argsort(-scores[good], kind="stable")][:MAX_RUNNER_UP_CANDIDATES]:
            rows.append((float(scores[k]), name, cand[k]))
    rows.sort(key=lambda r: -r[0])
    kept: list[tuple[Placement, float, NDArray]] = []
    for s, name, x in rows:
        P = transform(points, centroid, x.reshape(1, 3))[0]
        if all(p.orientation != name or _hausdorff(P, Q) >= o.separation for p, _, Q in kept):
            kept.append((Placement(float(x[0]), float(x[1]), float(x[2]), name), s, P))
        if len(kept) >= o.runner_ups:
            break
    return [(p, s) for p, s, _ in kept]


def _hausdorff(P: NDArray, Q: NDArray) -> float:
    d = np.sqrt(np.sum((P[:, None, :] - Q[None, :, :]) ** 2, axis=2))
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def search_orientation(
    P: NDArray,
    pmap: PayloadMap,
    name: str,
    index: str,
    include_at_limit: bool,
    interpolation: str,
    o: SearchOptions,
) -> tuple[OrientationResult, NDArray, NDArray]:
    """The brute-force grid and the optimiser for one orientation (one task of
    :func:`optimise_placement`); returns the result and the grid's candidates and scores."""
    obj = PlacementObjective(P, IndexField(pmap, index, include_at_limit, interpolation), name)
    cand, scores, land, gaxes, bounds = _search(obj, pmap, o)
    k = int(np.argmax(scores))
    g_ok = scores[k] > -PENALTY
    gbest = Placement(*map(float, cand[k]), name) if g_ok else None
    x, f, nfev = _optimise(obj, bounds, o)
    ok = f > -PENALTY
    best = Placement(float(x[0]), float(x[1]), float(x[2]), name) if ok else None
    pi = f if ok else None
    gpi = float(scores[k]) if g_ok else None
    beats = (gpi is None) or (pi is not None and pi >= gpi - BEATS_TOL * max(1.0, abs(gpi)))
    result = OrientationResult(
        orientation=name,
        best=best,
        pi=pi,
        grid_best=gbest,
        grid_pi=gpi,
        grid_evaluated=len(scores),
        grid_feasible=int(np.sum(scores > -PENALTY)),
        grid_near_optimal=int(np.sum(scores >= 0.99 * pi)) if pi is not None and pi > 0 else 0,
        optimiser_evaluations=nfev,
        beats_grid=beats,
        bounds=[tuple(map(float, b)) for b in bounds],
        grid_landscape=np.where(land > -PENALTY, land, np.nan),
        grid_axes=gaxes,
    )
    return result, cand, scores


def optimise_placement(
    points: ArrayLike,
    maps: Mapping[str, PayloadMap],
    *,
    index: str = "payload",
    include_at_limit: bool = False,
    interpolation: str = "corner-min",
    options: SearchOptions | None = None,
    executor: Executor | None = None,
) -> PlacementResult:
    """Best placement of a path over the orientations of ``maps`` (module doc).

    Args:
        points: the discretised path (N, 3) [m], evenly spaced along it.
        maps: one :class:`PayloadMap` per orientation name, covering the path's heights.
        index: ``"payload"`` (F_z,max downward), ``"payload-eq3"`` or ``"manipulability"``.
        include_at_limit: let points reached only at a joint limit count as feasible.
        interpolation: ``"corner-min"`` (conservative, default) or ``"linear"``, see
            :class:`IndexField`.
        options: :class:`SearchOptions`.
        executor: runs the orientations' searches as tasks (:mod:`rehabctl.engine`; default:
            one after the other in this process).
    """
    P = path_points(points)
    if not maps:
        raise ParameterError("'maps' must hold at least one PayloadMap")
    o = options or SearchOptions()
    IndexField(next(iter(maps.values())), index, include_at_limit, interpolation)  # checks
    tasks = [
        Task(
            f"{index}_{name}",
            search_orientation,
            (P, pmap, name, index, include_at_limit, interpolation, o),
        )
        for name, pmap in maps.items()
    ]
    found = executor.map(tasks) if executor is not None else [t.run() for t in tasks]
    per: dict[str, OrientationResult] = {r.orientation: r for r, _, _ in found}
    cands = [(cand, scores, r.orientation) for r, cand, scores in found]
    feasible = [r for r in per.values() if r.pi is not None]
    top = max(feasible, key=lambda r: r.pi) if feasible else None
    return PlacementResult(
        index=index,
        interpolation=interpolation,
        centroid=P.mean(axis=0),
        per_orientation=per,
        best=top.best if top else None,
        pi_opt=top.pi if top else None,
        runner_ups=_runner_ups(cands, P, P.mean(axis=0), o),
        options=o,
    )


# ----------------------------------------------------------------------------- exact check
@dataclass
class PathEvaluation:
    """The indices along a placed path from IK at every point (no interpolation)."""

    points: NDArray  #: (N, 3) placed points [m]
    status: NDArray  #: (N,) :class:`Status` codes
    fz_down: NDArray  #: (N,) [N] (NaN where no value)
    fz_eq3: NDArray
    manipulability: NDArray
    q: NDArray  #: (N, n)

    def pi(self, index: str = "payload", include_at_limit: bool = False) -> float | None:
        """min over the path, or None if some point has no value."""
        if not np.all(has_value(self.status, include_at_limit)):
            return None
        return float(np.min(getattr(self, INDEX_FIELDS.get(index, "manipulability"))))


def evaluate_path(
    robot,
    points: ArrayLike,
    rotation: ArrayLike,
    *,
    pmap: PayloadMap | None = None,
    redundancy: str = "payload",
) -> PathEvaluation:
    """IK and the indices at every point of a path, without interpolation.

    Each point is solved from the map's configurations at the corners of its grid cell (if
    ``pmap`` is given: the redundancy branches the map used there) and from the previous
    point's solution (a warm start along the path), then from the home pose if none of those
    reached it away from the limits. Of these solutions the one with the largest F_z,max is
    kept (``redundancy="payload"``, as the maps do) or the first away from the limits
    (``"first"``).
    """
    arm = as_arm(robot)
    P = path_points(points)
    R = np.asarray(rotation, dtype=np.float64)
    solver = LayerSolver(arm, redundancy=redundancy)
    n = len(P)
    out = PathEvaluation(
        points=P,
        status=np.full(n, Status.UNREACHABLE, dtype=np.uint8),
        fz_down=np.full(n, np.nan),
        fz_eq3=np.full(n, np.nan),
        manipulability=np.full(n, np.nan),
        q=np.full((n, arm.n), np.nan),
    )
    home = np.array(arm.home, dtype=np.float64)
    corners = _corner_q(pmap, P) if pmap is not None else [[] for _ in range(n)]
    last: NDArray | None = None
    for k in range(n):
        seeds = corners[k] + ([last] if last is not None else [])
        c, _ = solver.solve_point(P[k], R, seeds, home)
        if c is None or c.rank < 0:
            continue
        out.status[k] = c.status
        out.q[k] = c.sol.q
        out.manipulability[k] = c.manip
        if c.rank >= 1:
            out.fz_down[k], out.fz_eq3[k] = c.value, c.fz_eq3
        last = c.sol.q
    return out


def _corner_q(pmap: PayloadMap, P: NDArray) -> list[list[NDArray]]:
    """Per point, the map's configurations at the reached corners of its grid cell (or at the
    nearest reached grid point if no corner was reached)."""
    axes = pmap.grid.axes()
    reached = pmap.feasible(include_at_limit=True)
    pts = pmap.grid.points()[reached]
    qs = pmap.q[reached]
    out: list[list[NDArray]] = []
    for p in P:
        lists = []
        for k, ax in enumerate(axes):
            if ax.size == 1:
                lists.append([0])
                continue
            i = int(np.clip(np.searchsorted(ax, p[k]) - 1, 0, ax.size - 2))
            lists.append([i, i + 1])
        found = [
            pmap.q[i, j, m].copy()
            for i in lists[0]
            for j in lists[1]
            for m in lists[2]
            if reached[i, j, m]
        ]
        if not found and len(pts):
            found = [qs[int(np.argmin(np.sum((pts - p) ** 2, axis=1)))].copy()]
        out.append(found)
    return out
