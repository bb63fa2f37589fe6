"""Penalty guidance: a spring–damper towards the constraint set h(θ) = 0 (the virtual wall /
spring of VR rehabilitation, with the stiffness as the parameter), and plain admittance.

For a constraint h (the same object VCAC uses), with J = ∂h/∂θ and rows with
‖J_i‖² ≤ ``row_threshold`` dropped (as eq. 26–27 do for VCAC),

    F_c = −Jᵀ (J Jᵀ)⁻¹ (K h + B ḣ),                                              (penalty)

i.e. per row of a scalar constraint F_c = −(K d + B ḋ) n̂ with the first-order distance
d = h/‖∇h‖ and the unit normal n̂ = ∇h/‖∇h‖: a spring K [N/m] and a damper B [N·s/m] along the
normals (in joint space J⁺h is the minimum-norm joint correction and K is in N·m/rad). Unlike
VCAC the operator's force is never removed, so the deviation under a force F is F/K: rigidity
needs stiffness. :class:`PlainAdmittance` is F_c = 0 (no constraint).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ...constraints.base import Constraint
from ...dynamics.models import VirtualDynamics, spd_solve
from .._runtime import ConstraintParams, check_constraint
from .base import Baseline, ForceLaw, Stateless, law_param


class PenaltySpring(ConstraintParams, Stateless, Baseline):
    """Spring–damper towards h(θ) = 0 along the constraint's normals (module doc).

    Args:
        dynamics: the virtual dynamics.
        constraint: h(θ) with ``constraint.n == dynamics.n``.
        stiffness: K [N/m] (N·m/rad in joint space).
        damping: B [N·s/m] (N·m·s/rad).
        row_threshold: rows with ‖J_i‖² ≤ this are dropped (no force from them).
        integrator, max_correction, backend: As in :class:`~.base.Baseline`.
    """

    param_names = ("stiffness", "damping", "row_threshold")
    label = "penalty spring-damper"

    def __init__(
        self,
        dynamics: VirtualDynamics,
        constraint: Constraint,
        stiffness: float,
        damping: float,
        *,
        row_threshold: float = 1e-10,
        integrator: str = "rk4",
        max_correction: float = 200.0,
        backend: str = "auto",
    ) -> None:
        check_constraint(constraint, dynamics)
        self.constraint = constraint
        self.k = constraint.k
        self.info_names = ("masked_rows", *(f"h_{i + 1}" for i in range(self.k)))
        self._init_common(dynamics, integrator, max_correction)
        self._con_params = constraint.params
        self.stiffness = stiffness
        self.damping = damping
        self.row_threshold = row_threshold
        self._build(backend)

    def _layout(self) -> dict[str, slice]:
        out = super()._layout()
        off = max(s.stop for s in out.values())
        out["con"] = slice(off, off + len(self._con_params))
        return out

    def _param_values(self) -> NDArray:
        return np.concatenate([super()._param_values(), self._con_params])

    stiffness = law_param("stiffness")
    """K [N/m] (N·m/rad in joint space)."""
    damping = law_param("damping")
    """B [N·s/m] (N·m·s/rad)."""
    row_threshold = law_param("row_threshold", high=math.inf)
    """Rows with ‖J_i‖² ≤ this are dropped (no force from them)."""

    def _symbols(self, pv: ca.SX) -> dict[str, ca.SX]:
        p = super()._symbols(pv)
        p["con"] = pv[self._slices["con"]]
        return p

    def _force(self, theta, dtheta, z, tau, p, pre) -> ForceLaw:
        h, J, hdot, _ = self.constraint.derivatives(theta, dtheta, p["con"])
        mask = ca.if_else(ca.sum2(J * J) > p["row_threshold"], 1.0, 0.0)
        G = ca.mtimes(J, J.T)
        G = G * ca.mtimes(mask, mask.T) + ca.diag(1.0 - mask)
        w = spd_solve(G, mask * (p["stiffness"] * h + p["damping"] * hdot))
        force = -ca.mtimes(J.T, w)
        info = ca.vertcat(self.k - ca.sum1(mask), h)
        return ForceLaw(force, ca.SX.zeros(0), info)


class PlainAdmittance(Stateless, Baseline):
    """The virtual dynamics alone, u = τ (no constraint; paper 000's γ = 0)."""

    param_names = ()
    info_names = ()
    label = "plain admittance"

    def __init__(
        self, dynamics: VirtualDynamics, *, integrator: str = "rk4", backend: str = "auto"
    ) -> None:
        self._init_common(dynamics, integrator, float("inf"))
        self._build(backend)

    def _force(self, theta, dtheta, z, tau, p, pre) -> ForceLaw:
        return ForceLaw(ca.SX.zeros(self.n), ca.SX.zeros(0), ca.SX.zeros(0))
