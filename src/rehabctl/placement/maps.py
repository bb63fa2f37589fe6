"""Workspace payload maps on a 3-D grid (paper 002 §II, Fig. 2), computed in parallel.

For every grid point x_i and one constant handle orientation R̄ (:mod:`.orientations`) the map
holds q_i = IK(x_i, R̄) and the indices at q_i: F_z,max downward (``fz_down``), eq. (3) as
printed (``fz_eq3``), the manipulability √det(JJᵀ), and a :class:`~.payload.Status` per point
saying whether the numbers exist and why not. Arrays are indexed ``[ix, iy, iz]``; a value
array holds NaN exactly where ``status`` says there is no value (unreachable, provably out of
reach, gravity overload, unbounded) — a marker with its reason beside it, never the result of a
failed computation. AT_LIMIT points keep their numbers (the configuration exists) and the flag.

Redundancy. The Panda has 7 joints for a 6-D pose task, so IK(x, R̄) is a one-parameter family
of configurations (the elbow's self-motion) and F_z,max differs along it — measured on the
horizontal-handle map, neighbouring grid points reached on different branches differ by up to
75 N, and a plain "first solution found" map gives, at the optimiser's best placement of the
figure-eight, π = 116 N interpolated against 70 N re-computed (the paper writes q = IK(p) as if
it were a function and does not say which solution it takes). The default
``redundancy="payload"`` therefore resolves the redundancy for the payload: of the solutions
found from all seeds below, the one with the largest F_z,max is kept, and improvement passes
propagate good branches between neighbours. The index is then "the largest vertical load over
the configurations found for this pose" — an upper envelope over the branches explored, not a
proven maximum over the whole self-motion. ``redundancy="first"`` keeps a plain IK's first
solution away from the limits. The manipulability stored beside it is m(q) at the same kept
configuration.

Traversal (warm starts). The map is cut into z-layers, and a layer into x-slabs when the grid
has fewer than ``MIN_TASKS`` layers (:func:`slabs_per_layer`); each is one task, solved in
serpentine order (rows along y, alternating direction, row after row along x), each point
seeded with the last solution found (the neighbouring grid point, usually) and with its
neighbour's solution in the previous row, and from the home pose if neither reaches it away
from the limits. Then up to ``PASSES`` passes re-solve every point from each neighbour's (new)
solution: ``"payload"`` keeps any improvement, ``"first"`` only fills points without a
solution, until nothing changes — so a region entered "from the wrong side" is filled from its
edge. Every point still unreachable then gets ``probes`` random seeds (uniform within the
limits, seeded per task) — this finds regions the sweep never entered (the reachable set of a
layer can be several islands) — and the passes run again to grow what was found. Finally points
still AT_LIMIT get ``restarts`` random seeds. "Unreachable" therefore means "not reached from
the neighbours' solutions, the home pose or the random probes"; :func:`audit_unreachable`
measures how often a 20-seed random multi-start reaches such a point after all (the
false-negative rate, reported with the maps). Points beyond the arm's
reach bound (:meth:`.arm.Arm.reach_bound`) are flagged without IK. Tasks are independent and
seeded identically, so the map does not depend on the number of worker processes.

Parallelism: the tasks run on a :mod:`rehabctl.engine` executor — ``workers`` local processes
by default, or any executor passed in (e.g. Ray); each worker process builds its own
:class:`LayerSolver` (MuJoCo data) once. The map is the same whatever the engine or the number
of workers (the tasks and their seeds depend on the grid only).

Files (:meth:`PayloadMap.save` / :meth:`PayloadMap.load`): one compressed NPZ with the arrays
above plus ``q`` (IK configurations), IK errors and iterations, the grid axes, the rotation and
a JSON string ``meta`` (robot, torque limits, orientation name, IK options, timings).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._json import jsonable
from .._validate import vector
from ..engine import Executor, LocalExecutor, Task, available_cores, per_worker
from ..errors import ParameterError
from .arm import Arm, as_arm
from .ik import IKOptions, IKSolution, PoseIK
from .orientations import FlangeOrientation, orientation
from .payload import PayloadIndex, Status, has_value

MAP_FORMAT = "rehabctl.payload_map"
MAP_VERSION = 1
#: random IK restarts for the points reached only at a joint limit
RESTARTS = 32
#: redundancy resolutions of the maps (see :class:`LayerSolver`)
REDUNDANCY = ("payload", "first")
#: improvement passes of the ``"payload"`` redundancy resolution
PASSES = 3
#: random IK seeds tried at each point still unreachable after the passes
PROBES = 6
#: [N] an IK solution must raise F_z,max by more than this to replace the kept one
IMPROVEMENT = 1e-6
#: [rad] seeds closer than this in every joint count as one (solving from both is wasted work;
#: measured: a 0.3 rad threshold saves 30 % of the iterations but loses 7 % of the mean
#: horizontal-handle F_z,max, since nearby seeds still lead to better points of the self-motion)
BRANCH_TOL = 0.02
#: a map is cut into at least this many tasks (z-layers, split into x-slabs if needed)
MIN_TASKS = 8
#: the value array of each index name (attributes of :class:`PayloadMap` and
#: :class:`~.optimise.PathEvaluation`)
INDEX_FIELDS = {"payload": "fz_down", "payload-eq3": "fz_eq3", "manipulability": "manipulability"}


@dataclass(frozen=True)
class WorkspaceGrid:
    """A regular grid of points: ``x``, ``y``, ``z`` are (low, high, count) [m]."""

    x: tuple[float, float, int] = (-0.9, 0.9, 40)
    y: tuple[float, float, int] = (-0.9, 0.9, 40)
    z: tuple[float, float, int] = (-0.3, 1.2, 20)

    def __post_init__(self) -> None:
        for name in ("x", "y", "z"):
            v = getattr(self, name)
            if len(v) != 3:
                raise ParameterError(f"{name!r} must be (low, high, count), got {v!r}")
            lo, hi, n = float(v[0]), float(v[1]), v[2]
            if not isinstance(n, int | np.integer) or n < 1:
                raise ParameterError(f"{name!r}: count must be an integer >= 1, got {n!r}")
            if not (np.isfinite(lo) and np.isfinite(hi)) or (n > 1 and not lo < hi):
                raise ParameterError(f"{name!r}: need finite low < high, got {v!r}")
            object.__setattr__(self, name, (lo, hi, int(n)))

    @classmethod
    def from_axes(cls, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> WorkspaceGrid:
        """The grid whose axes are the given evenly spaced arrays."""
        out = []
        for name, a in (("x", x), ("y", y), ("z", z)):
            arr = vector(name, a)
            if arr.size > 2 and not np.allclose(np.diff(arr), arr[1] - arr[0], rtol=1e-9):
                raise ParameterError(f"{name!r} must be evenly spaced")
            out.append((float(arr[0]), float(arr[-1]), int(arr.size)))
        return cls(*out)

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.x[2], self.y[2], self.z[2])

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def axes(self) -> tuple[NDArray, NDArray, NDArray]:
        return tuple(np.linspace(*v) for v in (self.x, self.y, self.z))  # type: ignore[return-value]

    def points(self) -> NDArray:
        """All points, shape (nx, ny, nz, 3)."""
        X, Y, Z = np.meshgrid(*self.axes(), indexing="ij")
        return np.stack([X, Y, Z], axis=-1)


@dataclass(eq=False)
class PayloadMap:
    """A payload map of one orientation (module doc). Arrays have the grid's shape."""

    grid: WorkspaceGrid
    orientation: str
    rotation: NDArray  #: handle frame (3×3) used for every point
    status: NDArray  #: uint8 :class:`Status` codes
    fz_down: NDArray  #: F_z,max downward load [N]
    fz_eq3: NDArray  #: eq. (3) as printed [N]
    manipulability: NDArray  #: √det(JJᵀ)
    binding_joint: NDArray  #: int8, the joint setting F_z,max (−1: none)
    q: NDArray  #: (…, n) IK configurations [rad] (NaN where not reached)
    position_error: NDArray  #: [m] final IK position error (NaN where not attempted)
    rotation_error: NDArray  #: [rad]
    iterations: NDArray  #: total IK iterations spent on the point (all seeds)
    meta: dict[str, Any] = field(default_factory=dict)

    # --------------------------------------------------------------- views
    def index(self, name: str = "payload") -> NDArray:
        """``"payload"`` (F_z,max downward), ``"payload-eq3"`` or ``"manipulability"``."""
        try:
            return getattr(self, INDEX_FIELDS[name])
        except KeyError:
            raise ParameterError(
                f"'index' must be 'payload', 'payload-eq3' or 'manipulability', got {name!r}"
            ) from None

    def feasible(self, include_at_limit: bool = False) -> NDArray:
        """Points with a value: OK (and AT_LIMIT if asked)."""
        return has_value(self.status, include_at_limit)

    def counts(self) -> dict[str, int]:
        """Number of points per status."""
        return {s.name.lower(): int(np.sum(self.status == s)) for s in Status}

    def summary(self) -> dict[str, Any]:
        """Counts, feasible fraction and payload statistics over the feasible points."""
        f = self.feasible()
        v = self.fz_down[f]
        out: dict[str, Any] = {"points": self.grid.size, **self.counts()}
        out["feasible_fraction"] = float(np.mean(f))
        if v.size:
            out.update(
                fz_down_max_N=float(v.max()),
                fz_down_median_N=float(np.median(v)),
                fz_eq3_max_N=float(self.fz_eq3[f].max()),
                eq3_below_down_fraction=float(np.mean(self.fz_eq3[f] < self.fz_down[f] - 1e-9)),
            )
        for k in ("seconds", "points_per_second", "workers"):
            if k in self.meta:
                out[k] = self.meta[k]
        return out

    # --------------------------------------------------------------- files
    def save(self, file: str | os.PathLike) -> None:
        """Write the map as a compressed NPZ (module doc)."""
        meta = {**self.meta, "format": MAP_FORMAT, "version": MAP_VERSION}
        x, y, z = self.grid.axes()
        np.savez_compressed(
            file,
            x=x,
            y=y,
            z=z,
            rotation=self.rotation,
            status=self.status,
            fz_down=self.fz_down,
            fz_eq3=self.fz_eq3,
            manipulability=self.manipulability,
            binding_joint=self.binding_joint,
            q=self.q,
            position_error=self.position_error,
            rotation_error=self.rotation_error,
            iterations=self.iterations,
            orientation=np.array(self.orientation),
            meta=np.array(json.dumps(jsonable(meta))),
        )

    @classmethod
    def load(cls, file: str | os.PathLike) -> PayloadMap:
        """Read a map written by :meth:`save`."""
        with np.load(file, allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
            if meta.get("format") != MAP_FORMAT:
                raise ParameterError(f"{os.fspath(file)!r} is not a {MAP_FORMAT} file")
            return cls(
                grid=WorkspaceGrid.from_axes(f["x"], f["y"], f["z"]),
                orientation=str(f["orientation"]),
                rotation=f["rotation"],
                status=f["status"],
                fz_down=f["fz_down"],
                fz_eq3=f["fz_eq3"],
                manipulability=f["manipulability"],
                binding_joint=f["binding_joint"],
                q=f["q"],
                position_error=f["position_error"],
                rotation_error=f["rotation_error"],
                iterations=f["iterations"],
                meta=meta,
            )

    def columns(self) -> dict[str, NDArray]:
        """One row per grid point (for Parquet): x, y, z, status, indices."""
        pts = self.grid.points().reshape(-1, 3)
        return {
            "x": pts[:, 0],
            "y": pts[:, 1],
            "z": pts[:, 2],
            "status": self.status.ravel().astype(np.int16),
            "fz_down": self.fz_down.ravel(),
            "fz_eq3": self.fz_eq3.ravel(),
            "manipulability": self.manipulability.ravel(),
            "binding_joint": self.binding_joint.ravel().astype(np.int16),
        }


# ----------------------------------------------------------------------------- one layer
@dataclass
class _Layer:
    status: NDArray
    fz_down: NDArray
    fz_eq3: NDArray
    manip: NDArray
    binding: NDArray
    q: NDArray
    pos_err: NDArray
    rot_err: NDArray
    iters: NDArray


#: rank of a candidate's status; any other status (reached without a value) ranks 0
_RANK = {Status.OK: 2, Status.AT_LIMIT: 1, Status.UNREACHABLE: -1}


@dataclass
class _Candidate:
    """An IK solution at a point and the indices there, ranked for the redundancy choice."""

    sol: IKSolution
    value: float  #: F_z,max (−inf without a value)
    status: Status
    fz_eq3: float = float("nan")
    manip: float = float("nan")
    binding: int = -1

    @property
    def rank(self) -> int:
        """2 OK, 1 AT_LIMIT, 0 reached without a value, −1 not reached."""
        return _RANK.get(self.status, 0)

    def better_than(self, other: _Candidate | None, by: str) -> bool:
        if other is None or self.rank > other.rank:
            return True
        if by == "first" or self.rank < other.rank:
            return False
        return self.value > other.value + IMPROVEMENT


class LayerSolver:
    """IK + indices over one z-layer (or x-slab of one) of a grid (module doc).

    Args:
        arm: the arm.
        ik_options: :class:`~.ik.IKOptions`.
        restarts: random seeds for points reached only at a limit.
        redundancy: ``"payload"`` — of the IK solutions found from the seeds, keep the one
            with the largest F_z,max, and run improvement passes (re-solve every point from each
            neighbour's solution, keep improvements, until none or ``passes``); ``"first"`` —
            keep the first solution away from the limits (a plain IK; the passes only fill
            points that had none).
        passes: the most improvement passes (``"payload"``).
        probes: random seeds tried at every point still unreachable after the passes.
    """

    def __init__(
        self,
        arm: Arm,
        ik_options: IKOptions | None = None,
        restarts: int = RESTARTS,
        redundancy: str = "payload",
        passes: int = PASSES,
        probes: int = PROBES,
    ) -> None:
        if not isinstance(probes, int) or probes < 0:
            raise ParameterError(f"'probes' must be an integer >= 0, got {probes!r}")
        if not isinstance(restarts, int) or restarts < 0:
            raise ParameterError(f"'restarts' must be an integer >= 0, got {restarts!r}")
        if redundancy not in REDUNDANCY:
            raise ParameterError(f"'redundancy' must be one of {REDUNDANCY}, got {redundancy!r}")
        if not isinstance(passes, int) or passes < 0:
            raise ParameterError(f"'passes' must be an integer >= 0, got {passes!r}")
        self.arm = arm
        self.restarts = restarts
        self.redundancy = redundancy
        self.passes = passes
        self.probes = probes
        self.ik = PoseIK(arm, options=ik_options)
        self.payload = PayloadIndex(arm)
        self._a1, self._reach, self._c = arm.reach_bound()

    def beyond_reach(self, p: NDArray, R: NDArray) -> bool:
        """The reach bound of :mod:`.arm` (1 mm margin)."""
        a = p + R @ self._c - self._a1
        return float(np.sqrt(a @ a)) > self._reach + 1e-3

    def candidate(self, p: NDArray, R: NDArray, seed: NDArray) -> _Candidate:
        """IK from ``seed`` and the indices at the solution."""
        sol = self.ik.solve_unchecked(p, R, seed)
        if not sol.converged:
            return _Candidate(sol, -np.inf, Status.UNREACHABLE)
        pt = self.payload.from_data(self.ik.data)
        if pt.status != Status.OK:
            return _Candidate(sol, -np.inf, pt.status, manip=pt.manipulability)
        return _Candidate(
            sol,
            pt.fz_down,
            Status.AT_LIMIT if sol.at_limit else Status.OK,
            fz_eq3=pt.fz_eq3,
            manip=pt.manipulability,
            binding=pt.binding_joint,
        )

    def best_of(
        self, p: NDArray, R: NDArray, seeds: list[NDArray], current: _Candidate | None = None
    ) -> tuple[_Candidate | None, int]:
        """The best candidate from ``seeds`` (``"first"``: stop at the first OK one), or None if
        none beats ``current``; plus the iterations spent."""
        spent = 0
        best = current
        improved = None
        for s in seeds:
            c = self.candidate(p, R, s)
            spent += c.sol.iterations
            if c.better_than(best, self.redundancy):
                best = improved = c
                if self.redundancy == "first" and c.rank == 2:
                    break
        return improved, spent

    def solve_point(
        self, p: NDArray, R: NDArray, seeds: list[NDArray], home: NDArray
    ) -> tuple[_Candidate | None, int]:
        """The best candidate from ``seeds``, then from ``home`` if none reached the point away
        from the limits (None only without seeds and home); plus the iterations spent."""
        c, spent = self.best_of(p, R, seeds)
        if c is None or c.rank < 2:
            c2, more = self.best_of(p, R, [home], c)
            spent += more
            c = c2 or c
        return c, spent

    def solve(self, xs: NDArray, ys: NDArray, z: float, R: NDArray, seed: int = 0) -> _Layer:
        """The layer at height ``z``; ``seed`` seeds the random restarts."""
        nx, ny, n = len(xs), len(ys), self.arm.n
        nan = np.nan
        L = _Layer(
            status=np.full((nx, ny), Status.UNREACHABLE, dtype=np.uint8),
            fz_down=np.full((nx, ny), nan),
            fz_eq3=np.full((nx, ny), nan),
            manip=np.full((nx, ny), nan),
            binding=np.full((nx, ny), -1, dtype=np.int8),
            q=np.full((nx, ny, n), nan),
            pos_err=np.full((nx, ny), nan),
            rot_err=np.full((nx, ny), nan),
            iters=np.zeros((nx, ny), dtype=np.int32),
        )
        cands: dict[tuple[int, int], _Candidate] = {}
        home = np.array(self.arm.home, dtype=np.float64)
        last = home
        for ix in range(nx):
            order = range(ny) if ix % 2 == 0 else range(ny - 1, -1, -1)
            for iy in order:
                p = np.array([xs[ix], ys[iy], z])
                if self.beyond_reach(p, R):
                    L.status[ix, iy] = Status.BEYOND_REACH
                    continue
                seeds = [last]
                prev = cands.get((ix - 1, iy))
                if prev is not None and prev.rank >= 1 and not _same_branch(prev.sol.q, last):
                    seeds.append(prev.sol.q)
                c, spent = self.solve_point(p, R, seeds, home)
                L.iters[ix, iy] += spent
                if c is not None:
                    self._store(L, cands, ix, iy, c)
                    if c.rank >= 0:
                        last = c.sol.q
        version = np.zeros((nx, ny), dtype=np.int64)
        tried: dict[tuple[int, int, int, int], int] = {}
        rng = np.random.default_rng(seed)
        self._improve(L, cands, xs, ys, z, R, version, tried)
        # probes: random seeds at every UNREACHABLE point find regions (islands) the warm
        # starts never entered; the next improvement pass grows them
        if self._reseed(L, cands, xs, ys, z, R, rng, Status.UNREACHABLE, self.probes, version):
            self._improve(L, cands, xs, ys, z, R, version, tried)
        # restarts: any solution away from the limits beats an AT_LIMIT one (UNREACHABLE
        # points had their probes already)
        self._reseed(L, cands, xs, ys, z, R, rng, Status.AT_LIMIT, self.restarts, version)
        return L

    def _reseed(
        self,
        L: _Layer,
        cands: dict[tuple[int, int], _Candidate],
        xs: NDArray,
        ys: NDArray,
        z: float,
        R: NDArray,
        rng: np.random.Generator,
        status: Status,
        count: int,
        version: NDArray,
    ) -> bool:
        """``count`` random seeds (uniform in the limits) at every point of ``status``; True if
        any point improved."""
        if count == 0:
            return False
        lo, hi = np.asarray(self.arm.lower), np.asarray(self.arm.upper)
        found = False
        for ix, iy in np.argwhere(L.status == status):
            p = np.array([xs[ix], ys[iy], z])
            seeds = [rng.uniform(lo, hi) for _ in range(count)]
            c, spent = self.best_of(p, R, seeds, cands.get((ix, iy)))
            L.iters[ix, iy] += spent
            if c is not None:
                self._store(L, cands, ix, iy, c)
                version[ix, iy] += 1
                found = True
        return found

    def _store(
        self, L: _Layer, cands: dict[tuple[int, int], _Candidate], ix: int, iy: int, c: _Candidate
    ) -> None:
        cands[ix, iy] = c
        L.pos_err[ix, iy] = c.sol.position_error
        L.rot_err[ix, iy] = c.sol.rotation_error
        L.status[ix, iy] = c.status
        if c.rank < 0:
            return
        L.q[ix, iy] = c.sol.q
        L.manip[ix, iy] = c.manip
        if c.rank >= 1:
            L.fz_down[ix, iy] = c.value
            L.fz_eq3[ix, iy] = c.fz_eq3
            L.binding[ix, iy] = c.binding

    def _improve(
        self,
        L: _Layer,
        cands: dict[tuple[int, int], _Candidate],
        xs: NDArray,
        ys: NDArray,
        z: float,
        R: NDArray,
        version: NDArray,
        tried: dict[tuple[int, int, int, int], int],
    ) -> None:
        """Re-solve points from their neighbours' solutions (class doc): ``"payload"`` keeps
        any improvement, ``"first"`` only fills points without an OK solution. ``version``
        counts the changes per point and ``tried`` remembers which neighbour version a point
        was already solved from, so a repeated call only does new work."""
        nx, ny = L.status.shape
        limit = self.passes if self.redundancy == "payload" else 10**9
        for _ in range(max(limit, 1)):
            changed = False
            for ix in range(nx):
                for iy in range(ny):
                    here = cands.get((ix, iy))
                    if here is None:  # beyond reach
                        continue
                    if self.redundancy == "first" and here.rank == 2:
                        continue
                    seeds = []
                    for jx, jy in _neighbours(ix, iy, nx, ny):
                        nb = cands.get((jx, jy))
                        if nb is None or nb.rank < 1:
                            continue
                        key = (ix, iy, jx, jy)
                        if tried.get(key) == version[jx, jy]:
                            continue
                        tried[key] = int(version[jx, jy])
                        if here.rank >= 0 and _same_branch(nb.sol.q, here.sol.q):
                            continue  # a duplicate of the solution already kept
                        seeds.append(nb.sol.q)
                    if not seeds:
                        continue
                    p = np.array([xs[ix], ys[iy], z])
                    c, spent = self.best_of(p, R, seeds, here)
                    L.iters[ix, iy] += spent
                    if c is not None:
                        self._store(L, cands, ix, iy, c)
                        version[ix, iy] += 1
                        changed = True
            if not changed:
                break


def _same_branch(a: NDArray, b: NDArray) -> bool:
    """Two configurations closer than ``BRANCH_TOL`` in every joint (duplicate seeds)."""
    return bool(np.max(np.abs(a - b)) < BRANCH_TOL)


def _neighbours(ix: int, iy: int, nx: int, ny: int) -> Iterator[tuple[int, int]]:
    for dx, dy in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        jx, jy = ix + dx, iy + dy
        if 0 <= jx < nx and 0 <= jy < ny:
            yield jx, jy


# ----------------------------------------------------------------------------- workers
def solve_slab(
    solver_args: tuple, xs: NDArray, ys: NDArray, z: float, R: NDArray, seed: list[int]
) -> _Layer:
    """One task: a slab of a z-layer, on this worker's :class:`LayerSolver` (built once per
    process for the same arm and options)."""
    arm, options, restarts, redundancy, probes = solver_args
    solver = per_worker(LayerSolver, arm, options, restarts, redundancy, probes=probes)
    return solver.solve(xs, ys, z, R, seed)


def slabs_per_layer(grid: WorkspaceGrid) -> int:
    """Tasks per z-layer: enough x-slabs for ``MIN_TASKS`` tasks in all (a function of the
    grid only, so the map does not depend on the number of workers)."""
    nx, _, nz = grid.shape
    return int(min(nx, max(1, -(-MIN_TASKS // nz))))


def _join(parts: list[_Layer]) -> _Layer:
    """x-slabs of one layer, in order, joined along x."""
    if len(parts) == 1:
        return parts[0]
    return _Layer(
        **{
            f: np.concatenate([getattr(p, f) for p in parts], axis=0)
            for f in _Layer.__dataclass_fields__
        }
    )


def default_workers() -> int:
    """The number of cores this process may use."""
    return available_cores()


def compute_map(
    robot,
    grid: WorkspaceGrid | None = None,
    orient: str | ArrayLike | FlangeOrientation = "down",
    *,
    workers: int | None = None,
    ik_options: IKOptions | None = None,
    restarts: int = RESTARTS,
    redundancy: str = "payload",
    probes: int = PROBES,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
) -> PayloadMap:
    """The payload map of ``robot`` on ``grid`` for one handle orientation (module doc).

    Args:
        robot: a :class:`rehabctl.robots.Robot` or :class:`~.arm.Arm` (force site: its grip).
        grid: the points (default :class:`WorkspaceGrid`: 40×40×20 over the Panda's reach).
        orient: ``"down"``, ``"horizontal"``, ``"up"``, a 3×3 rotation or a FlangeOrientation.
        workers: local processes (default: all available cores; 1 = in this process).
        ik_options: IK tolerances (default :class:`~.ik.IKOptions`).
        restarts: random IK seeds per point reached only at a limit (after the sweep and the
            passes).
        redundancy: ``"payload"`` (default) or ``"first"``, see :class:`LayerSolver`.
        probes: random seeds per point still unreachable after the passes.
        seed: seeds the restarts (task (layer k, slab s) uses ``[seed, k, s]``).
        progress: called as ``progress(points_done, points_total)`` after each task.
        executor: where the tasks run (:mod:`rehabctl.engine`; instead of ``workers``).
        checkpoint: a folder for finished tasks (an interrupted map resumes from it).
    """
    arm = as_arm(robot)
    grid = grid or WorkspaceGrid()
    if not isinstance(grid, WorkspaceGrid):
        raise ParameterError(f"'grid' must be a WorkspaceGrid, got {type(grid).__name__}")
    fo = orient if isinstance(orient, FlangeOrientation) else orientation(arm, orient)
    if redundancy not in REDUNDANCY:
        raise ParameterError(f"'redundancy' must be one of {REDUNDANCY}, got {redundancy!r}")
    nproc = default_workers() if workers is None else int(workers)
    if nproc < 1:
        raise ParameterError(f"'workers' must be >= 1, got {workers!r}")
    xs, ys, zs = grid.axes()
    R = np.array(fo.rotation)
    nx, ny, nz = grid.shape
    slabs = np.array_split(np.arange(nx), slabs_per_layer(grid))
    tasks = [
        (iz, k, xs[sl], ys, float(zs[iz]), R, [int(seed), iz, k])
        for iz in range(nz)
        for k, sl in enumerate(slabs)
    ]
    if executor is not None and workers is not None:
        raise ParameterError("pass 'workers' or 'executor', not both")
    solver_args = (arm, ik_options, restarts, redundancy, probes)
    keys = {f"{fo.name}_z{t[0]}_s{t[1]}": t for t in tasks}
    points = {key: len(t[2]) * ny for key, t in keys.items()}
    done = 0

    def tick(key: str) -> None:
        nonlocal done
        done += points[key]
        if progress:
            progress(done, grid.size)

    t0 = time.perf_counter()
    ex = executor or LocalExecutor(min(nproc, len(tasks)))
    nproc = min(ex.workers, len(tasks))
    try:
        solved = ex.map(
            [Task(key, solve_slab, (solver_args, *t[2:])) for key, t in keys.items()],
            progress=tick,
            checkpoint=checkpoint,
        )
    finally:
        if executor is None:
            ex.close()
    parts = {(t[0], t[1]): layer for t, layer in zip(keys.values(), solved, strict=True)}
    seconds = time.perf_counter() - t0
    layers = {iz: _join([parts[iz, k] for k in range(len(slabs))]) for iz in range(nz)}

    def stack(attr: str) -> NDArray:
        return np.stack([getattr(layers[i], attr) for i in range(nz)], axis=2)

    q = stack("q")
    meta = {
        "robot": arm.name,
        "site": arm.site,
        "torque_limits": np.asarray(arm.torque_limits).tolist(),
        "joint_lower": np.asarray(arm.lower).tolist(),
        "joint_upper": np.asarray(arm.upper).tolist(),
        "ik_options": asdict(ik_options or IKOptions()),
        "restarts": restarts,
        "redundancy": redundancy,
        "probes": probes,
        "passes": PASSES,
        "seed": int(seed),
        "seconds": seconds,
        "points_per_second": grid.size / seconds,
        "workers": nproc,
        "grid": asdict(grid),
    }
    return PayloadMap(
        grid=grid,
        orientation=fo.name,
        rotation=R,
        status=stack("status"),
        fz_down=stack("fz_down"),
        fz_eq3=stack("fz_eq3"),
        manipulability=stack("manip"),
        binding_joint=stack("binding"),
        q=q,
        position_error=stack("pos_err"),
        rotation_error=stack("rot_err"),
        iterations=stack("iters"),
        meta=meta,
    )


def audit_unreachable(
    robot,
    pmap: PayloadMap,
    *,
    samples: int = 40,
    seeds: int = 20,
    rng_seed: int = 0,
) -> dict[str, Any]:
    """How often random multi-start IK reaches points the map calls UNREACHABLE, and finds a
    solution away from the limits for AT_LIMIT points (the maps' false-negative rates).

    ``samples`` points of each kind are drawn at random (seeded); each gets ``seeds`` IK starts
    uniform within the joint limits (the map's IK options).
    """
    arm = as_arm(robot)
    ik = PoseIK(
        arm, options=IKOptions(**pmap.meta["ik_options"]) if "ik_options" in pmap.meta else None
    )
    rng = np.random.default_rng(rng_seed)
    pts = pmap.grid.points()
    lo, hi = np.asarray(arm.lower), np.asarray(arm.upper)
    out: dict[str, Any] = {"seeds_per_point": seeds}
    for name, st in (("unreachable", Status.UNREACHABLE), ("at_limit", Status.AT_LIMIT)):
        idx = np.argwhere(pmap.status == st)
        pick = (
            idx[rng.choice(len(idx), size=min(samples, len(idx)), replace=False)]
            if len(idx)
            else idx
        )
        hits = 0
        for i, j, k in pick:
            for _ in range(seeds):
                sol = ik.solve_unchecked(pts[i, j, k], pmap.rotation, rng.uniform(lo, hi))
                if sol.converged and not sol.at_limit:
                    hits += 1
                    break
        out[f"{name}_sampled"] = len(pick)
        out[f"{name}_recovered"] = hits
        out[f"{name}_recovered_fraction"] = hits / len(pick) if len(pick) else 0.0
    return out
