"""The vcac-bimanual exoskeleton variant's configuration: the safety filter's joint limits."""

from __future__ import annotations

import numpy as np

from ...safety import SafetyConfig, presets
from ..vcac_bimanual import BimanualConfig

#: How far the filter's joint bounds lie outside the model's joint ranges [rad]: the virtual
#: dynamics already stop each joint inelastically at its range (VirtualBounds), so the filter's
#: bounds, with their braking zone (margin 2AΔt/r ≈ 9 mm plus the cascade's reach, < 5 mm at
#: 1 rad/s), must lie outside them or the two would fight at every limit contact.
BOUND_MARGIN = 0.05


def safety_config(cfg: BimanualConfig, robot) -> SafetyConfig:
    """The safety filter's limits for this task (14 virtual joints, rad and N·m), stated.

    The envelope of the nominal trial (35 s, logged virtual joint states and fused torques):
    |θ̇| < 0.72 rad/s; |θ̈| < 10 rad/s² except at the limit contacts, where the dynamics'
    inelastic stop zeroes a joint's velocity in one cycle (|θ̈| up to 474 rad/s² = v/Δt);
    |Δθ̈|/Δt up to 9·10³ rad/s³ away from contacts (noisy fused torques on Table I's small
    inertias), 5·10⁵ at them; |τ| < 19.3 N·m, changing by < 2 N·m per cycle except at the
    grasp (t = 5 s), where the held object's load steps in by 19.4 N·m in one cycle; the
    exoskeleton within 0.03 rad of the virtual joints. The limits:

    * joint bounds: the model's joint ranges widened by :data:`BOUND_MARGIN` (the dynamics'
      bounds act first; the filter's are the backstop should they ever be passed);
    * V = 2 rad/s (2.8×); A = 2000 rad/s² = V/Δt and no jerk limit: the filter must admit the
      dynamics' inelastic stops at the joint ranges (a velocity step of up to V in one cycle,
      and the step's position change up to AΔt²/2 = 1 mm), or it would fight them;
    * reading range ±100 N·m, rated 40 N·m (2× the peak), slew 40 N·m per cycle (2× the
      grasp step); the exoskeleton's joints within 0.1 rad of the command (3.4× the error);
    * no soft start (T = 0): its damping would change the controller's input and thus h.

    Args:
        cfg: The configuration (cycle time, correction bound).
        robot: The arms (their joint ranges).

    Returns:
        The filter's configuration (:func:`rehabctl.safety.presets.exoskeleton_joints`).
    """
    r = np.asarray(robot.joint_ranges, dtype=float)
    return presets.exoskeleton_joints(
        cfg.dt, r[:, 0] - BOUND_MARGIN, r[:, 1] + BOUND_MARGIN, cfg.max_correction
    )
