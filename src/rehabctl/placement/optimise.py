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
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import differential_evolution, minimize

from ..engine import Executor, Task
from ..errors import ParameterError
from .arm import as_arm
from .layer_solver import LayerSolver
from .maps import INDEX_FIELDS, PayloadMap
from .objective import (  # noqa: F401
    BEATS_TOL,
    FLAT_TOL,
    INDICES,
    INTERPOLATIONS,
    MAX_RUNNER_UP_CANDIDATES,
    PENALTY,
    IndexField,
    OrientationResult,
    Placement,
    PlacementObjective,
    PlacementResult,
    SearchOptions,
    path_points,
    transform,
)
from .payload import Status, has_value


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
    :func:`optimise_placement`).

    Args:
        P: The discretised path [m], shape (N, 3).
        pmap: The :class:`PayloadMap` of this orientation.
        name: The orientation's name.
        index: ``"payload"``, ``"payload-eq3"`` or ``"manipulability"``.
        include_at_limit: Let points reached only at a joint limit count as feasible.
        interpolation: ``"corner-min"`` or ``"linear"`` (:class:`IndexField`).
        o: The :class:`SearchOptions`.

    Returns:
        The :class:`OrientationResult`, the grid's candidate placements (rows of (dx [m],
        dy [m], ψ [rad])) and their scores.
    """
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

    Returns:
        The :class:`PlacementResult`: the result per orientation, the best placement and its
        π (``None`` if no orientation has a feasible one), and the runner-ups.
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
        """min of the index over the path.

        Args:
            index: ``"payload"`` (F_z,max downward [N]), ``"payload-eq3"`` [N] or
                ``"manipulability"``.
            include_at_limit: Let points reached only at a joint limit count as having a value.

        Returns:
            The minimum, or None if some point has no value.
        """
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
    reached it away from the limits.

    Args:
        robot: A :class:`rehabctl.robots.Robot` or :class:`~rehabctl.placement.arm.Arm`.
        points: The placed path [m], shape (N, 3).
        rotation: The constant grip-frame rotation, 3×3.
        pmap: A :class:`PayloadMap` whose configurations seed the IK (optional).
        redundancy: Of the solutions at a point, keep the one with the largest F_z,max
            (``"payload"``, as the maps do) or the first away from the limits (``"first"``).

    Returns:
        The :class:`PathEvaluation` (status, F_z,max [N], manipulability and q [rad] per point).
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
