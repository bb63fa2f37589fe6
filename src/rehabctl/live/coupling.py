"""The hand: a virtual coupling between the gizmo the person drags and the robot's handle.

The person's hand is rendered as a spring–damper between the set-point p_g (the gizmo's
position in the browser) and the grip point x of the simulated handle, saturated:

    F = sat_{F_max}( K_c (p_g − x) − B_c ẋ ),     sat scales the vector so that ‖F‖ ≤ F_max,

K_c [N/m], B_c [N·s/m], F_max [N]. The damping acts on the handle's velocity only (the
gizmo's velocity, sampled by a browser at its own frame rate, is too coarse to differentiate).
F is applied at the grip point of the simulated robot (``xfrc_applied``): it is what the
simulated F/T sensor then measures, so the controllers see the hand exactly as they see the
simulated operators of the reproductions — through the sensor's wrench, q and q̇.

Defaults: K_c = 300 N/m and B_c = 30 N·s/m, the simulated operators' hand impedance
(:mod:`rehabctl.sim.operator`), F_max = 60 N, their saturation.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .._validate import Checked

#: accepted ranges (the GUI's sliders span them; typed values outside are rejected)
STIFFNESS_RANGE = (0.0, 2000.0)  # N/m
DAMPING_RANGE = (0.0, 200.0)  # N·s/m
MAX_FORCE_RANGE = (1.0, 100.0)  # N


class VirtualCoupling:
    """F = sat(K_c (p_g − x) − B_c ẋ) (module doc); :meth:`force` allocates nothing."""

    stiffness = Checked(
        "coupling_stiffness", low=STIFFNESS_RANGE[0], high=STIFFNESS_RANGE[1], slot="_k"
    )
    """K_c [N/m], in :data:`STIFFNESS_RANGE`."""
    damping = Checked("coupling_damping", low=DAMPING_RANGE[0], high=DAMPING_RANGE[1], slot="_b")
    """B_c [N·s/m], in :data:`DAMPING_RANGE`."""
    max_force = Checked(
        "coupling_max_force", low=MAX_FORCE_RANGE[0], high=MAX_FORCE_RANGE[1], slot="_f"
    )
    """F_max [N], in :data:`MAX_FORCE_RANGE`."""

    def __init__(
        self, stiffness: float = 300.0, damping: float = 30.0, max_force: float = 60.0
    ) -> None:
        self.stiffness = stiffness
        self.damping = damping
        self.max_force = max_force
        self.force_out = np.zeros(3)
        self.saturated = False

    def force(self, target: NDArray, x: NDArray, x_dot: NDArray) -> NDArray:
        """The coupling force [N] (into :attr:`force_out`, returned); 0 for non-finite input.

        Args:
            target: the hand's target position [m].
            x: the handle's position [m].
            x_dot: the handle's velocity [m/s].

        Returns:
            :attr:`force_out` [N], saturated at :attr:`max_force`.
        """
        f = self.force_out
        np.subtract(target, x, out=f)
        f *= self._k
        f[0] -= self._b * x_dot[0]
        f[1] -= self._b * x_dot[1]
        f[2] -= self._b * x_dot[2]
        norm = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        if not math.isfinite(norm):
            f[:] = 0.0
            self.saturated = False
            return f
        self.saturated = norm > self._f
        if self.saturated:
            f *= self._f / norm
        return f
