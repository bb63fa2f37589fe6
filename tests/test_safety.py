"""The safety layer: configuration, input guard, limiter, controlled stop, energy tank, events.

Tolerances: limits hold to rounding — 1e-9 relative on A and J plus the rounding of
recomputing θ̈ = Δθ̇/Δt (4e-16·V/Δt); the filtered controller reproduces the controller's own
step to 1e-14 when nothing binds (same integrator, τ + (u − τ) rounding); energies from the
filter's account and from an independent energy balance agree to 2 % (O(Δt) quadrature).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rehabctl as rc
from rehabctl import constraints
from rehabctl.bench.cases import ellipse
from rehabctl.safety import (
    EventKind,
    EventLog,
    Mode,
    SafeController,
    SafetyConfig,
    SafetyFilter,
    StopReason,
    presets,
)
from rehabctl.safety.events import N_KERNEL_KINDS

CFG = presets.ellipse()
DT = CFG.cycle_time
X0 = np.array([0.0, -0.45, 0.0])

_CACHE: dict = {}


def safe_ellipse(**overrides) -> SafeController:
    key = ("ellipse", tuple(sorted(overrides.items())))
    if key not in _CACHE:
        cfg = presets.ellipse(**overrides)
        _CACHE[key] = SafeController(ellipse("interpreted").controller, cfg, backend="auto")
    sc = _CACHE[key]
    sc.reset(X0)
    return sc


def filt(**overrides) -> SafetyFilter:
    f = SafetyFilter(presets.ellipse(**overrides))
    f.reset(X0)
    return f


def md_step(f: SafetyFilter, tau, m=10.0, b=15.0):
    """A plain mass–damper admittance step from the filter's command (explicit Euler)."""
    x, v = f.command
    v1 = v + DT * (np.asarray(tau) - b * v) / m
    return x + DT * v1, v1


# ----------------------------------------------------------------------------- configuration
BAD = [
    ("n", 0, "'n'"),
    ("cycle_time", 0.0, "'cycle_time'"),
    ("cycle_time", math.nan, "'cycle_time'"),
    ("lower", [-1.0, math.nan, 0.0], "'lower'"),
    ("upper", [0.4, -0.05, math.inf], "'upper'"),
    ("upper", [-0.5, -0.05, 0.2], "'lower' must be < 'upper'"),
    ("velocity_limit", -1.0, "'velocity_limit'"),
    ("velocity_limit", 1e-4, "'velocity_limit' must be >= acceleration_limit"),
    ("acceleration_limit", math.inf, "'acceleration_limit'"),
    ("jerk_limit", 0.0, "'jerk_limit'"),
    ("sensor_range", [1.0, 2.0], "'sensor_range' must be a scalar or have length"),
    ("max_force", 600.0, "'max_force' must be in \\(0, sensor_range\\]"),
    ("max_force_change", 0.0, "'max_force_change'"),
    ("hold_cycles", -1, "'hold_cycles'"),
    ("hold_cycles", 2.5, "'hold_cycles'"),
    ("stale_cycles", True, "'stale_cycles'"),
    ("max_correction", math.inf, "'max_correction'"),
    ("soft_start_time", -0.1, "'soft_start_time'"),
    ("soft_start_damping", -1.0, "'soft_start_damping'"),
    ("stop_rate", 1e6, "'stop_rate' must be in"),
    ("tank_energy", -1.0, "'tank_energy'"),
    ("tank_max", 1.0, "'tank_max' must be in \\[2.0"),
    ("tank_refill", 1.5, "'tank_refill'"),
    ("tracking_tolerance", 0.0, "'tracking_tolerance'"),
    ("lower", [-0.4, -0.85, -1e-4], "braking margin"),
]


@pytest.mark.parametrize(("field", "value", "match"), BAD)
def test_bad_configuration_names_the_field(field, value, match):
    kw = {field: value}
    if field == "lower" and match == "braking margin":
        kw["upper"] = [0.4, -0.05, 1e-4]
    with pytest.raises(rc.ParameterError, match=match):
        presets.ellipse(**kw)


def stop_cycles_by_hand(dt, V, A, j, stop_rate=None):
    """The controlled stop's bound from the limits alone (the braking law of
    rehabctl.safety.config), for one coordinate.

    J = min(jΔt, A) is the acceleration change per cycle; the braking curve a = −k_b v with
    k_b = min(j/2A, 2r/(1 + rΔt), k, 0.5/Δt), k = min(j/A, 1/Δt) and the cascade rate
    r = 0.9 min(A/V', r_j, k, 0.5/Δt), V' = V + AΔt/2, r_j the positive root of
    V'r² + 2Ar = j. From |v| ≤ V and any a: ⌈2A/(J − k_b AΔt)⌉ cycles to reach the curve,
    ⌈(V − v_knee)/(AΔt)⌉ at full deceleration down to v_knee = min(V, A/k_b), then
    |v| ← (1 − k_bΔt)|v| down to the snap speed JΔt, ⌈ln(JΔt/v_knee)/ln(1 − k_bΔt)⌉
    cycles, plus 3 (snap v to 0, bring a to 0, one of slack).

    The preset ellipse (Δt = 1 ms, V = 0.5 m/s, A = 5 m/s², j = 500 m/s³): J = 0.5,
    k = 100, V' = 0.5025, r = 0.9·A/V' = 8.955 (r_j = 23.1), k_b = 2r/(1 + rΔt) = 17.75
    (j/2A = 50); reach ⌈10/(0.5 − 0.0888)⌉ = ⌈24.3⌉ = 25, constant
    ⌈(0.5 − 0.2817)/0.005⌉ = ⌈43.7⌉ = 44, exponential ⌈ln(0.0005/0.2817)/ln(0.98225)⌉ =
    ⌈353.6⌉ = 354: 25 + 44 + 354 + 3 = 426.
    """
    J = min(j * dt, A)
    j = J / dt
    k = min(j / A, 1 / dt)
    v_eff = V + A * dt / 2
    r_j = (-2 * A + math.sqrt(4 * A * A + 4 * v_eff * j)) / (2 * v_eff)
    r = 0.9 * min(A / v_eff, r_j, k, 0.5 / dt)
    kb = min(j / (2 * A), 2 * r / (1 + r * dt), k, 0.5 / dt)
    if stop_rate is not None:
        kb = min(kb, stop_rate)
    reach = math.ceil(2 * A / (J - kb * A * dt))
    v_knee = min(V, A / kb)
    const = math.ceil(max(V - v_knee, 0.0) / (A * dt))
    tail = math.ceil(math.log(J * dt / v_knee) / math.log1p(-kb * dt)) if J * dt < v_knee else 0
    return reach + const + tail + 3


def test_config_broadcasts_scalars_and_derives_gains():
    cfg = CFG
    assert cfg.velocity_limit.shape == (3,) and np.all(cfg.velocity_limit == 0.5)
    g = cfg.gains
    J = g.jerk_step
    # the conditions the limiter's guarantees rest on (see rehabctl.safety.config)
    A, V, j = cfg.acceleration_limit, cfg.velocity_limit, J / DT
    assert np.all(g.velocity_gain * A <= j * (1 + 1e-12)) and np.all(g.velocity_gain * DT <= 1)
    r = g.position_rate
    assert np.all(r * (V + 0.5 * A * DT) <= A)
    assert np.all(r**2 * (V + 0.5 * A * DT) + 2 * r * A <= j)
    assert np.all(g.stop_rate <= 2 * r / (1 + r * DT)) and np.all(g.stop_rate * A <= j / 2)
    assert cfg.stop_cycles == stop_cycles_by_hand(DT, 0.5, 5.0, 500.0) == 426
    d = cfg.describe()
    assert d["derived"]["stop_cycles"] == 426 and d["max_force"] == [100.0] * 3
    # a slower configured braking rate k_b = 5/s: v_knee = min(V, A/k_b) = V, so no constant
    # phase; reach ⌈10/(0.5 − 0.025)⌉ = 22, tail ⌈ln(0.0005/0.5)/ln(0.995)⌉ = ⌈1378.1⌉ = 1379
    slow = presets.ellipse(stop_rate=5.0)
    assert slow.stop_cycles == stop_cycles_by_hand(DT, 0.5, 5.0, 500.0, stop_rate=5.0) == 1404
    # no jerk limit: J = A = 5 (k_b stays 17.75): reach ⌈10/(5 − 0.089)⌉ = 3, constant 44,
    # tail down to JΔt = 5 mm/s ⌈ln(0.005/0.2817)/ln(0.98225)⌉ = ⌈225.1⌉ = 226
    free = presets.ellipse(jerk_limit=math.inf)
    assert free.stop_cycles == stop_cycles_by_hand(DT, 0.5, 5.0, math.inf) == 276
    # no jerk limit: J is the acceleration limit itself
    assert np.all(presets.ellipse(jerk_limit=math.inf).gains.jerk_step == 5.0)


# ----------------------------------------------------------------------------- input guard
def test_invalid_samples_are_held_then_stop_after_hold_cycles():
    f = filt(hold_cycles=3)
    for k in range(50):  # settle a good wrench (slew-limited from 0 at 5 N per cycle)
        tau = f.guard([20.0, 0.0, 0.0], k)
        f.limit(*md_step(f, tau))
    held = f._get("w").copy()
    assert held[0] == 20.0
    bad = [[np.nan, 0, 0], [np.inf, 0, 0], [600.0, 0, 0]]  # NaN, inf, beyond the range
    for i, w in enumerate(bad):
        f.guard(w, 100 + i)
        assert np.array_equal(f._get("w"), held) and f.mode == Mode.RUN
        f.limit(*md_step(f, held))
    f.guard([-1e9, 0, 0], 200)  # the 4th invalid sample in a row
    assert f.mode == Mode.STOPPING and f.stop_reason == StopReason.SENSOR
    assert f.events.count(EventKind.STOP_TRIGGERED) == 1
    assert f.events.cycles(EventKind.WRENCH_NONFINITE) == 2
    assert f.events.cycles(EventKind.WRENCH_OUT_OF_RANGE) == 2


def test_a_good_sample_resets_the_hold_counter():
    f = filt(hold_cycles=2)
    for k in range(30):
        bad = k % 3 != 2  # two bad, one good, repeated: never three in a row
        f.guard([np.nan] * 3 if bad else [1.0] * 3, k)
        f.limit(*f.command)
    assert f.mode == Mode.RUN


def test_stale_watchdog_stops_after_stale_cycles():
    f = filt(stale_cycles=5)
    f.guard([1.0, 0, 0], 7.0)
    f.limit(*f.command)
    for _ in range(5):  # the same sample id: stale, the last value is held
        f.guard([90.0, 0, 0], 7.0)
        f.limit(*f.command)
    assert f.mode == Mode.RUN and f._get("w")[0] == 1.0
    f.guard([1.0, 0, 0], 7.0)
    assert f.mode == Mode.STOPPING and f.stop_reason == StopReason.STALE
    # a non-finite id is never a new sample
    g = filt(stale_cycles=0)
    g.guard([1.0, 0, 0], 1.0)
    g.guard([1.0, 0, 0], math.nan)
    assert g.stop_reason == StopReason.STALE


def test_spikes_are_clipped_and_slew_limited():
    f = filt()
    f.guard([0.0, 0, 0], 0)
    w = f._get("w").copy()
    f.guard([450.0, -450.0, 3.0], 1)  # within the sensor range: clipped to ±100, then ±5
    np.testing.assert_array_equal(f._get("w"), w + np.array([5.0, -5.0, 3.0]))
    assert f.events.count(EventKind.WRENCH_CLIPPED) == 1
    assert f.events.count(EventKind.WRENCH_RATE_LIMITED) == 1
    f.guard([0.0, 0.0, 3.0], 2)  # the spike is gone: back at 5 N per cycle
    np.testing.assert_array_equal(f._get("w"), [0.0, 0.0, 3.0])


def test_readings_far_from_the_command_stop_after_hold_cycles():
    f = filt(hold_cycles=2, tracking_tolerance=0.01)
    x, v = f.command
    for k in range(2):
        f.guard([0, 0, 0], k, x + np.array([0.02, 0, 0]), v)
    assert f.mode == Mode.RUN and f.events.cycles(EventKind.READING_REJECTED) == 2
    f.guard([0, 0, 0], 3, [np.nan, 0, 0], v)
    assert f.mode == Mode.STOPPING and f.stop_reason == StopReason.READING


def test_stop_input_nan_requests_a_stop():
    f = filt()
    f.guard([0, 0, 0], 0, stop=math.nan)
    assert f.stop_reason == StopReason.REQUESTED


def test_soft_start_damping_ramps_to_zero():
    f = filt(soft_start_time=0.1, soft_start_damping=100.0)
    f._state = f._state.copy()
    f._state[f.state_layout.slices["v"]] = [0.1, 0.0, 0.0]  # moving at start (for the test)
    ramps = []
    for k in range(120):
        tau = f.guard([0.0, 0, 0], k)
        x, v = f.command
        ramps.append(-tau[0] / (100.0 * v[0]) if v[0] else 0.0)
        f.limit(x + DT * v, v)  # keep moving
    t = np.arange(120) * DT
    expected = np.where(t < 0.1, (1 - t / 0.1) ** 2, 0.0)
    np.testing.assert_allclose(ramps, expected, atol=1e-12)
    assert f.events.cycles(EventKind.SOFT_START) == 100


# ----------------------------------------------------------------------------- limiter & stop
def limited_run(f: SafetyFilter, steps: int, push: float):
    vs, xs = [], []
    for k in range(steps):
        x, v = f.command
        f.guard([push, -push, push], k)
        f.limit(x + DT * (v + 50.0), v + 50.0)  # a controller asking for 50 m/s² more, always
        vs.append(f.command[1])
        xs.append(f.command[0])
    return np.array(xs), np.array(vs)


def assert_within_limits(cfg: SafetyConfig, xs, vs, v0=None, a0=None):
    dt = cfg.cycle_time
    v_prev = np.vstack([np.zeros(cfg.n) if v0 is None else v0, vs[:-1]])
    acc = (vs - v_prev) / dt
    a_prev = np.vstack([np.zeros(cfg.n) if a0 is None else a0, acc[:-1]])
    tol = 1e-9 * cfg.acceleration_limit + 4e-16 * cfg.velocity_limit / dt
    assert np.all(xs >= cfg.lower) and np.all(xs <= cfg.upper)
    assert np.all(np.abs(vs) <= cfg.velocity_limit * (1 + 1e-12))
    assert np.all(np.abs(acc) <= cfg.acceleration_limit + tol)
    assert np.all(np.abs(acc - a_prev) <= cfg.gains.jerk_step + 2 * tol)
    return acc


def test_limits_hold_against_a_runaway_controller_and_bounds_are_approached_smoothly():
    f = filt()
    xs, vs = limited_run(f, 3000, 0.0)
    acc = assert_within_limits(f.config, xs, vs)
    assert np.max(np.abs(vs)) == pytest.approx(0.5, rel=1e-6)  # it does reach V
    assert np.max(np.abs(acc)) == pytest.approx(5.0, rel=1e-6)  # and A
    # it ends at rest against the bounds, inside the margin, without the last-resort clamp
    hi = f.config.upper - f.config.gains.margin
    assert np.all(xs[-1] <= f.config.upper) and np.all(xs[-1] >= hi - 1e-3)
    assert f.events.count(EventKind.POSITION_CLAMPED) == 0
    assert f.events.cycles(EventKind.POSITION_LIMITED) > 0


def test_controlled_stop_from_full_speed_within_the_stated_cycles():
    cfg = CFG
    worst = 0
    for push_back in (False, True):
        f = filt()
        f.reset([-0.3, -0.45, 0.0])
        for k in range(400):  # accelerate to V along +x, accelerating hard at the trigger
            f.guard([0, 0, 0], k)
            x, v = f.command
            f.limit(x + DT * (v + 0.01), v + 0.01 * (1 if k < 399 or not push_back else -1))
        assert f.command[1][0] == pytest.approx(0.5, rel=2e-3)
        v0, a0 = f.command[1], f.acceleration
        f.guard([0, 0, 0], 1000, stop=True)
        n = 0
        xs, vs = [], []
        while f.mode != Mode.STOPPED:
            n += 1
            f.limit(*f.command)
            xs.append(f.command[0])
            vs.append(f.command[1])
            if f.mode != Mode.STOPPED:
                f.guard([0, 0, 0], 1000 + n)
            assert n <= cfg.stop_cycles
        worst = max(worst, n)
        assert np.all(f.command[1] == 0.0)
        assert_within_limits(cfg, np.array(xs), np.array(vs), v0=v0, a0=a0)
    assert worst > 0.8 * cfg.stop_cycles  # the bound is not loose by much
    # frozen until a reset, which is honoured only at rest
    x_stop = f.command[0]
    f.guard([50.0, 0, 0], 5000)
    f.limit(x_stop + 1.0, np.ones(3))
    assert np.array_equal(f.command[0], x_stop) and f.mode == Mode.STOPPED
    f.guard([0, 0, 0], 5001, reset=True)
    assert f.mode == Mode.RUN and f.events.count(EventKind.RESET) == 1


def test_reset_is_ignored_while_moving():
    f = filt()
    for k in range(10):
        f.guard([100.0, 0, 0], k)
        f.limit(*md_step(f, [100.0, 0, 0]))
    f.guard([0, 0, 0], 11, reset=True)
    assert f.events.count(EventKind.RESET_IGNORED) == 1 and f.mode == Mode.RUN


def test_nonfinite_proposal_starts_a_stop():
    f = filt()
    f.guard([0, 0, 0], 0)
    th, _ = f.limit([np.nan, 0, 0], [0, 0, 0])
    assert np.all(np.isfinite(th)) and f.stop_reason == StopReason.CONTROLLER
    assert f.events.count(EventKind.CONTROLLER_FAULT) == 1


# ----------------------------------------------------------------------------- SafeController
@pytest.mark.parametrize("integrator", ["rk4", "midpoint", "zoh"])
def test_safe_controller_reproduces_the_controller_when_nothing_binds(integrator):
    ctrl = rc.VirtualConstraintController(
        rc.MassDamper([10.0] * 3, [15.0] * 3),
        constraints.Ellipse((0.0, -0.45), (0.15, 0.20)),
        (25.0, 10.0),
        0.7,
        integrator=integrator,
    )
    cfg = presets.ellipse(
        velocity_limit=5.0,
        acceleration_limit=1e3,
        jerk_limit=math.inf,
        soft_start_time=0.0,
        tank_energy=None,
        max_force_change=1e3,
        max_correction=1e6,
        sensor_range=1e6,
        max_force=1e5,
    )
    sc = SafeController(ctrl, cfg)
    sc.reset([0.1, -0.3, 0.0])
    th, dth = sc.command
    tau = np.array([3.0, -2.0, 1.0])
    for k in range(300):
        a = sc.step(th, dth, tau, k)
        b = ctrl.step(th, dth, tau, DT)
        np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-14)
        np.testing.assert_allclose(a[1], b[1], rtol=0, atol=1e-14)
        th, dth = a
    assert sc.events.total == 0


def test_safe_controller_survives_garbage_through_the_python_api():
    sc = safe_ellipse()
    inputs = [
        ([np.nan, 1, 2], 1, None, None, {}),
        ([np.inf, -np.inf, 0], 2, [np.nan] * 3, None, {"gamma": math.nan}),
        ([1e300, 0, 0], math.inf, None, [1e9] * 3, {"gamma": -3.0}),
        ((1.0, 2.0, 3.0), 3, None, None, {"stop": math.nan}),
    ]
    for w, sid, th, dth, kw in inputs:
        out = sc.step(th, dth, w, sid, **kw)
        assert all(np.all(np.isfinite(o)) for o in out)
    assert sc.events.count(EventKind.GAMMA_REJECTED) == 1  # two cycles in a row: one episode
    assert sc.mode in (Mode.STOPPING, Mode.STOPPED)  # it was at rest: the stop is immediate
    with pytest.raises(rc.ParameterError, match="'wrench' must have shape"):
        sc.step(None, None, [1.0, 2.0], 9)


def test_safe_controller_at_the_singular_centre_stays_bounded():
    """The ellipse's centre: ∇h₁ = 0 with h₁ = −1 (docs/math.md, “Masked rows”); the controller has no
    max_correction, the filter's bound holds."""
    sc = safe_ellipse()
    cfg = sc.config
    x0 = np.array([1e-3, -0.45 + 1e-3, 0.0])
    sc.reset(x0)
    th, dth = sc.command
    us = []
    for k in range(2000):
        th, dth = sc.step(th, dth, [0.0, 0.0, 0.0], k)
        us.append(sc.last_step_info["u"])
    assert np.all(np.abs(us) <= cfg.command_force_bound)
    assert sc.events.cycles(EventKind.CORRECTION_SATURATED) > 0
    assert sc.mode == Mode.RUN  # saturation is not a fault


def test_rollout_matches_python_steps_and_records_the_same_events():
    from rehabctl.safety import fuzz

    seg = [
        fuzz.Segment("smooth", 300),
        fuzz.Segment("nan", 5, 0.9),
        fuzz.Segment("spike", 200),
        fuzz.Segment("gamma_flip", 100),
        fuzz.Segment("stop", 1),
        fuzz.Segment("smooth", 500),
    ]
    scen = fuzz.build_scenario(CFG, seg, seed=4)
    a = safe_ellipse()
    inputs = fuzz.controller_inputs(scen, a.command)
    out = a.rollout(inputs)
    summary_rollout = a.events.summary()
    b = safe_ellipse()
    n = 3
    for row in inputs:
        b.step(
            row[n + 1 : 2 * n + 1],
            row[2 * n + 1 : 3 * n + 1],
            row[:n],
            row[n],
            gamma=row[3 * n + 1],
            stop=bool(row[3 * n + 2]),
            reset=bool(row[3 * n + 3]),
        )
    np.testing.assert_array_equal(out["theta"][-1], b.command[0])
    assert b.events.summary() == summary_rollout
    assert summary_rollout["by_kind"]["STOPPED"]["events"] == 1


# ----------------------------------------------------------------------------- energy tank
@pytest.fixture(scope="module")
def tank_runs():
    from rehabctl.safety import demo

    return {r.label: r for r in demo.passivity_demo(tank=0.5, duration=6.0)}


def test_tank_bounds_the_energy_the_moore_penrose_correction_injects(tank_runs):
    dyn = tank_runs["dynamic, no tank"]
    mp = tank_runs["moore-penrose, no tank"]
    mpt = tank_runs["moore-penrose, tank E0 = 0.5 J"]
    assert abs(dyn.injected_net) < 1e-6 and abs(dyn.balance_net) < 1e-4  # workless
    assert mp.injected_net > 1.5 * 0.5  # more than E₀: not passive without the tank
    assert mpt.injected_net <= 0.5 + 1e-9  # passive with storage offset E₀
    assert mpt.final_tank >= 0.0 and mpt.tank_damping_cycles > 0
    for r in (mp, mpt):  # the independent energy balance agrees
        assert r.balance_net == pytest.approx(r.injected_net, rel=0.02)
    assert mpt.max_abs_h < 1e-4  # the damping goes through eq. (12): Ω is kept
    assert all(r.limiter_cycles == 0 for r in tank_runs.values())  # the tank alone acts


# ----------------------------------------------------------------------------- events
def test_event_log_coalesces_and_counts_with_overflow():
    log = EventLog(1e-3, capacity=2)
    for c in (0, 1, 2, 5, 9):
        log.record(EventKind.JERK_LIMITED, c, float(c))
    log.record(EventKind.STOP_TRIGGERED, 9, 16.0)
    assert log.count(EventKind.JERK_LIMITED) == 3 and log.cycles(EventKind.JERK_LIMITED) == 5
    assert len(log) == 2 and log.dropped == 2 and log.total == 4
    ev = log.events
    assert ev[-1].kind == EventKind.STOP_TRIGGERED and ev[-1].detail == "REQUESTED"
    first = EventLog(1e-3)
    first.record(EventKind.JERK_LIMITED, 0, 1.0)
    first.record(EventKind.JERK_LIMITED, 1, 3.0)
    (e,) = first.events
    assert (e.cycle, e.cycles, e.value, e.time) == (0, 2, 3.0, 0.0)


@given(
    st.lists(st.lists(st.booleans(), min_size=3, max_size=3), min_size=1, max_size=60),
    st.integers(1, 5),
    st.integers(1, 40),
)
@settings(max_examples=40, deadline=None)
def test_event_log_ingest_equals_record(rows, capacity, split):
    k = N_KERNEL_KINDS
    flags = np.zeros((len(rows), 2 * k))
    kinds = [EventKind.JERK_LIMITED, EventKind.SAMPLE_STALE, EventKind.BRAKING]
    for i, row in enumerate(rows):
        for j, on in enumerate(row):
            flags[i, kinds[j]] = float(on)
            flags[i, k + kinds[j]] = float(i * (j + 1)) if on else 0.0
    a, b = EventLog(1e-3, capacity), EventLog(1e-3, capacity)
    for i in range(len(rows)):
        a.record_flags(flags[i], i)
    s = min(split, len(rows))
    b.ingest(flags[:s], 0)
    b.ingest(flags[s:], s)
    assert a.summary() == b.summary()
    assert [x.as_dict() for x in a.events] == [x.as_dict() for x in b.events]


def test_kernel_failure_freezes_the_command_without_nan(monkeypatch):
    sc = safe_ellipse()
    for k in range(20):
        sc.step(None, None, [50.0, 0, 0], k)
    x = sc.command[0]
    monkeypatch.setattr(sc._k, "call", lambda *a: -1)
    th, dth = sc.step(None, None, [50.0, 0, 0], 99)
    assert np.array_equal(th, x) and np.all(dth == 0.0) and sc.mode == Mode.STOPPED
    assert sc.events.count(EventKind.KERNEL_FAULT) == 1


def test_c_export_of_the_filter_compiles(tmp_path):
    import shutil
    import subprocess

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    c, h = filt().export_c(tmp_path, "safety")
    text = h.read_text()
    assert "SAFETY_GUARD_IN_WRENCH" in text and "State layout" in text
    proc = subprocess.run(
        [cc, "-std=c99", "-c", str(c), "-o", str(tmp_path / "s.o")], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr


def test_bench_harness_runs(monkeypatch):
    """The C timing harness of ``rehabctl.bench.safety_timing`` builds and runs (no timing asserted)."""
    from rehabctl.bench import safety_timing as bench

    # CI always has a C compiler (scripts/test.sh installs gcc): the harness must build, run
    # its 1000 cycles without a kernel error (that exits non-zero and raises) and print a
    # time per cycle
    ns = bench.time_filter(filt(), np.array([1.0, 2.0, 3.0]), steps=1000, repeat=1)
    assert isinstance(ns, float) and math.isfinite(ns) and ns > 0.0
    # without a compiler it says so (None), it does not guess a number
    monkeypatch.setattr(bench.runner, "_compiler", lambda: None)
    assert bench.time_filter(filt(), np.array([1.0, 2.0, 3.0]), steps=1000, repeat=1) is None


def test_a_restart_within_a_run_keeps_the_event_log():
    """reset(θ₀, keep_events=True) (the live app after a recovery or a move to an exercise's
    start) starts at rest at θ₀ with the events and the cycle count kept; a plain reset starts
    them again."""
    f = filt(hold_cycles=3)
    for k in range(4):
        tau = f.guard([np.nan, 0, 0], k)
        f.limit(*md_step(f, tau))
    total, cycle = f.events.total, f.cycle
    assert total > 0 and cycle == 4
    x1 = np.asarray(X0) + 0.01
    f.reset(x1, keep_events=True)
    assert f.events.total == total and f.cycle == cycle
    assert np.array_equal(f.command[0], x1) and not np.any(f.command[1])
    assert f.mode == Mode.RUN
    f.reset(X0)
    assert f.events.total == 0 and f.cycle == 0
