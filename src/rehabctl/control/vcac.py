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

**Bound, critical points and speed** (docs/hardening.md has the derivations and numbers):

* *Bound.* ‖u − τ‖ ≤ B = ``max_correction``; by default B = 20 m/s² · ‖M(0)‖_F (the force that
  accelerates every coordinate at about 2 g). A correction c that needs more is scaled down
  along its own direction (``saturated``).
* *Critical points.* c grows like 1/‖A_i‖ near a critical point of h where h ≠ 0 (the centre of
  an ellipse, circle or sphere). Bounded and scaled along its direction it still points the way
  h_i changes fastest, so it pushes the state off such a point at the bound. Rows with
  ‖A_i‖² ≤ ``row_threshold`` (default 1e-200: numerically no direction at all, e.g. exactly at
  the centre) are dropped (eq. 26–27); if such a row still asks for motion (v_i − L_f²h_i ≠ 0),
  the *escape* pushes along d = (I − A#A) Σ_i ∇²h_i e (e a fixed generic direction,
  :func:`escape_axis`; only constraints with
  :attr:`~rehabctl.constraints.Constraint.has_critical_points`), i.e. off the live rows, with
  what the bound leaves after c. In a flat region (h = 0, ∇h = 0) nothing asks for motion and
  u = τ as before. No continuous law could do this (the basin of an attracting sphere is never
  all of Rⁿ; docs).
* *Speed rule.* c = c_τ + c_x: c_τ = −γA#Aτ answers the operator's transversal force, c_x =
  A#(v − L_f²h) the state. Of c_x only the curvature term c_v = A#(∂(Jθ̇)/∂θ)θ̇ grows with the
  speed (∝ speed²); the restoring term A#v answers an offset from Ω, which slowing down does not
  shrink, so it never starts the rule (a plane's c_v is 0 at any speed and offset). The
  operator's force may turn transversal at any time, so the room it leaves the state is
  B − γ‖τ‖. When c_v needs more than ρ of that room (ρ = ``speed_limit_onset`` = ½),
  σ = (‖c_v‖² − (ρ·room)²)/(room² − (ρ·room)²) ∈ (0, 1] (1 if the room is ≤ 0 and c_v ≠ 0)
  removes σ of the operator's tangential force and adds the tangential damping σβMθ̇_T:
  t = −σ(I − A#A)(τ + βMθ̇), β = ``speed_limit_damping`` (default: the transversal law's damping
  rate). A t = 0 (it does not disturb ḧ); t = 0 exactly below the onset; it gets what the bound
  leaves after c (the largest λ ∈ [0, 1] with ‖c + λt‖ ≤ B; none while the escape pushes,
  which takes the rest of the bound), so ‖u − τ‖ ≤ B. The motion slows down and Ω is kept (``speed_limited`` = σ, reported, counted).

The escape p and the rule's λt are computed once per step, at its start, and held with τ over
the step (``held``): every stage of the integrator evaluates the bounded eq. (12) on τ + held,
which removes (γ of) their transversal part as the state moves within the step. The reported
u is the first stage's. Both are exactly 0 almost always, so the ``step`` and ``law`` kernels
have a fast path (:attr:`rehabctl.kernels.KernelSpec.fast`): the graph without them plus a
flag (a masked row, or c_v above the onset), the full graph only where the flag is set.

Note on the paper's proof of Objective 1: it claims A = 0 on Ω. That holds only where ∇h = 0;
on a regular level set (the ellipse) A ≠ 0 on Ω and the law removes γ of the transversal force
and adds the curvature compensation −A# L_f²h. The properties that do hold are tested:
γ = 0 ⇒ u = τ everywhere; in a flat region u = τ; γ = 1 ⇒ Ω invariant for any τ; γ > 0, τ = 0 ⇒
Ω attractive.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, scalar
from ..constraints.base import Constraint
from ..dynamics.bounds import VirtualBounds
from ..dynamics.models import VirtualDynamics
from ..errors import ParameterError
from ..kernels import KernelLibrary, build, export_c
from ._runtime import ConstraintParams, KernelController, check_constraint
from .transversal import LinearTransversal, NonlinearTransversal, TransversalLaw
from .vcac_graph import (  # noqa: F401  (re-exported)
    _LAW_INFO_KEYS,
    _STEP_INFO_KEYS,
    DEFAULT_CORRECTION_ACCELERATION,
    DEFAULT_ROW_THRESHOLD,
    EVENTS,
    INTEGRATORS,
    INVERSES,
    LAW_INFO,
    LAW_OUTPUTS,
    LIMITS,
    RELATIVE_PIVOT_FLOOR,
    STEP_INFO,
    Integrator,
    Inverse,
    LawTerms,
    _LawGraph,
    _room_along,
    _Sym,
    default_max_correction,
    escape_axis,
)


class VirtualConstraintController(ConstraintParams, KernelController, _LawGraph):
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
        row_threshold: rows with ‖A_i‖² ≤ this are dropped (eq. 26–27), in A's units. The
            default 1e-200 drops only rows whose direction is numerically void (exactly at a
            critical point of h); near one the correction is bounded instead (module doc).
        max_correction: bound B on ‖u − τ‖ (N, or N·m in joint space). Default (``None``):
            :func:`default_max_correction` — 20 m/s² (rad/s²) times ‖M(0)‖_F, 346 N for the
            paper's 10 kg point in 3-D. ``inf`` disables the bound, the escape
            from critical points and the speed rule (the law as printed).
        inverse_damping: λ ≥ 0 added to the k×k Gram matrix (damped least squares); 0 = exact.
        speed_limit_onset: ρ ∈ [0, 1): the speed rule starts when the correction's curvature
            term c_v needs ρ of the room B − γ‖τ‖ the operator's force leaves.
        speed_limit_damping: β > 0 [1/s], the rate of the speed rule's tangential damping;
            default (``None``): the transversal law's own damping rate (max k_{i,2}, or
            −∂v_i/∂ḣ_i at the origin for a nonlinear law).
        escape: push the state off critical points of h where h ≠ 0 (module doc).
        speed_rule: slow the tangential motion when the speed's share of the correction (the
            curvature term) would take the bound (module doc);
            ``False`` leaves it out of the generated code (for comparisons).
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
        row_threshold: float = DEFAULT_ROW_THRESHOLD,
        max_correction: float | None = None,
        inverse_damping: float = 0.0,
        speed_limit_onset: float = 0.5,
        speed_limit_damping: float | None = None,
        escape: bool = True,
        speed_rule: bool = True,
        backend: str = "auto",
    ) -> None:
        if not isinstance(dynamics, VirtualDynamics):
            raise ParameterError(f"'dynamics' must be a VirtualDynamics, got {dynamics!r}")
        check_constraint(constraint, dynamics)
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
        self.escape = bool(escape)
        self.speed_rule = bool(speed_rule)
        if max_correction is None:
            max_correction = default_max_correction(dynamics)
        beta = self.law.damping_rate() if speed_limit_damping is None else speed_limit_damping
        self._limits = np.array(
            [
                scalar("row_threshold", row_threshold, low=0.0),
                scalar("max_correction", max_correction, low=0.0, low_open=True, allow_inf=True),
                scalar("inverse_damping", inverse_damping, low=0.0),
                scalar("speed_limit_onset", speed_limit_onset, low=0.0, high=1.0, high_open=True),
                positive("speed_limit_damping", beta),
            ]
        )
        bounds: VirtualBounds = dynamics.bounds
        parts = [dynamics.params, constraint.params, self.law.params, bounds.lower, bounds.upper]
        self._slices = {}
        off = 0
        for name, arr in zip(("dyn", "con", "law", "lower", "upper"), parts, strict=True):
            self._slices[name] = slice(off, off + len(arr))
            off += len(arr)
        self._slices["limits"] = slice(off, off + len(LIMITS))
        params = np.concatenate([*parts, self._limits])
        self._lib: KernelLibrary = build(self._specs(len(params)), params, backend)
        self._k_step = self._lib["step"]
        self._k_law = self._lib["law"]
        self._k_h = self._lib["h"]
        self._k_ntau = self._lib["transversal_force"]
        self._events_flag = self._k_step.outputs["info"][STEP_INFO.index("events") :][:1]
        self._events = np.zeros(3, dtype=np.int64)
        self._strength = 0.0
        self.strength = strength

    # ------------------------------------------------------------------ parameters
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

    # ------------------------------------------------------------------ run time
    def _advance(self, theta: ArrayLike, dtheta: ArrayLike, tau: ArrayLike, dt: float) -> None:
        """:meth:`step`'s law: the constrained virtual dynamics at the strength γ (eq. 12), the
        new (θ, θ̇) on the constraint; counts the step's events."""
        k = self._k_step
        status = k.call(theta, dtheta, tau, self._strength, dt)
        if status:
            k.raise_for_status(status)
        if self._events_flag.item(0):  # .item: no numpy scalar per step
            self._count_events()

    @property
    def last_step_info(self) -> dict[str, float]:
        """Of the last :meth:`step` (its first stage): the command u, masked rows, saturation,
        virtual-bound contact, the speed rule's σ and whether the escape pushed."""
        o = self._k_step.outputs
        info = o["info"]
        return {
            "u": o["u"].copy(),
            "masked_rows": int(info[0]),
            "saturated": bool(info[1]),
            "at_bound": bool(info[2]),
            "speed_limited": float(info[3]),
            "escaping": bool(info[4]),
        }

    @property
    def event_counts(self) -> dict[str, int]:
        """Steps since construction (or :meth:`clear_events`) in which the bound bound
        (``saturated``), the speed rule acted (``speed_limited``) or the escape pushed
        (``escaping``) — at the step's first stage, as in :attr:`last_step_info`."""
        return dict(zip(EVENTS, self._events.tolist(), strict=True))

    def clear_events(self) -> None:
        self._events[:] = 0

    def _count_events(self) -> None:
        bits = int(self._events_flag[0])
        self._events += (bits & 1, (bits >> 1) & 1, (bits >> 2) & 1)

    def input(self, theta: ArrayLike, dtheta: ArrayLike, tau: ArrayLike) -> NDArray:
        """u(θ, θ̇, τ) of eq. (12): the input to the virtual dynamics.

        Args:
            theta: θ [n].
            dtheta: θ̇ [n].
            tau: The operator's wrench τ [n].

        Returns:
            u [n] at γ = :attr:`strength` (a new array).
        """
        self._run_law(theta, dtheta, tau)
        return self._k_law.outputs["u"].copy()

    def evaluate(self, theta: ArrayLike, dtheta: ArrayLike, tau: ArrayLike) -> LawTerms:
        """All terms of eq. (12) at one state (for logging and figures).

        Args:
            theta: The state's position θ [n].
            dtheta: Its velocity θ̇ [n], which ḣ and the damping act on.
            tau: The wrench τ [n] the operator applies there.

        Returns:
            u, h, ḣ, the restoring and removed parts, Nτ and the diagnostics.
        """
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
            held=o["held"].copy(),
            speed_limited=float(o["info"][2]),
            escaping=bool(o["info"][3]),
            correction_norm=float(o["info"][4]),
        )

    def _run_law(self, theta: ArrayLike, dtheta: ArrayLike, tau: ArrayLike) -> None:
        status = self._k_law.call(theta, dtheta, tau)
        if status:
            self._k_law.raise_for_status(status)

    def h(self, theta: ArrayLike) -> NDArray:
        """h(θ), the constraint's value.

        Args:
            theta: θ [n].

        Returns:
            h, shape (k,).
        """
        k = self._k_h
        status = k.call(theta)
        if status:
            k.raise_for_status(status)
        return k.outputs["h"].copy()

    def transversal_force(self, theta: ArrayLike, tau: ArrayLike) -> NDArray:
        """N(θ) τ (eq. 25): τ projected on the unit normals ∇h_i/‖∇h_i‖.

        Args:
            theta: θ [n].
            tau: The operator's wrench τ [n].

        Returns:
            The projections, shape (k,).
        """
        k = self._k_ntau
        status = k.call(theta, tau)
        if status:
            k.raise_for_status(status)
        return k.outputs["ntau"].copy()

    # ------------------------------------------------------------------ composition
    def function(self, name: str = "step") -> ca.Function:
        """The symbolic CasADi function behind a kernel, for composing larger loops.

        ``step``: (θ, θ̇, τ, γ, dt, p) → (θ⁺, θ̇⁺, u, info); ``law``: (θ, θ̇, τ, γ, p) → (u, h,
        ḣ, restoring, removed, Nτ, held, info); ``stage_law``: (θ, θ̇, τ, γ, p) → (u,
        saturated), the bounded eq. (12) alone, which the integrator's later stages evaluate
        on τ + held; ``p`` is :attr:`params` (layout :attr:`param_slices`).

        Args:
            name: ``"step"``, ``"law"``, ``"stage_law"``, ``"h"`` or ``"transversal_force"``.

        Returns:
            The CasADi function.
        """
        if name == "stage_law":
            return self._stage_law
        return self._lib[name].spec.function

    # ------------------------------------------------------------------ export
    def kernel(self, name: str = "step"):
        """The underlying :class:`rehabctl.kernels.Kernel`, for zero-copy loops: write
        ``inputs``, call, read ``outputs``.

        Args:
            name: ``"step"``, ``"law"``, ``"h"`` or ``"transversal_force"``.

        Returns:
            The kernel.
        """
        return self._lib[name]

    def export_c(self, directory: str, prefix: str = "vcac", fast_paths: bool = True) -> tuple:
        """Write ``prefix.c``/``prefix.h``: this controller's kernels as dependency-free C99.

        The current parameters become ``prefix_params``; γ is the ``gamma`` input port.

        Args:
            directory: The folder to write into.
            prefix: The prefix of the files and of every C symbol.
            fast_paths: False writes the step without its fast path (the escape and the speed
                rule always evaluated), so every call costs the same
                (:func:`rehabctl.kernels.export_c`).

        Returns:
            The paths of the .c and the .h file.
        """
        sl = self._slices
        note = (
            f"Virtually constrained admittance controller: n = {self.n}, k = {self.k}, "
            f"inverse = {self.inverse}, integrator = {self.integrator}.\n"
            f"Dynamics: {self.dynamics!r}; constraint: {self.constraint!r}.\n"
            "Parameter layout (offsets into p): "
            + ", ".join(f"{name} [{s.start}:{s.stop})" for name, s in sl.items())
            + f"\nlimits = ({', '.join(LIMITS)})."
        )
        specs = [k.spec for k in self._lib.kernels.values()]
        return export_c(specs, directory, prefix, self._lib.params, note, fast_paths)

    def __repr__(self) -> str:
        return (
            f"VirtualConstraintController(n={self.n}, k={self.k}, strength={self._strength}, "
            f"inverse={self.inverse!r}, integrator={self.integrator!r}, backend={self.backend!r})"
        )
