"""The vcac-bimanual reproduction's configuration: the two Table I arms, the task and the trial."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ...sim.bimanual import ObjectTask

NAME = "vcac-bimanual"


WRIST_FLEXION = "right_wrist_Z"  # joint 6 of the right arm (flexion/extension)


#: Paper 000 Table I, per arm, joints 1…7: virtual inertia [kg·m²] and damping [N·m·s/rad]
TABLE_I_INERTIA = np.array([0.5, 0.5, 0.25, 0.25, 0.125, 0.05, 0.05])


TABLE_I_DAMPING = np.array([2.5, 2.0, 1.0, 1.0, 1.0, 2.0, 2.0])


@dataclass(frozen=True)
class BimanualConfig:
    duration: float = 35.0  # s
    t_on: float = 5.0  # γ: 0 → 1, snapshot (p₀, α₀)
    t_off: float = 30.0  # γ: 1 → 0
    dt: float = 1e-3
    omega_n: float = 10.0  # rad/s, transversal law on every row of h (not printed in the paper)
    zeta: float = 1.0
    max_correction: float = 100.0  # N·m, bound on ‖u − τ‖
    wrist_flexion_lower_deg: float = -30.0  # paper 000 §V-B
    chart: str = "log"
    inverse: str = "dynamic"
    # midpoint: the same claim metric as RK4 (max |h| away from limits 1.06e-7 vs 9.98e-8 on the
    # default trial, threshold 1e-6) at half the cost (1.3 vs 3.1 µs per step from C), so the
    # benchmarked step (`rehabctl bench`, relpose14-midpoint) is the one this reproduction runs.
    # ZOH is cheaper still (0.8 µs) but lets h drift to 1.8e-4.
    integrator: str = "midpoint"
    # claim bound on |h_i| during γ = 1 away from limits [m for the position rows, rad for the
    # orientation rows]: 100× the midpoint step's drift (1e-7), 20× below ZOH's (1.8e-4)
    h_tol: float = 1e-5
    seed: int = 0
    seeds: int = 10  # the claims are evaluated on seeds seed … seed + seeds − 1 (virtual)
    workers: int = 2  # processes for the seeds (when run without an executor)
    robot: bool = False  # exoskeleton in the loop (MuJoCo) instead of perfect tracking
    task: ObjectTask = field(default_factory=ObjectTask)


def default_config(seed: int | None = None, robot: bool = False) -> BimanualConfig:
    """The paper's configuration with the given seed and variant.

    Args:
        seed: Replaces the default noise seed, if not None.
        robot: True: the exoskeleton in the loop.

    Returns:
        A :class:`BimanualConfig`.
    """
    cfg = BimanualConfig()
    return replace(cfg, seed=cfg.seed if seed is None else seed, robot=robot)


def n_trials(cfg: BimanualConfig) -> int:
    """Progress ticks: free / held / Moore–Penrose (virtual); free / held / released /
    inverse comparison (exoskeleton); then one per seed of the seed study (the main seed's
    claims are reused when the run is virtual).

    Args:
        cfg: Only ``cfg.seeds`` matters.

    Returns:
        One tick for the trial plus one per extra seed.
    """
    seeds = max(cfg.seeds, 1)
    return (4 + seeds) if cfg.robot else (3 + seeds - 1)


def _other(inverse: str) -> str:
    return "moore-penrose" if inverse == "dynamic" else "dynamic"
