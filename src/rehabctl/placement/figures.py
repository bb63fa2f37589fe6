"""Figures of the payload maps (cf. paper 002 Fig. 2) and of the placement search (paper 002 §II;
the paper shows no figure of it — its Fig. 3 is the design methodology's flowchart).

Colour is F_z,max [N] (or the chosen index); points without a value are drawn by their
status: light grey = unreachable by IK, white = provably out of reach, black dots = reached
only at a joint limit, red = gravity overload.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from numpy.typing import NDArray

from .maps import PayloadMap
from .optimise import PlacementResult
from .payload import Status, has_value

_UNITS = {"payload": "F_z,max [N]", "payload-eq3": "eq. (3) [N]", "manipulability": "m(q) [-]"}
_STATUS_CMAP = ListedColormap(
    ["#ffffff00", "#ffffff00", "#d9d9d9", "#ffffff", "#e34a33", "#fdbb84"]
)


def _limits(maps: Mapping[str, PayloadMap], index: str) -> tuple[float, float]:
    vals = [m.index(index)[m.feasible(True)] for m in maps.values()]
    vals = [v for v in vals if v.size]
    if not vals:
        return 0.0, 1.0
    allv = np.concatenate(vals)
    return float(np.min(allv)), float(np.percentile(allv, 99.5))


def _draw_plane(ax, m: PayloadMap, index: str, plane: str, k: int, vmin: float, vmax: float):
    """One slice: ``plane`` 'xy' at z index k, or 'xz' at y index k."""
    x, y, z = m.grid.axes()
    sl = (slice(None), slice(None), k) if plane == "xy" else (slice(None), k, slice(None))
    v, st = m.index(index)[sl], m.status[sl]
    h, w = (x, y) if plane == "xy" else (x, z)
    ext = [h[0], h[-1], w[0], w[-1]]
    ax.imshow(
        st.T,
        origin="lower",
        extent=ext,
        cmap=_STATUS_CMAP,
        vmin=0,
        vmax=5,
        aspect="equal",
        interpolation="nearest",
    )
    show = np.where(has_value(st), v, np.nan)
    im = ax.imshow(
        show.T,
        origin="lower",
        extent=ext,
        vmin=vmin,
        vmax=vmax,
        cmap="viridis",
        aspect="equal",
        interpolation="nearest",
    )
    lim = np.argwhere(st == Status.AT_LIMIT)
    if len(lim):
        ax.plot(h[lim[:, 0]], w[lim[:, 1]], "k.", ms=2)
    ax.plot([0.0], [0.0], marker="+", color="red", ms=8)  # the base axis / base origin
    return im


def figure_map_slices(
    maps: Mapping[str, PayloadMap],
    index: str = "payload",
    heights: Sequence[float] = (0.0, 0.3, 0.6),
):
    """Fig. 2-like panels: one column per orientation; rows = horizontal slices at ``heights``
    (the nearest grid layers) and a vertical x–z slice through the base (y ≈ 0).

    Args:
        maps: Orientation name → :class:`PayloadMap`, one column each.
        index: ``"payload"`` [N], ``"payload-eq3"`` [N] or ``"manipulability"``, the colour scale
            (shared by all panels).
        heights: z of the horizontal slices [m]; heights that pick the same layer give one row.

    Returns:
        The matplotlib figure.
    """
    names = list(maps)
    first = maps[names[0]]
    _, y, z = first.grid.axes()
    ks = list(dict.fromkeys(int(np.argmin(np.abs(z - h))) for h in heights))
    vmin, vmax = _limits(maps, index)
    vertical = len(z) > 1  # an x–z slice needs more than one layer
    rows = len(ks) + int(vertical)
    fig, axes = plt.subplots(
        rows,
        len(names),
        figsize=(3.6 * len(names), 3.3 * rows),
        squeeze=False,
        layout="constrained",
    )
    im = None
    jy = int(np.argmin(np.abs(y)))
    for c, name in enumerate(names):
        m = maps[name]
        for r, k in enumerate(ks):
            ax = axes[r, c]
            im = _draw_plane(ax, m, index, "xy", k, vmin, vmax)
            ax.set_title(f"{name}: z = {z[k]:.2f} m", fontsize=9)
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
        if not vertical:
            continue
        ax = axes[-1, c]
        im = _draw_plane(ax, m, index, "xz", jy, vmin, vmax)
        ax.set_title(f"{name}: x–z plane, y = {y[jy]:.2f} m", fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
    fig.colorbar(im, ax=axes, shrink=0.6, label=_UNITS.get(index, index))
    fig.suptitle(
        "Payload index maps (cf. paper 002 Fig. 2): grey = unreachable, white = beyond reach, "
        "black dots = at a joint limit; + = robot base axis",
        fontsize=10,
    )
    return fig


def figure_map_3d(maps: Mapping[str, PayloadMap], index: str = "payload", max_points: int = 6000):
    """3-D scatter of the reached points per orientation, coloured by the index, cut open at
    y = 0 (only y ≤ 0 drawn) so the inside of the reachable volume shows.

    Args:
        maps: Orientation name → :class:`PayloadMap`, one panel each.
        index: ``"payload"`` [N], ``"payload-eq3"`` [N] or ``"manipulability"``, the colour scale
            (shared by all panels).
        max_points: At most this many points per panel (a seeded random subset beyond).

    Returns:
        The matplotlib figure.
    """
    names = list(maps)
    vmin, vmax = _limits(maps, index)
    fig = plt.figure(figsize=(4.6 * len(names), 4.6), layout="constrained")
    sc = None
    for c, name in enumerate(names):
        m = maps[name]
        ax = fig.add_subplot(1, len(names), c + 1, projection="3d")
        f = m.feasible(True)
        n_reached = int(m.feasible().sum())  # the count the reports give (status OK)
        n_limit = int(f.sum()) - n_reached  # reached only with a joint at its limit
        f &= m.grid.points()[..., 1] <= 1e-9
        P = m.grid.points()[f]
        v = m.index(index)[f]
        if len(P) > max_points:
            sel = np.random.default_rng(0).choice(len(P), max_points, replace=False)
            P, v = P[sel], v[sel]
        sc = ax.scatter(P[:, 0], P[:, 1], P[:, 2], c=v, s=4, cmap="viridis", vmin=vmin, vmax=vmax)
        ax.set_title(
            f"flange {name}: {n_reached} reached points\n"
            + (f"(+{n_limit} only at a joint limit); " if n_limit else "")
            + "y ≤ 0 shown",
            fontsize=9,
        )
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.view_init(elev=22, azim=-60)
    if sc is not None:
        fig.colorbar(sc, ax=fig.axes, shrink=0.6, label=_UNITS.get(index, index))
    fig.suptitle("Payload index in the workspace, 3-D view (cf. paper 002 Fig. 2)", fontsize=10)
    return fig


def figure_placement(
    result: PlacementResult,
    maps: Mapping[str, PayloadMap],
    points: NDArray,
    index: str = "payload",
):
    """Per orientation: the map at the path's height with the optimal placement (red) and
    the runner-ups of that orientation (orange); below, the brute-force landscape
    max_ψ π(Δx, Δy) over the centroid's position.

    Args:
        result: The :class:`PlacementResult` of :func:`optimise_placement`.
        maps: The maps it was found on, by orientation name.
        points: The path as given to the optimiser [m], shape (N, 3).
        index: ``"payload"`` [N], ``"payload-eq3"`` [N] or ``"manipulability"``, the colour scale
            (shared by all panels).

    Returns:
        The matplotlib figure.
    """
    names = list(result.per_orientation)
    fig, axes = plt.subplots(
        2, len(names), figsize=(4.3 * len(names), 7.6), squeeze=False, layout="constrained"
    )
    vmin, vmax = _limits(maps, index)
    zc = float(result.centroid[2])
    for c, name in enumerate(names):
        m, r = maps[name], result.per_orientation[name]
        z = m.grid.axes()[2]
        k = int(np.argmin(np.abs(z - zc)))
        ax = axes[0, c]
        im = _draw_plane(ax, m, index, "xy", k, vmin, vmax)
        for p, _ in result.runner_ups:
            if p.orientation == name:
                P = p.apply(points, result.centroid)
                ax.plot(*np.vstack([P, P[:1]])[:, :2].T, color="orange", lw=0.8)
        if r.best is not None:
            P = r.best.apply(points, result.centroid)
            ax.plot(*np.vstack([P, P[:1]])[:, :2].T, color="red", lw=1.6)
            title = f"{name}: π = {r.pi:.4g}"
        else:
            title = f"{name}: no feasible placement"
        ax.set_title(f"{title} (z = {z[k]:.2f} m)", fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax2 = axes[1, c]
        gx, gy = r.grid_axes
        cx, cy = result.centroid[0] + gx, result.centroid[1] + gy
        if np.any(np.isfinite(r.grid_landscape)):
            im2 = ax2.imshow(
                r.grid_landscape.T,
                origin="lower",
                extent=[cx[0], cx[-1], cy[0], cy[-1]],
                cmap="magma",
                aspect="equal",
                interpolation="nearest",
            )
            fig.colorbar(im2, ax=ax2, shrink=0.8, label="max over ψ of π")
        if r.best is not None:
            ax2.plot(result.centroid[0] + r.best.dx, result.centroid[1] + r.best.dy, "c*", ms=10)
        ax2.set_title(
            f"{name}: brute-force grid ({r.grid_feasible}/{r.grid_evaluated} feasible)", fontsize=9
        )
        ax2.set_xlabel("centroid x [m]")
        ax2.set_ylabel("centroid y [m]")
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.7, label=_UNITS.get(index, index))
    fig.suptitle(
        f"Placement of the exercise (paper 002 §II, π_opt = max_j π_j); index: {index}; "
        f"π_opt = {result.pi_opt:.4g}"
        if result.pi_opt is not None
        else "no feasible placement",
        fontsize=10,
    )
    return fig
