"""The benchmark's analysis without a browser (rehabctl.live.latency): the cause of a late
period, the tap that collects them, the verdict and the printed summary."""

import numpy as np
import pytest

from rehabctl.live.latency import CAUSES, OverrunTap, classify, summary, verdict
from rehabctl.live.loop import RECORD


def rec(tick=0, err=0.0, busy=0.2, cpu=0.18, wake=0.05, run_delay=0.0):
    r = np.zeros(RECORD.size)
    for name, v in [
        ("tick", tick),
        ("period_error_ms", err),
        ("busy_ms", busy),
        ("cpu_ms", cpu),
        ("wake_late_ms", wake),
        ("run_delay_ms", run_delay),
    ]:
        r[RECORD[name].start] = v
    return r


@pytest.mark.parametrize(
    "row,prev,cause",
    [
        (rec(err=3.0), rec(busy=3.2, cpu=3.0), "long_compute"),
        (rec(err=3.0), rec(busy=3.2, cpu=0.3), "not_running"),
        (rec(err=2.5, wake=2.6, run_delay=2.4), rec(), "waited_for_cpu"),
        (rec(err=2.5, wake=2.6, run_delay=0.01), rec(), "late_wakeup"),
        (rec(err=2.5, wake=0.05), rec(), "other"),
    ],
)
def test_each_cause_is_told_apart(row, prev, cause):
    assert classify(row, prev) == cause
    assert cause in CAUSES


def test_the_tap_keeps_late_periods_in_its_window_with_the_cycle_before():
    tap = OverrunTap(limit_ms=2.0)
    block1 = np.stack([rec(tick=k) for k in range(5)])
    block1[4, RECORD["busy_ms"].start] = 3.3  # cycle 4 runs long …
    tap(block1)  # … before the window opens: nothing kept, but its row is remembered
    assert tap.pairs == []
    tap.start_tick, tap.end_tick = 5, 9
    block2 = np.stack([rec(tick=5, err=2.4), rec(tick=6), rec(tick=7, err=9.0), rec(tick=9, err=5)])
    tap(block2)
    assert len(tap.pairs) == 2  # ticks 5 and 7; tick 9 is past the window
    (row5, prev5), (row7, prev7) = tap.pairs
    assert row5[RECORD["tick"].start] == 5
    assert prev5[RECORD["tick"].start] == 4 and prev5[RECORD["busy_ms"].start] == 3.3
    assert prev7[RECORD["tick"].start] == 6 and row7[RECORD["tick"].start] == 7


def _result(p99=0.1, over2=0, lat=80.0):
    return {
        "robot": "point",
        "seconds": 60.0,
        "scheduler": "SCHED_FIFO 50",
        "realtime": {"memory": "locked"},
        "load_average": [1.0, 1.0, 1.0],
        "timing": {"periods": 60000, "p50_ms": 0.0, "p99_ms": p99, "over_2ms": over2},
        "floor": {"p99_ms": 0.05, "over_2ms": 3},
        "over_2ms_causes": dict.fromkeys(CAUSES, 0) | {"late_wakeup": over2},
        "latency": {"drags": 10, "measured": 10, "total_ms": {"median": lat, "max": lat}},
    }


def test_verdict_and_summary_say_met_or_missed_per_target():
    good = _result()
    good["verdict"] = verdict(good)
    assert all(v["met"] for v in good["verdict"].values())
    assert summary(good).count("MET ") == 3 and "MISSED" not in summary(good)
    bad = _result(p99=0.25, over2=4, lat=400.0)
    bad["verdict"] = verdict(bad)
    text = summary(bad)
    assert text.count("MISSED") == 3
    assert "late_wakeup" in text and "platform floor" in text
