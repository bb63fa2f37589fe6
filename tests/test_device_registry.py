"""The device registry: device URLs (sim:panda|ur10|point, franka://HOST) → devices, bad URLs
rejected naming 'url', make_device kept as the alias of sim:NAME, the interface importable
without MuJoCo or the simulator, and the opt-in robot-paced read of simulated devices."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from rehabctl.devices import (
    DEVICE_URLS,
    ROBOTS,
    Device,
    DeviceState,
    make_device,
    open_device,
    parse_device_url,
)
from rehabctl.errors import ParameterError


@pytest.mark.parametrize(
    ("url", "parsed"),
    [
        ("sim:panda", ("sim", "panda")),
        ("sim:ur10", ("sim", "ur10")),
        ("sim:point", ("sim", "point")),
        ("franka://172.16.0.2", ("franka", "172.16.0.2")),
        ("franka://fr3.local/", ("franka", "fr3.local")),
    ],
)
def test_urls_parse(url, parsed):
    assert parse_device_url(url) == parsed


@pytest.mark.parametrize(
    "url",
    ["panda", "sim:", "sim:kuka", "franka://", "franka://h:1337", "franka://a/b", "ur://h", 3],
)
def test_bad_urls_name_the_parameter(url):
    with pytest.raises(ParameterError, match="'url'"):
        parse_device_url(url)
    with pytest.raises(ParameterError, match="'url'"):
        open_device(url)


def test_registry_lists_every_scheme():
    assert DEVICE_URLS == ("sim:panda", "sim:ur10", "sim:point", "franka://HOST")
    assert [f"sim:{r}" for r in ROBOTS] == list(DEVICE_URLS[:3])


def test_sim_urls_and_make_device_give_the_same_robot():
    from rehabctl.devices import MujocoDevice

    a, b = open_device("sim:point"), make_device("point")
    assert isinstance(a, MujocoDevice) and isinstance(b, MujocoDevice)
    assert a.name == b.name and a.n == b.n == 3
    a.reset()
    b.reset()
    for _ in range(50):
        ra, rb = a.read(), b.read()
        a.write([1.0, 0.0, 0.0])
        b.write([1.0, 0.0, 0.0])
    assert np.array_equal(ra.q, rb.q) and ra.sample_id == rb.sample_id == 50


def test_franka_url_builds_a_device_without_connecting():
    from rehabctl.devices.franka import FrankaDevice
    from rehabctl.devices.wrench import RobotEstimate

    d = open_device("franka://192.0.2.1", late_limit=0.05)
    assert isinstance(d, FrankaDevice) and isinstance(d, Device)
    assert d.host == "192.0.2.1" and d.late_limit == 0.05 and d.robot is None
    assert isinstance(d.wrench_source, RobotEstimate)
    assert d.state == DeviceState.IDLE and d.n == 7 and d.dt == 1e-3
    with pytest.raises(ParameterError, match="reset"):
        d.read()


def test_sim_device_refuses_a_wrench_source():
    from rehabctl.devices.wrench import ZeroWrench

    with pytest.raises(ParameterError, match="'wrench'"):
        open_device("sim:point", wrench=ZeroWrench())


def test_importing_the_interface_loads_no_simulator():
    code = (
        "import sys, rehabctl.devices, rehabctl.devices.base, rehabctl.devices.wrench, "
        "rehabctl.devices.ati, rehabctl.devices.franka\n"
        "d = rehabctl.devices.open_device('franka://192.0.2.1')\n"
        "print(sorted(m for m in ('mujoco', 'rehabctl.sim', 'pylibfranka') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
    code = "import sys, rehabctl.devices as d; d.MujocoDevice; print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"  # the simulated devices load on first use


def test_paced_read_keeps_the_device_clock():
    """paced=True: read() returns no earlier than the sample's time on the wall clock (a lower
    bound only: a loaded machine may be later, never earlier)."""
    d = open_device("sim:point", paced=True)
    d.reset()
    w0 = time.perf_counter()
    for _ in range(300):
        r = d.read()
        d.write(np.zeros(3))
    elapsed = time.perf_counter() - w0
    assert r.t == pytest.approx(0.299, abs=1e-9)
    assert elapsed >= r.t - 1e-3
    free = make_device("point")  # the default is unchanged: as fast as it goes, same physics
    free.reset()
    for _ in range(300):
        rf = free.read()
        free.write(np.zeros(3))
    assert rf.t == r.t and np.array_equal(rf.q, r.q)
