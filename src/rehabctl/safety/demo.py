"""The energy tank on a case that is otherwise not passive (docs/math.md, “Which generalized inverse”).

Two Table I arms (14 joints, inertias 0.05–0.5 kg·m²) held on the k = 6 trigonometric
constraint of :func:`rehabctl.control.presets.sine14`, γ = 1. With the Moore–Penrose inverse the
correction force lies in range(M⁻¹Jᵀ) and does work on motions along Ω, so an operator who
merely moves along the constraint receives energy from the controller; the dynamically
consistent inverse is workless there. The tank bounds what the controller may inject.

Operator (stated, seeded, not tuned): each joint is pulled by a spring–damper towards its own
sinusoidal intent, τ_i = sat_{20 N·m}(K(θ*_i − θ_i) + B(θ̇*_i − θ̇_i)), K = 20 N·m/rad,
B = 2 N·m·s/rad, θ*_i(t) = θ₀_i + a_i sin(ω_i t + φ_i), a_i ~ U(0.05, 0.2) rad,
ω_i ~ U(0.25, 1.0)·2π/2 rad/s, φ_i ~ U(0, 2π) (seed 0). 10 s at 1 kHz.

Energy is reported two ways: the filter's own account Σ Δt θ̇ᵀ(u − τ) (stage-1 power), and an
independent energy balance of the virtual mass–damper along the commanded trajectory,
W_c = ΔK + Σ Δt θ̇̄ᵀBθ̇̄ − Σ Δt θ̇̄ᵀτ (θ̇̄ the mean velocity over a step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.presets import sine14
from .config import SafetyConfig
from .controller import SafeController
from .events import EventKind
from .presets import sine14 as sine14_config

STIFFNESS = 20.0  # N·m/rad
DAMPING = 2.0  # N·m·s/rad
SATURATION = 20.0  # N·m per joint
DURATION = 10.0  # s
LIMITER_KINDS = (
    EventKind.VELOCITY_LIMITED,
    EventKind.ACCELERATION_LIMITED,
    EventKind.JERK_LIMITED,
    EventKind.POSITION_LIMITED,
    EventKind.CORRECTION_SATURATED,
    EventKind.WRENCH_CLIPPED,
    EventKind.WRENCH_RATE_LIMITED,
)


@dataclass(frozen=True)
class TankRun:
    """Energies of one run [J] and the constraint error it kept."""

    label: str
    inverse: str
    tank: float | None  # E₀, or None without a tank
    injected_net: float  # filter's account, Σ Δt θ̇ᵀ(u − τ)
    injected_positive: float  # its positive part only
    balance_net: float  # independent energy balance of the trajectory
    max_abs_h: float
    tank_damping_cycles: int
    limiter_cycles: int  # cycles in which a velocity/acceleration/jerk/position limit bound
    final_tank: float

    def as_dict(self) -> dict:
        """The run as plain Python values (for JSON).

        Returns:
            The fields by name, numpy floats as Python floats.
        """
        return {
            k: (float(v) if isinstance(v, np.floating) else v) for k, v in self.__dict__.items()
        }


def demo_config(tank: float | None) -> SafetyConfig:
    """The sine14 preset with kinematic limits that this operator never reaches (so that the
    energy numbers show the tank alone; the limiter's event counts are reported to prove it):
    5 rad/s, 1000 rad/s², no jerk limit; no soft start.

    Args:
        tank: The tank's initial energy E₀ [J], or None for no tank.

    Returns:
        The configuration.
    """
    return sine14_config(
        velocity_limit=5.0,
        acceleration_limit=1000.0,
        jerk_limit=float("inf"),
        max_force_change=5.0,
        soft_start_time=0.0,
        tank_energy=tank,
        tank_max=max(2.0, tank or 0.0),
    )


def run(inverse: str, tank: float | None, seed: int = 0, duration: float = DURATION) -> TankRun:
    """One 14-DoF run of the operator above through a :class:`SafeController`.

    Args:
        inverse: The controller's generalized inverse (``"dynamic"`` or ``"moore-penrose"``).
        tank: The tank's initial energy E₀ [J], or None for no tank.
        seed: Seed of the operator's amplitudes, frequencies and phases.
        duration: Length of the run [s].

    Returns:
        The run's energies, constraint error and event counts.
    """
    # the controller's own kernels are not needed (the SafeController compiles its own graph)
    case = sine14(backend="interpreted", inverse=inverse)
    ctrl = case.controller
    cfg = demo_config(tank)
    sc = SafeController(ctrl, cfg, backend="auto")
    sc.reset(case.theta)
    rng = np.random.default_rng(seed)
    n = ctrl.n
    amp = rng.uniform(0.05, 0.2, n)
    omega = rng.uniform(0.25, 1.0, n) * 2 * np.pi / 2.0
    phase = rng.uniform(0.0, 2 * np.pi, n)
    dt = cfg.cycle_time
    steps = round(duration / dt)
    th, dth = sc.command
    th0 = th.copy()
    m, b = case.mass, case.damping
    balance = 0.0  # independent energy balance [J]
    max_h = 0.0
    for k in range(steps):
        t = k * dt
        target = th0 + amp * np.sin(omega * t + phase)
        vt = amp * omega * np.cos(omega * t + phase)
        tau = np.clip(STIFFNESS * (target - th) + DAMPING * (vt - dth), -SATURATION, SATURATION)
        th1, dth1 = sc.step(th, dth, tau, k)
        applied = sc.last_step_info["tau"]  # the wrench the law saw (after the guard)
        vbar = 0.5 * (dth + dth1)
        balance += 0.5 * (dth1 @ (m * dth1) - dth @ (m * dth)) + dt * vbar @ (b * vbar)
        balance -= dt * vbar @ applied
        th, dth = th1, dth1
        if k % 50 == 0:
            max_h = max(max_h, float(np.max(np.abs(ctrl.h(th)))))
    net, pos = sc.injected_energy
    limiter = sum(sc.events.cycles(k) for k in LIMITER_KINDS)

    return TankRun(
        label=f"{inverse}, " + ("no tank" if tank is None else f"tank E0 = {tank} J"),
        inverse=inverse,
        tank=tank,
        injected_net=net,
        injected_positive=pos,
        balance_net=balance,
        max_abs_h=max_h,
        tank_damping_cycles=sc.events.cycles(EventKind.TANK_DAMPING),
        limiter_cycles=limiter,
        final_tank=sc.tank_energy,
    )


def passivity_demo(tank: float = 0.5, seed: int = 0, duration: float = DURATION) -> list[TankRun]:
    """dynamic (no tank), Moore–Penrose without and with a tank of ``tank`` J.

    Args:
        tank: The initial energy E₀ of the third run's tank [J].
        seed: Seed of the operator (the same for the three runs).
        duration: Length of each run [s].

    Returns:
        The three runs, in that order.
    """
    return [
        run("dynamic", None, seed, duration),
        run("moore-penrose", None, seed, duration),
        run("moore-penrose", tank, seed, duration),
    ]
