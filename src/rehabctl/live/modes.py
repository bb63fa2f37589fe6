"""The live app's control modes, each its own small object over the same safety filter.

Every mode takes the sensed grip state and the guarded force of this cycle and returns the
limited command (x_c, ẋ_c) and the elastic force F_el the Cartesian impedance renders
(:mod:`.tracking`):

* :class:`ControlMode` — what every mode provides (``gamma``, ``reset``, ``step``);
* :class:`FreeMode` — the admittance step of eq. (12) with γ = 0 (also used while teaching: the
  UI records the handle's path meanwhile);
* :class:`VcacMode` — the same admittance on a constraint, γ ∈ [0, 1]
  (:class:`rehabctl.control.VirtualConstraintController`, one per constraint, built once);
* :class:`FixtureMode` — the guiding fixture's proxy and reference on a path
  (:class:`rehabctl.control.GuidingFixture`, eq. 5–8, 24–27).

Each mode fills ``metrics`` (deviation [m], normal and tangential force [N]), ``reference`` and,
for the fixture, ``proxy`` (s, ṡ); the limited command goes into the controller's ``command``
buffers (the filter's ``out=`` path: nothing is allocated per cycle).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .. import constraints
from ..control import LinearTransversal, VirtualConstraintController
from ..control.fixture import GuidingFixture
from ..dynamics import MassDamper
from ..kernels import KernelSpec, Port, build
from ..paths import Path

CONSTRAINTS = ("ellipse", "circle", "plane", "sphere")


def make_constraint(name: str, c: NDArray, cfg) -> constraints.Constraint:
    """The constraint ``name`` round the centre ``c`` with the sizes of ``cfg`` (LiveConfig).

    Args:
        name: one of :data:`CONSTRAINTS`.
        c: the centre [m].
        cfg: the live configuration (``ellipse_axes``, ``radius``).

    Returns:
        The constraint.
    """
    if name == "ellipse":
        return constraints.Ellipse(c[:2], cfg.ellipse_axes, plane_height=float(c[2]))
    if name == "circle":
        return constraints.Circle(c, cfg.radius)
    if name == "plane":
        return constraints.Plane(c, (0.0, 0.0, 1.0))
    return constraints.Sphere(c, cfg.radius)


def deviation_kernel(con: constraints.Constraint):
    """Compiled (θ, τ) → (distance to Ω ≈ √Σ(h_i/‖∇h_i‖)² [m], ‖Nτ‖, tangential ‖τ‖) from the
    constraint's own graph (first order in the distance, exact for planes and spheres).

    Args:
        con: the constraint.

    Returns:
        The compiled kernel (output ``out``, 3).
    """
    th, tau = ca.SX.sym("theta", 3), ca.SX.sym("tau", 3)
    p = ca.SX.sym("p", 0)
    h = con.expression(th, ca.DM(con.params))
    J = ca.jacobian(h, th)
    jn = ca.fmax(ca.sqrt(ca.sum2(J * J)), 1e-9)
    dist = ca.norm_2(h / jn)
    ntau = ca.mtimes(J, tau) / jn
    nn = ca.sumsqr(ntau)
    tang = ca.sqrt(ca.fmax(ca.sumsqr(tau) - nn, 0.0))
    spec = KernelSpec(
        "deviation",
        ca.Function("deviation", [th, tau, p], [ca.vertcat(dist, ca.sqrt(nn), tang)]),
        (Port("theta", 3), Port("tau", 3)),
        (Port("out", 3),),
        0,
        doc="distance to the constraint and the normal/tangential parts of a force",
    )
    return build([spec], np.zeros(0))["deviation"]


class AdmittanceFamily:
    """The VCAC controllers and deviation kernels of every constraint, built once (no compile
    while the loop runs); shared by :class:`FreeMode` and :class:`VcacMode`.

    Args:
        center: the constraints' centre [m].
        cfg: the live configuration.
    """

    def __init__(self, center: NDArray, cfg) -> None:
        dyn = MassDamper([cfg.vcac_mass] * 3, [cfg.vcac_damping] * 3)
        self.cfg = cfg
        self.vcac: dict[str, VirtualConstraintController] = {}
        self.deviation: dict[str, object] = {}
        for name in CONSTRAINTS:
            con = make_constraint(name, center, cfg)
            law = LinearTransversal.from_natural_frequency(5.0, 1.0, con.k)
            self.vcac[name] = VirtualConstraintController(
                dyn, con, law.gains, strength=1.0, max_correction=cfg.max_correction
            )
            self.deviation[name] = deviation_kernel(con)
        self._th = (np.zeros(3), np.zeros(3))  # the proposal
        self._cmd = (np.zeros(3), np.zeros(3))  # the filter's command the proposal starts from

    def set_field(self, omega_n: float, zeta: float) -> None:
        """The restoring field's ωₙ [rad/s] and ζ of every constraint (live, no stop).

        Args:
            omega_n: the natural frequency ωₙ [rad/s].
            zeta: the damping ratio ζ.
        """
        for ctrl in self.vcac.values():
            ctrl.gains = LinearTransversal.from_natural_frequency(omega_n, zeta, ctrl.k).gains


class ControlMode:
    """What every mode provides (module doc): the controller calls :meth:`reset` when it
    switches to the mode and :meth:`step` every cycle."""

    #: whether the mode runs an exercise on a path (the fixture's impedance renders it)
    exercise = False

    def gamma(self, values: dict) -> float:
        """The constraint strength this mode applies: 0 unless the mode takes it from the
        parameters.

        Args:
            values: the live parameters.

        Returns:
            γ.
        """
        return 0.0

    def reset(self, filt) -> None:
        """Re-anchor the mode when the controller switches to it; by default nothing (the
        admittance starts from the filter's command).

        Args:
            filt: the safety filter.
        """

    def step(self, lc, filt, dt: float) -> tuple[NDArray, NDArray]:
        """One proposal through the limiter; fills ``lc.f_el``, ``lc.metrics``, ``lc.reference``.

        Args:
            lc: the controller (its sensed state, guarded force, buffers).
            filt: the safety filter.
            dt: the cycle time [s].

        Returns:
            The limited command (x_c, ẋ_c): ``lc.command``'s buffers, written in place.
        """
        raise NotImplementedError


class FreeMode(ControlMode):
    """Admittance with γ = 0 (module doc) on the constraint held by ``state.constraint``.

    Args:
        family: the shared controllers.
    """

    def __init__(self, family: AdmittanceFamily) -> None:
        self.family = family

    def step(self, lc, filt, dt: float) -> tuple[NDArray, NDArray]:
        fam = self.family
        ctrl = fam.vcac[lc.constraint]
        g = self.gamma(lc.values)
        if ctrl.strength != g:
            ctrl.strength = g
        th, dth = filt.read_command(out=fam._cmd)
        ctrl.step(th, dth, lc.tau_guard, dt, out=fam._th)
        xc, vc = filt.limit(*fam._th, out=lc.command)
        np.subtract(lc.x_sensed, xc, out=lc.f_el)
        lc.f_el *= fam.cfg.tracking_stiffness
        k_dev = fam.deviation[lc.constraint]
        k_dev.call(lc.x_sensed, lc.f_sensed)
        lc.metrics[:] = k_dev.outputs["out"]
        lc.reference[:] = xc
        return xc, vc


class VcacMode(FreeMode):
    """Admittance on the constraint with γ from the parameters (module doc)."""

    def gamma(self, values: dict) -> float:
        """γ from the live parameters: ``values["gamma"]``."""
        return values["gamma"]


class FixtureMode(ControlMode):
    """The guiding fixture on a path (module doc); γ = 0 (the fixture constrains).

    Args:
        path: the exercise path.
        values: the live parameters (χ, δ, m, b, F_a).
        cfg: the live configuration (κ, the barrier's saturation).
    """

    exercise = True

    def __init__(self, path: Path, values: dict, cfg) -> None:
        self.path = path
        self.fixture = GuidingFixture(
            path,
            values["proxy_mass"],
            values["proxy_damping"],
            values["chi"],
            values["delta"],
            cfg.kappa,
            f_assist=values["assist"],
            max_force=cfg.fixture_max_force,
        )
        self._out = None
        self._tmp = np.zeros(3)

    def reset(self, filt) -> None:
        """Put the proxy at the path point closest to the command of the safety filter
        ``filt``, at rest."""
        self.fixture.reset(self.path.closest_arc_length(filt.command[0]), 0.0)

    def step(self, lc, filt, dt: float) -> tuple[NDArray, NDArray]:
        """As :meth:`ControlMode.step`; also fills ``lc.proxy`` (s, ṡ)."""
        fx = self.fixture
        out = fx.step(lc.x_sensed, lc.tau_guard, dt, self._out)
        self._out = out
        xc, vc = filt.limit(out.x_d, out.xd_dot, out=lc.command)
        lc.proxy[0], lc.proxy[1] = out.s, out.s_dot
        lc.reference[:] = out.x_d
        # F_el of the band at x relative to the (limited) command, tangent at the proxy
        k_el = fx.kernel("elastic")
        np.subtract(out.x_d, xc, out=self._tmp)
        self._tmp += lc.x_sensed
        k_el.call(out.s, self._tmp)
        lc.f_el[:] = k_el.outputs["force"]
        lc.metrics[0] = out.normal_deviation
        ft = out.tangential_force
        lc.metrics[2] = abs(ft)
        fn2 = float(lc.f_sensed @ lc.f_sensed) - ft * ft
        lc.metrics[1] = math.sqrt(max(fn2, 0.0))
        return xc, vc


__all__ = [
    "CONSTRAINTS",
    "AdmittanceFamily",
    "ControlMode",
    "FixtureMode",
    "FreeMode",
    "VcacMode",
    "deviation_kernel",
    "make_constraint",
]
