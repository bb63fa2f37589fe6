"""The study's measures, per trial, from a :class:`rehabctl.sim.safe_loop.LoopTrace`.

* deviation from the set (RMS and max, metres; for the relative pose the position part, the
  orientation part apart);
* operator effort: the operator's force across and along the set at the closest point;
* force continuity: the per-tick change of the controller's force F_c = u − τ, as a rate
  (N/s), overall and in the ticks where a method crosses a boundary of its force profile
  (the tunnel's wall, the band's saturation) or its closest point jumps branch;
* failures: branch jumps of a path parameter (|Δs| > 2 cm in one tick), saturated ticks,
  safety events;
* iterations of the nearest-point search (mean, max);
* for the contact task, stability (:func:`contact_stability`); for the transparency probe,
  the force along the motion (:func:`transparency`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ...safety.events import N_KERNEL_KINDS, EventKind
from ...sim.safe_loop import LoopTrace

JUMP = 0.02  # m: a path parameter moving more than this in one tick jumped (≫ 0.5 m/s · 1 ms)
LIMITER_KINDS = (
    EventKind.VELOCITY_LIMITED,
    EventKind.ACCELERATION_LIMITED,
    EventKind.JERK_LIMITED,
    EventKind.POSITION_LIMITED,
)


def path_parameter(method: str, tr: LoopTrace) -> NDArray | None:
    """The method's position along the path per tick (closest point or proxy), if it has one.

    Args:
        method: The method's name.
        tr: The trial's trace.

    Returns:
        s per tick [m] (``sigma_1`` of a 1-D nearest-point search, ``s`` of the tunnel or the
        proxy), or None for the other methods.
    """
    if method == "nearest-point" and "sigma_1" in tr.info and "sigma_2" not in tr.info:
        return tr.info["sigma_1"]
    if method == "tunnel":
        return tr.info["s"]
    if method == "proxy":
        return tr.info["s"]
    return None


def wrapped_diff(s: NDArray, length: float | None) -> NDArray:
    """Per-tick change of a path parameter, wrapped into [−L/2, L/2) on a closed path.

    Args:
        s: Path parameter per tick [m], shape (T,).
        length: L, the closed path's length [m]; None (or 0) for an open path (no wrapping).

    Returns:
        Δs [m], shape (T − 1,).
    """
    d = np.diff(s)
    if length:
        d = (d + 0.5 * length) % length - 0.5 * length
    return d


#: Diagnostics whose change marks a change of a force law's regime: the tunnel's wall, the
#: band's saturation and breach, masked rows of h (eq. 26–27), the force bound.
REGIME_FLAGS = ("outside", "barrier_saturated", "breached", "masked_rows", "saturated")


def boundary_ticks(method: str, tr: LoopTrace) -> NDArray:
    """Ticks (indices into np.diff) where the force profile changes regime at a boundary of
    its own (the tunnel's wall, the band's saturation or breach).

    Args:
        method: The method's name (only ``tunnel`` and ``proxy`` have such boundaries).
        tr: The trial's trace.

    Returns:
        A boolean mask, shape (T − 1,).
    """
    keys = {"tunnel": ("outside",), "proxy": ("barrier_saturated", "breached")}.get(method, ())
    mask = np.zeros(len(tr.t) - 1, dtype=bool)
    for k in keys:
        mask |= np.diff(tr.info[k]) != 0
    return mask


def regime_changes(tr: LoopTrace) -> int:
    """How often the force law switched regime (any of :data:`REGIME_FLAGS` changed).

    Args:
        tr: The trial's trace.

    Returns:
        The number of ticks at which some logged flag changed.
    """
    mask = np.zeros(len(tr.t) - 1, dtype=bool)
    for k in REGIME_FLAGS:
        if k in tr.info:
            mask |= np.diff(tr.info[k] > 0.5) != 0
    return int(np.sum(mask))


def regime_changes_by_flag(tr: LoopTrace) -> dict[str, int]:
    """How often each of :data:`REGIME_FLAGS` the trial logs changed (the reason behind
    :func:`regime_changes`).

    Args:
        tr: The trial's trace.

    Returns:
        ``regime_changes_<flag>`` → count, for the flags in ``tr.info``.
    """
    return {
        f"regime_changes_{k}": int(np.sum(np.diff(tr.info[k] > 0.5) != 0))
        for k in REGIME_FLAGS
        if k in tr.info
    }


def away_from_bounds(tr: LoopTrace, recovery: float = 1.0) -> NDArray:
    """Ticks not at a virtual bound and at least ``recovery`` s after the last contact with
    one (paper 000 Fig. 8: deviations at a joint limit are the hardware's, not the law's).

    Args:
        tr: The trial's trace.
        recovery: Time after leaving a bound that still counts as at it [s].

    Returns:
        A boolean mask per tick, shape (T,) (all True if the trace never touched a bound).
    """
    at = tr.info.get("at_bound", np.zeros(len(tr.t))) > 0.5
    if not at.any():
        return np.ones(len(tr.t), dtype=bool)
    dt = float(tr.t[1] - tr.t[0])
    last = np.maximum.accumulate(np.where(at, np.arange(len(at)), -(10**9)))
    return (np.arange(len(at)) - last) * dt > recovery


def common(method: str, tr: LoopTrace, task, dt: float, path_length: float | None) -> dict:
    """The measures of every trial (module doc): deviation, effort, force continuity, failures,
    search iterations, from ``task.settle`` on.

    Args:
        method: The method's name.
        tr: The trial's trace.
        task: The :class:`~rehabctl.experiments.comparison.tasks.Task` it ran.
        dt: Control period [s].
        path_length: The closed path's length [m], to unwrap the path parameter; None for an
            open path or none.

    Returns:
        Metric name → value (names carry their units: ``_m``, ``_N``, ``_N_per_s``, ``_rad``).
    """
    late = tr.t >= task.settle
    x = tr.theta[late]
    dev = task.geometry.deviation(x)
    free = away_from_bounds(tr)[late]
    across, along = task.geometry.decompose(x, tr.tau_operator[late])
    force = tr.force
    dF = np.linalg.norm(np.diff(force, axis=0), axis=1) / dt
    late_d = late[1:]
    rate = dF[late_d]
    out = {
        "deviation_rms_m": float(np.sqrt(np.mean(dev**2))),
        "deviation_max_m": float(np.max(dev)),
        "deviation_free_max_m": float(np.max(dev[free])) if free.any() else math.nan,
        "bound_ticks": int(np.sum(tr.info.get("at_bound", np.zeros(1)) > 0.5)),
        "regime_changes": regime_changes(tr),
        **regime_changes_by_flag(tr),
        "effort_transversal_N": float(np.mean(across)),
        "effort_transversal_peak_N": float(np.max(across)),
        "effort_tangential_N": float(np.mean(along)),
        "correction_mean_N": float(np.mean(np.linalg.norm(force[late], axis=1))),
        "force_rate_max_N_per_s": float(np.max(rate)),
        "force_rate_p99_N_per_s": float(np.percentile(rate, 99)),
        "saturated_ticks": int(np.sum(tr.info.get("saturated", np.zeros(1)) > 0.5)),
        "safety_events": int(tr.events["events"]) if tr.events else 0,
        "safety_kinds": {k: v["events"] for k, v in (tr.events or {}).get("by_kind", {}).items()},
    }
    if hasattr(task.geometry, "rotation"):
        rot = task.geometry.rotation(x)
        out["rotation_rms_rad"] = float(np.sqrt(np.mean(rot**2)))
        out["rotation_max_rad"] = float(np.max(rot))
    if "iterations" in tr.info:
        it = tr.info["iterations"]
        out["iterations_mean"] = float(np.mean(it))
        out["iterations_max"] = int(np.max(it))
        out["iterations_at_cap_ticks"] = int(np.sum(it >= np.max(it)))
    if "masked_rows" in tr.info:
        out["masked_row_ticks"] = int(np.sum(tr.info["masked_rows"] > 0))
    s = path_parameter(method, tr)
    if s is not None:
        ds = wrapped_diff(s, path_length)
        jumps = np.abs(ds) > JUMP
        out["branch_jumps"] = int(np.sum(jumps))
        out["jump_force_step_max_N"] = float(np.max(dF[jumps]) * dt) if jumps.any() else 0.0
    cross = boundary_ticks(method, tr)
    out["boundary_crossings"] = int(np.sum(cross & late_d))
    out["boundary_force_step_max_N"] = (
        float(np.max(dF[cross & late_d]) * dt) if np.any(cross & late_d) else 0.0
    )
    elsewhere = ~cross & late_d
    out["force_step_max_elsewhere_N"] = (
        float(np.max(dF[elsewhere]) * dt) if elsewhere.any() else 0.0
    )
    out["force_step_median_N"] = float(np.median(dF[late_d]) * dt)
    return out


def contact_stability(tr: LoopTrace, task, mass: float, growth_threshold: float) -> dict:
    """Stability in stiff contact, from the transversal motion after the push has built up.

    * growth: slope of log E_⊥ over 100 ms bins, E_⊥ = ½ m ‖v_⊥‖² the transversal kinetic
      energy (a stable contact decays or stays at the noise level; an unstable one grows
      exponentially until the safety limiter bounds it);
    * limit cycle: the safety limiter still intervenes in the last second (the limits lie
      above the task's envelope: a stable contact reaches them at most in a transient, such as
      the impact on the tunnel's wall; an oscillation that grew to the limits keeps hitting
      them);
    * unstable ⇔ growth > ``growth_threshold`` or a limit cycle. A real instability at 1 kHz
      grows by orders of magnitude per second (the sampled penalty at 1e6 N/m: spectral radius
      1.018 per tick, e^35 per second in energy), while the noise-driven fluctuation of a
      stable contact gives fitted rates of order ±1/s, hence the threshold of 10/s.

    Args:
        tr: The trial's trace.
        task: The contact task (its geometry gives v_⊥ and the penetration).
        mass: m of E_⊥ [kg].
        growth_threshold: The growth rate above which the contact is unstable [1/s].

    Returns:
        Metric name → value: ``energy_growth_per_s``, limiter ticks (all and last second),
        transversal speed [m/s] and energy [J] in the last second, penetration mean and max
        [m], and ``unstable``.
    """
    late = tr.t >= task.settle
    vn = task.geometry.normal_velocity(tr.dtheta)
    energy = 0.5 * mass * np.sum(vn**2, axis=1)
    e = energy[late]
    dt = float(tr.t[1] - tr.t[0])
    per = max(1, round(0.1 / dt))
    nb = len(e) // per
    bins = e[: nb * per].reshape(nb, per).mean(axis=1)
    tb = (np.arange(nb) + 0.5) * per * dt
    growth = float(np.polyfit(tb, np.log(bins + 1e-15), 1)[0]) if nb >= 3 else math.nan
    last = tr.t >= tr.t[-1] - 1.0
    limited = limited_last = 0
    if tr.flags is not None:
        act = tr.flags[:, :N_KERNEL_KINDS][:, [int(k) for k in LIMITER_KINDS]]
        hit = np.max(act, axis=1) > 0.5
        limited = int(np.sum(hit[late]))
        limited_last = int(np.sum(hit[last]))
    dev = task.geometry.deviation(tr.theta[late])
    return {
        "energy_growth_per_s": growth,
        "limiter_ticks": limited,
        "limiter_ticks_last_s": limited_last,
        "transversal_speed_rms_last_s_m_per_s": float(
            np.sqrt(np.mean(np.sum(vn[last] ** 2, axis=1)))
        ),
        "transversal_energy_last_s_J": float(np.mean(energy[last])),
        "penetration_mean_m": float(np.mean(dev)),
        "penetration_max_m": float(np.max(dev)),
        "unstable": bool(growth > growth_threshold or limited_last > 0),
    }


def transparency(tr: LoopTrace, task) -> dict:
    """The operator's force along the direction of motion (what moving along the set costs)
    and across it, and the speed reached, in the steady state (t ≥ settle).

    Args:
        tr: The trial's trace.
        task: The transparency task.

    Returns:
        Metric name → value: ``tangential_resistance_N``, ``transversal_support_N``,
        ``speed_mean_m_per_s``, ``deviation_rms_m``.
    """
    late = tr.t >= task.settle
    v = tr.dtheta[late]
    speed = np.linalg.norm(v, axis=1)
    vhat = v / np.maximum(speed[:, None], 1e-9)
    f = tr.tau_operator[late]
    along = np.sum(f * vhat, axis=1)
    across = np.linalg.norm(f - along[:, None] * vhat, axis=1)
    return {
        "tangential_resistance_N": float(np.mean(along)),
        "transversal_support_N": float(np.mean(across)),
        "speed_mean_m_per_s": float(np.mean(speed)),
        "deviation_rms_m": float(np.sqrt(np.mean(task.geometry.deviation(tr.theta[late]) ** 2))),
    }


def penalty_zoh_threshold(
    mass: float, damping: float, wall_damping: float, hand, dt: float, growth: float = 0.0
):
    """The smallest wall stiffness K at which the sampled (force held over the tick) penalty
    spring on a 1-D mass–damper coupled to the operator's impedance (K_h, B_h) is unstable.

    Unstable: the spectral radius ρ of the exact one-tick map exceeds 1 — or, with ``growth``
    > 0, its energy grows faster than that, 2 ln ρ / Δt > ``growth`` (what the contact
    experiment can detect). Bisection on K (an independent, linear prediction of the zoh
    penalty row).

    Args:
        mass: The virtual mass [kg].
        damping: The virtual damping [N·s/m].
        wall_damping: The penalty's damping [N·s/m].
        hand: (K_h [N/m], B_h [N·s/m]) of the operator.
        dt: The tick Δt [s].
        growth: The energy growth rate to exceed [1/s]; 0 for plain instability.

    Returns:
        K [N/m] (searched in [1, 1e9]), or inf when even 1e9 N/m is stable.
    """
    kh, bh = hand
    a = damping / mass
    E = math.exp(-a * dt)
    phi = (1.0 - E) / a

    def radius(K: float) -> float:
        F = np.array([-(K + kh), -(wall_damping + bh)])
        A = np.array([[1.0, phi], [0.0, E]]) + np.outer(
            [(dt - phi) / damping, (1 - E) / damping], F
        )
        return float(np.max(np.abs(np.linalg.eigvals(A))))

    limit = math.exp(0.5 * growth * dt)
    lo, hi = 1.0, 1e9
    if radius(hi) <= limit:
        return math.inf
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if radius(mid) <= limit else (lo, mid)
    return hi
