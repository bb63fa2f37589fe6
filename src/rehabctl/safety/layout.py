"""The safety filter's state and parameter vectors: where each quantity lives in the flat arrays
the compiled kernels read and write, and how they are filled."""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError
from .config import SafetyConfig

DBL_MAX = 1.7976931348623157e308

BIG = 1e150  # a controller value beyond this is treated as a fault (its square still fits)

NO_SAMPLE = -1e16  # "last sample id" after a reset: differs from every valid id (|id| ≤ 2⁵³)


# ----------------------------------------------------------------------------- layouts
class Layout:
    """Named blocks of a packed vector (state or parameters)."""

    def __init__(self, blocks: list[tuple[str, int]]) -> None:
        self.blocks = blocks
        self.slices: dict[str, slice] = {}
        off = 0
        for name, size in blocks:
            self.slices[name] = slice(off, off + size)
            off += size
        self.size = off

    def unpack(self, vec: ca.SX) -> dict[str, ca.SX]:
        """The named parts of a flat vector.

        Args:
            vec: A vector of this layout's size.

        Returns:
            Each quantity's slice of ``vec`` by name.
        """
        return {name: vec[s] for name, s in self.slices.items()}

    def pack(self, parts: dict[str, ca.SX]) -> ca.SX:
        """The flat vector of named parts (the inverse of :meth:`unpack`).

        Args:
            parts: Every quantity of the layout by name.

        Returns:
            The parts concatenated in layout order.
        """
        return ca.vertcat(*[parts[name] for name, _ in self.blocks])


_SCALARS = (
    "gamma",
    "bad_w",
    "stale",
    "bad_q",
    "last_id",
    "t_run",
    "mode",
    "reason",
    "stop_count",
    "tank",
    "w_net",
    "w_pos",
)


def state_layout(n: int) -> Layout:
    """The safety filter's state vector.

    x, v, a: the last command (position, velocity, acceleration); w: last good wrench;
    γ; counters; last sample id; time since start; mode, stop reason, cycles since the stop;
    tank energy; net and positive energy the correction injected (diagnostics).

    Args:
        n: The number of coordinates.

    Returns:
        The layout.
    """
    return Layout([("x", n), ("v", n), ("a", n), ("w", n)] + [(s, 1) for s in _SCALARS])


_PVECS = (
    "lo",
    "hi",
    "lo_m",
    "hi_m",
    "V",
    "A",
    "J",
    "Jdt",
    "k",
    "r2",
    "two_r",
    "inv_1rho",
    "kb",
    "dmax",
    "range",
    "F",
    "dF",
    "b0",
    "tol_x",
    "tol_v",
)

_PSCAL = ("dt", "inv_dt", "hold", "stale", "T", "inv_T", "C", "C2", "tank_on", "E0", "Emax", "eta")


def param_layout(n: int) -> Layout:
    """The safety filter's parameter vector: the limits of a :class:`SafetyConfig`.

    Args:
        n: The number of coordinates.

    Returns:
        The layout.
    """
    return Layout([(v, n) for v in _PVECS] + [(s, 1) for s in _PSCAL])


def param_vector(cfg: SafetyConfig) -> NDArray:
    """The numeric parameter vector of ``cfg``.

    Args:
        cfg: The limits.

    Returns:
        The values in :func:`param_layout` order.
    """
    g = cfg.gains
    lo_m, hi_m = cfg.margin_bounds
    vals = {
        "lo": cfg.lower,
        "hi": cfg.upper,
        "lo_m": lo_m,
        "hi_m": hi_m,
        "V": cfg.velocity_limit,
        "A": cfg.acceleration_limit,
        "J": g.jerk_step,
        "Jdt": g.jerk_step * cfg.cycle_time,
        "k": g.velocity_gain,
        "r2": g.position_rate**2,
        "two_r": 2.0 * g.position_rate,
        "inv_1rho": 1.0 / (1.0 + g.position_rate * cfg.cycle_time),
        "kb": g.stop_rate,
        "dmax": g.position_slack,
        "range": cfg.sensor_range,
        "F": cfg.max_force,
        "dF": cfg.max_force_change,
        "b0": cfg.soft_start_damping,
        "tol_x": cfg.tracking_tolerance,
        "tol_v": cfg.velocity_tolerance,
        "dt": cfg.cycle_time,
        "inv_dt": 1.0 / cfg.cycle_time,
        "hold": cfg.hold_cycles,
        "stale": cfg.stale_cycles,
        "T": cfg.soft_start_time,
        "inv_T": 1.0 / cfg.soft_start_time if cfg.soft_start_time > 0 else 0.0,
        "C": cfg.max_correction,
        "C2": cfg.max_correction**2,
        "tank_on": 1.0 if cfg.tank_enabled else 0.0,
        "E0": cfg.tank_energy or 0.0,
        "Emax": min(cfg.tank_max, 1e300) if cfg.tank_enabled else 0.0,
        "eta": cfg.tank_refill,
    }
    lay = param_layout(cfg.n)
    return np.concatenate(
        [np.broadcast_to(np.asarray(vals[nm], float), (sz,)) for nm, sz in lay.blocks]
    )


def initial_state(cfg: SafetyConfig, theta0: ArrayLike, gamma: float = 1.0) -> NDArray:
    """The state at rest at θ₀ right after a reset (θ₀ must keep the braking margin).

    Args:
        cfg: The limits.
        theta0: θ₀.
        gamma: The constraint strength γ.

    Returns:
        The state vector (:func:`state_layout`).
    """
    n = cfg.n
    th = np.array(theta0, dtype=float)
    if th.shape != (n,) or not np.all(np.isfinite(th)):
        raise ParameterError(f"'theta0' must be {n} finite numbers, got {theta0!r}")
    lo, hi = cfg.margin_bounds
    if np.any(th < lo) or np.any(th > hi):
        raise ParameterError(
            f"'theta0' must lie within the bounds less the braking margin, i.e. in "
            f"[{lo.tolist()}, {hi.tolist()}], got {th.tolist()}"
        )
    lay = state_layout(n)
    s = np.zeros(lay.size)
    s[lay.slices["x"]] = th
    s[lay.slices["gamma"]] = gamma
    s[lay.slices["last_id"]] = NO_SAMPLE
    s[lay.slices["tank"]] = cfg.tank_energy or 0.0
    return s
