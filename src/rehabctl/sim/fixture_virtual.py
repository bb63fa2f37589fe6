"""Virtual-only closed loop of the guiding fixture: patient ↔ proxy ↔ an ideal impedance.

The loop of :class:`~rehabctl.sim.panda.PandaFixtureLoop` without the robot: the Cartesian
impedance of paper 002 eq. (15) is taken as perfectly rendered, so the grip point x obeys

    M_A x̃̈ + K_D x̃̇ + F_el(x̃) = F_h,      x̃ = x − x_d(s),                     (15)

with a constant isotropic apparent mass M_A = m_A I and damping K_D = k_D I. The proxy
(s, ṡ) is the fixture's own compiled step (eq. 7–8, 24–27, exact ZOH) driven by the patient's
force F_h (an ideal force sensor), and F_h is the patient model of :mod:`rehabctl.sim.patient`:

    F_h = sat_{F_max}(drive_k − K_h x − B_h ẋ),     drive_k = K_h p*_k + B_h v*_k + n_k.

Discretisation at dt: the proxy step is exact for the held force; the grip point uses
semi-implicit Euler, ẋ⁺ = ẋ + dt·ẍ, x⁺ = x + dt·ẋ⁺ (stable while ω dt < 2 for the stiffest
local spring: with m_A = 3 kg and the barrier saturated at 50 N the largest stiffness is
χδ²(δ² + z_s²)/(δ² − z_s²)² ≈ 2.7e4 N/m for χ = 2500 N/m, δ = 1 cm, i.e. ω dt ≈ 0.09 at 1 kHz).

Defaults: m_A = 3 kg (the Panda's Cartesian inertia at the figure-eight's start pose has
diagonal ≈ 1.9 / 1.5 / 5.2 kg), k_D = 40 N·s/m (the impedance damping of the Panda
reproduction). The patient's K_h, B_h and F_max are per-step inputs (not compiled in), so one
compiled rollout serves patients of any strength and effort.

A whole repetition is one compiled rollout (the state is fed back in C): ~10 k steps in a
few milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .._validate import positive
from ..control.fixture import INFO, GuidingFixture
from ..errors import NumericalError, ParameterError
from ..kernels import KernelLibraryOwner, KernelSpec, Port, build
from .operator import saturate
from .patient import PatientModel, PatientPlan

#: the rollout's outputs per step: the :class:`FixtureTrace` fields, each (name, size)
_OUT = (
    ("s", 1),
    ("s_dot", 1),
    ("x", 3),
    ("x_dot", 3),
    ("force", 3),  # F_h, the patient's force
    ("x_d", 3),
    ("xd_dot", 3),
    ("elastic_force", 3),  # F_el (the fixture pushes the user with −F_el)
    ("tangent", 3),
    ("info", len(INFO)),
)


@dataclass
class FixtureTrace:
    """Per-step log of a virtual fixture trial (rows: the state at the start of each step)."""

    t: NDArray
    s: NDArray  # proxy arc length, wrapped to [0, L) on a closed path
    s_dot: NDArray
    x: NDArray  # grip point (3)
    x_dot: NDArray
    force: NDArray  # patient force F_h
    x_d: NDArray
    xd_dot: NDArray
    elastic_force: NDArray
    tangent: NDArray
    info: dict[str, NDArray]  # the fixture's INFO signals per step
    f_assist: float
    dt: float

    @property
    def steps(self) -> int:
        return len(self.t)


class FixtureVirtualLoop(KernelLibraryOwner):
    """Patient + guiding fixture + ideal impedance as one rollout kernel (module doc).

    Args:
        fixture: the guiding fixture (its path and integrator are compiled in; its parameters
            — χ, δ, m, b, κ, F_a, … — are read at every :meth:`run`).
        dt: time step [s].
        apparent_mass: m_A [kg].
        damping: k_D [N·s/m].
    """

    def __init__(
        self,
        fixture: GuidingFixture,
        dt: float = 1e-3,
        apparent_mass: float = 3.0,
        damping: float = 40.0,
    ) -> None:
        if not isinstance(fixture, GuidingFixture):
            raise ParameterError(f"'fixture' must be a GuidingFixture, got {fixture!r}")
        self.fixture = fixture
        self.dt = positive("dt", dt)
        self.apparent_mass = positive("apparent_mass", apparent_mass)
        self.damping = positive("damping", damping)
        step_f = fixture.kernel("step").spec.function
        n_fx = step_f.numel_in(4)
        X = ca.SX.sym("X", 8)  # s, ṡ, x, ẋ
        w = ca.SX.sym("w", 6)  # drive (3), K_h, B_h, F_max
        p = ca.SX.sym("p", n_fx + 2)
        s_state, x, xd = X[0:2], X[2:5], X[5:8]
        drive, K, B, fmax = w[0:3], w[3], w[4], w[5]
        m_a, k_d = p[n_fx], p[n_fx + 1]
        f_h = saturate(drive - K * x - B * xd, fmax)
        s1, phi, xd_dot, xd_ddot, f_el, tangent, info = step_f(s_state, x, f_h, self.dt, p[:n_fx])
        acc = xd_ddot + (f_h - k_d * (xd - xd_dot) - f_el) / m_a
        xd1 = xd + self.dt * acc
        x1 = x + self.dt * xd1
        y = ca.vertcat(s_state, x, xd, f_h, phi, xd_dot, f_el, tangent, info)
        spec = KernelSpec(
            "fixture_loop",
            ca.Function("fixture_loop", [X, w, p], [ca.vertcat(s1, x1, xd1), y]),
            (Port("X", 8), Port("w", 6)),
            (Port("X", 8), Port("y", int(y.shape[0]))),
            n_fx + 2,
            doc="virtual fixture loop: patient + proxy (eq. 7-8, 24-27) + ideal impedance (15)",
            rollout=True,
        )
        self._lib = build([spec], self._params(), fixture.backend)
        self._kernel = self._lib["fixture_loop"]

    def _params(self) -> NDArray:
        return np.r_[list(self.fixture.params.values()), self.apparent_mass, self.damping]

    def run(
        self,
        plan: PatientPlan,
        patient: PatientModel,
        x0: NDArray | None = None,
        s0: float = 0.0,
    ) -> FixtureTrace:
        """One trial: the proxy at rest at ``s0``, the grip at rest at ``x0`` (default φ(s0)),
        the patient's ``plan`` (sampled at this loop's dt) with the impedance of ``patient``.

        Args:
            plan: The patient's plan (intent and noise), sampled at this loop's dt.
            patient: The patient's impedance.
            x0: The grip's start [m] (default φ(s0)).
            s0: The proxy's start on the path [m].

        Returns:
            The trial's :class:`FixtureTrace`.
        """
        if abs(plan.dt - self.dt) > 1e-15:
            raise ParameterError(f"the plan's dt ({plan.dt}) must be the loop's ({self.dt})")
        fx = self.fixture
        fx.reset(s0, 0.0)
        x_start = fx.path.position(fx.s) if x0 is None else np.asarray(x0, dtype=float)
        X0 = np.r_[fx.state, x_start, np.zeros(3)]
        steps = plan.steps
        w = np.empty((steps, 6))
        w[:, :3] = plan.drive
        w[:, 3], w[:, 4], w[:, 5] = patient.stiffness, patient.damping, patient.max_force
        self._lib.params[:] = self._params()  # pick up run-time parameter changes
        y, status, x_end = self._kernel.rollout(X0, w)
        if status:
            raise NumericalError(f"virtual fixture loop failed with status {status}")
        cols, off = {}, 0
        for name, size in _OUT:
            cols[name] = y[:, off : off + size] if size > 1 else y[:, off]
            off += size
        info = cols.pop("info")
        fx.reset(x_end[0], x_end[1])
        return FixtureTrace(
            t=plan.t.copy(),
            **cols,
            info={name: info[:, i] for i, name in enumerate(INFO)},
            f_assist=fx.f_assist,
            dt=self.dt,
        )

    def describe(self) -> dict:
        """The loop's model and parameters, with units, for the outputs.

        Returns:
            A JSON-ready dict.
        """
        return {
            "model": "ideal Cartesian impedance M_A x~'' + K_D x~' + F_el = F_h (paper 002 eq. 15) "
            "with the guiding fixture's proxy; semi-implicit Euler for the grip point",
            "apparent_mass_kg": self.apparent_mass,
            "damping_Ns_per_m": self.damping,
            "dt_s": self.dt,
        }
