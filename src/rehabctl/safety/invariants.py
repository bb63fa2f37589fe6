"""The invariants every fuzzed rollout of the safety layer must keep (the fuzzer's module doc):
finite output, the position, velocity, acceleration and jerk bounds, the force bounds, no
change of the proposal without an event, and stops that begin when their cause is complete
and reach rest in time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .config import MAX_SAMPLE_ID, SafetyConfig
from .events import N_KERNEL_KINDS, EventKind, Mode, StopReason
from .filter import state_layout
from .scenarios import (
    Scenario,
)


def _bad_offset(x: NDArray) -> NDArray:
    """Entries of a reading offset that are adversarial (NaN, ±inf or beyond 1e6)."""
    return ~np.isfinite(x) | (np.abs(x) > 1e6)


def readings_bad(sc: Scenario) -> NDArray:
    """Cycles whose reading offset is adversarial (NaN, ±inf or beyond 1e6).

    Args:
        sc: The scenario.

    Returns:
        A boolean per cycle.
    """
    return (_bad_offset(sc.theta_m) | _bad_offset(sc.dtheta_m)).any(axis=1)


# ----------------------------------------------------------------------------- invariants
@dataclass
class Report:
    """Result of :func:`check` on one run."""

    steps: int
    violations: list[str]
    stops: int
    max_stop_cycles: int
    flag_cycles: NDArray  # cycles each kernel kind was active

    @property
    def ok(self) -> bool:
        return not self.violations


def _expected_stop_bits(
    cfg: SafetyConfig, sc: Scenario, th_bad: NDArray, state0: dict[str, float]
) -> NDArray:
    """Independent re-count of the guard's counters: the stop bits each cycle would raise."""
    n_steps = sc.steps
    bits = np.zeros(n_steps, dtype=np.int64)
    last = state0["last_id"]
    bad_w, stale, bad_q = state0["bad_w"], state0["stale"], state0["bad_q"]
    valid = np.all(np.abs(sc.wrench) <= cfg.sensor_range, axis=1)
    ids = sc.sample_id
    for k in range(n_steps):
        sid = ids[k]
        new = bool(abs(sid) <= MAX_SAMPLE_ID and abs(sid - last) > 0)
        if new:
            last = sid
            stale = 0
            bad_w = 0 if valid[k] else bad_w + 1
        else:
            stale += 1
        bad_q = bad_q + 1 if th_bad[k] else 0
        b = 0
        if bad_w > cfg.hold_cycles:
            b |= StopReason.SENSOR
        if stale > cfg.stale_cycles:
            b |= StopReason.STALE
        if bad_q > cfg.hold_cycles:
            b |= StopReason.READING
        if not sc.stop[k] < 0.5:
            b |= StopReason.REQUESTED
        bits[k] = b
    return bits


def check(
    cfg: SafetyConfig,
    out: dict[str, NDArray],
    state0: NDArray,
    sc: Scenario,
    bad_readings: NDArray | None = None,
) -> Report:
    """Every invariant of the module docstring on one rollout.

    Args:
        cfg: The limits.
        out: The rollout's per-cycle outputs.
        state0: The state before the first cycle.
        sc: The scenario.
        bad_readings: Cycles whose reading was adversarial (:func:`readings_bad`).

    Returns:
        The report: steps, stops, the longest stop and every violation found.
    """
    viol: list[str] = []
    k = N_KERNEL_KINDS
    x, v = out["theta"], out["dtheta"]
    flags = out["flags"]
    act = flags[:, :k] != 0
    steps = x.shape[0]
    if int(out["status"]) != 0:
        viol.append(f"kernel status {int(out['status'])}")
        return Report(steps, viol, 0, 0, act.sum(axis=0))
    for name in ("theta", "dtheta", "u", "tau", "theta_p", "dtheta_p", "flags", "trace"):
        if not np.all(np.isfinite(out[name])):
            viol.append(f"non-finite {name}")
    if viol:
        return Report(steps, viol, 0, 0, act.sum(axis=0))
    viol += _check_limits(cfg, out, state0, act)
    mode_before, mode_after, silent_msgs = _check_silent(cfg, out, state0, act)
    viol += silent_msgs
    trig, max_cycles, stop_msgs = _check_stops(cfg, act, v, mode_after)
    viol += stop_msgs
    if bad_readings is not None:
        viol += _check_triggers(cfg, sc, out, state0, bad_readings, mode_before)
    return Report(steps, viol, len(trig), max_cycles, act.sum(axis=0))


def _check_limits(cfg: SafetyConfig, out: dict[str, NDArray], state0: NDArray, act) -> list[str]:
    """The command's bounds: position, |θ̇| ≤ V, |θ̈| ≤ A, |Δθ̈| ≤ J per cycle (to rounding),
    the force bounds, and no position clamp needed."""
    viol: list[str] = []
    lay = state_layout(cfg.n)
    dt = cfg.cycle_time
    x, v = out["theta"], out["dtheta"]
    V, A, J = cfg.velocity_limit, cfg.acceleration_limit, cfg.gains.jerk_step
    tol_a = 1e-9 * A + 4e-16 * V / dt
    if np.any(x < cfg.lower) or np.any(x > cfg.upper):
        viol.append(
            f"position out of bounds by {max(np.max(cfg.lower - x), np.max(x - cfg.upper))}"
        )
    if np.any(np.abs(v) > V * (1 + 1e-12)):
        viol.append(f"velocity above V by {np.max(np.abs(v) - V)}")
    v_prev = np.vstack([state0[lay.slices["v"]], v[:-1]])
    acc = (v - v_prev) / dt
    if np.any(np.abs(acc) > A + tol_a):
        viol.append(f"acceleration above A by {np.max(np.abs(acc) - A)}")
    a_prev = np.vstack([state0[lay.slices["a"]], acc[:-1]])
    jerk = np.abs(acc - a_prev)
    if np.any(jerk > J + 2 * tol_a):
        i = int(np.argmax(np.max(jerk - J, axis=1)))
        viol.append(f"jerk step above J by {np.max(jerk - J)} at cycle {i}")
    if np.any(np.abs(out["u"]) > cfg.command_force_bound * (1 + 1e-9)):
        viol.append("command force above its bound")
    if np.any(np.abs(out["tau"]) > cfg.operator_force_bound * (1 + 1e-9)):
        viol.append("operator force above its bound")
    if np.any(act[:, EventKind.POSITION_CLAMPED]):
        viol.append(f"position clamp needed in {act[:, EventKind.POSITION_CLAMPED].sum()} cycles")
    return viol


def _check_silent(cfg: SafetyConfig, out: dict[str, NDArray], state0: NDArray, act):
    """Nothing silent: a command that differs from the proposal while running is flagged.
    Returns (mode before each cycle, mode after it, violations)."""
    lay = state_layout(cfg.n)
    dt = cfg.cycle_time
    x, v, tr = out["theta"], out["dtheta"], out["trace"]
    V, A = cfg.velocity_limit, cfg.acceleration_limit
    viol: list[str] = []
    mode_before = np.concatenate(
        [[state0[lay.slices["mode"]][0]], tr[:-1, lay.slices["mode"]][:, 0]]
    )
    mode_after = tr[:, lay.slices["mode"]][:, 0]
    running = (mode_before == Mode.RUN) & (mode_after == Mode.RUN)
    changed = (np.abs(v - out["dtheta_p"]) > 1e-9 * A * dt + 4e-16 * V).any(axis=1) | (
        np.abs(x - out["theta_p"]) > 1e-9 * cfg.gains.position_slack + 4e-16 * np.abs(x)
    ).any(axis=1)
    limiter = act[
        :,
        [
            EventKind.VELOCITY_LIMITED,
            EventKind.ACCELERATION_LIMITED,
            EventKind.JERK_LIMITED,
            EventKind.POSITION_LIMITED,
            EventKind.POSITION_CLAMPED,
            EventKind.RESET,
        ],
    ].any(axis=1)
    silent = running & changed & ~limiter
    if np.any(silent):
        viol.append(
            f"{silent.sum()} cycles changed the proposal without an event "
            f"(first {int(np.argmax(silent))})"
        )
    return mode_before, mode_after, viol


def _check_stops(cfg: SafetyConfig, act, v: NDArray, mode_after: NDArray):
    """Stops start in the cycle the cause is complete and reach rest in time, at v = 0.
    Returns (the cycles a stop was triggered in, the longest stop, violations)."""
    viol: list[str] = []
    steps = v.shape[0]
    trig = np.flatnonzero(act[:, EventKind.STOP_TRIGGERED])
    rest = np.flatnonzero(act[:, EventKind.STOPPED])
    max_cycles = 0
    for t0 in trig:
        after = rest[rest >= t0]
        if len(after) == 0:
            if steps - t0 > cfg.stop_cycles:
                viol.append(f"stop from cycle {t0} not at rest after {steps - t0} cycles")
            continue
        took = int(after[0] - t0 + 1)
        max_cycles = max(max_cycles, took)
        if took > cfg.stop_cycles:
            viol.append(f"stop from cycle {t0} took {took} > {cfg.stop_cycles} cycles")
        if np.any(v[after[0]] != 0.0):
            viol.append(f"STOPPED at cycle {after[0]} with v != 0")
    stopped = mode_after == Mode.STOPPED
    if np.any(v[stopped] != 0.0):
        viol.append("velocity not zero while STOPPED")
    return trig, max_cycles, viol


def _check_triggers(cfg, sc, out, state0, bad_readings, mode_before) -> list[str]:
    """A stop begins exactly when the re-counted guard says so (while running, no reset)."""
    lay = state_layout(cfg.n)
    k = N_KERNEL_KINDS
    act = out["flags"][:, :k] != 0
    s0 = {
        name: float(state0[lay.slices[name]][0]) for name in ("last_id", "bad_w", "stale", "bad_q")
    }
    # a reset resets the counters: only check up to the first honoured reset
    resets = np.flatnonzero(act[:, EventKind.RESET])
    end = int(resets[0]) if len(resets) else sc.steps
    sub = Scenario(
        sc.wrench[:end],
        sc.sample_id[:end],
        sc.theta_m[:end],
        sc.dtheta_m[:end],
        sc.gamma[:end],
        sc.stop[:end],
        sc.reset[:end],
        sc.disturbance[:end],
    )
    bits = _expected_stop_bits(cfg, sub, bad_readings[:end], s0)
    running = mode_before[:end] == Mode.RUN
    want = running & (bits > 0)
    got = act[:end, EventKind.STOP_TRIGGERED]
    fault = act[:end, EventKind.CONTROLLER_FAULT]
    viol = []
    missed = want & ~got
    if np.any(missed):
        viol.append(
            f"stop not triggered at cycle {int(np.argmax(missed))} (bits "
            f"{int(bits[np.argmax(missed)])})"
        )
    extra = got & ~want & ~fault
    if np.any(extra):
        viol.append(f"unexpected stop at cycle {int(np.argmax(extra))}")
    vals = out["flags"][:end, k + EventKind.STOP_TRIGGERED]
    both = got & want & ~fault
    if np.any(vals[both].astype(np.int64) != bits[both]):
        viol.append("stop reason bits differ from the re-count")
    return viol
