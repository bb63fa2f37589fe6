"""Cutting the live loop's records into laps (rehabctl.live.laps), on synthetic records."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from rehabctl.errors import ParameterError
from rehabctl.live.laps import LAP_TOLERANCE, LapCutter
from rehabctl.live.loop import RECORD
from rehabctl.sessions.measures import compute

R = RECORD.slices
L = 0.25  # m, path length of the synthetic records


def records(s, mode=2, safety=0, t0=0.0, wrap=True):
    """Record rows (1 kHz) with the proxy at arc lengths ``s`` (wrapped to [0, L) for a
    closed path)."""
    s = np.asarray(s, dtype=float)
    rows = np.zeros((len(s), RECORD.size))
    k = np.arange(len(s))
    rows[:, R["t"].start] = t0 + k * 1e-3
    rows[:, R["wall"].start] = 1000.0 + t0 + k * 1e-3
    rows[:, R["mode"].start] = mode
    rows[:, R["safety_mode"].start] = safety
    rows[:, R["s"].start] = np.mod(s, L) if wrap else s
    return rows


def moving(start, distance, speed=0.2, t0=0.0, **kw):
    n = round(distance / speed * 1e3)
    return records(start + speed * 1e-3 * np.arange(n), t0=t0, **kw)


def progress(lap):
    ds = np.diff(lap[:, R["s"].start])
    ds -= L * np.round(ds / L)
    return float(np.sum(ds))


def armed(closed=True, **kw):
    c = LapCutter(L, closed, **kw)
    c.arm(999.0)
    c.feed(records(np.zeros(5), safety=2))  # the switch's controlled stop
    return c


def test_the_tolerance_is_the_measures_completion_tolerance():
    assert compute.__kwdefaults__["completion_tolerance"] == LAP_TOLERANCE == 0.005


def test_laps_of_a_closed_path_follow_one_another_and_end_at_the_goal():
    c = armed()
    rows = moving(0.07, 3.5 * L)  # starts anywhere on the closed path
    laps = c.feed(rows)
    assert len(laps) == 3 and c.laps == 3 and c.interruptions == 0
    for lap in laps:
        p = progress(lap)
        # at or past L - tol, by less than 10 rows (the lap ends on a 100 Hz sample)
        assert L - LAP_TOLERANCE <= p < L - LAP_TOLERANCE + 10 * 0.2e-3 + 1e-12
        assert (len(lap) - 1) % 10 == 0
    # the completing row of each lap starts the next one: nothing between them is lost
    for a, b in itertools.pairwise(laps):
        np.testing.assert_array_equal(a[-1], b[0])
    assert c.state == "lap" and 0.4 < c.fraction < 0.6  # half of the fourth lap


def test_blocks_of_any_size_give_the_same_laps():
    rows = moving(0.0, 2.2 * L)
    one = armed().feed(rows)
    rng = np.random.default_rng(3)
    cuts = np.sort(rng.choice(np.arange(1, len(rows)), 40, replace=False))
    c = armed()
    split = [lap for block in np.split(rows, cuts) for lap in c.feed(block)]
    assert len(one) == len(split) == 2
    for a, b in zip(one, split, strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_stop_gives_up_the_lap_in_progress_and_the_next_starts_on_restart():
    c = armed()
    a = moving(0.0, 0.6 * L)
    stopped = records(np.full(300, 0.6 * L), safety=1, t0=a[-1, 0] + 1e-3)
    b = moving(0.6 * L, 1.2 * L, t0=stopped[-1, 0] + 1e-3)
    assert c.feed(a) == [] and c.feed(stopped) == []
    assert c.interruptions == 1 and c.state == "ready"
    laps = c.feed(b)
    assert len(laps) == 1
    np.testing.assert_array_equal(laps[0][0], b[0])  # begins where the robot runs again
    # another mode gives the lap up as well
    c.feed(records(np.zeros(10), mode=0, t0=10.0))
    assert c.interruptions == 2


def test_nothing_counts_before_the_switch_stop_after_arming():
    c = LapCutter(L, True)
    c.arm(1000.5)  # wall clock of the arming
    before = moving(0.0, 1.5 * L)  # running rows: all before the stop that follows the arming
    assert c.feed(before) == [] and c.state == "armed"
    stop = records(np.zeros(5), safety=2, t0=before[-1, 0] + 1e-3)
    c.feed(stop)
    assert c.state == "ready"
    assert len(c.feed(moving(0.0, 1.1 * L, t0=stop[-1, 0] + 1e-3))) == 1
    c.disarm()
    assert c.feed(moving(0.0, 2 * L)) == [] and c.state == "idle"


def test_going_backwards_undoes_progress():
    c = armed()
    fwd = moving(0.0, 0.8 * L)
    back = records(0.8 * L - 0.2e-3 * np.arange(1, 1001), t0=1.0)  # 0.2 m back
    assert c.feed(fwd) == [] and c.feed(back) == []
    assert c.progress == pytest.approx(0.0, abs=1e-9)


def test_an_open_path_lap_starts_at_its_start():
    c = armed(closed=False)
    s = np.r_[np.linspace(0.1, 0.0, 500), np.linspace(0.0, L, 2000), np.full(20, L)]
    rows = records(s, wrap=False)
    (lap,) = c.feed(rows)
    assert lap[0, R["s"].start] <= LAP_TOLERANCE
    assert lap[-1, R["s"].start] - lap[0, R["s"].start] >= L - LAP_TOLERANCE
    assert c.state == "ready"  # waits for the start again


def test_a_lap_longer_than_the_limit_is_given_up():
    c = armed(max_lap_s=1.0)
    assert c.feed(moving(0.0, 0.5 * L, speed=0.01)) == []  # 12.5 s for half a lap
    assert c.interruptions == 1


def test_bad_arguments():
    with pytest.raises(ParameterError, match="'length'"):
        LapCutter(0.0, True)
    with pytest.raises(ParameterError, match="'every'"):
        LapCutter(L, True, every=0)
    with pytest.raises(ParameterError, match="'tolerance'"):
        LapCutter(L, True, tolerance=0.2)
    assert armed().feed(np.zeros((3, 4))) == []  # not record rows: ignored
