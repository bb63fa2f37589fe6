"""One tick interface for every controller of the comparison, VCAC included.

A loop that composes a controller with an operator and the safety filter (e.g.
:class:`rehabctl.sim.safe_loop.SafeLoop`) needs, from any controller,

* ``n`` (coordinates), ``nz`` (internal state), ``params`` (the kernel parameter vector),
* ``step_function()``: (θ, θ̇, z, τ, dt, p) → (θ⁺, θ̇⁺, z⁺, u, info), whose ``info`` ends with
  (saturated, at_bound), and ``step_info_names`` naming every entry of ``info``,
* ``initial_state(θ)`` → z.

Every :class:`~.base.Baseline` has them; :class:`VCACTick` gives them to a
:class:`rehabctl.VirtualConstraintController` (no internal state; γ becomes a parameter).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..._validate import scalar
from ...errors import ParameterError
from ..vcac import STEP_INFO, VirtualConstraintController
from .base import Stateless

#: the step's info entries, reordered so that they end with (saturated, at_bound)
_BOUND_INFO = ("saturated", "at_bound")
_TICK_INFO = (*(k for k in STEP_INFO if k not in _BOUND_INFO), *_BOUND_INFO)


class VCACTick(Stateless):
    """A :class:`~rehabctl.VirtualConstraintController` at a fixed γ as a tick function.

    Args:
        controller: the controller (its integrator, inverse and bounds are used).
        gamma: the constraint strength γ ∈ [0, 1] (the last entry of :attr:`params`).
    """

    step_info_names = _TICK_INFO  # masked rows, speed rule, escape, event bits, then the bound's

    def __init__(self, controller: VirtualConstraintController, gamma: float) -> None:
        if not isinstance(controller, VirtualConstraintController):
            raise ParameterError(
                f"'controller' must be a VirtualConstraintController, got {controller!r}"
            )
        self.controller = controller
        self.n = controller.n
        self.gamma = scalar("gamma", gamma, low=0.0, high=1.0)
        self.label = f"VCAC γ = {self.gamma:g}"

    @property
    def params(self) -> NDArray:
        return np.concatenate([self.controller.params, [self.gamma]])

    @property
    def backend(self) -> str:
        return self.controller.backend

    def step_function(self) -> ca.Function:
        """One tick as a CasADi function (the tick interface of the module doc).

        (θ, θ̇, z, τ, dt, p) → (θ⁺, θ̇⁺, z⁺, u, info), z empty, p the controller's parameters
        then γ, ``info`` the step's diagnostics ending with (saturated, at_bound).

        Returns:
            The CasADi function.
        """
        f = self.controller.function("step")
        n = self.n
        n_p = f.numel_in(5)
        th, dth, z = ca.SX.sym("theta", n), ca.SX.sym("dtheta", n), ca.SX.sym("z", 0)
        tau, dt, p = ca.SX.sym("tau", n), ca.SX.sym("dt"), ca.SX.sym("p", n_p + 1)
        th1, dth1, u, info = f(th, dth, tau, p[n_p], dt, p[:n_p])
        info = ca.vertcat(*(info[STEP_INFO.index(k)] for k in _TICK_INFO))
        return ca.Function("step", [th, dth, z, tau, dt, p], [th1, dth1, ca.SX.zeros(0), u, info])

    def describe(self) -> dict:
        """The law, γ, the inverse, the integrator and the gains (for reports).

        Returns:
            A JSON-ready dict.
        """
        c = self.controller
        return {
            "law": "VCAC, paper 000 eq. (12)",
            "gamma": self.gamma,
            "inverse": c.inverse,
            "integrator": c.integrator,
            "gains": c.gains.tolist(),
        }
