"""Exercise paths for the placement optimiser: files and the figure-eight of the reproduction.

:func:`load_path_points` reads a discretised path, points in the robot base frame [m]:

* ``.npy``: an (N, 3) float array;
* ``.csv`` / ``.txt``: N rows ``x,y,z`` (comma- or whitespace-separated; an optional first
  header line such as ``x,y,z`` and ``#`` comment lines are skipped);
* ``.json``: a :class:`rehabctl.paths.Path` file (format ``rehabctl.path``), sampled at
  ``n_points`` points evenly spaced in arc length (a closed path without repeating the start).

Tabulated points are used as given (they should be evenly spaced along the path: their mean is
taken as the centre of gravity). ``n_points`` resamples them by arc length (piecewise linear).
"""

from __future__ import annotations

import os
from pathlib import Path as _FsPath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from .optimise import path_points

DEFAULT_SAMPLES = 120


def resample(points: NDArray, n: int, closed: bool = False) -> NDArray:
    """``n`` points evenly spaced in arc length along the polyline (piecewise linear).

    Args:
        points: The polyline's vertices [m], shape (N, 3).
        n: Number of points, ≥ 2.
        closed: The polyline closes back to its start (the start is not repeated at the end).

    Returns:
        The points [m], shape (n, 3), the first one at ``points[0]``.
    """
    if not isinstance(n, int | np.integer) or n < 2:
        raise ParameterError(f"'n_points' must be an integer >= 2, got {n!r}")
    P = np.vstack([points, points[:1]]) if closed else points
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0.0:
        raise ParameterError("the path has zero length")
    t = np.linspace(0.0, s[-1], int(n) + (1 if closed else 0))[: int(n)]
    return np.column_stack([np.interp(t, s, P[:, k]) for k in range(3)])


def load_path_points(file: str | os.PathLike, n_points: int | None = None) -> NDArray:
    """The points of a path file (module doc).

    Args:
        file: A ``.npy``, ``.csv``, ``.txt`` or ``.json`` (:class:`rehabctl.paths.Path`) file.
        n_points: Resample tabulated points to this many, evenly in arc length; for ``.json``
            the number of samples (default 120). ``None`` keeps tabulated points as given.

    Returns:
        The points in the robot base frame [m], shape (N, 3).
    """
    f = _FsPath(file)
    if not f.is_file():
        raise ParameterError(f"path file {os.fspath(file)!r} does not exist")
    ext = f.suffix.lower()
    if ext == ".npy":
        pts = path_points(np.load(f, allow_pickle=False))
    elif ext in (".csv", ".txt"):
        pts = path_points(_read_table(f))
    elif ext == ".json":
        return _read_rehabctl_path(f, n_points or DEFAULT_SAMPLES)
    else:
        raise ParameterError(
            f"path file {os.fspath(file)!r}: unknown extension {ext!r} (use .npy, .csv, .txt or "
            ".json)"
        )
    return resample(pts, n_points) if n_points else pts


def _read_table(f: _FsPath) -> NDArray:
    rows = []
    for line in f.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            if rows:
                raise ParameterError(f"{os.fspath(f)!r}: cannot read row {line!r}") from None
            continue  # a header line
    if not rows:
        raise ParameterError(f"{os.fspath(f)!r} holds no points")
    return np.array(rows, dtype=np.float64)


def _read_rehabctl_path(f: _FsPath, n: int) -> NDArray:
    from ..paths import Path as ExercisePath

    path = ExercisePath.load(f)
    m = int(n) + (1 if path.closed else 0)
    _, pts = path.sample(m)
    return path_points(pts[: int(n)])


def figure_eight(
    n_points: int = DEFAULT_SAMPLES,
    *,
    width: float = 0.30,
    height: float = 0.15,
    center: tuple[float, float, float] = (0.5, 0.0, 0.3),
) -> tuple[NDArray, dict[str, Any]]:
    """The reproduction's exercise: a horizontal figure-eight (lemniscate of Gerono) sampled evenly
    in arc length, and a description of its source.

    It is a noise-free simulated demonstration (:mod:`rehabctl.paths`) fitted with the
    smoothing spline and arc-length parameterised, as a therapist's recording would be.

    Args:
        n_points: Number of points (the closed loop's start is not repeated).
        width: Extent along x [m].
        height: Extent along y [m].
        center: The crossing point in the robot base frame [m].

    Returns:
        The points [m], shape (n_points, 3), and a dict describing the curve (source, length,
        size and centre in metres).
    """
    from ..paths import figure_eight_demonstration, path_from_demonstration

    c = tuple(float(v) for v in center)
    demo = figure_eight_demonstration(
        width=width, height=height, center=c, plane="horizontal", noise=0.0, seed=0
    )
    path = path_from_demonstration(demo.positions, demo.sample_period, closed=True)
    _, pts = path.sample(int(n_points) + 1)
    info = {
        "source": "rehabctl.paths.figure_eight_demonstration (noise 0) → "
        "path_from_demonstration (closed), sampled evenly in arc length",
        "length_m": float(path.length),
    }
    return path_points(pts[: int(n_points)]), {**info, **_describe(width, height, c)}


def _describe(width: float, height: float, center: tuple[float, float, float]) -> dict[str, Any]:
    return {
        "curve": "lemniscate of Gerono (figure-eight), horizontal plane",
        "width_m": width,
        "height_m": height,
        "center_m": list(center),
    }


def save_points(points: NDArray, file: str | os.PathLike) -> None:
    """Write points as ``.npy`` or ``.csv`` (with an ``x,y,z`` header) by extension.

    Args:
        points: The points [m], shape (N, 3).
        file: Destination ending in ``.npy`` or ``.csv``.
    """
    P = path_points(points)
    f = _FsPath(file)
    if f.suffix.lower() == ".npy":
        np.save(f, P)
    elif f.suffix.lower() == ".csv":
        np.savetxt(f, P, delimiter=",", header="x,y,z", comments="")
    else:
        raise ParameterError(f"'file' must end in .npy or .csv, got {os.fspath(file)!r}")


__all__ = ["figure_eight", "load_path_points", "resample", "save_points"]
