"""A virtually constrained admittance controller behind the safety filter, as ONE kernel.

Per cycle, in one compiled graph (state in → state out):

    reset → input guard → eq. (12) integrated with the energy tank and force limits
          → stop supervision → output limiter → command (θ, θ̇)

**Integration.** The step re-evaluates the controller's law u(θ, θ̇, τ, γ) (its symbolic
``law`` function: the single source of eq. 12) at every stage of the controller's own
integrator (``rk4``, ``midpoint`` or ``zoh``) and integrates M θ̈ + C + G = u with the
controller's dynamics and virtual bounds. τ = w_g − b(t)θ̇ₖ is the guarded wrench plus the
soft-start damping, held over the step like the wrench itself; during a stop the operator is
ignored and the proposal discarded.

**Energy tank** (passivity of the operator ↔ controller port). The virtual mass–damper is
passive; the constraint force is not (docs/math.md, “Which generalized inverse”): it injects P_c = θ̇ᵀ(u − τ). The tank
holds E (start E₀) and is charged once per cycle with the stage-1 power:
E ← min(E_max, E − Δt·max(P_c, 0) + ηΔt·max(−P_c, 0)). When a cycle would overdraw it
(P_c > Ē := E/Δt) the controller adds damping instead of injecting energy:

1. *through the operator channel*: τ' = τ − αθ̇ with α = (P_c − Ē)/θ̇ᵀq, where
   q = u(τ) − u(τ − θ̇) = (I − γA#A)θ̇ (eq. 12 is affine in τ; the second law evaluation
   shares everything but the τ-terms, ~2kn operations). For γ = 1 the law removes the
   transversal part of any τ, so this damping cannot pull the state off Ω (measured: max |h|
   6e-6 rad with the tank working vs 0.16 rad when the same damping is added after the law);
   θ̇ᵀq = ‖θ̇‖² − γ‖A⁺Aθ̇‖² ≥ 0 for the Moore–Penrose inverse, and ≈ ‖θ̇‖² near Ω for the
   dynamic one; ‖αθ̇‖ ≤ C;
2. *a per-stage net* for what (1) cannot remove (θ̇ᵀq ≈ 0, or the law saturating): with
   c = u − τ at the stage, c' = c − βθ̇, β = max(0, θ̇ᵀc − Ē)/‖θ̇‖² — the damping α of the
   issue, whose force max(0, θ̇ᵀc − Ē)/‖θ̇‖ ≤ ‖c‖ stays finite as ‖θ̇‖ → 0;
3. c'' = c' · min(1, C/‖c'‖) bounds the correction (‖u − τ‖ ≤ max_correction); scaling by
   ≤ 1 keeps θ̇ᵀc'' ≤ max(0, θ̇ᵀc') ≤ Ē.

So θ̇ᵀ(u − τ) ≤ Ē at every stage, E never goes below 0, and the net energy the controller
injects over any interval is at most E₀ plus what it dissipated before (η = 1): passive with
storage offset E₀. A non-finite correction (the law overflowed, e.g. next to a critical point
of h when the controller has no ``max_correction``) is replaced by 0 and starts a controlled
stop. Without a tank (``tank_energy=None``) the power is still accounted for
(:attr:`injected_energy`).

With no limit binding, no tank and the soft start over, a cycle reproduces the controller's own
``step`` to rounding (tested).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..control.vcac import LAW_INFO, LAW_OUTPUTS, LIMITS, VirtualConstraintController
from ..dynamics.bounds import VirtualBounds
from ..errors import NumericalError, ParameterError
from ..kernels import KernelSpec, Port, build
from .config import SafetyConfig
from .events import N_KERNEL_KINDS, EventKind, Mode, StopReason
from .filter import (
    BIG,
    Flags,
    _b,
    _FilterBase,
    _max,
    _min,
    _mode_bits,
    apply_reset,
    guard,
    limit,
    param_vector,
    proposal_ok,
    supervise,
)

#: Names and sizes (in units of n, or 1) of the per-cycle outputs of the rollout kernel.
OUTPUTS = ("theta", "dtheta", "u", "tau", "theta_p", "dtheta_p")


def _channel_damping(law, P, th, dth, tau, gamma, pc, e_bar, tank_on):
    """The law at the cycle's start and the tank damping through the operator channel (module
    docstring, 1): τ' = τ − αθ̇. The law is affine in τ, so u(τ − αθ̇) = u(τ) − αq with
    q = u(τ) − u(τ − θ̇) = (I − γA#A)θ̇; for γ = 1 the law removes the transversal part, so the
    damping cannot pull the state off Ω.

    Returns:
        u(τ), the law's info, its held terms (escape + speed rule, held over the cycle), q, the
        power over the tank's budget and α.
    """
    out0 = law(th, dth, tau, gamma, pc)
    u0, info0 = out0[0], out0[LAW_OUTPUTS.index("info")]
    held = out0[LAW_OUTPUTS.index("held")]  # escape + speed rule, held over the cycle
    q = u0 - law(th, dth, tau - dth, gamma, pc)[0]
    p0 = ca.dot(dth, u0 - tau)
    qq = ca.dot(dth, q)
    v2 = ca.dot(dth, dth)
    can = ca.logic_and(tank_on, qq > 1e-12 * v2)  # else the per-stage net acts
    need = ca.if_else(tank_on, _max(p0 - e_bar, 0.0), 0.0)
    alpha = ca.if_else(can, need / _max(qq, 1e-300), 0.0)
    alpha = _min(alpha, P["C"] / ca.sqrt(_max(v2, 1e-300)))  # ‖αθ̇‖ ≤ C
    finite0 = ca.dot(u0, u0) + ca.dot(q, q) <= BIG * BIG
    alpha = ca.if_else(finite0, alpha, 0.0)
    return u0, info0, held, q, need, alpha


def _advance(ctrl, accel, th, dth, b1, aux, dt, p_dyn):
    """One step of the controller's integrator from stage 1 (acceleration ``b1``, ``aux``).

    Returns:
        θ and θ̇ at the step's end (before the virtual bounds), and whether every stage was
        finite.
    """
    finite = aux["finite"]
    if ctrl.integrator == "zoh":
        th1, dth1 = ctrl.dynamics.zoh_step(th, dth, aux["u"], dt, p_dyn)
    elif ctrl.integrator == "midpoint":
        b2, a2 = accel(th + 0.5 * dt * dth, dth + 0.5 * dt * b1)
        finite = ca.logic_and(finite, a2["finite"])
        th1, dth1 = th + dt * (dth + 0.5 * dt * b1), dth + dt * b2
    else:  # classical RK4, as in VirtualConstraintController (τ held, law at every stage)
        a1 = dth
        a2 = dth + 0.5 * dt * b1
        b2, x2 = accel(th + 0.5 * dt * a1, a2)
        a3 = dth + 0.5 * dt * b2
        b3, x3 = accel(th + 0.5 * dt * a2, a3)
        a4 = dth + dt * b3
        b4, x4 = accel(th + dt * a3, a4)
        finite = ca.logic_and(
            ca.logic_and(finite, x2["finite"]), ca.logic_and(x3["finite"], x4["finite"])
        )
        th1 = th + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        dth1 = dth + dt / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4)
    return th1, dth1, finite


def _account_energy(P, st, aux, use, fl) -> None:
    """The energy tank and the injected-energy accounting of one cycle, from the stage-1
    power (module docstring), with the events of the tank, the correction's bound and the
    speed rule; ``st`` is updated in place, nothing changes unless ``use`` (running with a
    usable proposal)."""
    dt = P["dt"]
    p1 = aux["power"]
    gain, loss = _max(p1, 0.0), _max(-p1, 0.0)
    tank = _min(P["Emax"], _max(st["tank"] - dt * gain + P["eta"] * dt * loss, 0.0))
    st["tank"] = ca.if_else(ca.logic_and(use, P["tank_on"] > 0.5), tank, st["tank"])
    st["w_net"] = ca.if_else(use, st["w_net"] + dt * p1, st["w_net"])
    st["w_pos"] = ca.if_else(use, st["w_pos"] + dt * gain, st["w_pos"])
    fl.set(EventKind.TANK_DAMPING, ca.logic_and(use, aux["excess"] > 0), aux["excess"])
    fl.set(EventKind.CORRECTION_SATURATED, ca.logic_and(use, aux["saturated"]), aux["norm"])
    fl.set(
        EventKind.SPEED_LIMITED,
        ca.logic_and(use, aux["speed_limited"] > 0),
        aux["speed_limited"],
    )


def _cycle_ports(n: int, state_size: int) -> tuple[tuple[Port, ...], tuple[Port, ...]]:
    """The cycle kernel's inputs (the state, then the raw run-time inputs: any value, NaN
    included, is guarded) and outputs (the state, :data:`OUTPUTS`, the flags, the trace)."""
    raw = lambda name, size: Port(name, size, finite=False)  # noqa: E731
    inputs = (
        Port("state", state_size),
        raw("wrench", n),
        raw("sample_id", 1),
        raw("theta_m", n),
        raw("dtheta_m", n),
        raw("gamma", 1),
        raw("stop", 1),
        raw("reset", 1),
    )
    outputs = (
        Port("state", state_size),
        *(Port(name, n) for name in OUTPUTS),
        Port("flags", 2 * N_KERNEL_KINDS),
        Port("trace", state_size),
    )
    return inputs, outputs


class SafeController(_FilterBase):
    """:class:`~rehabctl.VirtualConstraintController` + safety filter + energy tank, one kernel.

    Args:
        controller: the constrained admittance controller (its integrator, inverse, dynamics
            and bounds are used as configured).
        config: the limits (``config.n == controller.n``); ``config.cycle_time`` is the step.
        backend: ``None`` for the controller's backend, else see :func:`rehabctl.kernels.build`.
        event_capacity: events kept in :attr:`events` (counts are always exact).

    Use::

        sc = SafeController(ctrl, cfg)
        sc.reset(theta0)
        theta, dtheta = sc.step(theta_m, dtheta_m, wrench, sample_id)   # every cycle

    Run-time inputs may hold anything (NaN, ±inf, 1e300): they are guarded, never raised on.
    """

    def __init__(
        self,
        controller: VirtualConstraintController,
        config: SafetyConfig,
        backend: str | None = None,
        event_capacity: int = 10_000,
    ) -> None:
        if not isinstance(controller, VirtualConstraintController):
            raise ParameterError(
                f"'controller' must be a VirtualConstraintController, got {controller!r}"
            )
        self._init_base(config, event_capacity)
        if config.n != controller.n:
            raise ParameterError(
                f"'config' has n = {config.n} coordinates but the controller has n = {controller.n}"
            )
        self.controller = controller
        self._n_safety = self.param_layout.size
        params = np.concatenate([param_vector(config), controller.params])
        spec = self._spec(len(params))
        self._lib = build([spec], params, backend or controller.backend)
        self._k = self._lib["cycle"]
        self._gamma_default = controller.strength

    # ------------------------------------------------------------------ graph
    def _spec(self, n_params: int) -> KernelSpec:
        n = self.n
        lay, play = self.state_layout, self.param_layout
        s = ca.SX.sym("state", lay.size)
        w = ca.SX.sym("wrench", n)
        sid = ca.SX.sym("sample_id")
        thm, dthm = ca.SX.sym("theta_m", n), ca.SX.sym("dtheta_m", n)
        gam, stop, reset = ca.SX.sym("gamma"), ca.SX.sym("stop"), ca.SX.sym("reset")
        p = ca.SX.sym("p", n_params)
        P = play.unpack(p[: self._n_safety])
        pc = p[self._n_safety :]
        fl = Flags()
        st = apply_reset(P, lay.unpack(s), reset, fl)
        st, w_g, b_x, bits = guard(P, st, w, sid, thm, dthm, stop, fl)
        # constraint strength: keep the last good value
        g_ok = ca.logic_and(gam >= 0.0, gam <= 1.0)
        st["gamma"] = ca.if_else(g_ok, gam, st["gamma"])
        fl.set(EventKind.GAMMA_REJECTED, ca.logic_not(g_ok))
        run0, _, _ = _mode_bits(st["mode"])
        tau_base = ca.if_else(run0, w_g, 0.0)
        th1, dth1, aux = self._integrate(P, pc, st, tau_base, b_x)
        ok = ca.logic_and(proposal_ok(th1, dth1), aux["finite"])
        bits = bits + float(StopReason.CONTROLLER) * _b(ca.logic_not(ok))
        st = supervise(st, bits, fl)
        fl.set(EventKind.CONTROLLER_FAULT, ca.logic_not(ok))
        run, _, _ = _mode_bits(st["mode"])
        use = ca.logic_and(run, ok)
        _account_energy(P, st, aux, use, fl)
        st = limit(P, st, th1, dth1, ok, fl)
        u_out = ca.if_else(use, aux["u"], 0.0)
        tau_out = ca.if_else(use, aux["tau"], 0.0)
        th_p = ca.if_else(ok, th1, st["x"])  # finite by construction; reported for auditing
        dth_p = ca.if_else(ok, dth1, st["v"])
        f = ca.Function(
            "cycle",
            [s, w, sid, thm, dthm, gam, stop, reset, p],
            [
                lay.pack(st),
                st["x"],
                st["v"],
                u_out,
                tau_out,
                th_p,
                dth_p,
                fl.vector(),
                lay.pack(st),
            ],
        )
        return KernelSpec(
            "cycle",
            f,
            *_cycle_ports(n, lay.size),
            n_params,
            doc="safety-filtered VCAC cycle: guard, eq. (12) with tank, limiter",
            rollout=True,
        )

    def _integrate(self, P, pc, st, tau_base, b_x):
        """The controller's integrator with the tank and force limits (module docstring)."""
        ctrl = self.controller
        law = ctrl.function("law")
        stage_law = ctrl.function("stage_law")  # the later stages: bounded law on τ + held
        sl = ctrl.param_slices
        p_dyn = pc[sl["dyn"]]
        # the law's own bound — and with it the escape and the speed rule — at min(its own, C)
        i_b = sl["limits"].start + LIMITS.index("max_correction")
        pc = ca.vertcat(pc[:i_b], _min(pc[i_b], P["C"]), pc[i_b + 1 :])
        gamma, dt = st["gamma"], P["dt"]
        e_bar = st["tank"] * P["inv_dt"]
        tank_on = P["tank_on"] > 0.5
        th, dth = st["x"], st["v"]
        # soft-start damping at the start-of-cycle velocity (|v| ≤ V), held like τ
        tau = tau_base - b_x * dth
        u0, info0, held, q, need, alpha = _channel_damping(
            law, P, th, dth, tau, gamma, pc, e_bar, tank_on
        )
        tau_d = tau - alpha * dth

        def force(th, dth, u=None, info=None):
            if u is None:
                u, sat = stage_law(th, dth, tau_d + held, gamma, pc)
                info = ca.SX.zeros(len(LAW_INFO))
                info[LAW_INFO.index("saturated")] = sat
            c = u - tau
            c2 = ca.dot(c, c)
            finite = c2 <= BIG * BIG  # false for NaN/±inf and for overflow
            c = ca.if_else(finite, c, 0.0)
            c2 = ca.if_else(finite, c2, 0.0)
            power = ca.dot(dth, c)
            w2 = ca.dot(dth, dth)
            # safety net: whatever the channel damping could not remove, damp here
            excess = ca.if_else(tank_on, _max(power - e_bar, 0.0), 0.0)
            beta = excess / _max(w2, 1e-300)
            # ‖c − βθ̇‖² and θ̇ᵀ(c − βθ̇) from the scalars already at hand
            n2 = _max(c2 - 2.0 * beta * power + beta * beta * w2, 0.0)
            saturated = n2 > P["C2"]
            scale = ca.if_else(saturated, P["C"] / ca.sqrt(n2), 1.0)
            law_sat = info[LAW_INFO.index("saturated")] > 0.5
            u = tau + scale * (c - beta * dth)
            return u, {
                "u": u,
                "tau": tau,
                "finite": finite,
                "power": scale * (power - excess),
                "excess": need,
                "norm": ca.if_else(law_sat, info[LAW_INFO.index("correction_norm")], ca.sqrt(n2)),
                "saturated": ca.logic_or(saturated, law_sat),
                "speed_limited": info[LAW_INFO.index("speed_limited")],
            }

        def accel(th, dth, u=None, info=None):
            u, aux = force(th, dth, u, info)
            return ctrl.dynamics.terms(th, dth, p_dyn).acceleration(u), aux

        # stage 1 from linearity in τ (exact unless the law's bound or speed rule acts; the
        # net and the finite check below see the value actually used)
        b1, aux = accel(th, dth, u0 - alpha * q, info0)
        th1, dth1, finite = _advance(ctrl, accel, th, dth, b1, aux, dt, p_dyn)
        th1, dth1 = VirtualBounds.apply(th1, dth1, pc[sl["lower"]], pc[sl["upper"]])
        aux = dict(aux)
        aux["finite"] = finite
        return th1, dth1, aux

    def function(self) -> ca.Function:
        """The symbolic cycle, for composing.

        (state, wrench, sample_id, theta_m, dtheta_m, gamma, stop, reset, p) → (state, theta,
        dtheta, u, tau, theta_p, dtheta_p, flags, trace); ``trace`` repeats the new state so that
        rollouts record it.

        Returns:
            The CasADi function.
        """
        return self._k.spec.function

    def kernel(self):
        """The compiled cycle kernel (rollout-capable) for zero-copy loops."""
        return self._k

    # ------------------------------------------------------------------ parameters
    def sync_controller_params(self) -> None:
        """Pick up run-time changes of the controller's parameters (gains, constraint)."""
        self._lib.params[self._n_safety :] = self.controller.params
        self._gamma_default = self.controller.strength

    def set_config(self, config: SafetyConfig) -> None:
        """New limits (same n), allowed before the first step or when STOPPED (at rest).

        Args:
            config: The new limits.

        Raises:
            ParameterError: When n differs or the filter is not at rest.
        """
        if not isinstance(config, SafetyConfig) or config.n != self.n:
            raise ParameterError(f"'config' must be a SafetyConfig with n = {self.n}")
        if self._started and self.mode != Mode.STOPPED:
            raise ParameterError("the limits can only change at rest (mode STOPPED)")
        self.config = config
        self._lib.params[: self._n_safety] = param_vector(config)

    # ------------------------------------------------------------------ run time
    def reset(self, theta0: ArrayLike, gamma: float | None = None) -> None:
        """Start at rest at θ₀ with constraint strength γ.

        A setup call: it jumps the command. In a real-time loop use ``step(..., reset=True)``,
        which is honoured only at rest.

        Args:
            theta0: θ₀.
            gamma: The constraint strength (default: the controller's).
        """
        self.sync_controller_params()
        g = self._gamma_default if gamma is None else float(gamma)
        if not 0.0 <= g <= 1.0:
            raise ParameterError(f"'gamma' must be in [0, 1], got {gamma!r}")
        self._start(theta0, g)

    def step(
        self,
        theta: ArrayLike | None,
        dtheta: ArrayLike | None,
        wrench: ArrayLike,
        sample_id: float,
        *,
        gamma: float | None = None,
        stop: bool = False,
        reset: bool = False,
        out: tuple[NDArray, NDArray] | None = None,
    ) -> tuple[NDArray, NDArray]:
        """One cycle: guard, the law, the limiter.

        Args:
            theta: joint readings, checked against the command (``None``: not available — pass
                the last command in a virtual loop).
            dtheta: joint velocity readings (``None`` likewise).
            wrench: the measured wrench (n), any values.
            sample_id: the sensor's sample counter (a repeat means no new sample).
            gamma: constraint strength γ for this cycle (default: the controller's).
            stop: request a controlled (soft) stop.
            reset: restart from rest after a stop (ignored unless STOPPED).
            out: As in :meth:`~rehabctl.safety.SafetyFilter.limit`.

        Returns:
            The command (θ, θ̇), as from :meth:`~rehabctl.safety.SafetyFilter.limit`.
        """
        self._require_started()
        k = self._k
        th = self._get("x") if theta is None else theta
        dth = self._get("v") if dtheta is None else dtheta
        g = self._gamma_default if gamma is None else gamma
        status = k.call(
            self._state, wrench, float(sample_id), th, dth, float(g), float(stop), float(reset)
        )
        self._commit(k, status)
        self.cycle += 1
        return self.read_command(out)

    @property
    def last_step_info(self) -> dict[str, NDArray]:
        """Of the last :meth:`step`: stage-1 force u, the wrench τ fed to the law, and the
        controller's unlimited proposal (θ_p, θ̇_p) (copies)."""
        o = self._k.outputs
        return {name: o[name].copy() for name in ("u", "tau", "theta_p", "dtheta_p")}

    def rollout(self, inputs: NDArray) -> dict[str, NDArray]:
        """Run ``len(inputs)`` cycles in C from the current state (events recorded).

        Args:
            inputs: One row per cycle: wrench (n), sample_id, theta_m (n), dtheta_m (n), gamma,
                stop, reset — see :func:`pack_inputs`.

        Returns:
            The per-cycle outputs (:data:`OUTPUTS`, ``flags`` and ``trace``: the state after each
            cycle).
        """
        self._require_started()
        y, status, _ = self._k.rollout(self._state.copy(), inputs)
        if status:
            raise NumericalError(f"safety rollout failed with status {status}")
        out = split_outputs(y, self.n)
        self.events.ingest(out["flags"], self.cycle)
        self.cycle += len(inputs)
        if len(inputs):
            self._state[:] = out["trace"][-1]
        return out

    def export_c(self, directory: str, prefix: str = "safe_vcac") -> tuple:
        """Write ``prefix.c``/``prefix.h``: the cycle kernel (and its rollout) as C99.

        Args:
            directory, prefix: As in :func:`rehabctl.kernels.export_c`.

        Returns:
            The paths of the .c and the .h file.
        """
        lay = self.state_layout
        note = (
            f"Safety-filtered VCAC cycle: n = {self.n}, controller {self.controller!r}.\n"
            "State layout: "
            + ", ".join(f"{k} [{s.start}:{s.stop})" for k, s in lay.slices.items())
            + f"\nParameters: the safety block [0:{self._n_safety}) then the controller's."
            + f"\nFlags: {N_KERNEL_KINDS} activity flags then {N_KERNEL_KINDS} values, "
            "in the order of rehabctl.safety.EventKind."
        )
        return self._export_library(directory, prefix, note, [self._k.spec])

    def __repr__(self) -> str:
        return (
            f"SafeController(n={self.n}, mode={self.mode.name}, "
            f"controller={self.controller!r}, backend={self.backend!r})"
        )


def split_outputs(y: NDArray, n: int) -> dict[str, NDArray]:
    """Per-cycle rollout outputs as named columns.

    Args:
        y: The rollout's outputs, (steps, ·).
        n: The number of coordinates.

    Returns:
        Views: :data:`OUTPUTS` (n each), ``flags`` (2K) and ``trace`` (the state after each
        cycle).
    """
    out, off = {}, 0
    for name in OUTPUTS:
        out[name] = y[:, off : off + n]
        off += n
    nf = 2 * N_KERNEL_KINDS
    out["flags"] = y[:, off : off + nf]
    out["trace"] = y[:, off + nf :]
    return out


def pack_inputs(
    n: int,
    wrench: NDArray,
    sample_id: NDArray,
    theta_m: NDArray,
    dtheta_m: NDArray,
    gamma: NDArray,
    stop: NDArray | None = None,
    reset: NDArray | None = None,
) -> NDArray:
    """Per-cycle rollout inputs of a :class:`SafeController` as one array.

    Args:
        n: The number of coordinates.
        wrench: (steps, n).
        sample_id: (steps,).
        theta_m: (steps, n).
        dtheta_m: (steps, n).
        gamma: (steps,).
        stop: (steps,), default 0.
        reset: (steps,), default 0.

    Returns:
        The (steps, 3n + 4) array.
    """
    steps = wrench.shape[0]
    z = np.zeros(steps)
    cols = [
        np.asarray(wrench, float).reshape(steps, n),
        np.asarray(sample_id, float).reshape(steps, 1),
        np.asarray(theta_m, float).reshape(steps, n),
        np.asarray(dtheta_m, float).reshape(steps, n),
        np.asarray(gamma, float).reshape(steps, 1),
        (z if stop is None else np.asarray(stop, float)).reshape(steps, 1),
        (z if reset is None else np.asarray(reset, float)).reshape(steps, 1),
    ]
    return np.hstack(cols)
