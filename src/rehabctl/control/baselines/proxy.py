"""The proxy-based guiding fixture of paper 002 (eq. 5–8, 24–27) on the comparison's virtual
dynamics.

:class:`rehabctl.control.GuidingFixture` is reused as it is: its compiled graph advances the
proxy on the path (m_p s̈ + b_p ṡ = φ′ᵀF̂_h + F_a, eq. 7–8) and gives the reference
x_d = φ(s), ẋ_d = φ′ṡ (eq. 5) and the band-type elastic force F_el(x̃) (eq. 24–27, saturated).
In paper 002 the robot renders M_A x̃̈ + (K_D + C_A) x̃̇ + F_el(x̃) = F_h (eq. 15); here the same
coupling acts on the comparison's admittance point (mass–damper M, b), x̃ = θ − φ(s):

    F_c = −F_el(θ − φ(s)) − K_D (θ̇ − φ′(s) ṡ),

with the operator's measured force τ driving the proxy (F̂_h = τ). The internal state is the
proxy's (s, ṡ), advanced once per tick by the fixture's own exact step; within a tick the
reference is held (the stages of an RK4 step re-evaluate F_el at their positions).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..._validate import runtime_vector
from ...dynamics.models import VirtualDynamics
from ...errors import ParameterError
from ..fixture import INFO, PARAMS, GuidingFixture
from .base import Baseline, ForceLaw, law_param, require_task_space

_INFO_INDEX = {name: i for i, name in enumerate(INFO)}


class ProxyFixture(Baseline):
    """Paper 002's guiding fixture coupled to the virtual point (module doc).

    Args:
        dynamics: the virtual dynamics (n = 3).
        fixture: a :class:`~rehabctl.control.GuidingFixture` (its path, parameters and proxy
            integrator are used; its parameters are copied at construction — change them
            through :meth:`set_fixture_param`).
        error_damping: K_D [N·s/m] on x̃̇ = θ̇ − φ′ṡ.
        integrator, max_correction, backend: As in :class:`~.base.Baseline`.
    """

    nz = 2
    info_names = ("s", "s_dot", "normal_deviation", "barrier_saturated", "breached")
    label = "proxy guiding fixture (paper 002)"

    def __init__(
        self,
        dynamics: VirtualDynamics,
        fixture: GuidingFixture,
        error_damping: float,
        *,
        integrator: str = "rk4",
        max_correction: float = 200.0,
        backend: str = "auto",
    ) -> None:
        if not isinstance(fixture, GuidingFixture):
            raise ParameterError(f"'fixture' must be a GuidingFixture, got {fixture!r}")
        require_task_space(dynamics, "proxy fixture")
        self.fixture = fixture
        self.path = fixture.path
        self.param_names = (*PARAMS, "error_damping")
        self._init_common(dynamics, integrator, max_correction)
        for name, value in fixture.params.items():
            self._set(name, value)
        self.error_damping = error_damping
        self._fx_step = fixture.kernel("step").spec.function
        self._fx_elastic = fixture.kernel("elastic").spec.function
        self._build(backend)

    error_damping = law_param("error_damping", high=math.inf)
    """K_D [N·s/m]."""

    def set_fixture_param(self, name: str, value: float) -> None:
        """Set a fixture parameter (χ, δ, κ, m, b, F_a, ...), validated by the fixture's own
        setter, and use it from the next tick on.

        Args:
            name: The parameter's name, one of ``PARAMS`` (:mod:`rehabctl.control.fixture_graph`).
            value: The new value, in that parameter's units.

        Raises:
            ParameterError: ``name`` is not a fixture parameter.
        """
        if name not in PARAMS:
            raise ParameterError(f"unknown fixture parameter {name!r}; known: {PARAMS}")
        setattr(self.fixture, name, value)
        self._set(name, self.fixture.params[name])

    def _force(self, theta, dtheta, z, tau, p, pre) -> ForceLaw:
        pf = ca.vertcat(*[p[name] for name in PARAMS])
        state1, _, xd_dot, _, _, _, info = self._fx_step(z, theta, tau, p["dt"], pf)
        f_el = self._fx_elastic(z[0], theta, pf)[0]
        force = -f_el - p["error_damping"] * (dtheta - xd_dot)
        diag = ca.vertcat(
            z[0],
            z[1],
            info[_INFO_INDEX["normal_deviation"]],
            info[_INFO_INDEX["barrier_saturated"]],
            info[_INFO_INDEX["breached"]],
        )
        return ForceLaw(force, state1, diag)

    def initial_state(self, theta: ArrayLike) -> NDArray:
        """The internal state z for a start at θ: the proxy at the path's closest point, at rest.

        Args:
            theta: θ, shape (3,) [m].

        Returns:
            z = (s, ṡ), shape (2,) [m, m/s].
        """
        x = runtime_vector("theta", theta, 3)
        return np.array([self.path.closest_arc_length(x), 0.0])
