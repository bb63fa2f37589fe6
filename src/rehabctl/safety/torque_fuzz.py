"""Fuzzing the torque safety layer (:mod:`rehabctl.safety.torque`) — ``rehabctl soak`` targets.

A run feeds adversarial streams for a number of cycles: wrench readings (NaN, ±inf, ±1e9,
spikes, sign flips, frozen sample ids, just out of range, …, the segments of
:mod:`rehabctl.safety.fuzz`), joint readings off by NaN/±inf/1e9, stop requests, resets, and —
for the standalone filter — a controller that misbehaves (torque steps of any size, spikes,
NaN/±inf proposals, a non-finite model). :func:`check_torque` states the invariants:

* every output finite; |τ_i| ≤ τ_max,i and |τ_i − τ_i⁻| ≤ τ̇_max,i Δt every cycle;
* nothing silent: while running, a command that differs from the proposal is flagged
  (TORQUE_RATE_LIMITED or TORQUE_LIMITED);
* during a stop the proposal is never used; a stop begins exactly in the cycle its cause is
  complete (an independent re-count of the guard's counters, or a non-finite proposal/model);
* every cycle the command steps towards clip(desired, ±τ_max) by at most τ̇_max Δt and takes it
  when it is that close — desired being the proposal while running and, during a stop, the
  braking or hold law (recomputed here from the model input and the guarded readings): so a
  stop reaches the braking law within ``config.stop_cycles`` cycles when the law stays put,
  and follows it exactly while it moves slower than the rate limit; the arm is STOPPED only at
  rest.

:func:`filter_target` runs the filter alone as one rollout in C (10⁶ cycles in seconds); the
Panda with paper 002's controller in MuJoCo is :mod:`rehabctl.sim.cobot_soak`.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..kernels import KernelSpec, Port, build
from .events import N_KERNEL_KINDS, EventKind, Mode
from .filter import _max
from .fuzz import Report, Target, _expected_stop_bits, build_scenario, random_segments
from .torque import WRENCH, TorqueSafetyConfig, TorqueSafetyFilter, torque_state_layout


@dataclass
class TorqueScenario:
    """Per-cycle inputs of one torque run (one row per cycle)."""

    wrench: NDArray  # (steps, 6) readings
    sample_id: NDArray
    q_offset: NDArray  # (steps, n) added to the true joint readings (NaN/inf allowed)
    dq_offset: NDArray
    stop: NDArray
    reset: NDArray
    tau_bad: NDArray  # (steps, n) added to the controller's proposal (standalone filter)
    bias_bad: NDArray  # (steps, n) added to the model's b(q, q̇)

    @property
    def steps(self) -> int:
        return int(self.wrench.shape[0])


def torque_scenario(
    cfg: TorqueSafetyConfig, rng: np.random.Generator, steps: int
) -> TorqueScenario:
    """Random segments (:func:`rehabctl.safety.fuzz.random_segments`) for the wrench and, drawn
    independently, for the readings and the controller.

    Args:
        cfg: The torque layer's configuration (``n``, ``cycle_time``, torque limits, the
            wrench sensor's rated force and range).
        rng: The random generator (segments, their seeds and the torque steps).
        steps: Cycles.

    Returns:
        The per-cycle inputs of the run.
    """
    w_cfg = SimpleNamespace(
        n=WRENCH, max_force=cfg.max_force, sensor_range=cfg.sensor_range, cycle_time=cfg.cycle_time
    )
    sw = build_scenario(w_cfg, random_segments(rng, steps), int(rng.integers(2**31)))
    j_cfg = SimpleNamespace(
        n=cfg.n,
        max_force=cfg.torque_limit,
        sensor_range=cfg.torque_limit,
        cycle_time=cfg.cycle_time,
    )
    sj = build_scenario(j_cfg, random_segments(rng, steps), int(rng.integers(2**31)))
    n = cfg.n
    tau_bad = sj.disturbance[:, n:] * cfg.torque_limit / 10.0  # ±inf, 1e9-scale, spikes, flips
    tau_bad = np.where(np.isnan(sj.disturbance[:, :n]), np.nan, tau_bad)
    steps_at = rng.uniform(size=steps) < 0.002  # occasional torque steps of any size
    tau_bad[steps_at] += rng.uniform(-3, 3, (int(steps_at.sum()), n)) * cfg.torque_limit
    bias_bad = np.where(rng.uniform(size=(steps, n)) < 1e-4, np.nan, 0.0)
    return TorqueScenario(
        sw.wrench,
        sw.sample_id,
        sj.theta_m,
        sj.dtheta_m,
        np.maximum(sw.stop, sj.stop),
        np.maximum(sw.reset, sj.reset),
        tau_bad,
        bias_bad,
    )


def readings_invalid(cfg: TorqueSafetyConfig, q: NDArray, dq: NDArray) -> NDArray:
    """Cycles whose joint reading the guard must reject (an independent statement of its rule).

    Args:
        cfg: The torque layer's configuration (joint range, its tolerance, velocity limits).
        q: Joint readings [rad], one row per cycle.
        dq: Joint velocity readings [rad/s], one row per cycle.

    Returns:
        One bool per cycle: True where the reading is out of range or too fast (or not finite).
    """
    lo, hi = cfg.joint_lower - cfg.range_tolerance, cfg.joint_upper + cfg.range_tolerance
    ok = (q >= lo) & (q <= hi) & (np.abs(dq) <= cfg.velocity_limit)
    return ~ok.all(axis=1)


def check_torque(
    cfg: TorqueSafetyConfig,
    out: dict[str, NDArray],
    state0: NDArray,
    sc: TorqueScenario,
    q_read: NDArray,
    dq_read: NDArray,
) -> Report:
    """The invariants of the module docstring on one run. ``q_read``/``dq_read`` are the
    readings given to the filter; ``out`` also holds the inputs ``tau_p`` and ``bias``.

    Args:
        cfg: The torque layer's configuration.
        out: The run's per-cycle outputs (:func:`split_torque_outputs`) plus the proposal
            ``tau_p`` [N·m] and the model's ``bias`` [N·m].
        state0: The filter's state before the first cycle.
        sc: The run's inputs.
        q_read: Joint readings given to the filter [rad], one row per cycle.
        dq_read: Joint velocity readings given to the filter [rad/s], one row per cycle.

    Returns:
        The violations found, the stops and the longest time to the braking law [cycles].
    """
    act = out["flags"][:, :N_KERNEL_KINDS] != 0
    bad = _first_non_finite(out)
    if bad is not None:
        return Report(sc.steps, [f"non-finite {bad}"], 0, 0, act.sum(axis=0))
    r = _run_arrays(cfg, out, state0, act)
    viol = _limit_violations(cfg, r)
    viol += _proposal_violations(r, out["tau_p"])
    viol += _trigger_violations(cfg, r, state0, sc, readings_invalid(cfg, q_read, dq_read))
    viol += _tracking_violations(cfg, r)
    viol += _law_violations(cfg, r, state0, out["bias"], out["tau_p"])
    stops, worst = _cycles_to_law(r)
    if _stopped_while_moving(cfg, r):
        viol.append("STOPPED while moving")
    return Report(sc.steps, viol, stops, worst, act.sum(axis=0))


def _first_non_finite(out: dict[str, NDArray]) -> str | None:
    """The first of the run's outputs with a non-finite entry, or None."""
    for name in ("tau", "desired", "used", "run", "flags", "trace"):
        if not np.all(np.isfinite(out[name])):
            return name
    return None


def _run_arrays(
    cfg: TorqueSafetyConfig, out: dict[str, NDArray], state0: NDArray, act: NDArray
) -> SimpleNamespace:
    """The per-cycle arrays the invariants are stated on: the command and the one before it,
    the desired torque and its clip to ±τ_max (``target``), the mode before each cycle, the
    proposal used / running flags, the guarded readings and the activity flags ``act``."""
    lay = torque_state_layout(cfg.n)
    tau, tr = out["tau"], out["trace"]
    mode = tr[:, lay.slices["mode"]][:, 0]
    tl = cfg.torque_limit
    return SimpleNamespace(
        lay=lay,
        act=act,
        tau=tau,
        tau_prev=np.vstack([state0[lay.slices["tau"]], tau[:-1]]),
        desired=out["desired"],
        target=np.clip(out["desired"], -tl, tl),
        tol=1e-12 * tl,
        trace=tr,
        mode_before=np.concatenate([[state0[lay.slices["mode"]][0]], mode[:-1]]),
        used=out["used"][:, 0] > 0.5,
        running=out["run"][:, 0] > 0.5,
        q_g=tr[:, lay.slices["q"]],
        dq_g=tr[:, lay.slices["dq"]],
    )


def _limit_violations(cfg: TorqueSafetyConfig, r: SimpleNamespace) -> list[str]:
    """|τ| ≤ τ_max and |τ − τ⁻| ≤ τ̇_max Δt every cycle."""
    viol = []
    tau = r.tau
    if np.any(np.abs(tau) > cfg.torque_limit * (1 + 1e-12)):
        viol.append(f"torque above its limit by {np.max(np.abs(tau) - cfg.torque_limit)}")
    step = np.abs(tau - r.tau_prev)
    if np.any(step > cfg.torque_step * (1 + 1e-9)):
        i = int(np.argmax(np.max(step - cfg.torque_step, axis=1)))
        viol.append(f"torque rate above its limit at cycle {i}")
    return viol


def _proposal_violations(r: SimpleNamespace, tau_p: NDArray) -> list[str]:
    """The proposal used only while running, and never changed without a flag."""
    viol = []
    used, act = r.used, r.act
    if np.any(used & ~r.running):
        viol.append("the proposal was used while not running")
    changed = used & np.any(r.tau != tau_p, axis=1)
    flagged = act[:, [EventKind.TORQUE_RATE_LIMITED, EventKind.TORQUE_LIMITED]].any(axis=1)
    if np.any(changed & ~flagged):
        viol.append(f"{int(np.sum(changed & ~flagged))} cycles changed the proposal silently")
    return viol


def _trigger_violations(
    cfg: TorqueSafetyConfig,
    r: SimpleNamespace,
    state0: NDArray,
    sc: TorqueScenario,
    invalid: NDArray,
) -> list[str]:
    """A stop begins exactly when its cause is complete: the re-counted guard (up to the
    first honoured reset; ``invalid`` the cycles of rejected joint readings) or a controller
    fault."""
    viol = []
    act, lay, steps = r.act, r.lay, sc.steps
    resets = np.flatnonzero(act[:, EventKind.RESET])
    end = int(resets[0]) if len(resets) else steps
    s0 = {n: float(state0[lay.slices[n]][0]) for n in ("last_id", "bad_w", "stale", "bad_q")}
    sub = SimpleNamespace(
        wrench=sc.wrench[:end], sample_id=sc.sample_id[:end], stop=sc.stop[:end], steps=end
    )
    bits = _expected_stop_bits(cfg, sub, invalid[:end], s0)
    got = act[:end, EventKind.STOP_TRIGGERED]
    fault = act[:end, EventKind.CONTROLLER_FAULT]
    want = (r.mode_before[:end] == Mode.RUN) & (bits > 0)
    if np.any(want & ~got):
        viol.append(f"stop not triggered at cycle {int(np.argmax(want & ~got))}")
    if np.any(got & ~want & ~fault):
        viol.append(f"unexpected stop at cycle {int(np.argmax(got & ~want & ~fault))}")
    return viol


def _tracking_violations(cfg: TorqueSafetyConfig, r: SimpleNamespace) -> list[str]:
    """The command steps towards clip(desired) by at most τ̇_max Δt, reaching it when it can."""
    dtau = cfg.torque_step
    expect = r.tau_prev + np.clip(r.target - r.tau_prev, -dtau, dtau)
    if np.any(np.abs(r.tau - expect) > r.tol):
        i = int(np.argmax(np.max(np.abs(r.tau - expect), axis=1)))
        return [f"the command does not track clip(desired) at the rate limit (cycle {i})"]
    return []


def _law_violations(
    cfg: TorqueSafetyConfig, r: SimpleNamespace, state0: NDArray, bias: NDArray, tau_p: NDArray
) -> list[str]:
    """The desired torque is the proposal while running and, during a stop, the braking or
    hold law, recomputed here from the model's ``bias`` and the guarded readings."""
    viol = []
    lay, tr, desired, used = r.lay, r.trace, r.desired, r.used
    stop_before = np.vstack([state0[lay.slices["q_stop"]], tr[:-1, lay.slices["q_stop"]]])
    b_ok = np.sum(bias * bias, axis=1, keepdims=True) <= 1e300
    brake = np.where(b_ok, bias, r.tau_prev) - cfg.stop_damping * r.dq_g
    law = np.where(
        (r.mode_before == Mode.STOPPED)[:, None],
        brake + cfg.hold_stiffness * (stop_before - r.q_g),
        brake,
    )
    braking = ~r.running
    scale = np.abs(law) + np.abs(desired) + 1.0
    if np.any(np.abs(desired - law)[braking] > 1e-12 * scale[braking]):
        viol.append("the stop's desired torque is not the braking/hold law")
    if np.any(desired[used] != tau_p[used]):
        viol.append("while running, the desired torque is not the proposal")
    return viol


def _cycles_to_law(r: SimpleNamespace) -> tuple[int, int]:
    """(stops, the longest time from a stop to the command on clip(desired) [cycles])."""
    trig = np.flatnonzero(r.act[:, EventKind.STOP_TRIGGERED])
    on_law = np.all(np.abs(r.tau - r.target) <= r.tol, axis=1)
    worst = 0
    for t0 in trig:
        after = np.flatnonzero(on_law[t0:])
        worst = max(worst, int(after[0]) + 1 if len(after) else 0)
    return len(trig), worst


def _stopped_while_moving(cfg: TorqueSafetyConfig, r: SimpleNamespace) -> bool:
    """Whether the arm was flagged STOPPED in a cycle it moved faster than the rest velocity."""
    rest = np.flatnonzero(r.act[:, EventKind.STOPPED])
    return bool(len(rest) and np.any(np.abs(r.dq_g[rest]) > cfg.rest_velocity))


class TorqueTarget(Target):
    """A fuzz target of the torque layer: ``runner(sc, rng) -> (out, state0, q_read, dq_read)``."""

    def __init__(self, name: str, cfg: TorqueSafetyConfig, runner):
        self.name = name
        self.config = cfg
        self._runner = runner
        self.special = []

    @property
    def stop_cycles(self) -> None:
        """No fixed bound on the cycles to the braking law: the law moves with the arm (it is
        tracked at the rate limit every cycle, which :func:`check_torque` checks); the
        reported figure is the longest time to reach it."""
        return None

    def trial(self, rng: np.random.Generator, length: int) -> tuple[Report, NDArray]:
        """One fuzzed run of ``length`` cycles.

        Args:
            rng: The random generator (scenario and runner).
            length: Cycles.

        Returns:
            (the report of :func:`check_torque`, the start joint position [rad]).
        """
        sc = torque_scenario(self.config, rng, length)
        out, s0, q_read, dq_read = self._runner(sc, rng)
        rep = check_torque(self.config, out, s0, sc, q_read, dq_read)
        return rep, s0[torque_state_layout(self.config.n).slices["q"]]


class FilterHarness:
    """The torque filter alone around a misbehaving controller, as one rollout in C: per cycle
    guard → (proposal if running, else 0) → limit."""

    def __init__(self, filt: TorqueSafetyFilter) -> None:
        self.filter = filt
        n = filt.n
        lay, play = filt.state_layout, filt.param_layout
        f_guard, f_limit = filt.functions()
        s = ca.SX.sym("state", lay.size)
        nw = WRENCH + 1 + 2 * n + 2 + 2 * n
        w = ca.SX.sym("w", nw)
        p = ca.SX.sym("p", play.size)
        wrench, sid = w[:WRENCH], w[WRENCH]
        o = WRENCH + 1
        q_m, dq_m = w[o : o + n], w[o + n : o + 2 * n]
        stop, reset = w[o + 2 * n], w[o + 2 * n + 1]
        tau_p, bias = w[o + 2 * n + 2 : o + 3 * n + 2], w[o + 3 * n + 2 :]
        s1, _, _, _, run, fl1 = f_guard(s, wrench, sid, q_m, dq_m, stop, reset, p)
        s2, tau, desired, used, fl2 = f_limit(s1, ca.if_else(run > 0.5, tau_p, 0.0), bias, p)
        k = N_KERNEL_KINDS
        flags = ca.vertcat(_max(fl1[:k], fl2[:k]), fl1[k:] + fl2[k:])
        y = ca.vertcat(tau, desired, used, run, flags, s2)
        spec = KernelSpec(
            "harness",
            ca.Function("harness", [s, w, p], [s2, y]),
            (Port("state", lay.size), Port("w", nw, finite=False)),
            (Port("state", lay.size), Port("y", int(y.shape[0]))),
            play.size,
            doc="torque safety filter around a misbehaving controller, for fuzzing",
            rollout=True,
        )
        self._lib = build([spec], filt.params, filt.backend)
        self.kernel = self._lib["harness"]

    def run(self, state0: NDArray, w: NDArray) -> dict[str, NDArray]:
        """Roll the harness out over the rows of ``w``.

        Args:
            state0: The filter's state before the first cycle.
            w: Per-cycle inputs, one row a cycle: wrench (6), sample id, q, q̇, stop, reset,
                the proposal and the model's b(q, q̇) (n each).

        Returns:
            The per-cycle outputs by name (:func:`split_torque_outputs`).
        """
        y, status, _ = self.kernel.rollout(state0, w)
        if status:
            raise RuntimeError(f"torque harness failed with status {status}")
        return split_torque_outputs(y, self.filter.n)


def split_torque_outputs(y: NDArray, n: int) -> dict[str, NDArray]:
    """The harness's output rows by name.

    Args:
        y: The harness's outputs, one row per cycle.
        n: Joints.

    Returns:
        ``tau`` (the command), ``desired``, ``used``, ``run``, ``flags`` (activity flags then
        values) and ``trace`` (the state after the cycle), each one row per cycle (views).
    """
    k = 2 * N_KERNEL_KINDS
    return {
        "tau": y[:, :n],
        "desired": y[:, n : 2 * n],
        "used": y[:, 2 * n : 2 * n + 1],
        "run": y[:, 2 * n + 1 : 2 * n + 2],
        "flags": y[:, 2 * n + 2 : 2 * n + 2 + k],
        "trace": y[:, 2 * n + 2 + k :],
    }


def filter_target(config: TorqueSafetyConfig | None = None) -> TorqueTarget:
    """The filter (the Panda preset on its URDF joint range) around a controller that
    misbehaves in every way, with smooth true joint motion, readings and model corrupted.

    Args:
        config: The torque layer's configuration, or None for :func:`~.presets.panda_torque`.

    Returns:
        The target (named ``"cobot-filter"``).
    """
    from . import presets

    if config is None:
        config = presets.panda_torque()
    filt = TorqueSafetyFilter(config)
    harness = FilterHarness(filt)
    n, dt = config.n, config.cycle_time
    lo, hi = config.joint_lower, config.joint_upper
    mid, amp = 0.5 * (lo + hi), 0.3 * (hi - lo)

    def runner(sc: TorqueScenario, rng: np.random.Generator):
        t = np.arange(sc.steps)[:, None] * dt
        f, ph = rng.uniform(0.1, 1.0, n) * 2 * np.pi, rng.uniform(0, 2 * np.pi, n)
        # true motion within the joint range, at most half the velocity limit, along a warped
        # time φ(t) whose rate φ' ∈ [0, 1] pauses now and then: at rest (q̇ = 0 exactly) a
        # stopped arm becomes STOPPED and a reset restarts it, so the running mode is fuzzed
        # after a stop too (with an arm that never rests, the first stop lasts the whole run)
        phi = _paused_time(rng, sc.steps, dt)[:, None]
        rate = np.gradient(phi[:, 0], dt)[:, None]
        a = np.minimum(amp * rng.uniform(0.1, 1.0, n), 0.5 * config.velocity_limit / f)
        q = mid + a * np.sin(f * phi + ph)
        dq = a * f * np.cos(f * phi + ph) * rate
        q_read, dq_read = q + sc.q_offset, dq + sc.dq_offset
        tau_p = 0.8 * config.torque_limit * np.sin(2 * f * t + ph) + sc.tau_bad
        bias = 0.5 * config.torque_limit * np.cos(f * t) + sc.bias_bad
        tau0 = np.clip(tau_p[0], -config.torque_limit, config.torque_limit)
        filt.reset(q[0], np.where(np.isfinite(tau0), tau0, 0.0), dq[0])
        s0 = filt.state
        w = np.hstack(
            [
                sc.wrench,
                sc.sample_id[:, None],
                q_read,
                dq_read,
                sc.stop[:, None],
                sc.reset[:, None],
                tau_p,
                bias,
            ]
        )
        out = harness.run(s0, w)
        out["tau_p"], out["bias"] = tau_p, bias
        return out, s0, q_read, dq_read

    return TorqueTarget("cobot-filter", config, runner)


def _paused_time(rng: np.random.Generator, steps: int, dt: float) -> NDArray:
    """A warped time φ (s) of ``steps`` cycles: φ' = 1 while moving, 0 during pauses of
    0.2–1 s (every 0.5–3 s), with linear 50 ms ramps between (so q̇ stays continuous and below
    the unwarped motion's)."""
    rate = np.ones(steps)
    k = int(rng.uniform(0.5, 3.0) / dt)
    while k < steps:
        pause = int(rng.uniform(0.2, 1.0) / dt)
        rate[k : k + pause] = 0.0
        k += pause + int(rng.uniform(0.5, 3.0) / dt)
    ramp = max(1, int(0.05 / dt))
    rate = np.convolve(rate, np.full(ramp, 1.0 / ramp), mode="same")
    return np.concatenate([[0.0], np.cumsum(rate[:-1]) * dt])
