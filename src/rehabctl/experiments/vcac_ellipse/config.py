"""The vcac-ellipse reproduction's configuration: the virtual point, the operator, the trials."""

from __future__ import annotations

from dataclasses import dataclass, field, replace


@dataclass(frozen=True)
class OperatorConfig:
    stiffness: float = 300.0  # N/m, human endpoint stiffness in posture (few hundred N/m)
    damping: float = 30.0  # N s/m
    max_force: float = 60.0  # N
    noise_std: float = 2.0  # N per axis
    noise_cutoff_hz: float = 2.0
    period: float = 30.0  # s per loop of the target ellipse (paper: ~30 s per trial)


@dataclass(frozen=True)
class EllipseConfig:
    mass: float = 10.0  # kg (paper 000 §III-A.1)
    damping: float = 15.0  # N s/m
    center: tuple[float, float] = (0.0, -0.45)  # m, both ellipses
    constraint_axes: tuple[float, float] = (0.15, 0.20)  # m (a along x1, b along x2), eq. (20)
    target_axes: tuple[float, float] = (0.20, 0.15)  # m: the constraint turned by 90°
    start: tuple[float, float, float] = (-0.20, -0.45, 0.0)  # target's left-most point
    gammas: tuple[float, ...] = (0.0, 0.3, 0.7, 1.0)
    duration: float = 30.0  # s
    dt: float = 1e-3  # s (1 kHz)
    omega_n: float = 5.0  # rad/s, restoring field
    zeta: float = 1.0
    max_correction: float = 200.0  # N, bound on ‖u − τ‖
    settle: float = 2.0  # s: statistics exclude the first seconds
    converged: float = 5.0  # s: (1 + ωₙt)e^{−ωₙt}·0.78 < 1e-8 from here on, for γ = 1
    seed: int = 0
    seeds: int = 10  # the claims are evaluated on seeds seed … seed + seeds − 1
    workers: int = 2  # processes for the seeds (when run without an executor)
    robot: bool = False  # robot in the loop (UR10 in MuJoCo) instead of perfect tracking
    operator: OperatorConfig = field(default_factory=OperatorConfig)


def default_config(seed: int | None = None, robot: bool = False) -> EllipseConfig:
    """The paper's configuration with the given seed and variant.

    Args:
        seed: Overrides the configuration's seed when given.
        robot: True selects the UR10 variant.

    Returns:
        An :class:`EllipseConfig`.
    """
    cfg = EllipseConfig()
    return replace(cfg, seed=cfg.seed if seed is None else seed, robot=robot)


def n_trials(cfg: EllipseConfig) -> int:
    """Progress ticks: the main seed's trials (one per γ with the robot), then one per other
    seed of the seed study.

    Args:
        cfg: Its γ values, seeds and variant.

    Returns:
        How often :func:`run` calls ``progress``.
    """
    return (len(cfg.gammas) if cfg.robot else 1) + max(cfg.seeds, 1) - 1
