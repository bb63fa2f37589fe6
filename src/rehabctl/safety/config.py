"""The safety filter's validated configuration and the limiter gains derived from it.

Every limit is per coordinate of the controller (n of them), in the controller's units: for a
task-space point mass m, m/s, m/s², m/s³ and N; for joint space rad, rad/s, rad/s², rad/s³ and
N·m. A scalar is broadcast to all n coordinates. Bad values raise
:class:`~rehabctl.errors.ParameterError` naming the field and the expected range.

The derived gains (:class:`LimiterGains`) make the output limiter's guarantees hold every cycle;
the derivation is in :mod:`rehabctl.safety.filter`. In short, with cycle time Δt, velocity limit
V, acceleration limit A and jerk limit j (J = min(jΔt, A) is the largest change of acceleration
per cycle):

* velocity envelope gain  k = min(j/A, 1/Δt)  (a ≤ k(V − v): kA ≤ j keeps jerk ≤ j, kΔt ≤ 1
  keeps |v| ≤ V — the scheme of libfranka's ``limitRate``);
* position cascade rate  r = 0.9·min(A/V', r_j, k, 0.5/Δt)  with V' = V + AΔt/2 and r_j the
  positive root of V'r² + 2Ar = j  (a ≤ (r²d − 2rv)/(1 + rΔt) towards a bound at distance d);
* braking rate of a controlled stop  k_b = min(j/(2A), 2r/(1 + rΔt), k, 0.5/Δt)  (or the
  configured ``stop_rate`` if smaller): the braking curve is a = clip(−k_b v, ±A);
* margin  ε = 2AΔt/r  kept from each position bound (it absorbs the O(Δt²) difference between
  the controller's RK4 position and the limiter's velocity integration).

A controlled stop reaches rest (v = 0 exactly) within :attr:`LimiterGains.stop_cycles` cycles:
at most ⌈2A/(J − k_bAΔt)⌉ cycles to reach the braking curve a = clip(−k_b v, ±A) (the curve
moves by at most k_bAΔt ≤ J/2 per cycle while a closes in by J), then ⌈(V − A/k_b)/(AΔt)⌉
cycles at full deceleration, then the exponential |v| ← (1 − k_bΔt)|v| from ≤ min(V, A/k_b)
down to JΔt, then one cycle to snap v to 0 and one to bring a to 0 (both jerk-feasible because
|v| ≤ JΔt), plus one cycle of slack. The braking rate k_b is capped by the position cascade
(2r/(1 + rΔt)): next to a bound, braking harder than that could not be told apart from
pushing towards the bound by the linear caps; away from the bounds it is the jerk limit
(j/2A) that caps it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import scalar
from ..errors import ParameterError

#: Largest sample id that is still an exact integer in float64 (2⁵³).
MAX_SAMPLE_ID = 9007199254740992.0


def _vec(
    name: str,
    value: Any,
    n: int,
    *,
    low: float = 0.0,
    low_open: bool = True,
    allow_inf: bool = False,
) -> NDArray:
    """``value`` (scalar or length-n) as a float64 (n,) array with every entry in range."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name!r} must be a number or {n} numbers, got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ParameterError(f"{name!r} must be a scalar or have length n = {n}, got {arr.shape}")
    bad = np.isnan(arr) | np.isneginf(arr) | (np.isposinf(arr) & (not allow_inf))
    bad |= arr <= low if low_open else arr < low
    if np.any(bad):
        what = "finite" if not allow_inf else "a number (inf allowed)"
        if math.isfinite(low):
            what += f" and {'>' if low_open else '>='} {low}"
        raise ParameterError(f"{name!r} must be {what} element-wise, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _loop_fields(cfg: Any) -> tuple[int, float]:
    """Validate and normalise the fields every safety configuration starts with: ``n`` (a
    positive integer) and ``cycle_time`` (Δt in (0, 0.1] s), set on the frozen ``cfg``.

    Args:
        cfg: The configuration being constructed (in its ``__post_init__``).

    Returns:
        (n, Δt).
    """
    n = cfg.n
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ParameterError(f"'n' must be a positive integer, got {n!r}")
    object.__setattr__(cfg, "n", int(n))
    dt = scalar("cycle_time", cfg.cycle_time, low=0.0, high=0.1, low_open=True)
    object.__setattr__(cfg, "cycle_time", dt)
    return int(n), dt


def _count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ParameterError(f"{name!r} must be an integer number of cycles >= 0, got {value!r}")
    if value > 10**9:
        raise ParameterError(f"{name!r} must be <= 1e9 cycles, got {value!r}")
    return int(value)


@dataclass(frozen=True, eq=False)
class LimiterGains:
    """Gains of the output limiter, derived from a :class:`SafetyConfig` (module docstring)."""

    jerk_step: NDArray  # J = min(jΔt, A): largest change of acceleration per cycle
    velocity_gain: NDArray  # k
    position_rate: NDArray  # r
    stop_rate: NDArray  # k_b
    margin: NDArray  # ε, kept from each position bound
    position_slack: NDArray  # δ_max = AΔt²/2, bound on the RK4-vs-Euler position difference
    stop_cycles: int  # a controlled stop reaches v = 0 within this many cycles
    max_stop_rate: NDArray  # the fastest k_b the limits allow


@dataclass(frozen=True, eq=False)  # eq=False: array fields make == and hash() ill-defined
class SafetyConfig:
    """Limits and timings of the safety filter (validated on construction).

    Args:
        n: number of coordinates of the controller.
        cycle_time: Δt of the real-time loop [s], in (0, 0.1]. The limits are per cycle, so the
            filter runs at a fixed rate; the kernels take Δt from here, never from a run-time input.
        lower, upper: position (workspace or joint) bounds of the command, finite, lower < upper.
        velocity_limit: V > 0, |θ̇| ≤ V.
        acceleration_limit: A > 0, |θ̈| ≤ A; needs V ≥ AΔt.
        jerk_limit: j > 0 (``inf`` for none), |Δθ̈| ≤ jΔt per cycle.
        sensor_range: > 0, a wrench reading with |w_i| > range_i (or NaN/±inf) is invalid.
        max_force: the rated force/torque F, 0 < F ≤ range: valid readings are clipped to ±F.
        max_force_change: > 0 [force units per cycle], slew limit of the guarded wrench (spike
            rejection: a one-sample spike of any size moves it by at most this much).
        hold_cycles: invalid samples in a row that are bridged by holding the last good value;
            one more triggers a controlled stop.
        stale_cycles: cycles in a row without a new sample id that are tolerated (the last
            value is held); one more triggers a controlled stop.
        max_correction: > 0, bound on ‖u − τ‖ of the controller's correction force.
        soft_start_time: T ≥ 0 [s]; after (re)start an extra damping b(t) = b₀(1 − t/T)² acts.
        soft_start_damping: b₀ ≥ 0 (force per unit velocity) per coordinate.
        stop_rate: k_b of a controlled stop [1/s] (braking curve a = −k_b v); ``None`` for the
            fastest rate the limits allow (:attr:`LimiterGains.max_stop_rate`).
        tank_energy: E₀ ≥ 0 [J] of the energy tank on the correction port; ``None`` disables it.
        tank_max: E_max ≥ E₀ (``inf`` allowed): the tank never holds more.
        tank_refill: η ∈ [0, 1], fraction of the energy the correction dissipates that refills
            the tank (η = 1: the tank holds E₀ minus the net energy injected so far).
        tracking_tolerance: > 0, a joint reading θ_m is invalid if |θ_m − θ_cmd| exceeds it;
            default: upper − lower (only non-finite or out-of-workspace readings are rejected).
        velocity_tolerance: > 0, likewise for θ̇_m; default 2V.
    """

    n: int
    cycle_time: float
    lower: ArrayLike
    upper: ArrayLike
    velocity_limit: ArrayLike
    acceleration_limit: ArrayLike
    jerk_limit: ArrayLike
    sensor_range: ArrayLike
    max_force: ArrayLike
    max_force_change: ArrayLike
    hold_cycles: int = 10
    stale_cycles: int = 20
    max_correction: float = 100.0
    soft_start_time: float = 0.5
    soft_start_damping: ArrayLike = 0.0
    stop_rate: float | None = None
    tank_energy: float | None = None
    tank_max: float = math.inf
    tank_refill: float = 1.0
    tracking_tolerance: ArrayLike | None = None
    velocity_tolerance: ArrayLike | None = None
    gains: LimiterGains = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n, dt = _loop_fields(self)
        s = object.__setattr__
        lo = _vec("lower", self.lower, n, low=-math.inf, low_open=False)
        hi = _vec("upper", self.upper, n, low=-math.inf, low_open=False)
        if np.any(lo >= hi):
            raise ParameterError(
                f"'lower' must be < 'upper' element-wise, got {lo.tolist()} and {hi.tolist()}"
            )
        s(self, "lower", lo)
        s(self, "upper", hi)
        V = _vec("velocity_limit", self.velocity_limit, n)
        A = _vec("acceleration_limit", self.acceleration_limit, n)
        j = _vec("jerk_limit", self.jerk_limit, n, allow_inf=True)
        if np.any(V < A * dt):
            raise ParameterError(
                "'velocity_limit' must be >= acceleration_limit * cycle_time element-wise "
                f"(one cycle at full acceleration), got V = {V.tolist()}, A·Δt = {(A * dt).tolist()}"
            )
        for name, arr in (("velocity_limit", V), ("acceleration_limit", A), ("jerk_limit", j)):
            s(self, name, arr)
        rng = _vec("sensor_range", self.sensor_range, n)
        F = _vec("max_force", self.max_force, n)
        if np.any(F > rng):
            raise ParameterError(
                f"'max_force' must be in (0, sensor_range] element-wise, got {F.tolist()} "
                f"with sensor_range {rng.tolist()}"
            )
        s(self, "sensor_range", rng)
        s(self, "max_force", F)
        s(self, "max_force_change", _vec("max_force_change", self.max_force_change, n))
        s(self, "hold_cycles", _count("hold_cycles", self.hold_cycles))
        s(self, "stale_cycles", _count("stale_cycles", self.stale_cycles))
        s(
            self,
            "max_correction",
            scalar("max_correction", self.max_correction, low=0.0, high=1e12, low_open=True),
        )
        s(
            self,
            "soft_start_time",
            scalar("soft_start_time", self.soft_start_time, low=0.0, high=1e6),
        )
        s(
            self,
            "soft_start_damping",
            _vec("soft_start_damping", self.soft_start_damping, n, low_open=False),
        )
        if self.tank_energy is not None:
            e0 = scalar("tank_energy", self.tank_energy, low=0.0, high=1e12)
            s(self, "tank_energy", e0)
            emax = scalar("tank_max", self.tank_max, low=e0, high=math.inf, allow_inf=True)
            s(self, "tank_max", emax)
        s(self, "tank_refill", scalar("tank_refill", self.tank_refill, low=0.0, high=1.0))
        tol_x = hi - lo if self.tracking_tolerance is None else self.tracking_tolerance
        tol_v = 2.0 * V if self.velocity_tolerance is None else self.velocity_tolerance
        s(self, "tracking_tolerance", _vec("tracking_tolerance", tol_x, n))
        s(self, "velocity_tolerance", _vec("velocity_tolerance", tol_v, n))
        gains = self._derive_gains()
        s(self, "gains", gains)
        room = hi - lo
        if np.any(room <= 4.0 * gains.margin):
            raise ParameterError(
                "'upper' - 'lower' must exceed 4x the braking margin 2·A·Δt/r = "
                f"{gains.margin.tolist()} element-wise, got {room.tolist()}"
            )

    def _derive_gains(self) -> LimiterGains:
        dt = self.cycle_time
        V, A = self.velocity_limit, self.acceleration_limit
        J = np.minimum(self.jerk_limit * dt, A)
        j = J / dt
        k = np.minimum(j / A, 1.0 / dt)
        v_eff = V + 0.5 * A * dt
        r_acc = A / v_eff
        r_jerk = (-2.0 * A + np.sqrt(4.0 * A * A + 4.0 * v_eff * j)) / (2.0 * v_eff)
        r = 0.9 * np.minimum.reduce([r_acc, r_jerk, k, np.full_like(V, 0.5 / dt)])
        rho = r * dt
        kb_max = np.minimum.reduce(
            [j / (2.0 * A), 2.0 * r / (1.0 + rho), k, np.full_like(V, 0.5 / dt)]
        )
        if self.stop_rate is None:
            kb = kb_max
        else:
            lim = float(np.min(kb_max))
            rate = scalar("stop_rate", self.stop_rate, low=0.0, high=lim, low_open=True)
            object.__setattr__(self, "stop_rate", rate)
            kb = np.full_like(V, rate)
        # braking: reach the curve a = clip(-k_b v, ±A), decelerate at A down to A/k_b, then
        # the exponential down to the snap speed JΔt
        n_reach = np.ceil(2.0 * A / (J - kb * A * dt))
        v_knee = np.minimum(V, A / kb)
        n_const = np.ceil(np.maximum(V - v_knee, 0.0) / (A * dt))
        v_snap = J * dt
        with np.errstate(divide="ignore", invalid="ignore"):
            n_exp = np.where(
                v_snap < v_knee, np.ceil(np.log(v_snap / v_knee) / np.log1p(-kb * dt)), 0.0
            )
        stop_cycles = int(np.max(n_reach + n_const + n_exp)) + 3
        arrays = {
            "jerk_step": J,
            "velocity_gain": k,
            "position_rate": r,
            "stop_rate": kb,
            "margin": 2.0 * A * dt / r,
            "position_slack": 0.5 * A * dt * dt,
            "max_stop_rate": kb_max,
        }
        for a in arrays.values():
            a.setflags(write=False)
        return LimiterGains(stop_cycles=stop_cycles, **arrays)

    # ------------------------------------------------------------------ derived bounds
    @property
    def tank_enabled(self) -> bool:
        return self.tank_energy is not None

    @property
    def margin_bounds(self) -> tuple[NDArray, NDArray]:
        """(lower + ε, upper − ε): the bounds less the braking margin (where a start is allowed)."""
        m = self.gains.margin
        return self.lower + m, self.upper - m

    @property
    def operator_force_bound(self) -> NDArray:
        """|τ_i| ≤ F_i + b₀_i V_i: the guarded wrench plus the soft-start damping force."""
        return self.max_force + self.soft_start_damping * self.velocity_limit

    @property
    def command_force_bound(self) -> NDArray:
        """|u_i| ≤ F_i + b₀_i V_i + C: the force that drives the virtual dynamics."""
        return self.operator_force_bound + self.max_correction

    @property
    def stop_cycles(self) -> int:
        """A controlled stop reaches rest within this many cycles (see the module docstring)."""
        return self.gains.stop_cycles

    def describe(self) -> dict[str, Any]:
        """Every field and derived gain as plain Python values (for metrics.json / reports).

        Returns:
            The fields by name (arrays as lists; ``gains`` left out) and, under ``"derived"``,
            the derived gains and bounds by name.
        """
        out: dict[str, Any] = {}
        for f in fields(self):
            if f.name == "gains":
                continue
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        g = self.gains
        out["derived"] = {
            "jerk_step_per_cycle": g.jerk_step.tolist(),
            "velocity_gain_per_s": g.velocity_gain.tolist(),
            "position_rate_per_s": g.position_rate.tolist(),
            "stop_rate_per_s": g.stop_rate.tolist(),
            "bound_margin": g.margin.tolist(),
            "stop_cycles": g.stop_cycles,
            "command_force_bound": self.command_force_bound.tolist(),
        }
        return out
