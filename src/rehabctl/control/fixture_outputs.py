"""What the guiding fixture returns: the output of one step (reference, elastic force, flags),
the elastic terms at one point and the storage function's parts (paper 002 eq. 5, 17, 24–27)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .fixture_graph import INFO

_OFF = 2 + 5 * 3  # offset of `info` in the step kernel's packed outputs

_I = {name: _OFF + i for i, name in enumerate(INFO)}

_SAT, _BREACH, _CLIP, _LAPS = (
    _I[n] for n in ("barrier_saturated", "breached", "force_clipped", "laps")
)


def _packed(name: str, kind: type = float) -> property:
    """A read-only attribute of :class:`FixtureOutput`: the packed output ``name`` as ``kind``
    (its docstring is the attribute docstring under the assignment)."""
    i = _I[name]
    return property(lambda self: kind(self._buf[i]))


@dataclass(frozen=True)
class ElasticTerms:
    """Eq. (24)–(27) at one (s, x): force, potential, deviations and flags."""

    force: NDArray  # F_el [N], along x̃ (the robot pushes the user with −F_el)
    potential: float  # U_el = U_par + U_perp [J]
    potential_tangential: float
    potential_normal: float
    normal_deviation: float  # ‖x̃_⊥‖ [m]
    tangential_deviation: float  # t̂ᵀx̃ [m]
    barrier_saturated: bool
    breached: bool
    tangential_saturated: bool


@dataclass(frozen=True)
class Storage:
    """Eq. (17) and its parts at one instant [J]; ``curvature_power`` [W] (module doc)."""

    total: float
    proxy_kinetic: float  # ½ m ṡ²
    error_kinetic: float  # ½ x̃̇ᵀ M_A x̃̇
    potential_tangential: float
    potential_normal: float
    curvature_power: float


class FixtureOutput:
    """What :meth:`GuidingFixture.step` returns, evaluated at the state *before* the step.

    Arrays (3,): ``x_d``, ``xd_dot``, ``xd_ddot`` (eq. 5), ``elastic_force`` (F_el of eq. 24,
    saturated), ``tangent`` (t̂ = φ′(s)/‖φ′(s)‖). Scalars: ``s``, ``s_dot`` (the proxy state
    at which they hold), ``s_ddot``, ``tangential_force`` (F_∥ of eq. 8, N),
    ``normal_deviation`` ‖x̃_⊥‖ and ``tangential_deviation`` t̂ᵀx̃ [m], and the flags. Pass one
    instance as ``out=`` to :meth:`GuidingFixture.step` to have it filled in place (no
    allocation); the arrays are views into one buffer that the next such step overwrites.
    """

    __slots__ = ("_buf", "elastic_force", "s", "s_dot", "tangent", "x_d", "xd_ddot", "xd_dot")

    _N = _OFF + len(INFO)  # the step kernel's packed outputs

    def __init__(self) -> None:
        self._buf = np.zeros(self._N)
        b = self._buf
        self.x_d, self.xd_dot, self.xd_ddot = b[2:5], b[5:8], b[8:11]
        self.elastic_force, self.tangent = b[11:14], b[14:17]
        self.s = self.s_dot = 0.0

    s_ddot = _packed("s_ddot")
    """s̈ [m/s²] (0 while resting against an end of an open path)."""
    tangential_force = _packed("tangential_force")
    """F_∥ = t̂ᵀF̂_h [N] (eq. 8; of the clipped reading if ``force_clipped``)."""
    normal_deviation = _packed("normal_deviation")
    """‖x̃_⊥‖ [m]."""
    tangential_deviation = _packed("tangential_deviation")
    """t̂ᵀx̃ [m]."""
    barrier_saturated = _packed("barrier_saturated", bool)
    """‖x̃_⊥‖ ≥ z_s: the barrier force is at ``max_force``."""
    breached = _packed("breached", bool)
    """‖x̃_⊥‖ ≥ δ: outside the channel."""
    tangential_saturated = _packed("tangential_saturated", bool)
    """The tangential spring force is at ``max_tangential_force``."""
    force_clipped = _packed("force_clipped", bool)
    """‖F̂_h‖ > ``force_range``: the reading was scaled down to it."""
    at_end = _packed("at_end", bool)
    """The proxy hit an end of an open path during the step (velocity zeroed)."""

    @property
    def restoring_force(self) -> NDArray:
        """−F_el: the force the fixture applies to the user (towards the path) [N]."""
        return -self.elastic_force

    @property
    def safety_event(self) -> bool:
        """The barrier saturated, the channel was breached or the force reading was clipped."""
        b = self._buf
        return bool(b.item(_SAT) or b.item(_BREACH) or b.item(_CLIP))

    def copy(self) -> FixtureOutput:
        """A copy of this output that the next step does not overwrite.

        Returns:
            The copy.
        """
        new = FixtureOutput()
        new._buf[:] = self._buf
        new.s, new.s_dot = self.s, self.s_dot
        return new

    def __repr__(self) -> str:
        return (
            f"FixtureOutput(s={self.s:.6g}, s_dot={self.s_dot:.6g}, x_d={self.x_d}, "
            f"elastic_force={self.elastic_force}, safety_event={self.safety_event})"
        )
