"""Nearest-point guidance fixture: spring–damper towards the closest point of a parameterised
path or surface, found by warm-started Newton iterations (the family of He et al. [7] and
Selvaggio et al. [8] in paper 000's Table II: "Path, 2D Surface", "Iterative (Newton's method)").

The constraint set is given by a parameterisation φ(σ), σ ∈ Rᵈ (d = 1: an arc-length path,
d = 2: a surface). Each tick the closest point σ* = argmin_σ ½‖φ(σ) − x‖² is refined from the
previous tick's σ (the warm start) by Newton's method on g(σ) = Φ′ᵀ(φ − x) = 0:

    H = Φ′ᵀΦ′ + Σ_i (φ_i − x_i) ∇²φ_i,      σ ← σ − clip(H⁻¹ g, ±Δ_max),

(Φ′ = ∂φ/∂σ, 3×d), falling back to the Gauss–Newton step (Φ′ᵀΦ′)⁻¹g where H is not positive
definite, for a fixed maximum of ``iterations`` unrolled in the compiled graph (constant
worst-case cost); an iteration whose step is below ``tolerance`` ends the search (the remaining
ones change nothing) and the number of iterations used is reported, with the final |g|.
Closed paths wrap σ modulo L, open paths clamp it to [0, L].

The force, with e = x − φ(σ*) (normal to the set at a converged σ*) and the normal projector
P_N = I − Φ′(Φ′ᵀΦ′)⁻¹Φ′ᵀ,

    F_c = −K e − B P_N θ̇                                                      (spring–damper)

acts only across the set: motion along it is left to the operator, to first order. The search
runs once per tick (at the tick's start); the stages of an RK4 step use the set's tangent
plane at σ*, e = P_N(x − φ(σ*)), which is exact at the tick's start.

Where the set crosses itself (the figure-eight of paper 002) the closest point is not unique:
a warm-started search stays on its branch while that branch is a local minimum of the distance,
and jumps when it stops being one; the jumps are what the comparison counts.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..._validate import positive, runtime_vector, vector
from ...dynamics.models import VirtualDynamics
from ...errors import ParameterError
from ...paths import Path
from .base import Baseline, ForceLaw, law_param, require_task_space


class Parameterization(ABC):
    """φ(σ): Rᵈ → R³ with its first and second derivatives as CasADi expressions."""

    d: int

    @abstractmethod
    def expression(self, sigma: ca.SX) -> tuple[ca.SX, ca.SX, list[ca.SX]]:
        """(φ (3), Φ′ (3×d), [∇²φ_i (d×d) for i = 1..3]).

        Args:
            sigma: σ, the parameters, (d,) (in the units its class states).

        Returns:
            φ(σ) (3,) [m], its Jacobian Φ′ (3, d) and the Hessians of its three components, as
            CasADi expressions.
        """

    @abstractmethod
    def wrap(self, sigma: ca.SX) -> ca.SX:
        """σ mapped into the parameter domain (wrapped or clamped).

        Args:
            sigma: σ, (d,) (in the units its class states).

        Returns:
            The wrapped σ, (d,), a CasADi expression.
        """

    @abstractmethod
    def closest(self, x: ArrayLike) -> NDArray:
        """A global closest-point search (numeric, for initialising the warm start).

        Args:
            x: The point, shape (3,) [m].

        Returns:
            σ of the closest point, shape (d,) (in the units its class states).
        """

    @abstractmethod
    def describe(self) -> dict:
        """The parameterization's kind and parameters, with units, for the outputs.

        Returns:
            A JSON-ready dict.
        """


class PathParameterization(Parameterization):
    """An arc-length path φ(s) (:class:`rehabctl.paths.Path`), d = 1: σ₁ = s [m], wrapped into
    [0, L) on a closed path and clamped to [0, L] on an open one; the global search is the path's
    closest arc length."""

    d = 1

    def __init__(self, path: Path) -> None:
        if not isinstance(path, Path):
            raise ParameterError(f"'path' must be a rehabctl.paths.Path, got {path!r}")
        self.path = path
        self._fn = path.casadi_function("nearest_point_path")

    def expression(self, sigma: ca.SX) -> tuple[ca.SX, ca.SX, list[ca.SX]]:
        phi, d1, d2 = self._fn(sigma[0])
        return phi, d1, [d2[i] for i in range(3)]

    def wrap(self, sigma: ca.SX) -> ca.SX:
        L = self.path.length
        s = sigma[0]
        if self.path.closed:
            return s - L * ca.floor(s / L)
        return ca.fmin(ca.fmax(s, 0.0), L)

    def closest(self, x: ArrayLike) -> NDArray:
        return np.array([self.path.closest_arc_length(x)])

    def describe(self) -> dict:
        return {"kind": "path", "length_m": self.path.length, "closed": self.path.closed}


class SphereParameterization(Parameterization):
    """A sphere by latitude σ₁ and longitude σ₂ [rad] (d = 2, singular at the poles σ₁ = ±π/2):

    φ(σ) = c + r (cos σ₁ cos σ₂, cos σ₁ sin σ₂, sin σ₁),

    the latitude clamped to [−π/2, π/2], the longitude wrapped into [−π, π); the global search
    is the latitude and longitude of x − c, in closed form.
    """

    d = 2

    def __init__(self, center: ArrayLike, radius: float) -> None:
        self.center = vector("center", center, 3)
        self.radius = positive("radius", radius)

    def expression(self, sigma: ca.SX) -> tuple[ca.SX, ca.SX, list[ca.SX]]:
        if not hasattr(self, "_fn"):
            sg = ca.SX.sym("sigma", 2)
            lat, lon = sg[0], sg[1]
            c, r = self.center, self.radius
            phi = c + r * ca.vertcat(
                ca.cos(lat) * ca.cos(lon), ca.cos(lat) * ca.sin(lon), ca.sin(lat)
            )
            hess = [ca.hessian(phi[i], sg)[0] for i in range(3)]
            self._fn = ca.Function("sphere", [sg], [phi, ca.jacobian(phi, sg), *hess])
        phi, D, *hess = self._fn(sigma)
        return phi, D, list(hess)

    def wrap(self, sigma: ca.SX) -> ca.SX:
        lat = ca.fmin(ca.fmax(sigma[0], -0.5 * math.pi), 0.5 * math.pi)
        lon = sigma[1] - 2 * math.pi * ca.floor((sigma[1] + math.pi) / (2 * math.pi))
        return ca.vertcat(lat, lon)

    def closest(self, x: ArrayLike) -> NDArray:
        d = runtime_vector("x", x, 3) - self.center
        rho = float(np.hypot(d[0], d[1]))
        return np.array([math.atan2(d[2], rho), math.atan2(d[1], d[0])])

    def describe(self) -> dict:
        return {
            "kind": "sphere (latitude, longitude)",
            "center_m": self.center.tolist(),
            "radius_m": self.radius,
        }


def _solve_spd_small(H: ca.SX, g: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(H⁻¹g, H positive definite) for d ∈ {1, 2} in closed form."""
    if H.shape[0] == 1:
        h = H[0, 0]
        return g / ca.if_else(ca.fabs(h) > 1e-300, h, 1e-300), h > 0
    a, b, c = H[0, 0], H[0, 1], H[1, 1]
    det = a * c - b * b
    ok = ca.logic_and(a > 0, det > 0)
    dsafe = ca.if_else(ca.fabs(det) > 1e-300, det, 1e-300)
    return ca.vertcat(c * g[0] - b * g[1], -b * g[0] + a * g[1]) / dsafe, ok


class NearestPointFixture(Baseline):
    """Spring–damper towards the closest point, found by warm-started Newton (module doc).

    Args:
        dynamics: the virtual dynamics (task space, n = 3).
        parameterization: :class:`PathParameterization` or :class:`SphereParameterization`.
        stiffness: K [N/m] of the spring towards the closest point.
        damping: B [N·s/m] on the velocity normal to the set.
        iterations: maximum Newton iterations per law evaluation (unrolled; ≥ 1).
        tolerance: a step shorter than this ends the search [σ's units].
        max_step: largest step per iteration [σ's units] (a trust region).
        integrator, max_correction, backend: As in :class:`~.base.Baseline`.
    """

    param_names = ("stiffness", "damping", "tolerance", "max_step")
    label = "nearest-point fixture (Newton)"

    def __init__(
        self,
        dynamics: VirtualDynamics,
        parameterization: Parameterization,
        stiffness: float,
        damping: float,
        *,
        iterations: int = 6,
        tolerance: float = 1e-10,
        max_step: float = 0.05,
        integrator: str = "rk4",
        max_correction: float = 200.0,
        backend: str = "auto",
    ) -> None:
        if not isinstance(parameterization, Parameterization):
            raise ParameterError(
                f"'parameterization' must be a Parameterization, got {parameterization!r}"
            )
        require_task_space(dynamics, "nearest-point fixture")
        if (
            isinstance(iterations, bool)
            or not isinstance(iterations, int)
            or not (1 <= iterations <= 100)
        ):
            raise ParameterError(f"'iterations' must be an integer in [1, 100], got {iterations!r}")
        self.parameterization = parameterization
        self.iterations = iterations
        self.nz = parameterization.d
        d = parameterization.d
        self.info_names = (
            "iterations",
            "gradient",
            "distance",
            *[f"sigma_{i + 1}" for i in range(d)],
        )
        self._init_common(dynamics, integrator, max_correction)
        self.stiffness = stiffness
        self.damping = damping
        self.tolerance = tolerance
        self.max_step = max_step
        self._build(backend)

    # ------------------------------------------------------------------ parameters
    stiffness = law_param("stiffness")
    """K [N/m] of the spring towards the closest point."""
    damping = law_param("damping")
    """B [N·s/m] on the velocity normal to the set."""
    tolerance = law_param("tolerance", allow_zero=False, high=math.inf)
    """A step shorter than this ends the search [σ's units]."""
    max_step = law_param("max_step", allow_zero=False, high=math.inf)
    """Largest step per iteration [σ's units] (a trust region)."""

    # ------------------------------------------------------------------ law
    def search(self, x: ca.SX, sigma0: ca.SX, p: dict[str, ca.SX]):
        """Warm-started Newton (module doc): (σ*, φ(σ*), Φ′(σ*), iterations used, |g|).

        Args:
            x: The point θ, (3,) [m].
            sigma0: The warm start σ₀, (d,).
            p: The law's parameters by name (``max_step``, ``tolerance``), CasADi scalars.

        Returns:
            ``(sigma, phi, D, used, grad)``: σ*, φ(σ*) (3,) [m], Φ′(σ*) (3, d), the iterations
            used and the gradient norm |Φ′ᵀ(φ − x)| at σ*, as CasADi expressions.
        """
        par = self.parameterization
        sigma = par.wrap(sigma0)
        used = ca.SX(0.0)
        done = ca.SX(0.0)
        for _ in range(self.iterations):
            phi, D, hess = par.expression(sigma)
            r = phi - x
            g = ca.mtimes(D.T, r)
            JtJ = ca.mtimes(D.T, D)
            H = JtJ + sum((r[i] * hess[i] for i in range(3)), ca.SX.zeros(par.d, par.d))
            newton, ok = _solve_spd_small(H, g)
            gauss, _ = _solve_spd_small(JtJ, g)
            step = ca.if_else(ok, newton, gauss)
            step = ca.fmin(ca.fmax(step, -p["max_step"]), p["max_step"])
            small = ca.norm_inf(step) < p["tolerance"]
            active = done < 0.5
            sigma = ca.if_else(active, par.wrap(sigma - step), sigma)
            used = used + ca.if_else(active, 1.0, 0.0)
            done = ca.if_else(ca.logic_or(done > 0.5, small), 1.0, 0.0)
        phi, D, _ = par.expression(sigma)
        grad = ca.norm_2(ca.mtimes(D.T, phi - x))
        return sigma, phi, D, used, grad

    def _prepare(self, theta, dtheta, z, tau, p) -> ca.SX:
        """The Newton search, once per tick at the tick's start: (σ*, φ*, Φ′*, used, |g|)."""
        sigma, phi, D, used, grad = self.search(theta, z, p)
        return ca.vertcat(sigma, phi, ca.vec(D), used, grad)

    def _force(self, theta, dtheta, z, tau, p, pre) -> ForceLaw:
        d = self.parameterization.d
        sigma, phi = pre[0:d], pre[d : d + 3]
        D = ca.reshape(pre[d + 3 : d + 3 + 3 * d], 3, d)
        used, grad = pre[4 * d + 3], pre[4 * d + 4]

        def tangential(w):  # Π w, the projection on the tangent space at σ*
            JtJ = ca.mtimes(D.T, D)
            if d == 1:
                return ca.mtimes(D, ca.mtimes(D.T, w)) / ca.fmax(JtJ[0, 0], 1e-300)
            sol, _ = _solve_spd_small(JtJ, ca.mtimes(D.T, w))
            return ca.mtimes(D, sol)

        # within the tick the set is its tangent plane at σ* (exact at the tick's start, where
        # x − φ* is normal at a converged σ*)
        r = theta - phi
        e = r - tangential(r)
        force = -p["stiffness"] * e - p["damping"] * (dtheta - tangential(dtheta))
        info = ca.vertcat(used, grad, ca.norm_2(e), sigma)
        return ForceLaw(force, sigma, info)

    def initial_state(self, theta: ArrayLike) -> NDArray:
        """The controller's initial state: σ of the closest point to θ.

        Args:
            theta: θ, shape (3,) [m].

        Returns:
            σ, shape (d,).
        """
        return self.parameterization.closest(runtime_vector("theta", theta, 3))

    def describe(self) -> dict:
        """The baseline's parameters, the iteration limit and the parameterization.

        Returns:
            A JSON-ready dict.
        """
        return {
            **super().describe(),
            "iterations_max": self.iterations,
            "parameterization": self.parameterization.describe(),
        }
