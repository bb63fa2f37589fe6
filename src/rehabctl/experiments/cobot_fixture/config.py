"""The cobot-fixture reproduction's configuration: the conditions (χ, δ, m, b, F_a), the patient and the trials' specifications."""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass, field, replace

from ...control.impedance import ImpedanceGains
from ...paths.demo import DemoConfig
from ...sim.patient import PatientModel

NAME = "cobot-fixture"


#: handle pointing down: flange x along base x, flange z along −base z (axes parallel to the base)
ORIENTATION = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))


GROUPS = ("sweep", "light", "assist")


@dataclass(frozen=True)
class CobotConfig:
    chis: tuple[float, ...] = (100.0, 500.0, 2500.0)  # N/m
    deltas: tuple[float, ...] = (0.01, 0.02, 0.03)  # m
    repetitions: int = 10
    mass: float = 5.0  # kg, proxy (sweep)
    damping: float = 15.0  # N s/m
    light_mass: float = 1.0  # kg (Fig. 12)
    light_damping: float = 3.0  # N s/m
    condition_chi: float = 500.0  # N/m: χ of the m, b and assist comparisons (not printed)
    condition_delta: float = 0.03  # m (Fig. 12: δ = 0.03 m)
    assist: tuple[float, ...] = (1.0, -1.0)  # N (Fig. 13)
    kappa: float = 1000.0  # N/m, tangential spring (eq. 25; not printed)
    max_force: float = 50.0  # N, saturation of the barrier (docs: Math, barrier saturation)
    laps: float = 1.0  # intent laps per trial after the ramp
    s0: float = 0.0  # m, start on the path
    dt: float = 1e-3  # s (1 kHz)
    seed: int = 0
    workers: int = 2
    passivity_tolerance: float = 0.0  # J: the margin of the accounted inequality (none)
    assist_tolerance: float = 0.15  # N: 15 % of F_a, the shift must be recognisably the printed one
    series_every: int = 10  # Parquet and box-plot samples every 10 ms
    convergence_check: bool = True  # re-run one trial at dt/2 (passivity residual ∝ dt)
    safety: bool = True  # the loop behind the torque safety layer (presets.panda_torque)
    demo: DemoConfig = field(default_factory=DemoConfig)
    patient: PatientModel = field(default_factory=PatientModel)
    gains: ImpedanceGains = field(default_factory=ImpedanceGains)


def default_config(seed: int | None = None, robot: bool = True) -> CobotConfig:
    """The paper's conditions. The robot is always in the loop (``robot`` is accepted for the
    ``reproduce`` interface and ignored).

    Args:
        seed: The patients' seed; None keeps the default.
        robot: Accepted and ignored.

    Returns:
        A :class:`CobotConfig`.
    """
    cfg = CobotConfig()
    return replace(cfg, seed=cfg.seed if seed is None else int(seed))


def condition_name(group: str, chi, delta, mass, damping, f_assist=0.0) -> str:
    """The key of a condition: ``{group}_chi{χ}_delta{δ}_m{m}_b{b}`` (+ ``_fa{±F_a}``).

    Args:
        group: ``"sweep"``, ``"light"`` or ``"assist"``.
        chi: χ, the barrier's stiffness [N/m].
        delta: δ, the barrier's half-width [m].
        mass: The proxy's mass m [kg].
        damping: The proxy's damping b [N·s/m].
        f_assist: The virtual assist force F_a [N] (0: no suffix).

    Returns:
        The key.
    """
    extra = f"_fa{f_assist:+g}" if f_assist else ""
    return f"{group}_chi{chi:g}_delta{delta:g}_m{mass:g}_b{damping:g}{extra}"


def n_workers(cfg: CobotConfig, n_specs: int) -> int:
    """Processes for ``n_specs`` trials: ``cfg.workers``, at most the CPUs and the trials.

    Args:
        cfg: The configuration.
        n_specs: Number of trials.

    Returns:
        The count, ≥ 1.
    """
    return max(1, min(int(cfg.workers), os.cpu_count() or 1, n_specs))


@dataclass(frozen=True)
class TrialSpec:
    group: str  # "sweep", "light" or "assist"
    chi: float
    delta: float
    mass: float
    damping: float
    f_assist: float
    rep: int
    seed: int

    @property
    def label(self) -> str:
        name = condition_name(
            self.group, self.chi, self.delta, self.mass, self.damping, self.f_assist
        )
        return f"{name}_r{self.rep}"


def trial_specs(cfg: CobotConfig) -> list[TrialSpec]:
    """Every trial: the χ × δ sweep, then the light-proxy and the assist/resist trials.

    Args:
        cfg: The configuration.

    Returns:
        The trials, in order.
    """
    seeds = [1000 * cfg.seed + r for r in range(cfg.repetitions)]
    out = [
        TrialSpec("sweep", c, d, cfg.mass, cfg.damping, 0.0, r, s)
        for c, d in itertools.product(cfg.chis, cfg.deltas)
        for r, s in enumerate(seeds)
    ]
    c, d = cfg.condition_chi, cfg.condition_delta
    out += [
        TrialSpec("light", c, d, cfg.light_mass, cfg.light_damping, 0.0, r, s)
        for r, s in enumerate(seeds)
    ]
    out += [
        TrialSpec("assist", c, d, cfg.mass, cfg.damping, fa, r, s)
        for fa in cfg.assist
        for r, s in enumerate(seeds)
    ]
    return out


def n_trials(cfg: CobotConfig) -> int:
    """Progress ticks of :func:`run`: every trial, plus the time-step convergence check.

    Args:
        cfg: Its conditions and repetitions.

    Returns:
        The number of trials.
    """
    return len(trial_specs(cfg)) + (1 if cfg.convergence_check else 0)


def trial_duration(cfg: CobotConfig, path_length: float) -> float:
    """T_r + laps·L/v, rounded to whole steps.

    Args:
        cfg: The configuration (the patient's ramp time T_r and speed v, laps, dt).
        path_length: L [m].

    Returns:
        The duration [s].
    """
    p = cfg.patient
    T = p.ramp_time + cfg.laps * path_length / p.speed
    return round(T / cfg.dt) * cfg.dt
