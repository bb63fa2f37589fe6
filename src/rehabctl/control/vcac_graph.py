"""The symbolic graph of the VCAC law (eq. 12 with its bound, escape and speed rule) and its
integrators, as kernel specs: the graph half of
:class:`~rehabctl.control.vcac.VirtualConstraintController`, which adds the parameters and the
run-time calls (module doc of :mod:`.vcac` for the math)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..dynamics.bounds import VirtualBounds
from ..dynamics.models import VirtualDynamics, smax, smin, spd_solve
from ..kernels import KernelSpec, Port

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
    component non-zero and no two equal, so e lies in no coordinate plane or diagonal.

    Args:
        n: The dimension.

    Returns:
        e, shape (n,), ‖e‖ = 1.
    """
    e = 1.0 / np.sqrt(np.arange(1.0, n + 1.0))
    return e / np.linalg.norm(e)


def default_max_correction(dynamics: VirtualDynamics) -> float:
    """The default bound B on ‖u − τ‖: a_max ‖M(0)‖_F with a_max = 20 m/s² (rad/s² for
    rotational coordinates), about 2 g — for a diagonal M the force that accelerates every
    coordinate at a_max at once (docs/hardening.md). The paper's 10 kg point in 3-D: 346 N;
    two Table I arms (n = 14): 22.7 N·m.

    Args:
        dynamics: The virtual dynamics (its mass matrix at θ = 0 is used).

    Returns:
        B, in the units of τ ([N] or [N·m]).
    """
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


class _LawGraph:
    """The graph-building methods of the controller (a base class of it; they read the
    controller's dynamics, constraint, transversal law and options)."""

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
        R, G, mask = self._gram(s, J, A)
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
        held = ca.SX.zeros(self.n)
        escaping, sigma = ca.SX(0.0), ca.SX(0.0)
        if not rules:  # where would the escape or the speed rule act? (the fast step's flag)
            want = self._rules_wanted(s, mask, tau, curvature, gamma, bound)
            out["rules"] = ca.if_else(active, want, 0.0)
        if escape_dir is not None:  # the masked rows' escape, off the live rows
            push, escaping = self._escape_push(
                escape_dir - ca.mtimes(R, Y[:, -1]), active, bound, norm
            )
            held = held + push
        if rules and self.speed_rule:
            # w = (I − A#A)(τ + βMθ̇), the tangential motion the rule damps
            w = tau + s.speed_damping * ca.mtimes(dyn.M, dtheta) - ca.mtimes(R, Y[:, 4])
            ramp = self._speed_ramp(s, tau, curvature, gamma, bound)
            sigma, hold = self._speed_hold(
                ramp, w, active, correction, norm2, scale, saturated, bound, escaping
            )
            held = held + hold
        out["held"] = ca.if_else(active, held, 0.0)
        out["speed_limited"] = sigma
        out["escaping"] = escaping
        out["u"] = ca.if_else(active, tau + scale * correction + held, tau)
        out["ntau"] = self._transversal_force(J, tau)
        return out

    def _gram(self, s: _Sym, J: ca.SX, A: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """The right inverse A# = R G⁻¹ of eq. (12) and the row mask of eq. (26).

        Dynamic inverse: R = Jᵀ, G = J M⁻¹ Jᵀ = A Jᵀ; Moore–Penrose: R = Aᵀ, G = A Aᵀ. Only G's
        lower triangle is read (spd_solve), so only it is computed. Rows with ‖A_i‖² ≤ the
        threshold are dropped: their rows and columns of G become the identity and their
        right-hand sides 0, so their Y_i = 0 and Rᵀ needs no masking.

        Returns:
            R, G (masked, with the damping λI added) and the mask (1: row kept).
        """
        R = J.T if self.inverse == "dynamic" else A.T
        G = ca.mtimes(A, R)
        mask = ca.if_else(ca.sum2(A * A) > s.row_threshold, 1.0, 0.0)
        G = G * ca.mtimes(mask, mask.T) + ca.diag(1.0 - mask) + s.damping * ca.SX.eye(self.k)
        return R, G, mask

    def _rules_wanted(self, s: _Sym, mask, tau, curvature, gamma, bound) -> ca.SX:
        """1 where the escape or the speed rule might act, else 0 (the fast step's flag: where
        it is 1 the full graph runs): a masked row of a constraint with critical points, or
        :meth:`_speed_wanted` (σ > 0, or a superset of it; the full graph then says σ)."""
        want = ca.SX(0.0)
        if self.escape and self.constraint.has_critical_points:
            want = ca.if_else(ca.sum1(mask) < self.k - 0.5, 1.0, want)
        if self.speed_rule:
            want = ca.if_else(self._speed_wanted(s, tau, curvature, gamma, bound), 1.0, want)
        return want

    @staticmethod
    def _escape_push(d, active, bound, norm) -> tuple[ca.SX, ca.SX]:
        """The escape's force along ``d`` (the escape direction less its part in the live rows'
        span), of the size the bound leaves after the correction c: ‖c + p‖ ≤ ‖c‖ + ‖p‖ = B.

        Returns:
            The push (0 where it does not act) and whether it acts (0/1).
        """
        dn = ca.norm_2(d)
        go = ca.logic_and(active, ca.logic_and(dn > 0.0, bound < ca.inf))
        size = (bound - smin(norm, bound)) / ca.if_else(go, dn, 1.0)
        return ca.if_else(go, size * d, 0.0), ca.if_else(go, 1.0, 0.0)

    @staticmethod
    def _speed_hold(ramp, w, active, c, c2, scale, saturated, bound, escaping):
        """The speed rule's force t = −μ w (module doc): σ = ``ramp`` clipped to [0, 1], and the
        rule gets what the bound leaves after the scaled correction c_s: μ = min(σ, μ_max),
        μ_max the largest μ with ‖c_s − μ w‖ ≤ B, computed from the unscaled ``c`` (‖c‖² =
        ``c2``) alongside the saturation; μ = 0 while the escape pushes.

        Returns:
            σ and the force t.
        """
        sigma = ca.if_else(ca.logic_and(active, ramp > 0.0), ca.if_else(ramp < 1.0, ramp, 1.0), 0.0)
        mu_max = _room_along(c, w, c2, scale, saturated, bound)
        mu = smin(sigma, ca.if_else(escaping > 0.5, 0.0, mu_max))
        return sigma, ca.if_else(sigma > 0.0, -mu * w, 0.0)

    @staticmethod
    def _transversal_force(J, tau) -> ca.SX:
        """Eq. (25): the operator force along each constraint normal, J_i τ/‖J_i‖ (0 where J_i = 0)."""
        jn = ca.sqrt(ca.sum2(J * J))
        jt = ca.mtimes(J, tau)
        return ca.if_else(jn > 1e-300, jt / smax(jn, 1e-300), 0.0)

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
        return [step, law, *self._constraint_specs(s, t0, n_params)]

    def _constraint_specs(self, s: _Sym, t0: dict[str, ca.SX], n_params: int) -> list[KernelSpec]:
        """The kernels of the constraint alone: h(θ) and N(θ)τ of eq. (25) (at θ̇ = 0)."""
        n, k = self.n, self.k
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
        return [h_fn, ntau]
