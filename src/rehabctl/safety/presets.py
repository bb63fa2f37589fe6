"""Safety configurations for the benchmark cases (:mod:`rehabctl.control.presets`).

The numbers are stated, not tuned per test: a rehabilitation-speed envelope for the upper limb.

* ``ellipse`` (paper 000 §III-A, 10 kg point in metres): workspace box around the ellipses,
  0.5 m/s, 5 m/s², 500 m/s³; a ±500 N sensor, 100 N rated force, 5 N per cycle (5 kN/s) slew.
* ``sine14`` (two Table I arms, radians): ±1.5 rad joint range, 1 rad/s, 10 rad/s², 1000 rad/s³;
  a ±100 N·m reading range, 30 N·m rated, 2 N·m per cycle.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from .config import SafetyConfig

if TYPE_CHECKING:
    from .torque import TorqueSafetyConfig


def ellipse(**overrides) -> SafetyConfig:
    """The filter's limits for the ``ellipse`` case (module doc): the grip point's
    (:func:`cartesian_robot`) at 1 kHz in the box around the ellipses, with a softer jerk
    limit, a soft start and an energy tank.

    Args:
        **overrides: Further :class:`SafetyConfig` fields, or replacements of the preset's.

    Returns:
        The configuration.
    """
    kw = dict(
        lower=[-0.4, -0.85, -0.2],
        upper=[0.4, -0.05, 0.2],
        max_correction=200.0,
        jerk_limit=500.0,
        soft_start_time=0.5,
        soft_start_damping=100.0,
        tank_energy=2.0,
        tank_max=10.0,
    )
    kw.update(overrides)
    return cartesian_robot(1e-3, **kw)


def sine14(**overrides) -> SafetyConfig:
    """The filter's limits for the ``sine14`` case (module doc).

    Args:
        **overrides: Further :class:`SafetyConfig` fields, or replacements of the preset's.

    Returns:
        The configuration.
    """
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


def cartesian_robot(dt: float, lower, upper, max_correction: float, **overrides) -> SafetyConfig:
    """The filter's limits for a 3-D grip point on a robot (the vcac-ellipse robot trials, the
    comparison's task-space tasks and the live cobot): ±500 N reading range, 100 N rated,
    5 N per cycle slew; 0.5 m/s, 5 m/s², 2500 m/s³; no soft start unless overridden.

    Args:
        dt: Cycle time Δt (s).
        lower: Workspace box, lower corner (m, 3 values or one for all).
        upper: Workspace box, upper corner (m).
        max_correction: Largest correction force the filter may apply (N).
        **overrides: Further :class:`SafetyConfig` fields, or replacements of the above.

    Returns:
        The configuration.
    """
    kw = dict(
        n=3,
        cycle_time=dt,
        lower=lower,
        upper=upper,
        velocity_limit=0.5,
        acceleration_limit=5.0,
        jerk_limit=2500.0,
        sensor_range=500.0,
        max_force=100.0,
        max_force_change=5.0,
        hold_cycles=10,
        stale_cycles=20,
        max_correction=max_correction,
        soft_start_time=0.0,
        soft_start_damping=0.0,
    )
    kw.update(overrides)
    return SafetyConfig(**kw)


def exoskeleton_joints(dt: float, lower, upper, max_correction: float, **overrides) -> SafetyConfig:
    """The filter's limits for the bimanual exoskeleton's joints (the vcac-bimanual robot
    trials): 2 rad/s, 2000 rad/s² = V/Δt and no jerk limit (the dynamics' inelastic stops at
    the joint ranges must pass); ±100 N·m reading range, 40 N·m rated, 40 N·m per cycle;
    the joints within 0.1 rad of the command; no soft start.

    Args:
        dt: Cycle time Δt (s).
        lower: Joint bounds, lower (rad, one a joint; the count sets ``n``).
        upper: Joint bounds, upper (rad).
        max_correction: Largest correction torque the filter may apply (N·m).
        **overrides: Further :class:`SafetyConfig` fields, or replacements of the above.

    Returns:
        The configuration.
    """
    kw = dict(
        n=len(lower),
        cycle_time=dt,
        lower=lower,
        upper=upper,
        velocity_limit=2.0,
        acceleration_limit=2000.0,
        jerk_limit=float("inf"),
        sensor_range=100.0,
        max_force=40.0,
        max_force_change=40.0,
        hold_cycles=10,
        stale_cycles=20,
        max_correction=max_correction,
        soft_start_time=0.0,
        soft_start_damping=0.0,
        tracking_tolerance=0.1,
    )
    kw.update(overrides)
    return SafetyConfig(**kw)


def panda_torque(joint_lower=None, joint_upper=None, **overrides) -> TorqueSafetyConfig:
    """The Franka Panda behind :class:`~rehabctl.safety.TorqueSafetyFilter` at 1 kHz: Franka's
    torque limits (87/12 N·m) and torque rate (1000 N·m/s, libfranka ``kMaxTorqueRate``) and
    joint velocity limits (2.175/2.61 rad/s) as reading checks; the handle's F/T sensor read up to
    ±500 N / ±50 N·m, rated ±150 N / ±15 N·m (a patient's push on a handle is well below), slew
    20 N (2 N·m) per cycle (20 kN/s: a step of the rated force takes 7.5 ms); 10 invalid or 20
    missing samples in a row stop the arm; braking damping 5 N·m·s/rad, hold 50 N·m/rad. The
    joint range defaults to the Panda's (datasheet = URDF).

    Args:
        joint_lower: Joint range, lower bounds [rad, 7 values], or None for the Panda's.
        joint_upper: Joint range, upper bounds [rad, 7 values], or None for the Panda's.
        **overrides: Further :class:`TorqueSafetyConfig` fields, or replacements of the above.

    Returns:
        The configuration.
    """
    from .torque import (
        FRANKA_JOINT_LOWER,
        FRANKA_JOINT_UPPER,
        FRANKA_TORQUE_LIMITS,
        FRANKA_TORQUE_RATE,
        FRANKA_VELOCITY_LIMITS,
        TorqueSafetyConfig,
    )

    kw = dict(
        n=7,
        cycle_time=1e-3,
        torque_limit=FRANKA_TORQUE_LIMITS,
        torque_rate_limit=FRANKA_TORQUE_RATE,
        joint_lower=FRANKA_JOINT_LOWER if joint_lower is None else joint_lower,
        joint_upper=FRANKA_JOINT_UPPER if joint_upper is None else joint_upper,
        velocity_limit=FRANKA_VELOCITY_LIMITS,
        sensor_range=[500.0] * 3 + [50.0] * 3,
        max_force=[150.0] * 3 + [15.0] * 3,
        max_force_change=[20.0] * 3 + [2.0] * 3,
        hold_cycles=10,
        stale_cycles=20,
        stop_damping=5.0,
        hold_stiffness=50.0,
    )
    kw.update(overrides)
    return TorqueSafetyConfig(**kw)


PRESETS: dict[str, Callable[..., SafetyConfig]] = {"ellipse": ellipse, "sine14": sine14}
