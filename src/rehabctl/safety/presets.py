"""Safety configurations for the benchmark cases (:mod:`rehabctl.bench.cases`).

The numbers are stated, not tuned per test: a rehabilitation-speed envelope for the upper limb.

* ``ellipse`` (paper 000 §III-A, 10 kg point in metres): workspace box around the ellipses,
  0.5 m/s, 5 m/s², 500 m/s³; a ±500 N sensor, 100 N rated force, 5 N per cycle (5 kN/s) slew.
* ``sine14`` (two Table I arms, radians): ±1.5 rad joint range, 1 rad/s, 10 rad/s², 1000 rad/s³;
  a ±100 N·m reading range, 30 N·m rated, 2 N·m per cycle.
"""

from __future__ import annotations

from collections.abc import Callable

from .config import SafetyConfig


def ellipse(**overrides) -> SafetyConfig:
    kw = dict(
        n=3,
        cycle_time=1e-3,
        lower=[-0.4, -0.85, -0.2],
        upper=[0.4, -0.05, 0.2],
        velocity_limit=0.5,
        acceleration_limit=5.0,
        jerk_limit=500.0,
        sensor_range=500.0,
        max_force=100.0,
        max_force_change=5.0,
        hold_cycles=10,
        stale_cycles=20,
        max_correction=200.0,
        soft_start_time=0.5,
        soft_start_damping=100.0,
        tank_energy=2.0,
        tank_max=10.0,
    )
    kw.update(overrides)
    return SafetyConfig(**kw)


def sine14(**overrides) -> SafetyConfig:
    kw = dict(
        n=14,
        cycle_time=1e-3,
        lower=-1.5,
        upper=1.5,
        velocity_limit=1.0,
        acceleration_limit=10.0,
        jerk_limit=1000.0,
        sensor_range=100.0,
        max_force=30.0,
        max_force_change=2.0,
        hold_cycles=10,
        stale_cycles=20,
        max_correction=50.0,
        soft_start_time=0.5,
        soft_start_damping=2.0,
        tank_energy=0.5,
        tank_max=2.0,
    )
    kw.update(overrides)
    return SafetyConfig(**kw)


PRESETS: dict[str, Callable[..., SafetyConfig]] = {"ellipse": ellipse, "sine14": sine14}
