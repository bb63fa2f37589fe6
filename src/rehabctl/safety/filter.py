"""The safety filter: input guard, stop machine and output limiter as CasADi graphs.

The filter is a discrete-time system whose whole state — the last command (θ, θ̇, θ̈), the last
good wrench, counters, the stop machine, the energy tank — is one vector that goes through a
compiled kernel every cycle (state in → state out), so it runs in C with no allocation, can be
exported as C99, and can be iterated in C (rollouts) for fuzzing. Inputs may hold NaN/±inf:
every use of a raw input is guarded by a comparison that is false for NaN (``|w| ≤ range``),
and branches are C ternaries, so a rejected value never reaches an output.

**Input guard** (each cycle, with the sensor's sample id):

* a sample is *new* iff its id is finite and differs from the last id; no new sample for more
  than ``stale_cycles`` cycles in a row → controlled stop (the last value is held meanwhile);
* a new sample is *valid* iff |w_i| ≤ sensor_range_i for all i (false for NaN/±inf); invalid
  samples are replaced by the last good value, more than ``hold_cycles`` in a row → stop;
* a valid sample is clipped to the rated force ±F and slew-limited:
  w_g ← w_g + clip(clip(w, ±F) − w_g, ±ΔF) (a one-sample spike moves w_g by at most ΔF);
* a joint reading (θ_m, θ̇_m) is valid iff |θ_m − θ_cmd| ≤ tol_θ and |θ̇_m − θ̇_cmd| ≤ tol_θ̇;
  more than ``hold_cycles`` invalid readings in a row → stop.

**Soft start**: for t < T after a (re)start an extra damping force −b₀(1 − t/T)²·θ̇ₖ (at the
cycle's start velocity, |θ̇ₖ| ≤ V) joins the operator's wrench; b(t) is C¹ at T, so the
admittance fades in without a step.

**Output limiter.** The command obeys, per coordinate, with J = min(jΔt, A):
|θ̇| ≤ V, |θ̈| ≤ A, |Δθ̈| ≤ J per cycle and lower ≤ θ ≤ upper — every cycle, for any proposal,
from any start at rest inside the bounds (to floating-point rounding; the fuzz tests check them
to 1e-9 relative).
The limiter picks θ̈ₖ₊₁ = clip(a_des, L, U), a_des = (θ̇_prop − θ̇ₖ)/Δt, with

    U = min(A, θ̈ₖ + J, k(V − θ̇ₖ), (r²d⁺ − 2rθ̇ₖ)/(1 + rΔt)),
    L = max(−A, θ̈ₖ − J, −k(V + θ̇ₖ), −(r²d⁻ + 2rθ̇ₖ)/(1 + rΔt)),

d⁺ = upper − ε − θₖ, d⁻ = θₖ − lower − ε, then θ̇ₖ₊₁ = θ̇ₖ + θ̈ₖ₊₁Δt and
θₖ₊₁ = θₖ + Δt θ̇ₖ₊₁ + clip(δ, ±AΔt²/2), δ = θ_prop − θₖ − Δt θ̇_prop (the controller's own
RK4 position is kept, to rounding, when no limit binds). Why the limits hold:

* velocity (libfranka's ``limitRate`` argument): θ̇ₖ₊₁ ≤ θ̇ₖ + kΔt(V − θ̇ₖ) ≤ V for kΔt ≤ 1;
  the cap falls by at most kAΔt ≤ J per cycle, so it never demands more than the jerk limit;
* position (a discrete cascade): μ = r d − θ̇ obeys μₖ₊₁ ≥ (1 − rΔt)μₖ − rδ, hence the approach
  to a bound is exponential and d stays ≥ −2δ_max/(rΔt) ≥ −ε; the cap changes by at most
  Δt(r²V' + 2rA) ≤ J per cycle, is ≥ −A, and U ≥ L always holds (the gains in
  :mod:`rehabctl.safety.config` are chosen so); a last-resort clamp (POSITION_CLAMPED event)
  covers rounding and is never needed in the fuzz tests.

**Controlled stop** (a fault, or the stop input): the operator is ignored and the proposal
dropped; the braking curve a_des = −k_b θ̇ goes through the same limiter (so it is clipped to
±A and jerk-limited), and once |θ̇| ≤ JΔt and the step is jerk-feasible θ̇ snaps to 0. Rest is
reached within :attr:`SafetyConfig.stop_cycles` cycles (derivation in
:mod:`rehabctl.safety.config`); the command then stays frozen (STOPPED). The stop is latched —
no automatic restart after a fault: only the reset input, honoured once at rest (θ̇ = θ̈ = 0),
restarts the filter, with a new soft start and a full tank.

**Known limitation.** The limits act per coordinate, so while one binds the command leaves the
constraint's geometry (the restoring law of eq. 12 brings it back afterwards); they are meant
for faults and misuse, not to shape normal motion — choose them above the task's envelope.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError
from ..kernels import KernelSpec, Port, build
from .config import MAX_SAMPLE_ID, SafetyConfig
from .events import N_KERNEL_KINDS, EventKind, EventLog, Mode, StopReason
from .kernel_state import KernelState, copy_into
from .kernel_terms import (
    Flags,
    _b,
    _clip,
    _max,
    _min,
    _mode_bits,
    guard_events,
    guard_stop_bits,
    supervise,
)
from .layout import (  # noqa: F401
    _PSCAL,
    _PVECS,
    _SCALARS,
    BIG,
    DBL_MAX,
    NO_SAMPLE,
    Layout,
    initial_state,
    param_layout,
    param_vector,
    state_layout,
)


# ----------------------------------------------------------------------------- symbolic core
def apply_reset(
    P: dict[str, ca.SX], st: dict[str, ca.SX], reset: ca.SX, flags: Flags
) -> dict[str, ca.SX]:
    """The reset input restarts from rest — honoured only when STOPPED (at rest).

    Args:
        P: The parameters by name (:func:`param_layout`).
        st: The state by name (:func:`state_layout`).
        reset: The reset request (> 0.5 asks).
        flags: The cycle's events (RESET, RESET_IGNORED set here).

    Returns:
        The state after the reset (unchanged when it is not honoured).
    """
    _, _, stopped = _mode_bits(st["mode"])
    req = ca.logic_not(reset < 0.5)  # NaN counts as set; it is then ignored unless at rest
    # at rest: STOPPED and the acceleration already back to 0 (the first STOPPED cycle does
    # that), so restarting from θ̈ = 0 keeps the jerk bound
    rest = ca.logic_and(stopped, ca.sum1(ca.fabs(st["a"])) + ca.sum1(ca.fabs(st["v"])) == 0.0)
    do = ca.logic_and(req, rest)
    fresh = {
        "v": ca.SX.zeros(st["v"].shape[0]),
        "a": ca.SX.zeros(st["a"].shape[0]),
        "w": ca.SX.zeros(st["w"].shape[0]),
        "bad_w": 0.0,
        "stale": 0.0,
        "bad_q": 0.0,
        "last_id": NO_SAMPLE,
        "t_run": 0.0,
        "mode": float(Mode.RUN),
        "reason": 0.0,
        "stop_count": 0.0,
        "tank": P["E0"],
    }
    out = dict(st)
    for key, val in fresh.items():
        out[key] = ca.if_else(do, val, st[key])
    flags.set(EventKind.RESET, do)
    flags.set(EventKind.RESET_IGNORED, ca.logic_and(req, ca.logic_not(rest)), st["mode"] + 1)
    return out


def guard(
    P: dict[str, ca.SX],
    st: dict[str, ca.SX],
    wrench: ca.SX,
    sample_id: ca.SX,
    theta_m: ca.SX,
    dtheta_m: ca.SX,
    stop: ca.SX,
    flags: Flags,
) -> tuple[dict[str, ca.SX], ca.SX, ca.SX, ca.SX]:
    """Input guard and soft start (module docstring).

    The stop bits are not applied to the mode here (see :func:`supervise`).

    Args:
        P: The parameters by name (:func:`param_layout`).
        st: The state by name (:func:`state_layout`).
        wrench: The measured wrench (NaN/±inf allowed).
        sample_id: The sensor's sample counter (a repeated id is a stale sample).
        theta_m: The measured θ.
        dtheta_m: The measured θ̇.
        stop: The stop request (NaN requests a stop).
        flags: The cycle's events.

    Returns:
        (state, guarded wrench w_g, soft-start damping b(t) per coordinate, stop bits).
    """
    n = wrench.shape[0]
    out = dict(st)
    mag = ca.fabs(wrench)
    n_bad = n - ca.sum1(_b(mag <= DBL_MAX))  # NaN and ±inf fail every comparison but ≠
    n_out = n - ca.sum1(_b(mag <= P["range"]))
    valid = n_out < 0.5
    new = ca.logic_and(ca.fabs(sample_id) <= MAX_SAMPLE_ID, ca.fabs(sample_id - st["last_id"]) > 0)
    good = ca.logic_and(new, valid)
    # clip to ±F, then slew-limit by ±ΔF (NaN only reaches the discarded branch)
    step = _clip(wrench, -P["F"], P["F"]) - st["w"]
    dw = _clip(step, -P["dF"], P["dF"])
    w_g = ca.if_else(good, st["w"] + dw, st["w"])
    out["w"] = w_g
    out["last_id"] = ca.if_else(new, sample_id, st["last_id"])
    out["stale"] = ca.if_else(new, 0.0, _min(st["stale"] + 1.0, 1e15))
    out["bad_w"] = ca.if_else(
        new, ca.if_else(valid, 0.0, _min(st["bad_w"] + 1.0, 1e15)), st["bad_w"]
    )
    # readings: finite and close to the command
    n_q = ca.sum1(_b(ca.fabs(theta_m - st["x"]) <= P["tol_x"])) + ca.sum1(
        _b(ca.fabs(dtheta_m - st["v"]) <= P["tol_v"])
    )
    ok_q = n_q > 2 * n - 0.5
    out["bad_q"] = ca.if_else(ok_q, 0.0, _min(st["bad_q"] + 1.0, 1e15))
    # soft start
    run, _, _ = _mode_bits(st["mode"])
    ramp = ca.if_else(
        ca.logic_and(run, st["t_run"] < P["T"]), (1.0 - st["t_run"] * P["inv_T"]) ** 2, 0.0
    )
    out["t_run"] = ca.if_else(run, _min(st["t_run"] + P["dt"], 1e15), st["t_run"])
    bits = guard_stop_bits(P, out, stop)
    guard_events(flags, P, out, mag, step, new, good, n_bad, n_out, ok_q)
    flags.set(EventKind.SOFT_START, ramp > 0, ramp)
    return out, w_g, ramp * P["b0"], bits


def proposal_ok(theta_p: ca.SX, dtheta_p: ca.SX) -> ca.SX:
    """Whether a proposal is usable: ‖θ‖² + ‖θ̇‖² ≤ BIG² (false for any NaN/±inf, or overflow).

    Args:
        theta_p: The proposed θ.
        dtheta_p: The proposed θ̇.

    Returns:
        A CasADi condition.
    """
    return ca.dot(theta_p, theta_p) + ca.dot(dtheta_p, dtheta_p) <= BIG * BIG


def limit(
    P: dict[str, ca.SX],
    st: dict[str, ca.SX],
    theta_p: ca.SX,
    dtheta_p: ca.SX,
    ok: ca.SX,
    flags: Flags,
) -> dict[str, ca.SX]:
    """The output limiter and the braking of a controlled stop (module docstring).

    Updates x, v, a (the command), the mode (STOPPING → STOPPED at rest) and the stop counter.

    Args:
        P: The parameters by name (:func:`param_layout`).
        st: The state by name (:func:`state_layout`).
        theta_p: The controller's proposed θ.
        dtheta_p: The proposed θ̇.
        ok: Whether the proposal is finite; when it is not, the caller has already started a
            stop.
        flags: The cycle's events.

    Returns:
        The state after the cycle.
    """
    x, v, a = st["x"], st["v"], st["a"]
    dt = P["dt"]
    run, stopping, stopped = _mode_bits(st["mode"])
    use = ca.logic_and(run, ok)
    a_run = ca.if_else(use, (dtheta_p - v) * P["inv_dt"], 0.0)
    delta_raw = ca.if_else(use, theta_p - x - dt * dtheta_p, 0.0)
    delta = _clip(delta_raw, -P["dmax"], P["dmax"])
    a_des = ca.if_else(run, a_run, -P["kb"] * v)  # braking curve (clipped to ±A below)
    A, J, k = P["A"], P["J"], P["k"]
    vel_hi = k * (P["V"] - v)
    vel_lo = -k * (P["V"] + v)
    pos_hi = (P["r2"] * (P["hi_m"] - x) - P["two_r"] * v) * P["inv_1rho"]
    pos_lo = -(P["r2"] * (x - P["lo_m"]) + P["two_r"] * v) * P["inv_1rho"]
    U = _min(_min(_min(A, a + J), vel_hi), pos_hi)
    L = _max(_max(_max(-A, a - J), vel_lo), pos_lo)
    a_c = _clip(a_des, L, U)  # U wins if rounding ever made L > U
    # the braking's last step: v → 0 exactly when that is jerk- and acceleration-feasible
    snap = ca.logic_and(
        stopping, ca.logic_and(ca.fabs(v) <= P["Jdt"], ca.fabs(v * P["inv_dt"] + a) <= J)
    )
    v_new = ca.if_else(ca.logic_or(snap, stopped), 0.0, v + a_c * dt)
    a_new = ca.if_else(stopped, 0.0, ca.if_else(snap, -v * P["inv_dt"], a_c))
    x_new = ca.if_else(stopped, x, x + dt * v_new + delta)
    x_cl = _clip(x_new, P["lo"], P["hi"])
    clamped = ca.sum1(ca.fabs(x_cl - x_new))
    moving = ca.sum1(_b(v_new != 0.0)) + ca.sum1(_b(ca.fabs(a_new) > J))
    at_rest = ca.logic_and(stopping, moving < 0.5)  # then a → 0 next cycle is jerk-feasible
    out = dict(st)
    out["x"], out["v"], out["a"] = x_cl, v_new, a_new
    out["stop_count"] = ca.if_else(stopping, _min(st["stop_count"] + 1.0, 1e15), st["stop_count"])
    out["mode"] = ca.if_else(at_rest, float(Mode.STOPPED), st["mode"])
    # events (limiter interventions only while running with a usable proposal)
    amount = ca.sum1(ca.fabs(a_des - a_c))  # how much the proposal was changed, ‖·‖₁
    n_vel = ca.sum1(_b(ca.logic_or(a_des > vel_hi, a_des < vel_lo)))
    n_acc = ca.sum1(_b(ca.logic_or(ca.fabs(a_des) > A, ca.fabs(delta_raw) > P["dmax"])))
    n_jerk = ca.sum1(_b(ca.fabs(a_des - a) > J))
    n_pos = ca.sum1(_b(ca.logic_or(a_des > pos_hi, a_des < pos_lo)))
    flags.set(EventKind.VELOCITY_LIMITED, ca.logic_and(use, n_vel > 0.5), amount)
    flags.set(EventKind.ACCELERATION_LIMITED, ca.logic_and(use, n_acc > 0.5), amount)
    flags.set(EventKind.JERK_LIMITED, ca.logic_and(use, n_jerk > 0.5), amount)
    flags.set(EventKind.POSITION_LIMITED, ca.logic_and(use, n_pos > 0.5), amount)
    flags.set(EventKind.POSITION_CLAMPED, clamped > 0, clamped)
    flags.set(EventKind.BRAKING, stopping, ca.sum1(ca.fabs(v)))
    flags.set(EventKind.STOPPED, at_rest, out["stop_count"])
    return out


# ----------------------------------------------------------------------------- Python API
class _FilterBase(KernelState):
    """What the standalone filter and the composed controller share: state, events, reset."""

    config: SafetyConfig
    events: EventLog

    def _init_base(self, config: SafetyConfig, event_capacity: int) -> None:
        if not isinstance(config, SafetyConfig):
            raise ParameterError(f"'config' must be a SafetyConfig, got {config!r}")
        self._init_state(config, state_layout(config.n), param_layout(config.n), event_capacity)

    @property
    def command(self) -> tuple[NDArray, NDArray]:
        """The last command (θ, θ̇) (copies; :meth:`read_command` fills buffers instead)."""
        return self.read_command()

    def read_command(self, out: tuple[NDArray, NDArray] | None = None) -> tuple[NDArray, NDArray]:
        """The last command (θ, θ̇), like :attr:`command`.

        Args:
            out: Two float64 arrays of shape (n,) to write θ and θ̇ into (then nothing is
                allocated); by default new arrays.

        Returns:
            ``out`` itself when given, else (θ, θ̇) as new arrays.
        """
        if out is None:
            return self._get("x").copy(), self._get("v").copy()
        copy_into(self._get("x"), out[0])
        copy_into(self._get("v"), out[1])
        return out

    @property
    def acceleration(self) -> NDArray:
        """The last command's θ̈ (a copy; :meth:`read_acceleration` fills a buffer instead)."""
        return self.read_acceleration()

    def read_acceleration(self, out: NDArray | None = None) -> NDArray:
        """The last command's θ̈, like :attr:`acceleration`.

        Args:
            out: A float64 array of shape (n,) to write θ̈ into (then nothing is allocated);
                by default a new array.

        Returns:
            ``out`` itself when given, else a new array.
        """
        return copy_into(self._get("a"), out)

    @property
    def tank_energy(self) -> float:
        return float(self._get("tank")[0])

    @property
    def injected_energy(self) -> tuple[float, float]:
        """(net, positive part) of the energy the controller's correction injected [J]."""
        return float(self._get("w_net")[0]), float(self._get("w_pos")[0])

    def _start(self, theta0: ArrayLike, gamma: float = 1.0, keep_events: bool = False) -> None:
        """Start at rest at θ₀ with constraint strength γ (the body of the ``reset`` methods);
        the event log and the cycle count start again unless ``keep_events``."""
        self._state[:] = initial_state(self.config, theta0, gamma)
        if not keep_events:
            self.events.clear()
            self.cycle = 0
        self._started = True

    def _kernel_fault(self, status: int) -> None:
        """Last resort if a kernel ever fails: freeze the command at rest (never NaN)."""
        self._get("v")[:] = 0.0
        self._get("a")[:] = 0.0
        self._get("mode")[:] = float(Mode.STOPPED)
        self.events.record(EventKind.KERNEL_FAULT, self.cycle, float(status))

    def _require_started(self) -> None:
        if not self._started:
            raise ParameterError("call reset(theta0) before the first step")


class SafetyFilter(_FilterBase):
    """The safety filter on its own, around any admittance controller (two C calls per cycle).

    Each cycle::

        tau = filt.guard(wrench, sample_id, theta_m, dtheta_m)    # guarded wrench for the controller
        th_p, dth_p = my_controller.step(*filt.command, tau, dt)   # the controller's proposal
        theta, dtheta = filt.limit(th_p, dth_p)                    # the command to send

    The per-cycle calls (:meth:`guard`, :meth:`limit`, :meth:`read_command`,
    :meth:`read_acceleration`) return new arrays, or — given ``out=`` buffers, numpy style —
    write into them and return them, allocating nothing (a real-time loop's way).

    ``tau`` is the guarded wrench minus the soft-start damping, or 0 during a stop (then the
    proposal is ignored and the command brakes to rest). The energy tank needs the controller's
    correction and lives in :class:`~rehabctl.safety.SafeController`.

    Args:
        config: the limits.
        backend: see :func:`rehabctl.kernels.build`.
        event_capacity: events kept in :attr:`events` (counts are always exact).
    """

    def __init__(
        self, config: SafetyConfig, backend: str = "auto", event_capacity: int = 10_000
    ) -> None:
        self._init_base(config, event_capacity)
        self._lib = build(self._specs(), param_vector(config), backend)
        self._k_guard = self._lib["guard"]
        self._k_limit = self._lib["limit"]

    # ------------------------------------------------------------------ graphs
    def functions(self) -> tuple[ca.Function, ca.Function]:
        """The symbolic (guard, limit) functions, for composing with a controller's graph.

        guard: (state, wrench, sample_id, theta_m, dtheta_m, stop, reset, p) →
        (state, tau, flags); limit: (state, theta_p, dtheta_p, p) → (state, theta, dtheta,
        flags), with ``p`` the parameter vector (:func:`param_vector`).

        Returns:
            The two CasADi functions.
        """
        return self._lib["guard"].spec.function, self._lib["limit"].spec.function

    def _specs(self) -> list[KernelSpec]:
        n = self.n
        lay, play = self.state_layout, self.param_layout
        s = ca.SX.sym("state", lay.size)
        p = ca.SX.sym("p", play.size)
        w = ca.SX.sym("wrench", n)
        sid = ca.SX.sym("sample_id")
        thm, dthm = ca.SX.sym("theta_m", n), ca.SX.sym("dtheta_m", n)
        stop, reset = ca.SX.sym("stop"), ca.SX.sym("reset")
        P = play.unpack(p)
        fl = Flags()
        st = apply_reset(P, lay.unpack(s), reset, fl)
        st, w_g, b_x, bits = guard(P, st, w, sid, thm, dthm, stop, fl)
        st = supervise(st, bits, fl)
        run, _, _ = _mode_bits(st["mode"])
        v_c = _clip(st["v"], -P["V"], P["V"])
        tau = ca.if_else(run, w_g - b_x * v_c, 0.0)
        f_guard = ca.Function(
            "guard", [s, w, sid, thm, dthm, stop, reset, p], [lay.pack(st), tau, fl.vector()]
        )
        th_p, dth_p = ca.SX.sym("theta_p", n), ca.SX.sym("dtheta_p", n)
        fl2 = Flags()
        st2 = lay.unpack(s)
        ok = proposal_ok(th_p, dth_p)
        st2 = supervise(st2, float(StopReason.CONTROLLER) * _b(ca.logic_not(ok)), fl2)
        fl2.set(EventKind.CONTROLLER_FAULT, ca.logic_not(ok))
        st2 = limit(P, st2, th_p, dth_p, ok, fl2)
        f_limit = ca.Function(
            "limit", [s, th_p, dth_p, p], [lay.pack(st2), st2["x"], st2["v"], fl2.vector()]
        )
        nf = 2 * N_KERNEL_KINDS
        raw = lambda name, size: Port(name, size, finite=False)  # noqa: E731
        return [
            KernelSpec(
                "guard",
                f_guard,
                (
                    Port("state", lay.size),
                    raw("wrench", n),
                    raw("sample_id", 1),
                    raw("theta_m", n),
                    raw("dtheta_m", n),
                    raw("stop", 1),
                    raw("reset", 1),
                ),
                (Port("state", lay.size), Port("tau", n), Port("flags", nf)),
                play.size,
                doc="input guard, soft start, stop triggers",
            ),
            KernelSpec(
                "limit",
                f_limit,
                (Port("state", lay.size), raw("theta_p", n), raw("dtheta_p", n)),
                (Port("state", lay.size), Port("theta", n), Port("dtheta", n), Port("flags", nf)),
                play.size,
                doc="output limiter and controlled stop",
            ),
        ]

    # ------------------------------------------------------------------ run time
    def reset(self, theta0: ArrayLike, *, keep_events: bool = False) -> None:
        """Start at rest at θ₀.

        Setup only: this jumps the command; the ``reset`` input of :meth:`guard` is the real-time
        way and is honoured only at rest.

        Args:
            theta0: θ₀.
            keep_events: keep the event log and the cycle count (a restart within one run,
                after the arm was moved by something else: a recovery, a move to a start);
                by default they start again.
        """
        self._start(theta0, keep_events=keep_events)

    def guard(
        self,
        wrench: ArrayLike,
        sample_id: float,
        theta: ArrayLike | None = None,
        dtheta: ArrayLike | None = None,
        *,
        stop: bool = False,
        reset: bool = False,
        out: NDArray | None = None,
    ) -> NDArray:
        """Guard one sample (NaN/±inf welcome).

        Args:
            wrench: The measured wrench.
            sample_id: The sensor's sample counter.
            theta: The measured θ (default: the last command).
            dtheta: The measured θ̇ (default: the last command's).
            stop: Request a controlled stop.
            reset: Request a restart from rest (honoured only when stopped).
            out: A float64 array of shape (n,) to write τ into (then nothing is allocated; it
                may be one of the inputs); by default a new array.

        Returns:
            τ for the controller (zeros if the kernel failed): ``out`` itself when given, else
            a new array.
        """
        self._require_started()
        k = self._k_guard
        th = self._get("x") if theta is None else theta
        dth = self._get("v") if dtheta is None else dtheta
        status = k.call(self._state, wrench, float(sample_id), th, dth, float(stop), float(reset))
        if not self._commit(k, status):
            if out is None:
                return np.zeros(self.n)
            out.fill(0.0)
            return out
        return copy_into(k.outputs["tau"], out)

    def limit(
        self,
        theta: ArrayLike,
        dtheta: ArrayLike,
        *,
        out: tuple[NDArray, NDArray] | None = None,
    ) -> tuple[NDArray, NDArray]:
        """Limit the controller's proposal.

        Args:
            theta: The proposed θ.
            dtheta: The proposed θ̇.
            out: Two float64 arrays of shape (n,) to write the command (θ, θ̇) into (then
                nothing is allocated; they may be the inputs); by default new arrays.

        Returns:
            The command (θ, θ̇): ``out`` itself when given, else new arrays.
        """
        self._require_started()
        k = self._k_limit
        self._commit(k, k.call(self._state, theta, dtheta))
        self.cycle += 1
        return self.read_command(out)

    def export_c(self, directory: str, prefix: str = "safety") -> tuple:
        """Write ``prefix.c``/``prefix.h``: the guard and limit kernels as C99.

        Args:
            directory, prefix: As in :func:`rehabctl.kernels.export_c`.

        Returns:
            The paths of the .c and the .h file.
        """
        return self._export_kernels(
            directory,
            prefix,
            f"rehabctl safety filter, n = {self.n}. Call PREFIX_guard then your controller "
            "then PREFIX_limit each cycle, passing the state vector through.\n",
            f"\nFlags: {N_KERNEL_KINDS} activity flags then {N_KERNEL_KINDS} values, "
            "in the order of rehabctl.safety.EventKind.",
        )

    def __repr__(self) -> str:
        return f"SafetyFilter(n={self.n}, mode={self.mode.name}, backend={self.backend!r})"
