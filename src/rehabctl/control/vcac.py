"""Virtually constrained admittance control (paper 000 §II-D, eq. 12), on compiled kernels.

With A := L_g L_f h = J M⁻¹ and L_f²h = (∂(Jθ̇)/∂θ) θ̇ − J M⁻¹(C + G), the law is

    u = τ − γ A# A τ + sgn(γ) A# (v(η) − L_f²h),        η_i = (h_i, ḣ_i),

where A# is a right inverse of A (A A# = I). Substituted into M θ̈ + C + G = u it gives the
transversal error dynamics ë = (1 − γ) A τ + sgn(γ)(v − L_f²h) + L_f²h, i.e. ë = v for γ = 1 (any
τ) and for γ > 0 with τ = 0 (eq. 16–17). Motions tangent to Ω are left to the operator.

Right inverses (docs/math.md, “Which generalized inverse”):

* ``"dynamic"`` (default) — A# = Jᵀ(J M⁻¹ Jᵀ)⁻¹ (Gauss's principle). The correction lies in
  range(Jᵀ), so it does no work on any velocity tangent to Ω: the constrained system is
  transparent along Ω and the constraint forces are workless.
* ``"moore-penrose"`` — A# = Aᵀ(A Aᵀ)⁻¹, as printed. With an anisotropic M the correction lies
  in range(M⁻¹Jᵀ) and does work on tangent motions (neither transparent nor passive).

Rows of A that are numerically zero (‖A_i‖² ≤ ``row_threshold``) are dropped (eq. 26–27): in a
flat region of h (∇h = 0) the law leaves u = τ. Because the correction grows like 1/‖A_i‖ near a
critical point of h where h ≠ 0 (the centre of an ellipse), the correction ‖u − τ‖ is also
saturated at ``max_correction`` and every saturation is reported (docs/math.md, “Masked rows”).

Note on the paper's proof of Objective 1: it claims A = 0 on Ω. That holds only where ∇h = 0;
on a regular level set (the ellipse) A ≠ 0 on Ω and the law removes γ of the transversal force
and adds the curvature compensation −A# L_f²h. The properties that do hold are tested:
γ = 0 ⇒ u = τ everywhere; in a flat region u = τ; γ = 1 ⇒ Ω invariant for any τ; γ > 0, τ = 0 ⇒
Ω attractive.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import scalar, time_step, vector
from ..constraints.base import Constraint
from ..dynamics.bounds import VirtualBounds
from ..dynamics.models import VirtualDynamics, spd_solve
from ..errors import ParameterError
from ..kernels import KernelLibrary, KernelSpec, Port, build, export_c
from .transversal import LinearTransversal, NonlinearTransversal, TransversalLaw

Inverse = Literal["dynamic", "moore-penrose"]
Integrator = Literal["rk4", "midpoint", "zoh"]
INVERSES = ("dynamic", "moore-penrose")
INTEGRATORS = ("rk4", "midpoint", "zoh")


@dataclass(frozen=True)
class LawTerms:
    """Every term of eq. (12) at one state, for logging and figures (numpy arrays)."""

    u: NDArray  # command to the virtual dynamics
    h: NDArray  # constraint value, (k,)
    hdot: NDArray  # J θ̇, (k,)
    restoring: (
        NDArray  # A#(v − L_f²h) as applied: the restoring field (same for all γ > 0; 0 at γ = 0)
    )
    removed: NDArray  # −γ A#Aτ: the part of the operator's force taken away
    transversal_force: NDArray  # N τ of eq. (25), (k,)
    masked_rows: int  # rows of A dropped as numerically zero
    saturated: bool  # the correction hit ``max_correction``


@dataclass(frozen=True)
class _Sym:
    """Symbols and parameter slices of one controller graph."""

    theta: ca.SX
    dtheta: ca.SX
    tau: ca.SX
    gamma: ca.SX
    dt: ca.SX
    p: ca.SX
    p_dyn: ca.SX
    p_con: ca.SX
    p_law: ca.SX
    lower: ca.SX
    upper: ca.SX
    row_threshold: ca.SX
    max_correction: ca.SX
    damping: ca.SX


class VirtualConstraintController:
    """Eq. (12) plus the virtual dynamics, generated as C and called on preallocated buffers.

    Args:
        dynamics: the virtual dynamics (e.g. :class:`rehabctl.MassDamper`).
        constraint: h(θ) = 0 with ``constraint.n == dynamics.n``.
        gains: transversal gains k_i ≻ 0, shape (k, 2) or (2,) — or a callable
            ``v(h, hdot)`` in CasADi operations for a nonlinear transversal law.
        strength: γ ∈ [0, 1]; settable at run time (``controller.strength = 0.5``).
        inverse: ``"dynamic"`` (default) or ``"moore-penrose"`` (as printed in the paper).
        integrator: ``"rk4"`` (default; eq. 12 re-evaluated at every stage with τ held, which
            keeps h = 0 to ~1e-11 under γ = 1), ``"midpoint"``, or ``"zoh"`` (u held over the
            step; exact for a mass–damper but h drifts by O(dt²) per step).
        row_threshold: rows with ‖A_i‖² ≤ this are dropped (eq. 26–27), in A's units.
        max_correction: bound on ‖u − τ‖ (N, or N·m in joint space); ``inf`` for none.
        inverse_damping: λ ≥ 0 added to the k×k Gram matrix (damped least squares); 0 = exact.
        backend: ``"auto"``, ``"compiled"`` or ``"interpreted"`` (see :func:`rehabctl.kernels.build`).

    Inputs are θ [n], θ̇ [n], τ [n] in the dynamics' units; bad values raise ``ValueError``
    subclasses naming the argument and leave everything unchanged.
    """

    def __init__(
        self,
        dynamics: VirtualDynamics,
        constraint: Constraint,
        gains: ArrayLike | Callable[[ca.SX, ca.SX], ca.SX],
        strength: float = 1.0,
        inverse: Inverse = "dynamic",
        *,
        integrator: Integrator = "rk4",
        row_threshold: float = 1e-10,
        max_correction: float = math.inf,
        inverse_damping: float = 0.0,
        backend: str = "auto",
    ) -> None:
        if not isinstance(dynamics, VirtualDynamics):
            raise ParameterError(f"'dynamics' must be a VirtualDynamics, got {dynamics!r}")
        if not isinstance(constraint, Constraint):
            raise ParameterError(f"'constraint' must be a Constraint, got {constraint!r}")
        if constraint.n != dynamics.n:
            raise ParameterError(
                f"'constraint' acts on n = {constraint.n} coordinates but 'dynamics' has "
                f"n = {dynamics.n}"
            )
        if inverse not in INVERSES:
            raise ParameterError(f"'inverse' must be one of {INVERSES}, got {inverse!r}")
        if integrator not in INTEGRATORS:
            raise ParameterError(f"'integrator' must be one of {INTEGRATORS}, got {integrator!r}")
        self.dynamics = dynamics
        self.constraint = constraint
        self.n, self.k = dynamics.n, constraint.k
        self.inverse: Inverse = inverse
        self.integrator: Integrator = integrator
        self.law: TransversalLaw = (
            NonlinearTransversal(gains, self.k)
            if callable(gains)
            else LinearTransversal(gains, self.k)
        )
        self._limits = np.array(
            [
                scalar("row_threshold", row_threshold, low=0.0),
                scalar("max_correction", max_correction, low=0.0, low_open=True, allow_inf=True),
                scalar("inverse_damping", inverse_damping, low=0.0),
            ]
        )
        bounds: VirtualBounds = dynamics.bounds
        parts = [dynamics.params, constraint.params, self.law.params, bounds.lower, bounds.upper]
        self._slices = {}
        off = 0
        for name, arr in zip(("dyn", "con", "law", "lower", "upper"), parts, strict=True):
            self._slices[name] = slice(off, off + len(arr))
            off += len(arr)
        self._slices["limits"] = slice(off, off + 3)
        params = np.concatenate([*parts, self._limits])
        self._lib: KernelLibrary = build(self._specs(len(params)), params, backend)
        self._k_step = self._lib["step"]
        self._k_law = self._lib["law"]
        self._k_h = self._lib["h"]
        self._k_ntau = self._lib["transversal_force"]
        self._strength = 0.0
        self.strength = strength

    # ------------------------------------------------------------------ symbolic graph
    def _symbols(self, n_params: int) -> _Sym:
        n = self.n
        p = ca.SX.sym("p", n_params)
        sl = self._slices
        lim = p[sl["limits"]]
        return _Sym(
            theta=ca.SX.sym("theta", n),
            dtheta=ca.SX.sym("dtheta", n),
            tau=ca.SX.sym("tau", n),
            gamma=ca.SX.sym("gamma"),
            dt=ca.SX.sym("dt"),
            p=p,
            p_dyn=p[sl["dyn"]],
            p_con=p[sl["con"]],
            p_law=p[sl["law"]],
            lower=p[sl["lower"]],
            upper=p[sl["upper"]],
            row_threshold=lim[0],
            max_correction=lim[1],
            damping=lim[2],
        )

    def _terms(self, s: _Sym, theta: ca.SX, dtheta: ca.SX) -> dict[str, ca.SX]:
        """Eq. (12) at (theta, dtheta) with the held τ and γ of ``s``."""
        dyn = self.dynamics.terms(theta, dtheta, s.p_dyn)
        h, J, hdot, drift = self.constraint.derivatives(theta, dtheta, s.p_con)
        A = ca.mtimes(J, dyn.Minv)  # L_g L_f h  (with g = [0; +M⁻¹])
        lf2h = drift - ca.mtimes(A, dyn.bias)  # L_f² h
        v = self.law.expression(h, hdot, s.p_law)
        gamma = ca.fmin(ca.fmax(s.gamma, 0.0), 1.0)  # the Python API rejects others; C clamps
        # Right inverse A# = R (G)⁻¹: dynamic R = Jᵀ, G = J M⁻¹ Jᵀ = A Jᵀ; Moore–Penrose R = Aᵀ,
        # G = A Aᵀ. Only G's lower triangle is read (spd_solve), so only it is computed.
        R = J.T if self.inverse == "dynamic" else A.T
        G = ca.mtimes(A, R)
        # Eq. (26): drop rows with ‖A_i‖² ≤ threshold. Masked rows and columns of G become the
        # identity and their right-hand sides 0, so their Y_i = 0 and Rᵀ needs no masking.
        mask = ca.if_else(ca.sum2(A * A) > s.row_threshold, 1.0, 0.0)
        G = G * ca.mtimes(mask, mask.T) + ca.diag(1.0 - mask) + s.damping * ca.SX.eye(self.k)
        active = gamma > 0  # sgn(γ) for γ ∈ [0, 1]
        restoring_rhs = mask * (v - lf2h)
        removed_rhs = mask * ca.mtimes(A, s.tau)  # A τ
        # One solve for the applied correction (the step needs only this column); the two
        # terms separately for logging (the law kernel). The factorisation is shared.
        Y = spd_solve(
            G,
            ca.horzcat(
                ca.if_else(active, restoring_rhs, 0.0) - gamma * removed_rhs,
                restoring_rhs,
                removed_rhs,
            ),
        )
        correction = ca.mtimes(R, Y[:, 0])  # A#(sgn γ (v − L_f²h) − γ A τ)
        restoring = ca.mtimes(R, Y[:, 1])
        projected = ca.mtimes(R, Y[:, 2])  # A# A τ
        norm = ca.norm_2(correction)
        saturated = norm > s.max_correction
        scale = ca.if_else(saturated, s.max_correction / norm, 1.0)
        u = ca.if_else(active, s.tau + scale * correction, s.tau)
        jn = ca.sqrt(ca.sum2(J * J))
        jt = ca.mtimes(J, s.tau)
        ntau = ca.if_else(jn > 1e-300, jt / ca.fmax(jn, 1e-300), 0.0)  # eq. (25)
        return {
            "u": u,
            "h": h,
            "hdot": hdot,
            "restoring": ca.if_else(active, scale * restoring, 0.0),  # as applied (0 for γ = 0)
            "removed": -scale * gamma * projected,
            "ntau": ntau,
            "masked": self.k - ca.sum1(mask),
            "saturated": ca.if_else(ca.logic_and(active, saturated), 1.0, 0.0),
            "dynamics": dyn,
        }

    def _integrate(self, s: _Sym) -> tuple[ca.SX, ca.SX, dict[str, ca.SX]]:
        t0 = self._terms(s, s.theta, s.dtheta)
        # The law as a function of the state, inlined at every stage (τ, γ, p held).
        accel = ca.Function(
            "accel",
            [s.theta, s.dtheta, s.tau, s.gamma, s.p],
            [t0["dynamics"].acceleration(t0["u"])],
        )

        def rhs(th, dth):
            return dth, accel(th, dth, s.tau, s.gamma, s.p)

        th, dth, dt = s.theta, s.dtheta, s.dt
        if self.integrator == "zoh":
            th1, dth1 = self.dynamics.zoh_step(th, dth, t0["u"], dt, s.p_dyn)
        elif self.integrator == "midpoint":
            a1, b1 = rhs(th, dth)
            a2, b2 = rhs(th + 0.5 * dt * a1, dth + 0.5 * dt * b1)
            th1, dth1 = th + dt * a2, dth + dt * b2
        else:  # classical RK4, τ held over the step, law re-evaluated at every stage
            a1, b1 = rhs(th, dth)
            a2, b2 = rhs(th + 0.5 * dt * a1, dth + 0.5 * dt * b1)
            a3, b3 = rhs(th + 0.5 * dt * a2, dth + 0.5 * dt * b2)
            a4, b4 = rhs(th + dt * a3, dth + dt * b3)
            th1 = th + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
            dth1 = dth + dt / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4)
        thb, dthb = VirtualBounds.apply(th1, dth1, s.lower, s.upper)
        moved = ca.sum1(ca.fabs(thb - th1)) + ca.sum1(ca.fabs(dthb - dth1))
        return thb, dthb, {**t0, "at_bound": ca.if_else(moved > 0, 1.0, 0.0)}

    def _specs(self, n_params: int) -> list[KernelSpec]:
        s = self._symbols(n_params)
        n, k = self.n, self.k
        th1, dth1, t0 = self._integrate(s)
        state_in = (Port("theta", n), Port("dtheta", n), Port("tau", n), Port("gamma", 1))
        step = KernelSpec(
            "step",
            ca.Function(
                "step",
                [s.theta, s.dtheta, s.tau, s.gamma, s.dt, s.p],
                [th1, dth1, t0["u"], ca.vertcat(t0["masked"], t0["saturated"], t0["at_bound"])],
            ),
            (*state_in, Port("dt", 1)),
            (Port("theta", n), Port("dtheta", n), Port("u", n), Port("info", 3)),
            n_params,
            doc=f"one {self.integrator} step of the constrained virtual dynamics; "
            "info = (masked rows, saturated, at bound)",
        )
        law = KernelSpec(
            "law",
            ca.Function(
                "law",
                [s.theta, s.dtheta, s.tau, s.gamma, s.p],
                [
                    t0["u"],
                    t0["h"],
                    t0["hdot"],
                    t0["restoring"],
                    t0["removed"],
                    t0["ntau"],
                    ca.vertcat(t0["masked"], t0["saturated"]),
                ],
            ),
            state_in,
            (
                Port("u", n),
                Port("h", k),
                Port("hdot", k),
                Port("restoring", n),
                Port("removed", n),
                Port("ntau", k),
                Port("info", 2),
            ),
            n_params,
            doc="eq. (12) and its terms; info = (masked rows, saturated)",
        )
        h_expr = ca.SX(self.constraint.expression(s.theta, s.p_con))
        h_fn = KernelSpec(
            "h",
            ca.Function("h", [s.theta, s.p], [h_expr]),
            (Port("theta", n),),
            (Port("h", k),),
            n_params,
            doc="the constraint h(theta)",
        )
        ntau_fn = ca.Function("ntau", [s.theta, s.dtheta, s.tau, s.p], [t0["ntau"]])
        ntau = KernelSpec(
            "transversal_force",
            ca.Function(
                "transversal_force",
                [s.theta, s.tau, s.p],
                [ntau_fn(s.theta, ca.SX.zeros(n), s.tau, s.p)],
            ),
            (Port("theta", n), Port("tau", n)),
            (Port("ntau", k),),
            n_params,
            doc="N(theta) tau of eq. (25)",
        )
        return [step, law, h_fn, ntau]

    # ------------------------------------------------------------------ parameters
    @property
    def backend(self) -> str:
        """``"compiled"`` or ``"interpreted"``."""
        return self._lib.backend

    @property
    def strength(self) -> float:
        """Constraint strength γ ∈ [0, 1]. Setting NaN or a value outside raises; the old value stays."""
        return self._strength

    @strength.setter
    def strength(self, value: float) -> None:
        g = scalar("strength", value, low=0.0, high=1.0)
        self._strength = g
        self._k_step.inputs["gamma"][0] = g
        self._k_law.inputs["gamma"][0] = g

    @property
    def gains(self) -> NDArray:
        """Transversal gains (k, 2) of the linear law (a copy)."""
        if not isinstance(self.law, LinearTransversal):
            raise ParameterError("this controller uses a nonlinear transversal law (no gains)")
        return self._lib.params[self._slices["law"]].reshape(self.k, 2).copy()

    @gains.setter
    def gains(self, value: ArrayLike) -> None:
        if not isinstance(self.law, LinearTransversal):
            raise ParameterError("this controller uses a nonlinear transversal law (no gains)")
        self._lib.params[self._slices["law"]] = LinearTransversal(value, self.k).params

    @property
    def constraint_params(self) -> NDArray:
        """The constraint's parameter vector in use (a copy)."""
        return self._lib.params[self._slices["con"]].copy()

    def set_constraint_params(self, params: ArrayLike) -> None:
        """Change the constraint's parameters at run time (e.g. a pose snapshot); no recompile."""
        sl = self._slices["con"]
        self._lib.params[sl] = vector("params", params, sl.stop - sl.start)

    @property
    def params(self) -> NDArray:
        """The whole kernel parameter vector (a copy); layout in :attr:`param_slices`."""
        return self._lib.params.copy()

    @property
    def param_slices(self) -> dict[str, slice]:
        return dict(self._slices)

    # ------------------------------------------------------------------ run time
    def step(
        self,
        theta: ArrayLike,
        dtheta: ArrayLike,
        tau: ArrayLike,
        dt: float,
        out: tuple[NDArray, NDArray] | None = None,
    ) -> tuple[NDArray, NDArray]:
        """Advance the constrained virtual dynamics by ``dt`` [s] with τ held.

        Returns the new (θ, θ̇) — new arrays, or ``out`` filled in place (no allocation).
        """
        h = time_step(dt)
        k = self._k_step
        status = k.call(theta, dtheta, tau, self._strength, h)
        if status:
            k.raise_for_status(status)
        o = k.outputs
        if out is None:
            return o["theta"].copy(), o["dtheta"].copy()
        out[0][:] = o["theta"]
        out[1][:] = o["dtheta"]
        return out

    @property
    def last_step_info(self) -> dict[str, float]:
        """Of the last :meth:`step`: the command u, masked rows, saturation, bound contact."""
        o = self._k_step.outputs
        return {
            "u": o["u"].copy(),
            "masked_rows": int(o["info"][0]),
            "saturated": bool(o["info"][1]),
            "at_bound": bool(o["info"][2]),
        }

    def input(self, theta: ArrayLike, dtheta: ArrayLike, tau: ArrayLike) -> NDArray:
        """u(θ, θ̇, τ) of eq. (12): the input to the virtual dynamics."""
        self._run_law(theta, dtheta, tau)
        return self._k_law.outputs["u"].copy()

    def evaluate(self, theta: ArrayLike, dtheta: ArrayLike, tau: ArrayLike) -> LawTerms:
        """All terms of eq. (12) at one state (for logging and figures)."""
        self._run_law(theta, dtheta, tau)
        o = self._k_law.outputs
        return LawTerms(
            u=o["u"].copy(),
            h=o["h"].copy(),
            hdot=o["hdot"].copy(),
            restoring=o["restoring"].copy(),
            removed=o["removed"].copy(),
            transversal_force=o["ntau"].copy(),
            masked_rows=int(o["info"][0]),
            saturated=bool(o["info"][1]),
        )

    def _run_law(self, theta: ArrayLike, dtheta: ArrayLike, tau: ArrayLike) -> None:
        status = self._k_law.call(theta, dtheta, tau)
        if status:
            self._k_law.raise_for_status(status)

    def h(self, theta: ArrayLike) -> NDArray:
        """h(θ), shape (k,)."""
        k = self._k_h
        status = k.call(theta)
        if status:
            k.raise_for_status(status)
        return k.outputs["h"].copy()

    def transversal_force(self, theta: ArrayLike, tau: ArrayLike) -> NDArray:
        """N(θ) τ (eq. 25): τ projected on the unit normals ∇h_i/‖∇h_i‖, shape (k,)."""
        k = self._k_ntau
        status = k.call(theta, tau)
        if status:
            k.raise_for_status(status)
        return k.outputs["ntau"].copy()

    # ------------------------------------------------------------------ composition
    def function(self, name: str = "step") -> ca.Function:
        """The symbolic CasADi function behind a kernel, for composing larger loops.

        ``step``: (θ, θ̇, τ, γ, dt, p) → (θ⁺, θ̇⁺, u, info); ``law``: (θ, θ̇, τ, γ, p) → (u, h,
        ḣ, restoring, removed, Nτ, info); ``p`` is :attr:`params` (layout :attr:`param_slices`).
        """
        return self._lib[name].spec.function

    # ------------------------------------------------------------------ export
    def kernel(self, name: str = "step"):
        """The underlying :class:`rehabctl.kernels.Kernel` (``step``, ``law``, ``h``,
        ``transversal_force``) for zero-copy loops: write ``inputs``, call, read ``outputs``."""
        return self._lib[name]

    def export_c(self, directory: str, prefix: str = "vcac") -> tuple:
        """Write ``prefix.c``/``prefix.h``: this controller's kernels as dependency-free C99.

        The current parameters become ``prefix_params``; γ is the ``gamma`` input port.
        """
        sl = self._slices
        note = (
            f"Virtually constrained admittance controller: n = {self.n}, k = {self.k}, "
            f"inverse = {self.inverse}, integrator = {self.integrator}.\n"
            f"Dynamics: {self.dynamics!r}; constraint: {self.constraint!r}.\n"
            "Parameter layout (offsets into p): "
            + ", ".join(f"{name} [{s.start}:{s.stop})" for name, s in sl.items())
            + "\nlimits = (row_threshold, max_correction, inverse_damping)."
        )
        specs = [k.spec for k in self._lib.kernels.values()]
        return export_c(specs, directory, prefix, self._lib.params, note)

    def __repr__(self) -> str:
        return (
            f"VirtualConstraintController(n={self.n}, k={self.k}, strength={self._strength}, "
            f"inverse={self.inverse!r}, integrator={self.integrator!r}, backend={self.backend!r})"
        )
