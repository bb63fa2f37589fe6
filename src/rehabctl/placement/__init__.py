"""Workspace payload maps and exercise placement (paper 002 §II, eq. 3, Fig. 2).

* :func:`vertical_force_bound`, :class:`PayloadIndex` — F_z,max at a configuration (eq. 3,
  derived in :mod:`.payload`: the downward-load bound and eq. (3) as printed) and the
  manipulability √det(JJᵀ), from the MuJoCo model's gravity torques and Jacobian and the URDF
  torque limits.
* :class:`PoseIK` — IK of the handle pose with joint limits (Levenberg–Marquardt on MuJoCo's
  Jacobians, active-set clamping, eq. (32) joint-limit avoidance in the null space); why not
  ``mink`` and how it is validated against it (:class:`MinkIK`): :mod:`.ik`.
* :func:`orientation` — the flange orientations of Fig. 2 (down, horizontal, up).
* :func:`compute_map` → :class:`PayloadMap` — a 3-D grid map for one orientation, computed in
  parallel with warm-started IK, every point with a :class:`Status` (never a made-up number),
  saved as NPZ.
* :func:`optimise_placement` → :class:`PlacementResult` — the best translation (x, y), rotation
  about the centroid and orientation of an exercise path (max of π = min_k P_z(φ_k)),
  differential evolution checked against a brute-force grid; :func:`evaluate_path` re-computes
  π without interpolation.
* :func:`load_path_points`, :func:`figure_eight` — exercise paths from files (.npy, .csv,
  ``rehabctl.path`` JSON) and the reproduction's figure-eight.

Example::

    from rehabctl.robots import panda
    from rehabctl import placement as pl
    robot = panda()
    grid = pl.WorkspaceGrid(x=(-0.9, 0.9, 61), y=(-0.9, 0.9, 61), z=(0.3, 0.3, 1))
    maps = {o: pl.compute_map(robot, grid, o) for o in pl.NAMES}
    points, _ = pl.figure_eight()
    result = pl.optimise_placement(points, maps)
    print(result.pi_opt, result.best)
"""

from .arm import Arm, as_arm
from .ik import IKOptions, IKSolution, MinkIK, PoseIK, rotation_log
from .layer_solver import LayerSolver
from .maps import (
    PayloadMap,
    WorkspaceGrid,
    audit_unreachable,
    compute_map,
    default_workers,
)
from .optimise import (
    INDICES,
    IndexField,
    PathEvaluation,
    Placement,
    PlacementObjective,
    PlacementResult,
    SearchOptions,
    evaluate_path,
    optimise_placement,
    path_points,
)
from .orientations import NAMES, FlangeOrientation, orientation, orientations
from .pathfile import figure_eight, load_path_points, resample, save_points
from .payload import (
    PayloadIndex,
    PayloadPoint,
    Status,
    VerticalForceBound,
    manipulability,
    vertical_force_bound,
)

__all__ = [
    "INDICES",
    "NAMES",
    "Arm",
    "FlangeOrientation",
    "IKOptions",
    "IKSolution",
    "IndexField",
    "LayerSolver",
    "MinkIK",
    "PathEvaluation",
    "PayloadIndex",
    "PayloadMap",
    "PayloadPoint",
    "Placement",
    "PlacementObjective",
    "PlacementResult",
    "PoseIK",
    "SearchOptions",
    "Status",
    "VerticalForceBound",
    "WorkspaceGrid",
    "as_arm",
    "audit_unreachable",
    "compute_map",
    "default_workers",
    "evaluate_path",
    "figure_eight",
    "load_path_points",
    "manipulability",
    "optimise_placement",
    "orientation",
    "orientations",
    "path_points",
    "resample",
    "rotation_log",
    "save_points",
    "vertical_force_bound",
]
