"""The platform floor (rehabctl.live.floor): a null 1 kHz loop and its timing."""

import numpy as np
import pytest

from rehabctl.errors import ParameterError
from rehabctl.live.floor import HIST_BINS, FloorProcess, calibrate, timing_from_histogram


def test_timing_from_a_known_histogram():
    h = np.zeros(HIST_BINS)
    h[10] = 980  # 10 µs
    h[150] = 10  # 0.15 ms
    h[1500] = 6  # 1.5 ms
    h[2500] = 4  # 2.5 ms
    t = timing_from_histogram(h)
    assert t["periods"] == 1000
    assert t["p50_ms"] == pytest.approx(0.010)
    assert t["p99_ms"] == pytest.approx(0.150)  # the 990th of 1000
    assert t["p999_ms"] == pytest.approx(2.5)
    assert (t["over_0.2ms"], t["over_1ms"], t["over_2ms"]) == (10, 10, 4)


def test_calibration_scales_the_iterations_to_the_time_asked(monkeypatch):
    """On a clock that advances 1 ms per reading, 1000 iterations take 1 ms: 1 µs each, so
    2 ms of work is 2000 iterations (a fake clock: the machine's speed and load do not enter)."""
    import itertools
    import time

    clock = itertools.count(0.0, 1e-3)
    monkeypatch.setattr(time, "perf_counter", lambda: next(clock))
    assert calibrate(2e-3) in (1999, 2000)  # int() of 2e-3 / (1e-3 / 1000) in floating point
    assert calibrate(1e-9) == 1  # never zero work


def test_the_floor_loop_runs_its_periods():
    fp = FloorProcess(1.0, work_s=1e-4)
    try:
        r = fp.result(timeout=60.0)
    finally:
        fp.close()
    assert r["finished"]
    # 1000 cycles: every cycle after the first measures one period, late or not; a missed
    # deadline re-anchors the schedule (counted in "missed") without dropping a cycle
    assert r["periods"] == 999
    assert 0 <= r["missed"] <= r["periods"]
    assert 0.0 <= r["p50_ms"] <= r["p99_ms"] <= r["max_ms"] + 1e-3


def test_bad_duration_is_rejected():
    with pytest.raises(ParameterError, match="'seconds'"):
        FloorProcess(0.0)
