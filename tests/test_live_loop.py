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


def test_records_say_what_the_os_did_in_each_cycle(loop):
    time.sleep(0.3)
    rows = loop.drain()
    col = lambda name: rows[:, RECORD[name].start]  # noqa: E731
    busy, cpu = col("busy_ms"), col("cpu_ms")
    assert np.all(busy > 0) and np.all(cpu >= 0)
    # CPU time is measured inside the cycle's wall-clock interval: never more than it
    # (1 µs for the two clocks' reads)
    assert np.all(cpu <= busy + 1e-3)
    assert np.all(col("faults") >= 0) and np.all(col("switches") >= 0)
    assert np.all(col("run_delay_ms") >= 0) and np.all(col("wake_late_ms") >= 0)


def test_timing_statistics_are_reported(loop):
    t = loop.timing()
    assert t["periods"] > 1000
    assert 0.0 <= t["p50_ms"] <= t["p99_ms"] <= t["max_ms"] + 1e-3


def test_timing_reset_zeroes_histogram_and_maxima(loop):
    tick = loop.reset_timing()
    assert tick > 0
    time.sleep(0.3)
    t = loop.timing()
    assert 100 <= t["periods"] <= 5000  # only what came after the reset
    assert t["busy_max_ms"] < 1000.0


@pytest.mark.parametrize(
    "args,msg", [(["--robot", "kuka"], "--robot"), (["--port", "70000"], "--port")]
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
