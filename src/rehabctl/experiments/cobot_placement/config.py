"""The cobot-placement reproduction's configuration: the paths, the search grids and the robot's mount."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ... import placement as pl

NAME = "cobot-placement"


COARSE = ((-0.9, 0.9, 20), (-0.9, 0.9, 20), (-0.3, 1.2, 10))


FINE = ((-0.9, 0.9, 40), (-0.9, 0.9, 40), (-0.3, 1.2, 20))


@dataclass(frozen=True)
class PathConfig:
    width: float = 0.30  # m
    height: float = 0.15  # m
    center: tuple[float, float, float] = (0.5, 0.0, 0.3)  # m, robot base frame
    n_points: int = 120


@dataclass(frozen=True)
class PlacementConfig:
    grid: tuple = COARSE  # (x, y, z) each (low, high, count) [m]
    layer_step: float = 0.03  # m, spacing of the optimiser's map layer at the path height
    layer_box: tuple[float, float] = (-0.9, 0.9)  # m, x and y extent of that layer
    orientations: tuple[str, ...] = pl.NAMES
    path: PathConfig = field(default_factory=PathConfig)
    grid_step: float = 0.05  # m, brute-force placement grid
    grid_angle_deg: float = 15.0
    popsize: int = 30
    maxiter: int = 300
    near_base_radius: float = 0.4  # m, "near the base" for the down/up comparison
    near_base_z: tuple[float, float] = (0.0, 0.6)  # m
    audit_samples: int = 100
    audit_seeds: int = 20
    workers: int | None = None  # default: all cores
    fine: bool = False
    seed: int = 0


def default_config(seed: int | None = None, robot: bool = False, fine: bool = False):
    """Coarse maps by default (CI-friendly); ``fine=True``: 40×40×20 maps, 0.02 m layer.
    (``robot`` is accepted for the common interface; this experiment always uses the Panda.)

    Args:
        seed: Seed of the IK probes and the optimiser.
        robot: Unused (always the Panda).
        fine: 40×40×20 maps and a 0.02 m layer instead of the coarse ones.

    Returns:
        A :class:`PlacementConfig`.
    """
    cfg = PlacementConfig(seed=0 if seed is None else int(seed))
    if fine:
        cfg = replace(cfg, grid=FINE, layer_step=0.02, fine=True)
    return cfg


def n_trials(cfg: PlacementConfig) -> int:
    """Progress ticks: maps, layers, two optimisations, the exact check, the audit.

    Args:
        cfg: Its orientations.

    Returns:
        Maps, layers and the five steps after them.
    """
    return 2 * len(cfg.orientations) + 4


def _grid(cfg: PlacementConfig) -> pl.WorkspaceGrid:
    return pl.WorkspaceGrid(*cfg.grid)


def _layer_grid(cfg: PlacementConfig, z: float) -> pl.WorkspaceGrid:
    lo, hi = cfg.layer_box
    n = round((hi - lo) / cfg.layer_step) + 1
    return pl.WorkspaceGrid((lo, hi, n), (lo, hi, n), (z, z, 1))
