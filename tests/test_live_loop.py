"""The loop process without a browser (rehabctl.live.loop): commands, watchdog, records."""

import json
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from rehabctl.cli import app as cli_app
from rehabctl.live.loop import RECORD, RECORD_COLUMNS, LoopProcess
from rehabctl.live.recording import ResultsRecorder, run_metrics


def wait(cond, timeout=10.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        v = cond()
        if v:
            return v
        time.sleep(0.02)
    return cond()


@pytest.fixture(scope="module")
def loop():
    lp = LoopProcess("point")
    yield lp
    lp.close()


def mode(lp):
    s = lp.snapshot()
    return None if s is None else int(s["safety_mode"][0])


def test_starts_stopped_until_a_driver_connects_and_presses_start(loop):
    assert wait(lambda: mode(loop) == 2)  # no driver: the watchdog holds it stopped
    loop.set_connected(True)
    assert loop.send("start")[0] == "ok"
    assert wait(lambda: mode(loop) == 0)


def test_commands_are_validated_in_the_loop(loop):
    assert loop.send("set", "gamma", 0.4) == ("ok", "set", "gamma", 0.4)
    reply = loop.send("set", "gamma", float("nan"))
    assert reply[0] == "error" and "'gamma'" in reply[1]
    assert loop.send("mode", "warp", None)[0] == "error"
    assert loop.send("bogus")[0] == "error"
    assert mode(loop) == 0  # the loop ran on


def test_hand_set_point_moves_the_robot(loop):
    x0 = loop.snapshot()["x"].copy()
    pid = loop.set_hand_target(x0 + np.array([0.0, 0.05, 0.0]))
    assert wait(lambda: loop.snapshot()["setpoint_id"][0] == pid)
    assert wait(lambda: loop.snapshot()["x"][1] - x0[1] > 0.02, 5.0)


def test_disconnect_trips_the_watchdog_within_the_bound(loop):
    loop.set_connected(False)
    assert wait(lambda: loop.snapshot()["watchdog"][0] == 1.0, 2.0)
    assert wait(lambda: mode(loop) == 2, 5.0)
    # the bound, counted in the loop's own cycles (not this test's wall clock, which a loaded
    # machine stretches): from the watchdog's stop request to rest within stop_cycles
    assert 0 < loop.snapshot()["last_stop_cycles"][0] <= loop.info["stop_cycles"]
    loop.set_connected(True)
    loop.send("start")
    assert wait(lambda: mode(loop) == 0)


def test_stale_heartbeat_trips_the_watchdog(loop):
    loop.pause_heartbeat()  # the UI process "hangs": no heartbeat any more
    assert wait(lambda: loop.snapshot()["watchdog"][0] == 1.0, 3.0)
    assert wait(lambda: mode(loop) == 2, 5.0)


def test_records_are_contiguous_and_write_parquet_and_metrics(loop, tmp_path):
    rows = loop.drain()
    assert len(rows) > 1000
    ticks = rows[:, RECORD["tick"]][:, 0]
    np.testing.assert_array_equal(np.diff(ticks), 1.0)  # every cycle, none lost
    assert loop.ring.lost == 0
    rec = ResultsRecorder(tmp_path, RECORD_COLUMNS, flush_rows=500)
    rec.begin({"robot": "point"})
    rec.append(rows)
    table = rec.close_series()
    metrics = {"timing": loop.timing(), "per_mode": run_metrics(table)}
    path = rec.finish(metrics, ["test"])
    import pyarrow.parquet as pq

    t = pq.read_table(tmp_path / "series" / "live.parquet")
    assert t.num_rows == len(rows) and t.column_names == RECORD_COLUMNS
    data = json.loads(path.read_text())
    assert data["experiment"] == "live" and data["metrics"]["rows"] == len(rows)
    assert "provenance" in data and data["metrics"]["per_mode"]["free"]["seconds"] > 0.5


def column(rows, name):
    return rows[:, RECORD[name].start]


def wait_for_records(lp, n: int) -> int:
    """Wait until the loop has published n more records (n of its own cycles) and return the
    count it started from; the timeout only guards against a hung loop, nothing is timed."""
    start = lp.ring.written
    assert wait(lambda: lp.ring.written >= start + n, 60.0), f"the loop ran < {n} cycles"
    return start


def period_errors(rows, dt):
    """|(t_k − t_{k−1}) − Δt| from the records' cycle-start clock, the loop's own arithmetic."""
    return np.abs(np.diff(column(rows, "wall")) - dt)


def test_records_say_what_the_os_did_in_each_cycle(loop):
    wait_for_records(loop, 1)
    first = loop.drain()  # ≥ 1 row: what came before; this test counts from here
    wait_for_records(loop, 300)
    rows = loop.drain()
    ticks = column(rows, "tick")
    # every cycle after the first drain, in order, none lost: row i is cycle start + i
    start = column(first, "tick")[-1] + 1
    assert len(rows) >= 300 and ticks[0] == start
    np.testing.assert_array_equal(ticks, start + np.arange(len(rows)))
    # the period error each record carries is the one its cycle-start clock gives
    dt = (column(rows, "t")[-1] - column(rows, "t")[0]) / (ticks[-1] - ticks[0])
    np.testing.assert_allclose(
        column(rows, "period_error_ms")[1:], period_errors(rows, dt) * 1e3, rtol=0, atol=1e-9
    )
    busy, cpu = column(rows, "busy_ms"), column(rows, "cpu_ms")
    # every cycle computes a step: it costs wall time and CPU time (ns clocks)
    assert np.all(busy > 0) and np.all(cpu > 0)
    # CPU time is measured inside the cycle's wall-clock interval: never more than it
    # (1 µs for the two clocks' reads)
    assert np.all(cpu <= busy + 1e-3)
    # the OS counters are differences of cumulative counts: whole and never negative
    for name in ("faults", "switches"):
        c = column(rows, name)
        np.testing.assert_array_equal(c, np.round(c))
        assert np.all(c >= 0), name
    assert np.all(column(rows, "run_delay_ms") >= 0) and np.all(column(rows, "wake_late_ms") >= 0)


def test_timing_statistics_and_their_reset_agree_with_the_records():
    """A loop of its own, stopped before its statistics are read, so that they are final:
    the histogram and maxima must equal what the records say, cycle by cycle."""
    lp = LoopProcess("point")
    try:
        wait_for_records(lp, 200)
        k_reset = lp.reset_timing()
        wait_for_records(lp, 300)
        before = lp.drain()
    finally:
        bye = lp.close()
    rows = np.vstack([before, lp.final_rows])
    assert lp.ring.lost == 0 and bye is not None
    ticks = column(rows, "tick")
    k_end = int(bye["ticks"])  # the last cycle: cycles 0 … k_end ran
    np.testing.assert_array_equal(ticks, np.arange(k_end + 1))
    dt = column(rows, "t")[1]  # t_k = k·Δt, so t_1 is Δt itself
    err = np.r_[np.nan, period_errors(rows, dt)]  # err[k]: the period that ends cycle k
    # the reset zeroes the histogram in cycle k_reset after that cycle's period went in:
    # from then on one count per cycle, in the bin of its error in µs
    assert k_end > k_reset + 300
    after = err[k_reset + 1 :]
    t, snap = lp.final_timing, lp.final_snapshot
    assert t["periods"] == k_end - k_reset
    bins = np.minimum((after * 1e6).astype(int), 5000)
    h = np.bincount(bins, minlength=5001)
    c = np.cumsum(h) / h.sum()
    assert t["p50_ms"] == np.searchsorted(c, 0.5) * 1e-3
    assert t["p99_ms"] == np.searchsorted(c, 0.99) * 1e-3
    assert t["over_0.2ms"] == int(np.sum(bins >= 200))
    # the maxima, from the last snapshot (cycle k_s, written before that cycle's cost is
    # known): the period errors of cycles k_reset + 1 … k_s and the costs of k_reset … k_s − 1
    k_s = int(snap["tick"][0])
    assert k_end - 4 < k_s <= k_end and int(snap["n_periods"][0]) == k_s
    assert t["max_ms"] == np.max(err[k_reset + 1 : k_s + 1]) * 1e3
    assert t["busy_max_ms"] == np.max(column(rows, "busy_ms")[k_reset:k_s])
    assert t["p50_ms"] <= t["p99_ms"] <= t["max_ms"] + 1e-3


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--robot", "kuka"], "--robot"),
        (["--port", "70000"], "--port"),
        (["--device", "sim:kuka"], "--device"),
        (["--device", "franka://host:1337"], "port 1337 is fixed"),
        (["--device", "sim:point", "--robot", "panda"], "contradicts"),
        (["--device", "sim:point", "--hand", "estimate"], "simulated hand only"),
        (["--device", "franka://127.0.0.1", "--hand", "sensor"], "--sensor"),
        (["--hand", "telepathy"], "--hand"),
    ],
)
def test_cli_rejects_bad_options_before_starting(args, msg):
    res = CliRunner().invoke(cli_app, ["live", *args])
    assert res.exit_code == 2 and msg in res.output


def test_a_live_run_is_recorded_as_a_therapy_session(loop, tmp_path):
    from rehabctl.live.recording import SessionsRecorder
    from rehabctl.sessions import SessionStore

    url = f"sqlite:///{tmp_path / 'therapy.db'}"
    rec = SessionsRecorder(url, "P-live", operator="test")
    rec.begin({"robot": "point"})
    loop.set_hand_target(loop.snapshot()["x"])
    time.sleep(0.5)
    rows = loop.drain()
    rec.append(rows)
    rec.finish({"per_mode": {"free": {"seconds": 1.0}}, "rows": len(rows)}, ["note"])
    store = SessionStore.open(url)
    (session,) = store.sessions()
    assert session.source == "live" and session.status == "complete"
    (rep,) = store.repetitions(session.id)
    series = store.load_series(rep)  # hash-checked
    assert len(series["t"]) == len(rows[::10])
    np.testing.assert_array_equal(series["x_1"], rows[::10, RECORD["x"].start])
    assert rep.measures["rows_1khz"] == len(rows)
    assert store.check().ok
    store.close()


def test_device_urls_and_the_robot_alias():
    from rehabctl.errors import ParameterError
    from rehabctl.live.cli import is_loopback
    from rehabctl.live.loop import device_url

    assert device_url("point") == "sim:point"  # --robot NAME is sim:NAME
    assert device_url("franka://172.16.0.2") == "franka://172.16.0.2"
    with pytest.raises(ParameterError, match="'url'"):
        device_url("ur5")
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("10.1.2.3")


def test_the_simulated_clock_and_the_robot_clock():
    from rehabctl.live.scheduler import DeadlineScheduler, RobotClock

    c = RobotClock(1e-3)
    assert c.wait() == 0.0  # never sleeps: read() blocks
    c.advance(1.5e-3)
    c.advance(2.5e-3)  # more than two cycles: missed
    assert c.missed == 1 and c.robot_paced
    d = DeadlineScheduler(1e-3)
    d.wait()
    assert time.perf_counter() >= d.t_next and not d.robot_paced  # waited for its deadline
