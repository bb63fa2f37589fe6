"""Real-time set-up (rehabctl.live.rt), each step in a fresh process (it changes the process)."""

import multiprocessing as mp

import pytest

from rehabctl.errors import ParameterError
from rehabctl.live.rt import make_realtime, timer_slack_ns


def _child(q, priority, lock):
    granted = make_realtime(priority, lock_memory=lock, cpu=0)
    import os

    q.put((granted, timer_slack_ns(), os.sched_getaffinity(0), os.sched_getscheduler(0)))


def _run(priority, lock):
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_child, args=(q, priority, lock))
    p.start()
    out = q.get(timeout=60)
    p.join(10)
    return out


def test_normal_scheduling_still_gets_timer_slack_and_cpu():
    granted, slack, cpus, _ = _run(None, False)
    assert granted["scheduler"] == "normal" and granted["memory"] == "not locked"
    assert granted["timer_slack"] == "1 ns" and slack == 1
    assert granted["cpu"] == "0" and cpus == {0}


def test_fifo_and_locked_memory_are_reported_as_granted_or_refused():
    import os

    granted, _, _, policy = _run(50, True)
    if granted["scheduler"] == "SCHED_FIFO 50":
        assert policy == os.SCHED_FIFO
    else:  # not permitted here: said so, and nothing else broke
        assert "not permitted" in granted["scheduler"]
    assert granted["memory"] == "locked" or granted["memory"].startswith("not locked (")


def test_bad_priority_is_rejected():
    with pytest.raises(ParameterError, match="'priority'"):
        make_realtime(0)
