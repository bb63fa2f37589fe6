"""The safety layer of a torque-controlled arm: paper 002's guiding fixture + Cartesian
impedance (or any joint-torque controller) between an input guard and a torque limiter.

Each cycle, two compiled kernels (state in → state out, like :class:`~rehabctl.safety.SafetyFilter`)::

    w, q, dq = filt.guard(wrench, sample_id, q_m, dq_m)   # guarded readings for the controller
    M, b = model(q, dq)                                    # the controller's own model
    tau_p = controller.step(q, dq, w, M, b, dt)            # its proposal (skipped in a stop)
    tau = filt.limit(tau_p, b)                             # the torque to send

**Input guard.** The handle wrench (6: force then torque, sensor frame): a sample is *new* iff
its id is finite and differs from the last; *valid* iff every |w_i| ≤ ``sensor_range_i`` (false
for NaN/±inf). A valid new sample is clipped to the rated ±``max_force`` and slew-limited by
``max_force_change`` per cycle; a valid sample within both limits passes unchanged (bit for
bit). Invalid samples are replaced by the last good one, more than ``hold_cycles`` in a row stop
the arm; more than ``stale_cycles`` cycles without a new sample too (the watchdog). The joint
readings (q, q̇) are valid iff q lies in the joint range widened by ``range_tolerance`` and
|q̇| ≤ ``velocity_limit`` (Franka's joint velocity limits); an invalid reading is replaced by
the last good one (so the controller always sees finite values), more than ``hold_cycles``
invalid readings in a row stop the arm.

**Torque limiter.** With τ⁻ the last command, the proposal τ_p becomes
τ = clip(τ⁻ + clip(τ_p − τ⁻, ±τ̇_max Δt), ±τ_max) — |τ| ≤ τ_max and |τ − τ⁻| ≤ τ̇_max Δt every
cycle (clipping into the box cannot increase the step because τ⁻ is in it); a proposal within
both limits passes unchanged. These are the limits of the Franka torque interface: torque rate
τ̇_max = 1000 N·m/s per joint (libfranka ``rate_limiting.h``, ``kMaxTorqueRate``; the
robot rejects faster commands — we use 1000 − 10⁻³ as libfranka does) and the joint torque
limits 87/87/87/87/12/12/12 N·m (Franka datasheet, the URDF efforts). Franka publishes no limit
on the torque's second derivative; the joint jerk limits (7500…10000 rad/s³) belong to its
motion generators and are not enforced on a torque command.

**Controlled stop** (a fault of the sensor, the readings or the controller — a non-finite
proposal or model —, the watchdog, or the stop input): the operator and the controller are
ignored (the controller is not stepped, its proposal dropped) and the desired torque becomes the
braking law τ_b = b(q, q̇) − D q̇ (the model's gravity and Coriolis terms plus joint damping D =
``stop_damping``), reached through the same rate limit within :attr:`TorqueSafetyConfig.stop_cycles`
cycles (2τ_max/(τ̇_max Δt) at most) and followed exactly after that while its own rate is
below τ̇_max. Once |q̇| ≤ ``rest_velocity`` on every joint the arm is STOPPED and held at that
posture q_s: τ = b(q, q̇) + K (q_s − q) − D q̇ (K = ``hold_stiffness``). The stop is latched; only
the reset input, honoured when STOPPED, restarts (the command then moves from the holding torque
to the controller's at the rate limit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import scalar
from ..errors import ParameterError
from ..kernels import KernelSpec, Port, build
from .config import MAX_SAMPLE_ID, _count, _loop_fields, _vec
from .events import N_KERNEL_KINDS, EventKind, Mode, StopReason
from .kernel_state import KernelState, copy_into
from .kernel_terms import (
    Flags,
    _b,
    _clip,
    _min,
    _mode_bits,
    guard_events,
    guard_stop_bits,
    supervise,
)
from .layout import BIG, DBL_MAX, NO_SAMPLE, Layout

#: Franka's torque-rate limit [N·m/s] as libfranka enforces it (kMaxTorqueRate = 1000 − 1e-3)
FRANKA_TORQUE_RATE = 1000.0 - 1e-3
#: Franka Panda joint torque limits [N·m] (datasheet; the URDF efforts)
FRANKA_TORQUE_LIMITS = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
#: Franka Panda joint range [rad] (datasheet; the URDF limits)
FRANKA_JOINT_LOWER = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
FRANKA_JOINT_UPPER = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)
#: Franka Panda joint velocity limits [rad/s] (libfranka kMaxJointVelocity)
FRANKA_VELOCITY_LIMITS = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
WRENCH = 6  # force (3) then torque (3)


@dataclass(frozen=True, eq=False)
class TorqueSafetyConfig:
    """Limits of the torque safety layer (validated; module docstring for their use).

    Args:
        n: joints.
        cycle_time: Δt [s] of the loop, in (0, 0.1].
        torque_limit: τ_max > 0 per joint [N·m].
        torque_rate_limit: τ̇_max > 0 per joint [N·m/s].
        joint_lower, joint_upper: the joint range [rad] (finite, lower < upper).
        velocity_limit: > 0, a reading with |q̇_i| above it is invalid [rad/s].
        range_tolerance: ≥ 0 [rad], how far outside its range a valid joint reading may be.
        sensor_range: > 0 (6 or scalar), a wrench reading beyond it (or NaN/±inf) is invalid.
        max_force: rated wrench, 0 < F ≤ sensor_range: valid readings are clipped to ±F.
        max_force_change: > 0, slew limit of the guarded wrench per cycle.
        hold_cycles, stale_cycles: as in :class:`~rehabctl.safety.SafetyConfig`.
        stop_damping: D ≥ 0 [N·m·s/rad] of the braking law.
        hold_stiffness: K ≥ 0 [N·m/rad] that holds the stopped posture.
        rest_velocity: > 0 [rad/s], the arm is at rest when every |q̇_i| is below it.
    """

    n: int
    cycle_time: float
    torque_limit: ArrayLike
    torque_rate_limit: ArrayLike
    joint_lower: ArrayLike
    joint_upper: ArrayLike
    velocity_limit: ArrayLike
    sensor_range: ArrayLike
    max_force: ArrayLike
    max_force_change: ArrayLike
    range_tolerance: float = 0.05
    hold_cycles: int = 10
    stale_cycles: int = 20
    stop_damping: ArrayLike = 5.0
    hold_stiffness: ArrayLike = 50.0
    rest_velocity: float = 0.02
    stop_cycles: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n, dt = _loop_fields(self)
        s = object.__setattr__
        for name in ("torque_limit", "torque_rate_limit", "velocity_limit"):
            s(self, name, _vec(name, getattr(self, name), n))
        lo = _vec("joint_lower", self.joint_lower, n, low=-math.inf, low_open=False)
        hi = _vec("joint_upper", self.joint_upper, n, low=-math.inf, low_open=False)
        if np.any(lo >= hi):
            raise ParameterError("'joint_lower' must be < 'joint_upper' element-wise")
        s(self, "joint_lower", lo)
        s(self, "joint_upper", hi)
        rng = _vec("sensor_range", self.sensor_range, WRENCH)
        F = _vec("max_force", self.max_force, WRENCH)
        if np.any(F > rng):
            raise ParameterError("'max_force' must be in (0, sensor_range] element-wise")
        s(self, "sensor_range", rng)
        s(self, "max_force", F)
        s(self, "max_force_change", _vec("max_force_change", self.max_force_change, WRENCH))
        s(self, "range_tolerance", scalar("range_tolerance", self.range_tolerance, low=0.0))
        s(self, "hold_cycles", _count("hold_cycles", self.hold_cycles))
        s(self, "stale_cycles", _count("stale_cycles", self.stale_cycles))
        s(self, "stop_damping", _vec("stop_damping", self.stop_damping, n, low_open=False))
        s(self, "hold_stiffness", _vec("hold_stiffness", self.hold_stiffness, n, low_open=False))
        s(
            self,
            "rest_velocity",
            scalar("rest_velocity", self.rest_velocity, low=0.0, low_open=True),
        )
        step = self.torque_rate_limit * dt
        s(self, "stop_cycles", int(np.max(np.ceil(2.0 * self.torque_limit / step))))

    @property
    def torque_step(self) -> NDArray:
        """τ̇_max Δt: the largest change of the command per cycle [N·m]."""
        return self.torque_rate_limit * self.cycle_time

    def describe(self) -> dict[str, Any]:
        """The configuration as plain values (for reports and JSON).

        Returns:
            Every field by name, arrays as lists.
        """
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        return out


_PVECS_N = ("tau_max", "dtau", "q_lo", "q_hi", "dq_max", "D", "K")
_PVECS_W = ("range", "F", "dF")
_PSCAL = ("hold", "stale", "v_rest")


def torque_param_layout(n: int) -> Layout:
    """The torque layer's parameter vector.

    Args:
        n: The number of joints.

    Returns:
        The layout.
    """
    return Layout(
        [(v, n) for v in _PVECS_N] + [(v, WRENCH) for v in _PVECS_W] + [(s, 1) for s in _PSCAL]
    )


def torque_param_vector(cfg: TorqueSafetyConfig) -> NDArray:
    """The torque layer's parameters as numbers, for the kernels.

    Args:
        cfg: Torque and rate limits, guard thresholds, the stop and hold gains.

    Returns:
        One vector, laid out as :func:`torque_param_layout` says.
    """
    tol = cfg.range_tolerance
    vals = {
        "tau_max": cfg.torque_limit,
        "dtau": cfg.torque_step,
        "q_lo": cfg.joint_lower - tol,
        "q_hi": cfg.joint_upper + tol,
        "dq_max": cfg.velocity_limit,
        "D": cfg.stop_damping,
        "K": cfg.hold_stiffness,
        "range": cfg.sensor_range,
        "F": cfg.max_force,
        "dF": cfg.max_force_change,
        "hold": cfg.hold_cycles,
        "stale": cfg.stale_cycles,
        "v_rest": cfg.rest_velocity,
    }
    lay = torque_param_layout(cfg.n)
    return np.concatenate(
        [np.broadcast_to(np.asarray(vals[k], float), (size,)) for k, size in lay.blocks]
    )


_SCALARS = ("bad_w", "stale", "bad_q", "last_id", "mode", "reason", "stop_count")


def torque_state_layout(n: int) -> Layout:
    """The torque layer's state vector.

    tau: the last command; w: the last good wrench; q, dq: the last good reading; q_stop:
    the posture held when STOPPED; counters, last sample id, mode, stop reason, cycles since
    the stop began.

    Args:
        n: The number of joints.

    Returns:
        The layout.
    """
    blocks = [("tau", n), ("w", WRENCH), ("q", n), ("dq", n), ("q_stop", n)]
    return Layout(blocks + [(s, 1) for s in _SCALARS])


def torque_guard(P, st, wrench, sample_id, q_m, dq_m, stop, reset, flags: Flags):
    """Reset, wrench guard, reading guard and stop triggers (module docstring).

    Args:
        P: The parameters by name.
        st: The state by name.
        wrench: The F/T reading (NaN/±inf allowed).
        sample_id: The sensor's sample counter.
        q_m: The measured q.
        dq_m: The measured q̇.
        stop: The stop request.
        reset: The reset request.
        flags: The cycle's events.

    Returns:
        (state, guarded wrench, guarded q, guarded q̇); a triggered stop is already in the
        state's mode.
    """
    n = q_m.shape[0]
    out = dict(st)
    # reset: honoured when STOPPED and at rest
    _, _, stopped = _mode_bits(st["mode"])
    req = ca.logic_not(reset < 0.5)
    rest = ca.logic_and(stopped, ca.sum1(_b(ca.fabs(st["dq"]) <= P["v_rest"])) > n - 0.5)
    do = ca.logic_and(req, rest)
    for key, val in {
        "bad_w": 0.0,
        "stale": 0.0,
        "bad_q": 0.0,
        "last_id": NO_SAMPLE,
        "mode": float(Mode.RUN),
        "reason": 0.0,
        "stop_count": 0.0,
    }.items():
        out[key] = ca.if_else(do, val, st[key])
    out["w"] = ca.if_else(do, ca.SX.zeros(WRENCH), st["w"])
    flags.set(EventKind.RESET, do)
    flags.set(EventKind.RESET_IGNORED, ca.logic_and(req, ca.logic_not(rest)), st["mode"] + 1)
    # the wrench
    mag = ca.fabs(wrench)
    n_bad = WRENCH - ca.sum1(_b(mag <= DBL_MAX))
    n_out = WRENCH - ca.sum1(_b(mag <= P["range"]))
    valid = n_out < 0.5
    new = ca.logic_and(ca.fabs(sample_id) <= MAX_SAMPLE_ID, ca.fabs(sample_id - out["last_id"]) > 0)
    good = ca.logic_and(new, valid)
    w_c = _clip(wrench, -P["F"], P["F"])  # exactly w when within ±F
    step = w_c - out["w"]
    slewed = ca.if_else(ca.fabs(step) <= P["dF"], w_c, out["w"] + _clip(step, -P["dF"], P["dF"]))
    w_g = ca.if_else(good, slewed, out["w"])
    out["w"] = w_g
    out["last_id"] = ca.if_else(new, sample_id, out["last_id"])
    out["stale"] = ca.if_else(new, 0.0, _min(out["stale"] + 1.0, 1e15))
    out["bad_w"] = ca.if_else(
        new, ca.if_else(valid, 0.0, _min(out["bad_w"] + 1.0, 1e15)), out["bad_w"]
    )
    # the joint readings
    n_ok = (
        ca.sum1(_b(q_m >= P["q_lo"]))
        + ca.sum1(_b(q_m <= P["q_hi"]))
        + ca.sum1(_b(ca.fabs(dq_m) <= P["dq_max"]))
    )
    ok_q = n_ok > 3 * n - 0.5
    out["q"] = ca.if_else(ok_q, q_m, st["q"])
    out["dq"] = ca.if_else(ok_q, dq_m, st["dq"])
    out["bad_q"] = ca.if_else(ok_q, 0.0, _min(out["bad_q"] + 1.0, 1e15))
    bits = guard_stop_bits(P, out, stop)
    guard_events(flags, P, out, mag, step, new, good, n_bad, n_out, ok_q)
    out = supervise(out, bits, flags)
    return out, w_g, out["q"], out["dq"]


def torque_limit(P, st, tau_p, bias, flags: Flags):
    """Controller-fault check, braking and hold laws, rate and torque limits (module doc).

    Args:
        P: The parameters by name.
        st: The state by name.
        tau_p: The controller's proposed torque.
        bias: The model's b(q, q̇) [N·m].
        flags: The cycle's events.

    Returns:
        (state, the torque to send, the torque wanted before the rate and torque limits,
        whether the proposal was used).
    """
    ok_b = ca.dot(bias, bias) <= BIG * BIG
    ok = ca.logic_and(ca.dot(tau_p, tau_p) <= BIG * BIG, ok_b)
    st = supervise(st, float(StopReason.CONTROLLER) * _b(ca.logic_not(ok)), flags)
    flags.set(EventKind.CONTROLLER_FAULT, ca.logic_not(ok))
    run, stopping, stopped = _mode_bits(st["mode"])
    q, dq, prev = st["q"], st["dq"], st["tau"]
    bias_ok = ca.if_else(ok_b, bias, prev)  # a non-finite model: hold the last torque
    brake = bias_ok - P["D"] * dq
    hold = brake + P["K"] * (st["q_stop"] - q)
    desired = ca.if_else(run, tau_p, ca.if_else(stopped, hold, brake))
    desired = ca.if_else(ca.logic_or(ok, ca.logic_not(run)), desired, prev)
    d = desired - prev
    ramp = ca.if_else(ca.fabs(d) <= P["dtau"], desired, prev + _clip(d, -P["dtau"], P["dtau"]))
    tau = _clip(ramp, -P["tau_max"], P["tau_max"])
    out = dict(st)
    out["tau"] = tau
    n = tau.shape[0]
    still = ca.sum1(_b(ca.fabs(dq) <= P["v_rest"])) > n - 0.5
    at_rest = ca.logic_and(stopping, still)
    out["mode"] = ca.if_else(at_rest, float(Mode.STOPPED), st["mode"])
    out["q_stop"] = ca.if_else(at_rest, q, st["q_stop"])
    out["stop_count"] = ca.if_else(stopping, _min(st["stop_count"] + 1.0, 1e15), st["stop_count"])
    use = ca.logic_and(run, ok)
    n_rate = ca.sum1(_b(ca.fabs(d) > P["dtau"]))
    n_tau = ca.sum1(_b(ca.fabs(ramp) > P["tau_max"]))
    flags.set(EventKind.TORQUE_RATE_LIMITED, n_rate > 0.5, ca.sum1(ca.fabs(desired - ramp)))
    flags.set(EventKind.TORQUE_LIMITED, n_tau > 0.5, ca.sum1(ca.fabs(ramp - tau)))
    flags.set(EventKind.BRAKING, ca.logic_not(run), ca.sum1(ca.fabs(dq)))
    flags.set(EventKind.STOPPED, at_rest, out["stop_count"])
    return out, tau, desired, use


class TorqueSafetyFilter(KernelState):
    """The torque safety layer (module docstring) as two compiled kernels.

    Args:
        config: the torque, rate, range and guard limits.
        backend: ``"auto"``, ``"compiled"`` or ``"interpreted"`` (:func:`rehabctl.kernels.build`).
        event_capacity: how many events :attr:`events` keeps (its counts are always exact).
    """

    def __init__(
        self, config: TorqueSafetyConfig, backend: str = "auto", event_capacity: int = 10_000
    ) -> None:
        if not isinstance(config, TorqueSafetyConfig):
            raise ParameterError(f"'config' must be a TorqueSafetyConfig, got {config!r}")
        lay, play = torque_state_layout(config.n), torque_param_layout(config.n)
        self._init_state(config, lay, play, event_capacity)
        self._lib = build(self._specs(), torque_param_vector(config), backend)
        self._k_guard = self._lib["guard"]
        self._k_limit = self._lib["limit"]

    # ------------------------------------------------------------------ graphs
    def _specs(self) -> list[KernelSpec]:
        n, lay, play = self.n, self.state_layout, self.param_layout
        s = ca.SX.sym("state", lay.size)
        p = ca.SX.sym("p", play.size)
        P = play.unpack(p)
        w, sid = ca.SX.sym("wrench", WRENCH), ca.SX.sym("sample_id")
        q_m, dq_m = ca.SX.sym("q_m", n), ca.SX.sym("dq_m", n)
        stop, reset = ca.SX.sym("stop"), ca.SX.sym("reset")
        fl = Flags()
        st, w_g, q_g, dq_g = torque_guard(P, lay.unpack(s), w, sid, q_m, dq_m, stop, reset, fl)
        run, _, _ = _mode_bits(st["mode"])
        f_guard = ca.Function(
            "guard",
            [s, w, sid, q_m, dq_m, stop, reset, p],
            [lay.pack(st), w_g, q_g, dq_g, ca.if_else(run, 1.0, 0.0), fl.vector()],
        )
        tau_p, bias = ca.SX.sym("tau_p", n), ca.SX.sym("bias", n)
        fl2 = Flags()
        st2, tau, desired, use = torque_limit(P, lay.unpack(s), tau_p, bias, fl2)
        f_limit = ca.Function(
            "limit",
            [s, tau_p, bias, p],
            [lay.pack(st2), tau, desired, ca.if_else(use, 1.0, 0.0), fl2.vector()],
        )
        nf = 2 * N_KERNEL_KINDS
        raw = lambda name, size: Port(name, size, finite=False)  # noqa: E731
        return [
            KernelSpec(
                "guard",
                f_guard,
                (
                    Port("state", lay.size),
                    raw("wrench", WRENCH),
                    raw("sample_id", 1),
                    raw("q_m", n),
                    raw("dq_m", n),
                    raw("stop", 1),
                    raw("reset", 1),
                ),
                (
                    Port("state", lay.size),
                    Port("wrench", WRENCH),
                    Port("q", n),
                    Port("dq", n),
                    Port("run", 1),
                    Port("flags", nf),
                ),
                play.size,
                doc="wrench and joint-reading guard, watchdog, stop triggers",
            ),
            KernelSpec(
                "limit",
                f_limit,
                (Port("state", lay.size), raw("tau_p", n), raw("bias", n)),
                (
                    Port("state", lay.size),
                    Port("tau", n),
                    Port("desired", n),
                    Port("used", 1),
                    Port("flags", nf),
                ),
                play.size,
                doc="controller-fault check, braking/hold laws, torque rate and torque limits",
            ),
        ]

    def functions(self) -> tuple[ca.Function, ca.Function]:
        """The symbolic (guard, limit) functions (see :meth:`_specs` for their ports).

        Returns:
            The two CasADi functions.
        """
        return self._k_guard.spec.function, self._k_limit.spec.function

    # ------------------------------------------------------------------ run time
    def reset(self, q0: ArrayLike, tau0: ArrayLike, dq0: ArrayLike | None = None) -> None:
        """Start (RUN) with a reading and the torque being sent.

        The first command moves from τ0 at the rate limit.

        Args:
            q0: The joint reading [rad].
            tau0: The torque being sent [N·m] (e.g. the gravity torque that holds the arm).
            dq0: The joint velocities [rad/s] (default 0).
        """
        n, lay = self.n, self.state_layout
        q = np.asarray(q0, float)
        tau = np.asarray(tau0, float)
        dq = np.zeros(n) if dq0 is None else np.asarray(dq0, float)
        for name, v in (("q0", q), ("tau0", tau), ("dq0", dq)):
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise ParameterError(f"{name!r} must be {n} finite numbers, got {v!r}")
        if np.any(np.abs(tau) > self.config.torque_limit):
            raise ParameterError("'tau0' must lie within the torque limits")
        s = np.zeros(lay.size)
        s[lay.slices["tau"]] = tau
        s[lay.slices["q"]] = q
        s[lay.slices["dq"]] = dq
        s[lay.slices["q_stop"]] = q
        s[lay.slices["last_id"]] = NO_SAMPLE
        self._state[:] = s
        self.events.clear()
        self.cycle = 0
        self._started = True

    def guard(
        self,
        wrench: ArrayLike,
        sample_id: float,
        q: ArrayLike,
        dq: ArrayLike,
        *,
        stop: bool = False,
        reset: bool = False,
    ) -> tuple[NDArray, NDArray, NDArray]:
        """Guard one cycle's readings (NaN/±inf welcome).

        :attr:`running` says afterwards whether to step the controller.

        Args:
            wrench: The F/T reading.
            sample_id: The sensor's sample counter.
            q: The joint reading [rad].
            dq: The joint velocities [rad/s].
            stop: Request a controlled stop.
            reset: Request a restart.

        Returns:
            The guarded (wrench, q, q̇), views overwritten by the next call.
        """
        if not self._started:
            raise ParameterError("call reset(q0, tau0) before the first cycle")
        k = self._k_guard
        status = k.call(self._state, wrench, float(sample_id), q, dq, float(stop), float(reset))
        self._commit(k, status)
        o = k.outputs
        return o["wrench"], o["q"], o["dq"]

    @property
    def running(self) -> bool:
        """Whether the last :meth:`guard` left the filter running (step the controller)."""
        return self.mode == Mode.RUN

    def limit(self, tau_p: ArrayLike, bias: ArrayLike, *, out: NDArray | None = None) -> NDArray:
        """The torque to send for the controller's proposal.

        Args:
            tau_p: The proposal τ_p [N·m] (pass anything, e.g. zeros, when not running).
            bias: The model's b(q, q̇) [N·m].
            out: A float64 array of shape (n,) to write the torque into (then nothing is
                allocated; it may be one of the inputs); by default a new array.

        Returns:
            The torque: ``out`` itself when given, else a new array.
        """
        k = self._k_limit
        status = k.call(self._state, tau_p, bias)
        self._commit(k, status)
        self.cycle += 1
        return self.read_torque(out)

    def _kernel_fault(self, status: int) -> None:
        """A kernel failed (never observed): keep the last torque and stop."""
        self._get("mode")[:] = float(Mode.STOPPING)
        self.events.record(EventKind.KERNEL_FAULT, self.cycle, float(status))

    # ------------------------------------------------------------------ state
    @property
    def torque(self) -> NDArray:
        """The last command [N·m] (a copy; :meth:`read_torque` fills a buffer instead)."""
        return self.read_torque()

    def read_torque(self, out: NDArray | None = None) -> NDArray:
        """The last command [N·m], like :attr:`torque`.

        Args:
            out: A float64 array of shape (n,) to write it into (then nothing is allocated);
                by default a new array.

        Returns:
            ``out`` itself when given, else a new array.
        """
        return copy_into(self._get("tau"), out)

    def export_c(self, directory: str, prefix: str = "torque_safety") -> tuple:
        """Write ``prefix.c``/``prefix.h``: the guard and limit kernels as C99.

        Args:
            directory, prefix: As in :func:`rehabctl.kernels.export_c`.

        Returns:
            The paths of the .c and the .h file.
        """
        return self._export_kernels(
            directory,
            prefix,
            f"rehabctl torque safety layer, n = {self.n} joints. Call PREFIX_guard, then the "
            "controller (when the 'run' output is 1), then PREFIX_limit each cycle.\n",
        )

    def __repr__(self) -> str:
        return f"TorqueSafetyFilter(n={self.n}, mode={self.mode.name}, backend={self.backend!r})"
