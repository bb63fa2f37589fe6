"""The safety layer's allocation-free path: ``out=`` buffers give the same bits as new arrays.

Each per-cycle call (SafetyFilter.guard/limit/read_command/read_acceleration,
SafeController.step, TorqueSafetyFilter.limit/read_torque) is run on a few hundred random
cycles — NaN/±inf wrenches, readings and proposals, stale ids, stop and reset requests — by two
filters fed the same inputs, one through the allocating path and one through ``out=``; every
result, the state and the events must agree bit for bit. ``EventLog.total`` (a kept counter)
must equal the episodes summed over the kinds. tracemalloc counts are deterministic: the out=
path keeps nothing per call where the allocating one keeps its results.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from rehabctl.bench.cases import ellipse
from rehabctl.safety import (
    EventKind,
    EventLog,
    SafeController,
    SafetyFilter,
    TorqueSafetyFilter,
    presets,
)
from rehabctl.safety.events import N_KERNEL_KINDS

X0 = np.array([0.0, -0.45, 0.0])
Q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
CYCLES = 400
BAD = (np.nan, np.inf, -np.inf, 1e300)


def same(a, b) -> bool:
    """Bit for bit (NaN patterns included)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def spoil(rng, x, p=0.05):
    """``x`` with each entry replaced by NaN/±inf/1e300 with probability ``p``."""
    x = np.array(x, float)
    hit = rng.random(x.shape) < p
    x[hit] = rng.choice(BAD, hit.sum())
    return x


def cycle_inputs(rng, n, k):
    """One cycle's raw inputs: wrench, sample id, a measured-reading perturbation (or None),
    a proposal perturbation, stop, reset."""
    sid = float(k) if rng.random() > 0.05 else rng.choice([k - 1.0, np.nan])  # stale / bad id
    meas = None if rng.random() < 0.5 else spoil(rng, rng.normal(0, 1e-4, (2, n)), 0.02)
    prop = spoil(rng, rng.normal(0, 1e-3, (2, n)), 0.02)
    return (
        spoil(rng, rng.normal(0, 20.0, n)),
        sid,
        meas,
        prop,
        bool(rng.random() < 0.01),
        bool(rng.random() < 0.05),
    )


def test_safety_filter_out_path_is_bitwise_the_allocating_path(rng):
    cfg = presets.ellipse()
    a, b = SafetyFilter(cfg), SafetyFilter(cfg)
    a.reset(X0), b.reset(X0)
    n = cfg.n
    tau_o, acc_o = np.zeros(n), np.zeros(n)
    cmd_o, rd_o = (np.zeros(n), np.zeros(n)), (np.zeros(n), np.zeros(n))
    for k in range(CYCLES):
        w, sid, meas, prop, stop, reset = cycle_inputs(rng, n, k)
        th_m = dth_m = None
        if meas is not None:
            th_m, dth_m = a.command[0] + meas[0], a.command[1] + meas[1]
        ta = a.guard(w, sid, th_m, dth_m, stop=stop, reset=reset)
        tb = b.guard(w, sid, th_m, dth_m, stop=stop, reset=reset, out=tau_o)
        assert tb is tau_o and same(ta, tb)
        ca_, cb = a.read_command(), b.read_command(out=rd_o)
        assert cb is rd_o and same(ca_[0], cb[0]) and same(ca_[1], cb[1])
        assert same(a.command[0], ca_[0]) and same(a.command[1], ca_[1])
        th_p, dth_p = ca_[0] + prop[0], ca_[1] + prop[1]
        xa = a.limit(th_p, dth_p)
        xb = b.limit(th_p, dth_p, out=cmd_o)
        assert xb is cmd_o and same(xa[0], xb[0]) and same(xa[1], xb[1])
        assert same(a.acceleration, b.read_acceleration(out=acc_o))
        assert same(a.state, b.state)
    assert a.events.summary() == b.events.summary()
    assert a.events.count(EventKind.STOP_TRIGGERED) > 0 and a.events.count(EventKind.RESET) > 0
    assert a.events.cycles(EventKind.WRENCH_NONFINITE) > 0


def test_safety_filter_out_path_on_a_failed_kernel(monkeypatch):
    cfg = presets.ellipse()
    a, b = SafetyFilter(cfg), SafetyFilter(cfg)
    for f in (a, b):
        f.reset(X0)
        f.guard([30.0, 0, 0], 1)
        f.limit(*f.command)
        monkeypatch.setattr(f._k_guard, "call", lambda *args: -1)
        monkeypatch.setattr(f._k_limit, "call", lambda *args: -1)
    tau_o = np.full(cfg.n, 7.0)
    assert same(a.guard([1.0, 0, 0], 2), b.guard([1.0, 0, 0], 2, out=tau_o))
    assert np.all(tau_o == 0.0)
    cmd_o = (np.full(cfg.n, 7.0), np.full(cfg.n, 7.0))
    xa, xb = a.limit(X0, X0), b.limit(X0, X0, out=cmd_o)
    assert same(xa[0], xb[0]) and same(xa[1], xb[1]) and np.all(xb[1] == 0.0)


def test_safe_controller_out_path_is_bitwise_the_allocating_path(rng):
    cfg = presets.ellipse()
    a = SafeController(ellipse("interpreted").controller, cfg, backend="auto")
    b = SafeController(ellipse("interpreted").controller, cfg, backend="auto")
    a.reset(X0), b.reset(X0)
    n = cfg.n
    out = (np.zeros(n), np.zeros(n))
    for k in range(CYCLES):
        w, sid, meas, _, stop, reset = cycle_inputs(rng, n, k)
        th_m = dth_m = None
        if meas is not None:
            th_m, dth_m = a.command[0] + meas[0], a.command[1] + meas[1]
        g = None if rng.random() < 0.9 else float(rng.choice([0.3, np.nan, 2.0]))
        kw = {"gamma": g, "stop": stop, "reset": reset}
        xa = a.step(th_m, dth_m, w, sid, **kw)
        xb = b.step(th_m, dth_m, w, sid, **kw, out=out)
        assert xb is out and same(xa[0], xb[0]) and same(xa[1], xb[1])
        assert same(a.state, b.state)
    assert a.events.summary() == b.events.summary()
    assert a.events.count(EventKind.STOP_TRIGGERED) > 0


def test_torque_filter_out_path_is_bitwise_the_allocating_path(rng):
    cfg = presets.panda_torque()
    a, b = TorqueSafetyFilter(cfg), TorqueSafetyFilter(cfg)
    z7 = np.zeros(7)
    a.reset(Q0, z7), b.reset(Q0, z7)
    out, read = np.zeros(7), np.zeros(7)
    for k in range(CYCLES):
        sid = float(k) if rng.random() > 0.05 else np.nan
        w = spoil(rng, rng.normal(0, 5.0, 6))
        q, dq = (
            spoil(rng, Q0 + rng.normal(0, 1e-2, 7), 0.01),
            spoil(rng, rng.normal(0, 0.1, 7), 0.01),
        )
        stop, reset = bool(rng.random() < 0.01), bool(rng.random() < 0.05)
        for f in (a, b):
            f.guard(w, sid, q, dq, stop=stop, reset=reset)
        tau_p = spoil(rng, a.torque + rng.normal(0, 2.0, 7), 0.02)
        bias = spoil(rng, rng.normal(0, 1.0, 7), 0.01)
        ta, tb = a.limit(tau_p, bias), b.limit(tau_p, bias, out=out)
        assert tb is out and same(ta, tb)
        assert same(a.torque, b.read_torque(out=read))
        assert same(a.state, b.state)
    assert a.events.summary() == b.events.summary()
    assert a.events.count(EventKind.STOP_TRIGGERED) > 0


def test_event_log_total_is_the_episodes_summed(rng):
    k = N_KERNEL_KINDS
    log = EventLog(1e-3, capacity=7)
    for block in range(30):
        if block % 3 == 2:  # a rollout block
            flags = np.zeros((50, 2 * k))
            on = rng.random((50, k)) < 0.05
            flags[:, :k], flags[:, k:] = on, on * rng.random((50, k))
            log.ingest(flags, block * 50)
        else:
            for i in range(50):
                f = np.zeros(2 * k)
                on = rng.random(k) < 0.05
                f[:k], f[k:] = on, on * rng.random(k)
                log.record_flags(f, block * 50 + i)
        if block == 20:
            log.record(EventKind.KERNEL_FAULT, block * 50 + 49, 1.0)
        assert log.total == int(log._episodes.sum()) == sum(log.count(e) for e in EventKind)
    assert log.total > log.capacity and log.dropped > 0
    log.clear()
    assert log.total == 0


def test_record_flags_values_without_activity_record_nothing():
    log = EventLog(1e-3)
    f = np.zeros(2 * N_KERNEL_KINDS)
    f[N_KERNEL_KINDS + 3] = 5.0  # a value but no flag: not an event
    log.record_flags(f, 0)
    assert log.total == 0 and len(log) == 0


def net_bytes(fn, calls=1000):
    """Memory still traced after ``calls`` calls whose results are kept (after a warm-up)."""
    keep = [None] * calls
    for i in range(50):
        keep[i] = fn()
    tracemalloc.start()
    try:
        c0, _ = tracemalloc.get_traced_memory()
        for i in range(calls):
            keep[i] = fn()
        c1, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return c1 - c0


@pytest.mark.parametrize("which", ["guard", "limit", "read_command", "read_acceleration", "step"])
def test_out_path_keeps_nothing_per_call(which):
    """Results kept for 1000 calls: new arrays add ≥ 100 kB, out= buffers nothing."""
    cfg, n = presets.ellipse(), 3
    w = np.zeros(n)  # at rest on the ellipse nothing binds: no new events either
    one, two = np.zeros(n), (np.zeros(n), np.zeros(n))
    if which == "step":
        f = SafeController(ellipse("interpreted").controller, cfg, backend="auto")
    else:
        f = SafetyFilter(cfg)
    f.reset(X0 + np.array([0.15, 0.0, 0.0]))  # on the ellipse (the test controller's)
    sid = iter(range(10**9))
    th, dth = f.command
    calls = {
        "guard": (lambda: f.guard(w, next(sid)), lambda: f.guard(w, next(sid), out=one)),
        "limit": (lambda: f.limit(th, dth), lambda: f.limit(th, dth, out=two)),
        "read_command": (f.read_command, lambda: f.read_command(out=two)),
        "read_acceleration": (f.read_acceleration, lambda: f.read_acceleration(out=one)),
        "step": (
            lambda: f.step(None, None, w, next(sid)),
            lambda: f.step(None, None, w, next(sid), out=two),
        ),
    }
    alloc, free = calls[which]
    assert net_bytes(alloc) > 100_000
    assert net_bytes(free) < 4_000  # < 4 B a call: counters and tracemalloc's own


def test_torque_out_path_keeps_nothing_per_call():
    f = TorqueSafetyFilter(presets.panda_torque())
    z7 = np.zeros(7)
    f.reset(Q0, z7)
    out = np.zeros(7)
    assert net_bytes(lambda: f.limit(z7, z7)) > 100_000
    assert net_bytes(lambda: f.limit(z7, z7, out=out)) < 4_000
    assert net_bytes(f.read_torque) > 100_000
    assert net_bytes(lambda: f.read_torque(out=out)) < 4_000
