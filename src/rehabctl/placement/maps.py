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
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._json import jsonable
from .._validate import vector
from ..engine import Executor, LocalExecutor, Task, available_cores
from ..errors import ParameterError
from .arm import as_arm
from .ik import IKOptions, PoseIK
from .layer_solver import (  # noqa: F401  (re-exported: the map's options)
    PASSES,
    PROBES,
    REDUNDANCY,
    RESTARTS,
    LayerSolver,
    _join,
    slabs_per_layer,
    solve_slab,
)
from .orientations import FlangeOrientation, orientation
from .payload import Status, has_value

MAP_FORMAT = "rehabctl.payload_map"
MAP_VERSION = 1
#: the :class:`PayloadMap` arrays a map file holds under their own names (with the grid's axes
#: ``x``, ``y``, ``z``, the orientation's name and the meta data): :meth:`PayloadMap.save`
#: writes them, :meth:`PayloadMap.load` reads them
_FILE_ARRAYS = (
    "rotation",
    "status",
    "fz_down",
    "fz_eq3",
    "manipulability",
    "binding_joint",
    "q",
    "position_error",
    "rotation_error",
    "iterations",
)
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
        """The grid whose axes are the given evenly spaced arrays.

        Args:
            x: The x values [m], evenly spaced.
            y: The y values [m].
            z: The z values [m].

        Returns:
            The grid.
        """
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
        """The grid's coordinates along each axis.

        Returns:
            (x, y, z) [m], each evenly spaced.
        """
        return tuple(np.linspace(*v) for v in (self.x, self.y, self.z))  # type: ignore[return-value]

    def points(self) -> NDArray:
        """All points of the grid.

        Returns:
            The points [m], shape (nx, ny, nz, 3).
        """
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
        """The value array of one index.

        Args:
            name: ``"payload"`` (F_z,max downward), ``"payload-eq3"`` or ``"manipulability"``.

        Returns:
            The values, indexed ``[ix, iy, iz]`` (NaN where the status says there is none).
        """
        try:
            return getattr(self, INDEX_FIELDS[name])
        except KeyError:
            raise ParameterError(
                f"'index' must be 'payload', 'payload-eq3' or 'manipulability', got {name!r}"
            ) from None

    def feasible(self, include_at_limit: bool = False) -> NDArray:
        """Points with a value: OK (and AT_LIMIT if asked).

        Args:
            include_at_limit: Count the points reached only at a joint limit too.

        Returns:
            A boolean mask, indexed ``[ix, iy, iz]``.
        """
        return has_value(self.status, include_at_limit)

    def counts(self) -> dict[str, int]:
        """Number of points per status.

        Returns:
            Counts by status name.
        """
        return {s.name.lower(): int(np.sum(self.status == s)) for s in Status}

    def summary(self) -> dict[str, Any]:
        """Counts, feasible fraction and payload statistics over the feasible points.

        Returns:
            The figures by name (e.g. ``fz_down_max_N``, ``seconds``).
        """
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
        """Write the map as a compressed NPZ (module doc).

        Args:
            file: The file to write.
        """
        meta = {**self.meta, "format": MAP_FORMAT, "version": MAP_VERSION}
        x, y, z = self.grid.axes()
        np.savez_compressed(
            file,
            x=x,
            y=y,
            z=z,
            **{name: getattr(self, name) for name in _FILE_ARRAYS},
            orientation=np.array(self.orientation),
            meta=np.array(json.dumps(jsonable(meta))),
        )

    @classmethod
    def load(cls, file: str | os.PathLike) -> PayloadMap:
        """Read a map written by :meth:`save`.

        Args:
            file: The NPZ file.

        Returns:
            The map.
        """
        with np.load(file, allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
            if meta.get("format") != MAP_FORMAT:
                raise ParameterError(f"{os.fspath(file)!r} is not a {MAP_FORMAT} file")
            return cls(
                grid=WorkspaceGrid.from_axes(f["x"], f["y"], f["z"]),
                orientation=str(f["orientation"]),
                **{name: f[name] for name in _FILE_ARRAYS},
                meta=meta,
            )

    def columns(self) -> dict[str, NDArray]:
        """One row per grid point (for Parquet): x, y, z, status, indices.

        Returns:
            Column name → flat array: ``x``, ``y``, ``z`` [m], ``status``, ``fz_down`` and
            ``fz_eq3`` [N], ``manipulability``, ``binding_joint``.
        """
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


def default_workers() -> int:
    """The number of cores this process may use.

    Returns:
        The count, from :func:`rehabctl.engine.available_cores`.
    """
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

    Returns:
        The map: configurations, indices and status per point, and the run's metadata.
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
    R = np.array(fo.rotation)
    keys, n_slabs = _map_tasks(grid, fo.name, R, seed)
    if executor is not None and workers is not None:
        raise ParameterError("pass 'workers' or 'executor', not both")
    solver_args = (arm, ik_options, restarts, redundancy, probes)
    t0 = time.perf_counter()
    ex = executor or LocalExecutor(min(nproc, len(keys)))
    nproc = min(ex.workers, len(keys))
    try:
        solved = _solve_tasks(ex, keys, solver_args, grid, progress, checkpoint)
    finally:
        if executor is None:
            ex.close()
    seconds = time.perf_counter() - t0
    parts = {(t[0], t[1]): layer for t, layer in zip(keys.values(), solved, strict=True)}
    nz = grid.shape[2]
    layers = {iz: _join([parts[iz, k] for k in range(n_slabs)]) for iz in range(nz)}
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
    return _assemble(grid, fo.name, R, [layers[i] for i in range(nz)], meta)


def _map_tasks(
    grid: WorkspaceGrid, name: str, R: NDArray, seed: int
) -> tuple[dict[str, tuple], int]:
    """The tasks of a map, keyed by name: (z-layer, slab, xs, ys, z, R, seed) each, in the
    order layer by layer, slab by slab; and the number of slabs per layer."""
    xs, ys, zs = grid.axes()
    nx, _, nz = grid.shape
    slabs = np.array_split(np.arange(nx), slabs_per_layer(grid))
    tasks = [
        (iz, k, xs[sl], ys, float(zs[iz]), R, [int(seed), iz, k])
        for iz in range(nz)
        for k, sl in enumerate(slabs)
    ]
    return {f"{name}_z{t[0]}_s{t[1]}": t for t in tasks}, len(slabs)


def _solve_tasks(
    ex: Executor,
    keys: dict[str, tuple],
    solver_args: tuple,
    grid: WorkspaceGrid,
    progress: Callable[[int, int], None] | None,
    checkpoint: str | os.PathLike | None,
) -> list:
    """The solved slabs of the tasks, in order, on executor ``ex`` (progress in points)."""
    ny = grid.shape[1]
    points = {key: len(t[2]) * ny for key, t in keys.items()}
    done = 0

    def tick(key: str) -> None:
        nonlocal done
        done += points[key]
        if progress:
            progress(done, grid.size)

    return ex.map(
        [Task(key, solve_slab, (solver_args, *t[2:])) for key, t in keys.items()],
        progress=tick,
        checkpoint=checkpoint,
    )


def _assemble(
    grid: WorkspaceGrid, name: str, R: NDArray, layers: list, meta: dict[str, Any]
) -> PayloadMap:
    """The map of the solved z-layers (bottom to top)."""

    def stack(attr: str) -> NDArray:
        return np.stack([getattr(layer, attr) for layer in layers], axis=2)

    return PayloadMap(
        grid=grid,
        orientation=name,
        rotation=R,
        status=stack("status"),
        fz_down=stack("fz_down"),
        fz_eq3=stack("fz_eq3"),
        manipulability=stack("manip"),
        binding_joint=stack("binding"),
        q=stack("q"),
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
    """The maps' false-negative rates.

    How often random multi-start IK reaches points the map calls UNREACHABLE, and finds a
    solution away from the limits for AT_LIMIT points. ``samples`` points of each kind are drawn
    at random (seeded); each gets ``seeds`` IK starts uniform within the joint limits (the map's
    IK options).

    Args:
        robot: The robot the map is of.
        pmap: The map.
        samples: Points drawn of each kind.
        seeds: IK starts per point.
        rng_seed: Seed of the draws.

    Returns:
        Per kind (``unreachable``, ``at_limit``): points sampled, recovered and the recovered
        fraction; and ``seeds_per_point``.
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
