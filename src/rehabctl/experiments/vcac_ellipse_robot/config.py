"""The vcac-ellipse robot variant's configuration: the task frame on the UR10 and the safety filter's limits."""

from __future__ import annotations

from ...safety import SafetyConfig, presets
from ..vcac_ellipse import EllipseConfig

#: world position of the task frame: the ellipses' centre sits at the UR10's home grip point
#: (0.688, 0.164, 0.597) m, 0.7 m in front of the base, tool pointing down.
TASK_ORIGIN = (0.688, 0.164 + 0.45, 0.597)


def safety_config(cfg: EllipseConfig) -> SafetyConfig:
    """The safety filter's limits for this task (task-space point, m and N), stated, not tuned.

    The envelope of the nominal trials (all four γ, 30 s, logged virtual-point states): |θ̇| <
    0.13 m/s, |θ̈| < 1.1 m/s², |Δθ̈| < 1.09 m/s² per cycle (the first cycle: for γ > 0 the
    start lies 5 cm off the constraint and eq. 12's restoring force acts at once, a step from
    rest to 1.09 m/s²; < 0.22 m/s² per cycle for γ = 0 and < 0.04 afterwards), measured force
    < 19 N, change < 2.2 N per cycle, the virtual point inside x ∈ [−0.22, 0.21],
    y ∈ [−0.64, −0.26], |z| < 0.02 m. The limits:

    * sensor range ±500 N, rated force 100 N: well above the operator model's 60 N saturation;
      slew 5 N per cycle (5 kN/s), 2.3× the largest nominal change;
    * V = 0.5 m/s (3.8×), A = 5 m/s² (4.5×), j = 2500 m/s³, i.e. 2.5 m/s² per cycle (2.3× the
      first-cycle step; 500 m/s³ would jerk-limit the first two cycles of every γ > 0 trial);
    * workspace box: the ellipses (x ∈ ±0.2, y ∈ [−0.65, −0.25], z = 0) plus 0.2 m each way;
    * readings: the grip point within 5 cm and 0.5 m/s of the command (tracking error < 2 cm);
    * no soft start (T = 0): a soft start's extra damping would change the controller's input
      during the settle time (2 s) and so the reproduced results; the trials start at rest
      with the operator's force building up continuously, so there is no step to soften.

    Args:
        cfg: The configuration (cycle time, correction bound).

    Returns:
        The filter's configuration (:func:`rehabctl.safety.presets.cartesian_robot`).
    """
    return presets.cartesian_robot(
        cfg.dt,
        [-0.4, -0.85, -0.2],
        [0.4, -0.05, 0.2],
        cfg.max_correction,
        tracking_tolerance=0.05,
        velocity_tolerance=0.5,
    )
