"""The IK solver of one map task: a z-layer slab solved in serpentine order with warm starts,
improvement passes, random probes and restarts (the traversal of :mod:), and the task
plumbing that cuts a map into slabs."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..engine import per_worker
from ..errors import ParameterError
from .arm import Arm
from .ik import IKOptions, IKSolution, PoseIK
from .payload import PayloadIndex, Status

if TYPE_CHECKING:
    from .maps import WorkspaceGrid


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


@dataclass
class _LayerWork:
    """One :meth:`LayerSolver.solve` in progress: the layer being filled, the candidate kept
    at each point, the layer's grid and orientation, and the improvement passes' bookkeeping
    (``version`` counts the changes per point, ``tried`` the neighbour version a point was
    last solved from)."""

    layer: _Layer
    xs: NDArray
    ys: NDArray
    z: float
    R: NDArray
    version: NDArray
    cands: dict[tuple[int, int], _Candidate] = field(default_factory=dict)
    tried: dict[tuple[int, int, int, int], int] = field(default_factory=dict)

    def point(self, ix: int, iy: int) -> NDArray:
        """The grip position [m] of grid point (ix, iy)."""
        return np.array([self.xs[ix], self.ys[iy], self.z])

    def store(self, ix: int, iy: int, c: _Candidate) -> None:
        """Keep ``c`` at (ix, iy) and write its numbers into the layer."""
        L = self.layer
        self.cands[ix, iy] = c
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
        """Whether a pose is beyond the reach bound of :mod:`.arm` (1 mm margin).

        Args:
            p: The grip position [m].
            R: The handle orientation (3×3).

        Returns:
            True when no IK is worth trying.
        """
        a = p + R @ self._c - self._a1
        return float(np.sqrt(a @ a)) > self._reach + 1e-3

    def candidate(self, p: NDArray, R: NDArray, seed: NDArray) -> _Candidate:
        """IK from ``seed`` and the indices at the solution.

        Args:
            p: The grip position [m].
            R: The handle orientation.
            seed: The IK's start configuration [rad].

        Returns:
            The candidate: the IK solution, its status, F_z,max and the manipulability.
        """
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
        """The best candidate from ``seeds`` (``"first"``: stop at the first OK one).

        Args:
            p: The grip position [m].
            R: The handle orientation.
            seeds: Start configurations, tried in order.
            current: The point's kept candidate, to be beaten.

        Returns:
            (the best candidate, or None if none beats ``current``; the IK iterations spent).
        """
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
        from the limits.

        Args:
            p: The grip position [m].
            R: The handle orientation.
            seeds: Warm starts (the neighbours' solutions).
            home: The arm's home configuration.

        Returns:
            (the candidate, None only without seeds and home; the IK iterations spent).
        """
        c, spent = self.best_of(p, R, seeds)
        if c is None or c.rank < 2:
            c2, more = self.best_of(p, R, [home], c)
            spent += more
            c = c2 or c
        return c, spent

    def solve(self, xs: NDArray, ys: NDArray, z: float, R: NDArray, seed: int = 0) -> _Layer:
        """The layer at height ``z``: the sweep, the passes, the probes, the restarts (module doc).

        Args:
            xs: The slab's x values [m].
            ys: The y values [m].
            z: The layer's height [m].
            R: The handle orientation.
            seed: Seeds the random probes and restarts.

        Returns:
            The solved layer (status, indices, configurations per point).
        """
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
        w = _LayerWork(L, xs, ys, z, R, version=np.zeros((nx, ny), dtype=np.int64))
        self._sweep(w)
        rng = np.random.default_rng(seed)
        self._improve(w)
        # probes: random seeds at every UNREACHABLE point find regions (islands) the warm
        # starts never entered; the next improvement pass grows them
        if self._reseed(w, rng, Status.UNREACHABLE, self.probes):
            self._improve(w)
        # restarts: any solution away from the limits beats an AT_LIMIT one (UNREACHABLE
        # points had their probes already)
        self._reseed(w, rng, Status.AT_LIMIT, self.restarts)
        return L

    def _sweep(self, w: _LayerWork) -> None:
        """The first pass: a serpentine over the layer, each point warm-started from the last
        point solved (and the point before it in x on another branch), then from home."""
        L, cands = w.layer, w.cands
        nx, ny = L.status.shape
        home = np.array(self.arm.home, dtype=np.float64)
        last = home
        for ix in range(nx):
            order = range(ny) if ix % 2 == 0 else range(ny - 1, -1, -1)
            for iy in order:
                p = w.point(ix, iy)
                if self.beyond_reach(p, w.R):
                    L.status[ix, iy] = Status.BEYOND_REACH
                    continue
                seeds = [last]
                prev = cands.get((ix - 1, iy))
                if prev is not None and prev.rank >= 1 and not _same_branch(prev.sol.q, last):
                    seeds.append(prev.sol.q)
                c, spent = self.solve_point(p, w.R, seeds, home)
                L.iters[ix, iy] += spent
                if c is not None:
                    w.store(ix, iy, c)
                    if c.rank >= 0:
                        last = c.sol.q

    def _reseed(self, w: _LayerWork, rng: np.random.Generator, status: Status, count: int) -> bool:
        """``count`` random seeds (uniform in the limits) at every point of ``status``; True if
        any point improved."""
        if count == 0:
            return False
        lo, hi = np.asarray(self.arm.lower), np.asarray(self.arm.upper)
        found = False
        for ix, iy in np.argwhere(w.layer.status == status):
            seeds = [rng.uniform(lo, hi) for _ in range(count)]
            c, spent = self.best_of(w.point(ix, iy), w.R, seeds, w.cands.get((ix, iy)))
            w.layer.iters[ix, iy] += spent
            if c is not None:
                w.store(ix, iy, c)
                w.version[ix, iy] += 1
                found = True
        return found

    def _improve(self, w: _LayerWork) -> None:
        """Re-solve points from their neighbours' solutions (class doc): ``"payload"`` keeps
        any improvement, ``"first"`` only fills points without an OK solution. ``w.version``
        counts the changes per point and ``w.tried`` remembers which neighbour version a point
        was already solved from, so a repeated call only does new work."""
        L, cands, version, tried = w.layer, w.cands, w.version, w.tried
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
                    c, spent = self.best_of(w.point(ix, iy), w.R, seeds, here)
                    L.iters[ix, iy] += spent
                    if c is not None:
                        w.store(ix, iy, c)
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
    """One task: a slab of a z-layer, on this worker's :class:`LayerSolver`.

    The solver is built once per process for the same arm and options.

    Args:
        solver_args: (arm, IK options, restarts, redundancy, probes).
        xs: The slab's x values [m].
        ys: The y values [m].
        z: The height [m].
        R: The handle orientation.
        seed: The task's seed, ``[seed, layer, slab]``.

    Returns:
        The solved slab.
    """
    arm, options, restarts, redundancy, probes = solver_args
    solver = per_worker(LayerSolver, arm, options, restarts, redundancy, probes=probes)
    return solver.solve(xs, ys, z, R, seed)


def slabs_per_layer(grid: WorkspaceGrid) -> int:
    """Tasks per z-layer: enough x-slabs for ``MIN_TASKS`` tasks in all.

    A function of the grid only, so the map does not depend on the number of workers.

    Args:
        grid: The map's grid.

    Returns:
        The number of x-slabs per layer.
    """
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
