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
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, scalar, time_step, vector
from ..constraints.base import Constraint
from ..dynamics.bounds import VirtualBounds
from ..dynamics.models import VirtualDynamics, smax, smin, spd_solve
from ..errors import ParameterError
from ..kernels import KernelLibrary, KernelSpec, Port, build, export_c
from .transversal import LinearTransversal, NonlinearTransversal, TransversalLaw

Inverse = Literal["dynamic", "moore-penrose"]
Integrator = Literal["rk4", "midpoint", "zoh"]
INVERSES = ("dynamic", "moore-penrose")
INTEGRATORS = ("rk4", "midpoint", "zoh")
#: the controller's numeric limits, in this order at ``param_slices["limits"]``
LIMITS = ("row_threshold", "max_correction", "inverse_damping", "speed_onset", "speed_damping")
#: the output ports of the ``law`` kernel, in order
LAW_OUTPUTS = ("u", "h", "hdot", "restoring", "removed", "ntau", "held", "info")
#: the ``info`` port of the ``law`` kernel and of the ``step`` kernel (values at stage 1)
LAW_INFO = ("masked_rows", "saturated", "speed_limited", "escaping", "correction_norm")
STEP_INFO = ("masked_rows", "saturated", "at_bound", "speed_limited", "escaping", "events")
_LAW_INFO_KEYS = ("masked", "saturated", "speed_limited", "escaping", "correction_norm")
#: what :attr:`VirtualConstraintController.event_counts` counts
EVENTS = ("saturated", "speed_limited", "escaping")
_STEP_INFO_KEYS = ("masked", "saturated", "at_bound", "speed_limited", "escaping", "events")
#: default bound on the virtual acceleration the correction may impose [m/s² or rad/s²]
DEFAULT_CORRECTION_ACCELERATION = 20.0
#: default row threshold ‖A_i‖²: only rows whose direction is numerically void are masked
DEFAULT_ROW_THRESHOLD = 1e-200
#: pivots of the k×k Gram matrix are floored at this fraction of its diagonal entry: rows
#: dependent to within 1e-6 rad (a rank-deficient stack, a singular arm) give large but finite
#: corrections, which the bound then scales down (never an overflow)
RELATIVE_PIVOT_FLOOR = 1e-12


def _room_along(c: ca.SX, w: ca.SX, c2: ca.SX, scale: ca.SX, saturated: ca.SX, bound: ca.SX):
    """The largest μ ≥ 0 with ‖scale·c − μw‖ ≤ bound (inf for w = 0), c the unscaled correction
    (c2 = ‖c‖²). Unsaturated (scale = 1): μ = (c·w + √((c·w)² + ‖w‖²(B² − ‖c‖²)))/‖w‖², which
    needs no result of the saturation; saturated (‖scale·c‖ = B): μ = max(2 scale c·w, 0)/‖w‖².
    So the root and the division run alongside the saturation's, not after it."""
    ww = ca.dot(w, w)
    cw = ca.dot(c, w)
    pos = ww > 0.0
    inv = 1.0 / ca.if_else(pos, ww, 1.0)
    free = (cw + ca.sqrt(cw * cw + ww * smax(bound * bound - c2, 0.0))) * inv
    at_bound = smax(2.0 * scale * cw, 0.0) * inv
    return ca.if_else(pos, smax(ca.if_else(saturated, at_bound, free), 0.0), ca.inf)


def escape_axis(n: int) -> NDArray:
    """The fixed unit direction e of the escape from critical points: e_j ∝ 1/√j — every
    component non-zero and no two equal, so e lies in no coordinate plane or diagonal."""
    e = 1.0 / np.sqrt(np.arange(1.0, n + 1.0))
    return e / np.linalg.norm(e)


def default_max_correction(dynamics: VirtualDynamics) -> float:
    """The default bound B on ‖u − τ‖: a_max ‖M(0)‖_F with a_max = 20 m/s² (rad/s² for
    rotational coordinates), about 2 g — for a diagonal M the force that accelerates every
    coordinate at a_max at once (docs/hardening.md). The paper's 10 kg point in 3-D: 346 N;
    two Table I arms (n = 14): 22.7 N·m."""
    M = dynamics.mass_matrix(np.zeros(dynamics.n))
    return DEFAULT_CORRECTION_ACCELERATION * float(np.linalg.norm(M))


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
    held: NDArray  # escape + speed-rule force, held with τ over a step (0 when neither acts)
    speed_limited: float  # σ ∈ [0, 1] of the speed rule (0: inactive)
    escaping: bool  # a masked row at a critical point of h is pushed off it
    correction_norm: float  # ‖c‖ before the bound: the correction eq. (12) asks for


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
    speed_onset: ca.SX
    speed_damping: ca.SX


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
            speed_onset=lim[3],
            speed_damping=lim[4],
        )

    def _terms(
        self, s: _Sym, theta: ca.SX, dtheta: ca.SX, tau: ca.SX, rules: bool = True
    ) -> dict[str, ca.SX]:
        """Eq. (12) at (θ, θ̇) with the operator force ``tau`` and γ, p of ``s``, the correction
        bounded; with ``rules`` also the escape and the speed rule, whose force ``held`` the
        integrator adds to τ for the whole step (module doc)."""
        dyn = self.dynamics.terms(theta, dtheta, s.p_dyn)
        h, J, hdot, drift = self.constraint.derivatives(theta, dtheta, s.p_con)
        A = ca.mtimes(J, dyn.Minv)  # L_g L_f h  (with g = [0; +M⁻¹])
        lf2h = drift - ca.mtimes(A, dyn.bias)  # L_f² h
        v = self.law.expression(h, hdot, s.p_law)
        gamma = smin(smax(s.gamma, 0.0), 1.0)  # the Python API rejects others; C clamps
        # Right inverse A# = R (G)⁻¹: dynamic R = Jᵀ, G = J M⁻¹ Jᵀ = A Jᵀ; Moore–Penrose R = Aᵀ,
        # G = A Aᵀ. Only G's lower triangle is read (spd_solve), so only it is computed.
        R = J.T if self.inverse == "dynamic" else A.T
        G = ca.mtimes(A, R)
        # Eq. (26): drop rows with ‖A_i‖² ≤ threshold. Masked rows and columns of G become the
        # identity and their right-hand sides 0, so their Y_i = 0 and Rᵀ needs no masking.
        mask = ca.if_else(ca.sum2(A * A) > s.row_threshold, 1.0, 0.0)
        G = G * ca.mtimes(mask, mask.T) + ca.diag(1.0 - mask) + s.damping * ca.SX.eye(self.k)
        active = gamma > 0  # sgn(γ) for γ ∈ [0, 1]
        need = v - lf2h  # the transversal acceleration eq. (12) asks for, per row
        restoring_rhs = mask * need
        removed_rhs = mask * ca.mtimes(A, tau)  # A τ
        cols = [
            ca.if_else(active, restoring_rhs, 0.0) - gamma * removed_rhs,
            restoring_rhs,
            removed_rhs,
        ]
        escape_dir = self._escape_direction(theta, s, need, mask) if rules else None
        if self.speed_rule:
            # the speed rule's measure: the curvature term A#(∂(Jθ̇)/∂θ)θ̇, the part of the
            # correction that grows with the speed (0 on a plane at any speed or offset)
            cols.append(mask * drift)
        if rules and self.speed_rule:
            # (I − A#A)(τ + βMθ̇) = τ + βMθ̇ − R G⁻¹(Aτ + βJθ̇): the tangential parts
            cols.append(removed_rhs + s.speed_damping * mask * hdot)
        if escape_dir is not None:
            cols.append(mask * ca.mtimes(A, escape_dir))
        # One solve for every column (the factorisation is shared); CasADi keeps only what
        # an output depends on.
        Y = spd_solve(G, ca.horzcat(*cols), relative_floor=RELATIVE_PIVOT_FLOOR)
        correction = ca.mtimes(R, Y[:, 0])  # A#(sgn γ (v − L_f²h) − γ A τ)
        restoring = ca.mtimes(R, Y[:, 1])
        projected = ca.mtimes(R, Y[:, 2])  # A# A τ
        curvature = ca.mtimes(R, Y[:, 3]) if self.speed_rule else None  # A# (∂(Jθ̇)/∂θ)θ̇
        bound = s.max_correction
        norm2 = ca.dot(correction, correction)
        norm = ca.sqrt(norm2)
        saturated = norm > bound
        scale = ca.if_else(saturated, bound / norm, 1.0)
        c_s = scale * correction
        out = {
            "h": h,
            "hdot": hdot,
            "restoring": ca.if_else(active, scale * restoring, 0.0),  # as applied (0 for γ = 0)
            "removed": -scale * gamma * projected,
            "masked": self.k - ca.sum1(mask),
            "saturated": ca.if_else(ca.logic_and(active, saturated), 1.0, 0.0),
            "correction_norm": ca.if_else(active, smin(norm, 1e300), 0.0),
            "dynamics": dyn,
        }
        held, used = ca.SX.zeros(self.n), c_s
        escaping, sigma = ca.SX(0.0), ca.SX(0.0)
        if not rules:  # where would the escape or the speed rule act? (the fast step's flag)
            want = ca.SX(0.0)
            if self.escape and self.constraint.has_critical_points:
                want = ca.if_else(ca.sum1(mask) < self.k - 0.5, 1.0, want)
            if self.speed_rule:  # σ > 0, or a superset of it (then the full graph says σ)
                want = ca.if_else(self._speed_wanted(s, tau, curvature, gamma, bound), 1.0, want)
            out["rules"] = ca.if_else(active, want, 0.0)
        if escape_dir is not None:  # the masked rows' escape, off the live rows
            d = escape_dir - ca.mtimes(R, Y[:, -1])
            dn = ca.norm_2(d)
            go = ca.logic_and(active, ca.logic_and(dn > 0.0, bound < ca.inf))
            # what the bound leaves after c: ‖c + p‖ ≤ ‖c‖ + ‖p‖ = B
            size = (bound - smin(norm, bound)) / ca.if_else(go, dn, 1.0)
            push = ca.if_else(go, size * d, 0.0)
            held, used = held + push, used + push
            escaping = ca.if_else(go, 1.0, 0.0)
        if rules and self.speed_rule:
            ramp = self._speed_ramp(s, tau, curvature, gamma, bound)
            sigma = ca.if_else(
                ca.logic_and(active, ramp > 0.0), ca.if_else(ramp < 1.0, ramp, 1.0), 0.0
            )
            # t = −σ w, w = (I − A#A)(τ + βMθ̇); the rule gets what the bound leaves after c:
            # μ = min(σ, μ_max), μ_max the largest μ with ‖c_s − μ w‖ ≤ B, computed from the
            # unscaled c alongside the saturation (module doc), 0 while the escape pushes
            w = tau + s.speed_damping * ca.mtimes(dyn.M, dtheta) - ca.mtimes(R, Y[:, 4])
            mu_max = _room_along(correction, w, norm2, scale, saturated, bound)
            mu = smin(sigma, ca.if_else(escaping > 0.5, 0.0, mu_max))
            held = held + ca.if_else(sigma > 0.0, -mu * w, 0.0)
        out["held"] = ca.if_else(active, held, 0.0)
        out["speed_limited"] = sigma
        out["escaping"] = escaping
        out["u"] = ca.if_else(active, tau + c_s + held, tau)
        jn = ca.sqrt(ca.sum2(J * J))
        jt = ca.mtimes(J, tau)
        out["ntau"] = ca.if_else(jn > 1e-300, jt / smax(jn, 1e-300), 0.0)  # eq. (25)
        return out

    @staticmethod
    def _speed_ramp(s: _Sym, tau, curvature, gamma, bound) -> ca.SX:
        """σ before clipping to [0, 1] (module doc), in squares: the τ-only terms are ready
        early and the path from the state holds no root or division. Only the curvature
        term c_v = A#(∂(Jθ̇)/∂θ)θ̇ counts — the part of the correction that grows with the
        speed —, never the restoring term of an offset from Ω (a plane's c_v is 0); 1 when
        the operator's force alone exceeds the bound and c_v ≠ 0."""
        room = bound - gamma * ca.norm_2(tau)  # what the operator's force leaves
        c_v2 = ca.dot(curvature, curvature)  # ‖c_v‖² ∝ speed⁴
        on2 = (s.speed_onset * room) ** 2
        inv = 1.0 / smax(room * room - on2, 1e-300)
        return ca.if_else(room > 0.0, (c_v2 - on2) * inv, ca.if_else(c_v2 > 0.0, 1.0, 0.0))

    @staticmethod
    def _speed_wanted(s: _Sym, tau, curvature, gamma, bound) -> ca.SX:
        """Whether the speed rule may act: true wherever :meth:`_speed_ramp` > 0 (c_v² > ρ²·room²
        for room > 0, c_v ≠ 0 otherwise; true also in the few cases of rounding where the ramp
        itself is 0), without the ramp's division — the fast path's flag needs no more."""
        room = bound - gamma * ca.norm_2(tau)
        c_v2 = ca.dot(curvature, curvature)
        on2 = (s.speed_onset * room) ** 2
        return ca.if_else(room > 0.0, c_v2 > on2, c_v2 > 0.0)

    def _escape_direction(self, theta: ca.SX, s: _Sym, need: ca.SX, mask: ca.SX) -> ca.SX | None:
        """d = Σ_i [row i masked and asking for motion] ∇²h_i(θ) e, with e a fixed direction:
        where ∇h_i = 0 but h_i ≠ 0 (a critical point), the direction in which ∇h_i grows away
        from it (``None`` when the constraint has no such points)."""
        if not self.escape:
            return None
        H = self.constraint.curvature_along(theta, s.p_con, ca.SX(ca.DM(escape_axis(self.n))))
        if H is None or H.nnz() == 0:
            return None
        w = (1.0 - mask) * ca.if_else(need != 0.0, 1.0, 0.0)
        return ca.mtimes(H.T, w)

    def _integrate(self, s: _Sym, rules: bool = True) -> tuple[ca.SX, ca.SX, dict[str, ca.SX]]:
        # Stage 1: the whole law — bound, escape, speed rule. The escape's and the speed rule's
        # force ``held`` joins τ for the whole step (like τ, it is an input of the step); every
        # stage then evaluates the bounded eq. (12) on τ + held, which removes (γ of) its
        # transversal part as the state moves within the step.
        t0 = self._terms(s, s.theta, s.dtheta, s.tau, rules=rules)
        tau_h = s.tau + t0["held"]
        tb = self._terms(s, s.theta, s.dtheta, s.tau, rules=False)
        accel = ca.Function(
            "accel",
            [s.theta, s.dtheta, s.tau, s.gamma, s.p],
            [tb["dynamics"].acceleration(tb["u"])],
        )
        self._stage_law = ca.Function(
            "stage_law", [s.theta, s.dtheta, s.tau, s.gamma, s.p], [tb["u"], tb["saturated"]]
        )

        def rhs(th, dth):
            return dth, accel(th, dth, tau_h, s.gamma, s.p)

        th, dth, dt = s.theta, s.dtheta, s.dt
        b1 = t0["dynamics"].acceleration(t0["u"])  # = the bounded law on τ + held at stage 1
        if self.integrator == "zoh":
            th1, dth1 = self.dynamics.zoh_step(th, dth, t0["u"], dt, s.p_dyn)
        elif self.integrator == "midpoint":
            a2, b2 = rhs(th + 0.5 * dt * dth, dth + 0.5 * dt * b1)
            th1, dth1 = th + dt * a2, dth + dt * b2
        else:  # classical RK4, τ held over the step, law re-evaluated at every stage
            a1 = dth
            a2, b2 = rhs(th + 0.5 * dt * a1, dth + 0.5 * dt * b1)
            a3, b3 = rhs(th + 0.5 * dt * a2, dth + 0.5 * dt * b2)
            a4, b4 = rhs(th + dt * a3, dth + dt * b3)
            th1 = th + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
            dth1 = dth + dt / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4)
        thb, dthb = VirtualBounds.apply(th1, dth1, s.lower, s.upper)
        moved = ca.sum1(ca.fabs(thb - th1)) + ca.sum1(ca.fabs(dthb - dth1))
        # one number for the Python side's event counter: saturated + 2·slowed + 4·escaping
        events = t0["saturated"] + 2.0 * (t0["speed_limited"] > 0) + 4.0 * t0["escaping"]
        return thb, dthb, {**t0, "at_bound": ca.if_else(moved > 0, 1.0, 0.0), "events": events}

    def _specs(self, n_params: int) -> list[KernelSpec]:
        s = self._symbols(n_params)
        n, k = self.n, self.k
        th1, dth1, t0 = self._integrate(s)

        def law_outputs(t: dict[str, ca.SX]) -> list[ca.SX]:
            return [
                *(t[key] for key in ("u", "h", "hdot", "restoring", "removed", "ntau", "held")),
                ca.vertcat(*[t[key] for key in _LAW_INFO_KEYS]),
            ]

        fast = law_fast = None
        if self.escape or self.speed_rule:
            # the step and the law without the escape and the speed rule, and a flag that says
            # where they would act (a masked row, or σ > 0 at the step's start): the compiled
            # kernels run the whole graph only there; elsewhere both give the same numbers
            # (held = 0, σ = 0, not escaping)
            p1, q1, f0 = self._integrate(s, rules=False)
            fast = ca.Function(
                "step_fast",
                [s.theta, s.dtheta, s.tau, s.gamma, s.dt, s.p],
                [p1, q1, f0["u"], ca.vertcat(*[f0[key] for key in _STEP_INFO_KEYS]), f0["rules"]],
            )
            law_fast = ca.Function(
                "law_fast",
                [s.theta, s.dtheta, s.tau, s.gamma, s.p],
                [*law_outputs(f0), f0["rules"]],
            )
        state_in = (Port("theta", n), Port("dtheta", n), Port("tau", n), Port("gamma", 1))
        step = KernelSpec(
            "step",
            ca.Function(
                "step",
                [s.theta, s.dtheta, s.tau, s.gamma, s.dt, s.p],
                [th1, dth1, t0["u"], ca.vertcat(*[t0[key] for key in _STEP_INFO_KEYS])],
            ),
            (*state_in, Port("dt", 1)),
            (Port("theta", n), Port("dtheta", n), Port("u", n), Port("info", len(STEP_INFO))),
            n_params,
            doc=f"one {self.integrator} step of the constrained virtual dynamics; "
            f"info = ({', '.join(STEP_INFO)})",
            fast=fast,
        )
        law = KernelSpec(
            "law",
            ca.Function("law", [s.theta, s.dtheta, s.tau, s.gamma, s.p], law_outputs(t0)),
            state_in,
            (
                Port("u", n),
                Port("h", k),
                Port("hdot", k),
                Port("restoring", n),
                Port("removed", n),
                Port("ntau", k),
                Port("held", n),
                Port("info", len(LAW_INFO)),
            ),
            n_params,
            doc=f"eq. (12) and its terms; info = ({', '.join(LAW_INFO)})",
            fast=law_fast,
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
        if self._events_flag[0]:
            self._count_events()
        o = k.outputs
        if out is None:
            return o["theta"].copy(), o["dtheta"].copy()
        out[0][:] = o["theta"]
        out[1][:] = o["dtheta"]
        return out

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
        ḣ, restoring, removed, Nτ, held, info); ``stage_law``: (θ, θ̇, τ, γ, p) → (u,
        saturated), the bounded eq. (12) alone, which the integrator's later stages evaluate
        on τ + held; ``p`` is :attr:`params` (layout :attr:`param_slices`).
        """
        if name == "stage_law":
            return self._stage_law
        return self._lib[name].spec.function

    # ------------------------------------------------------------------ export
    def kernel(self, name: str = "step"):
        """The underlying :class:`rehabctl.kernels.Kernel` (``step``, ``law``, ``h``,
        ``transversal_force``) for zero-copy loops: write ``inputs``, call, read ``outputs``."""
        return self._lib[name]

    def export_c(self, directory: str, prefix: str = "vcac", fast_paths: bool = True) -> tuple:
        """Write ``prefix.c``/``prefix.h``: this controller's kernels as dependency-free C99.

        The current parameters become ``prefix_params``; γ is the ``gamma`` input port.
        ``fast_paths=False``: the step without its fast path (the escape and the speed rule
        always evaluated), so every call costs the same (:func:`rehabctl.kernels.export_c`).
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
