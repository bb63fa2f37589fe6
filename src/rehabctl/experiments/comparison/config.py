"""The comparison study's parameters: chosen once, the same for every task, stated in every
output (docs/comparison.md explains each choice)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace

from ...errors import ParameterError

#: Every method of the study, in the order of the table.
METHODS = (
    "nearest-point",
    "tunnel",
    "proxy",
    "penalty",
    "admittance",
    "vcac-0.3",
    "vcac-0.7",
    "vcac-1",
)
#: Table II's row for each method (paper 000 §V-A and its references).
FAMILY = {
    "nearest-point": "He [7] / Selvaggio [8]: nearest point (Newton) + spring-damper",
    "tunnel": "Asl [14]: tunnel, continuous force profiles, sampled path",
    "proxy": "Onfiani (paper 002): proxy on the path + band barrier",
    "penalty": "penalty spring-damper towards h = 0 (VR virtual wall)",
    "admittance": "plain admittance (no constraint)",
    "vcac-0.3": "VCAC (paper 000), γ = 0.3",
    "vcac-0.7": "VCAC (paper 000), γ = 0.7",
    "vcac-1": "VCAC (paper 000), γ = 1",
}
PATH_METHODS = ("nearest-point", "tunnel", "proxy")
TASKS = ("ellipse", "figure8", "sphere", "bimanual", "contact", "transparency")
#: Tasks also run with the UR10 in the loop (the robot table): the two paths of the papers.
ROBOT_TASKS = ("ellipse", "figure8")


@dataclass(frozen=True)
class Gains:
    """The restoring scale every guidance method shares: VCAC's transversal law ωₙ = 5 rad/s,
    ζ = 1 on the 10 kg point is a spring m ωₙ² = 250 N/m and a damper 2ζωₙ m = 100 N·s/m along
    the normal; each baseline gets that spring and that damper."""

    omega_n: float = 5.0  # rad/s
    zeta: float = 1.0
    mass: float = 10.0  # kg, the virtual point (paper 000 §III-A)
    damping: float = 15.0  # N·s/m

    @property
    def stiffness(self) -> float:
        return self.mass * self.omega_n**2

    @property
    def normal_damping(self) -> float:
        return 2.0 * self.zeta * self.omega_n * self.mass


@dataclass(frozen=True)
class BaselineConfig:
    """Parameters of the baselines beyond the shared spring and damper."""

    newton_iterations: int = 6  # cap of the warm-started Newton search per tick
    tunnel_radius: float = 0.02  # m, = the proxy's band δ (paper 002: δ ∈ {0.01, 0.02, 0.03})
    tunnel_samples: int = 256  # path segments of the sampled search (4.3 mm on the ellipse)
    proxy_mass: float = 5.0  # kg (paper 002)
    proxy_damping: float = 15.0  # N·s/m (paper 002)
    proxy_delta: float = 0.02  # m (paper 002's middle value)
    proxy_max_force: float = 50.0  # N, the fixture's default saturation
    max_correction: float = 200.0  # N, ‖F_c‖ bound of every Cartesian method (VCAC's too)


@dataclass(frozen=True)
class ContactConfig:
    """The stiff-contact task: a rigid straight rail pressed sideways while sliding along it."""

    stiffnesses: tuple[float, ...] = (1e4, 3e4, 1e5, 3e5, 1e6)  # N/m
    integrators: tuple[str, ...] = ("rk4", "zoh")
    duration: float = 4.0  # s
    speed: float = 0.1  # m/s along the rail
    offset: float = 0.05  # m: the intent 5 cm beyond the rail (K_h·o = 15 N into it)
    start: tuple[float, float, float] = (-0.2, -0.45, 0.0)
    settle: float = 1.0  # s: measures after the push has built up
    growth_threshold: float = 10.0  # 1/s: transversal kinetic energy growing faster is unstable


@dataclass(frozen=True)
class ComparisonConfig:
    seeds: tuple[int, ...] = tuple(range(10))
    dt: float = 1e-3
    gains: Gains = field(default_factory=Gains)
    baselines: BaselineConfig = field(default_factory=BaselineConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    tasks: tuple[str, ...] = TASKS
    methods: tuple[str, ...] = METHODS
    ellipse_duration: float = 30.0  # s (paper 000 §IV-A: ~30 s per trial)
    figure8_duration: float = 20.0  # s: the 1 s start ramp and two laps of the intent
    sphere_duration: float = 20.0  # s: one loop
    transparency_speeds: tuple[float, ...] = (0.05, 0.1, 0.2)  # m/s along the ellipse
    transparency_duration: float = 15.0  # s (statistics from 5 s on)
    settle: float = 2.0  # s: statistics exclude the first seconds (as vcac-ellipse)
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    bench: bool = True  # compute per tick (timing.py, C timing)
    bench_quick: bool = False
    series_stride: int = 10  # Parquet series at 100 Hz
    seed: int = 0  # offset of the seeds (`rehabctl reproduce --seed`)
    robot: bool = False  # also run ``robot_tasks`` with the UR10 in the loop (the robot table)
    robot_tasks: tuple[str, ...] = ROBOT_TASKS  # every method, the same seeds and durations

    def __post_init__(self) -> None:
        bad = [t for t in self.robot_tasks if t not in ROBOT_TASKS]
        if bad:
            raise ParameterError(
                f"'robot_tasks' must be a subset of {ROBOT_TASKS} (task-space paths the UR10 "
                f"can follow), got {bad}"
            )


def default_config(seed: int | None = None, robot: bool = False) -> ComparisonConfig:
    """The full study on the virtual dynamics (perfect tracking) for every method alike.

    Args:
        seed: Offset of the seeds (``rehabctl reproduce --seed``); None keeps 0.
        robot: Also every method on :data:`ROBOT_TASKS` with the UR10 in the loop.

    Returns:
        The configuration.
    """
    cfg = replace(ComparisonConfig(), robot=bool(robot))
    return cfg if seed is None else replace(cfg, seed=int(seed))


def tiny_config(**overrides) -> ComparisonConfig:
    """A small configuration for tests: two seeds, short trials, no C timing.

    Args:
        **overrides: Fields of :class:`ComparisonConfig` to set instead.

    Returns:
        The configuration.
    """
    kw: dict = dict(
        seeds=(0, 1),
        ellipse_duration=4.0,
        figure8_duration=4.0,
        sphere_duration=4.0,
        transparency_speeds=(0.1,),
        transparency_duration=6.0,
        settle=1.0,
        contact=ContactConfig(stiffnesses=(1e4, 1e6), duration=2.5),
        bench=False,
        workers=1,
    )
    kw.update(overrides)
    return ComparisonConfig(**kw)
