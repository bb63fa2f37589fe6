"""``python -m rehabctl.devices.franka_sim`` (franka-sim for yourself, docs/devices.md) stops the
simulator with itself: on SIGTERM (kill, a process manager) and on SIGINT also when started in
the background, where the shell ignores SIGINT. Killed alone, it used to leave franka-sim
holding port 1337, and the next start refused ("something already listens")."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from rehabctl.devices.franka_sim import port_open


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_to_the_harness_stops_franka_sim(sig):
    deadline = time.monotonic() + 30  # an earlier test's server may still be closing
    while port_open("127.0.0.1") and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not port_open("127.0.0.1"), "another robot or franka-sim is on 127.0.0.1:1337"
    proc = subprocess.Popen(
        [sys.executable, "-m", "rehabctl.devices.franka_sim"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),  # as `… &` does
    )
    server = None
    try:
        seen = []  # the ready line, after whatever the harness printed before it
        while not (seen and seen[-1].startswith("franka-sim ready")) and len(seen) < 200:
            line = proc.stdout.readline()
            assert line, "the harness ended before it was ready:\n" + "".join(seen)
            seen.append(line)
        line = seen[-1]
        assert line.startswith("franka-sim ready"), "".join(seen)
        server = int(re.search(r"\(pid (\d+),", line).group(1))
        assert "SCHED_FIFO 40" in line, line  # a robot's own computer, emulated (CI: root)
        assert port_open("127.0.0.1")
        proc.send_signal(sig)
        assert proc.wait(timeout=60) == 0
        deadline = time.monotonic() + 30
        while port_open("127.0.0.1") and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not port_open("127.0.0.1"), "franka-sim still listens after the harness ended"
    finally:
        if proc.poll() is None:
            proc.kill()
        if server is not None:  # a failed stop leaves no server for the next tests
            with contextlib.suppress(ProcessLookupError):
                os.kill(server, signal.SIGKILL)
