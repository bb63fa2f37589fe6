"""The steps behind ``rehabctl placement map`` / ``optimise``: maps for a path, map folders.

* :func:`maps_for_path` — the maps an optimisation needs: for a path in a horizontal plane
  (height spread ≤ 1 mm) one grid layer exactly at its height, else a 3-D box covering its
  heights (plus one grid step above and below), x and y over ``extent``.
* :func:`save_maps` / :func:`load_maps` — a folder of ``map_<orientation>.npz`` files.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from .._validate import positive
from ..engine import Executor
from ..errors import ParameterError
from .maps import PayloadMap, WorkspaceGrid, compute_map
from .optimise import path_points

FLAT = 1e-3  #: [m] a path whose heights span less than this is planar (one map layer)


def path_grid(
    points: ArrayLike, step: float = 0.03, extent: tuple[float, float] = (-0.9, 0.9)
) -> WorkspaceGrid:
    """The grid :func:`maps_for_path` uses for ``points`` (module doc).

    Args:
        points: The path's points [m].
        step: The grid spacing [m].
        extent: The x and y range of the grid [m].

    Returns:
        The grid over the extent in x and y, its z layers spanning the path's heights (one
        layer for a flat path).
    """
    P = path_points(points)
    h = positive("step", step)
    lo, hi = float(extent[0]), float(extent[1])
    if not lo < hi:
        raise ParameterError(f"'extent' must be (low, high), got {extent!r}")
    n = round((hi - lo) / h) + 1
    z0, z1 = float(P[:, 2].min()), float(P[:, 2].max())
    if z1 - z0 <= FLAT:
        zc = float(np.mean(P[:, 2]))
        return WorkspaceGrid((lo, hi, n), (lo, hi, n), (zc, zc, 1))
    nz = int(np.ceil((z1 - z0) / h)) + 3
    return WorkspaceGrid((lo, hi, n), (lo, hi, n), (z0 - h, z0 - h + (nz - 1) * h, nz))


def maps_for_path(
    robot,
    points: ArrayLike,
    orientations: Sequence[str],
    *,
    step: float = 0.03,
    extent: tuple[float, float] = (-0.9, 0.9),
    workers: int | None = None,
    redundancy: str = "payload",
    seed: int = 0,
    progress: Callable[[str, int, int], None] | None = None,
    executor: Executor | None = None,
) -> dict[str, PayloadMap]:
    """One map per orientation on :func:`path_grid`.

    Args:
        robot: The robot.
        points: The path's points [m].
        orientations: Names of the handle orientations.
        step: The grid spacing [m].
        extent: The x and y range [m].
        workers: Local processes (instead of ``executor``).
        redundancy: ``"payload"`` or ``"first"`` (:func:`~.maps.compute_map`).
        seed: Seeds the maps' restarts.
        progress: Called as ``progress(orientation, done, total)``.
        executor: Where the maps' tasks run.

    Returns:
        The maps by orientation.
    """
    grid = path_grid(points, step, extent)
    out = {}
    for o in orientations:
        cb = (lambda d, t, o=o: progress(o, d, t)) if progress else None
        out[o] = compute_map(
            robot,
            grid,
            o,
            workers=workers,
            redundancy=redundancy,
            seed=seed,
            progress=cb,
            executor=executor,
        )
    return out


def save_maps(maps: Mapping[str, PayloadMap], folder: str | os.PathLike) -> list[Path]:
    """Write ``folder/map_<orientation>.npz`` for each map.

    Args:
        maps: The maps by orientation.
        folder: The folder (created if missing).

    Returns:
        The paths written.
    """
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, m in maps.items():
        p = d / f"map_{name}.npz"
        m.save(p)
        paths.append(p)
    return paths


def load_maps(folder: str | os.PathLike) -> dict[str, PayloadMap]:
    """The maps of a folder written by :func:`save_maps`.

    Args:
        folder: The folder.

    Returns:
        The maps, keyed by orientation.
    """
    d = Path(folder)
    files = sorted(d.glob("map_*.npz"))
    if not files:
        raise ParameterError(f"{os.fspath(folder)!r} holds no map_*.npz files")
    maps = {}
    for f in files:
        m = PayloadMap.load(f)
        maps[m.orientation] = m
    return maps


def covers(pmap: PayloadMap, points: ArrayLike) -> bool:
    """Whether the map's z range contains every point's height (1 µm tolerance).

    Args:
        pmap: The map.
        points: The path's points [m].

    Returns:
        True when the map covers the path's heights.
    """
    P = path_points(points)
    z = pmap.grid.axes()[2]
    return bool(P[:, 2].min() >= z[0] - 1e-6 and P[:, 2].max() <= z[-1] + 1e-6)
