"""The loop thread's OS counters (rehabctl.live.probe): cumulative, and they move when the
thread computes, touches new memory, sleeps."""

import time

import numpy as np

from rehabctl.live.probe import FIELDS, ThreadProbe, new_sample


def test_fields_and_sample_shape():
    assert FIELDS == ("cpu", "faults", "switches", "run_delay")
    assert new_sample().shape == (4,)


def test_counters_follow_what_the_thread_does():
    probe = ThreadProbe()
    a, b, c = new_sample(), new_sample(), new_sample()
    probe.sample(a)
    x = 0
    for i in range(300_000):  # ~10 ms of CPU
        x += i
    probe.sample(b)
    assert b[0] - a[0] > 2e-3  # CPU time of the loop above
    # a fresh 64 MB block, every page touched: at least one fault per 2 MB (huge pages) and
    # in practice one per 4 kB page
    block = np.empty(64 * 2**20, dtype=np.uint8)
    block[::4096] = 1
    time.sleep(0.01)  # a voluntary context switch
    probe.sample(c)
    assert c[1] - b[1] >= 32
    assert c[2] - b[2] >= 1
    assert np.all(np.diff(np.vstack([a, b, c]), axis=0) >= 0)  # cumulative
    probe.close()


def test_cpu_time_never_exceeds_wall_time():
    probe = ThreadProbe()
    a, b = new_sample(), new_sample()
    t0 = time.perf_counter()
    probe.sample(a)
    time.sleep(0.02)  # CPU time stays almost still while asleep
    probe.sample(b)
    wall = time.perf_counter() - t0
    assert 0.0 <= b[0] - a[0] <= wall
    assert b[0] - a[0] < 0.01
