"""Wrench sources: the simulated hand's spring–damper and its sensor reading (checked against the
inverse the Cartesian impedance's sense step applies), the robot's estimate turned into a flange
reading, and the ATI Net F/T RDT client against a fake sensor on loopback that speaks the packet
format of ATI's manual (request 0x1234/command/count; 36-byte big-endian records)."""

from __future__ import annotations

import socket
import struct
import threading
import time

import numpy as np
import pytest

from rehabctl.devices.ati import (
    CMD_SET_BIAS,
    CMD_START_REALTIME,
    CMD_STOP,
    NetFTSensor,
    parse_record,
    rdt_record,
    rdt_request,
)
from rehabctl.devices.wrench import RobotEstimate, SimulatedHand, ZeroWrench
from rehabctl.errors import ParameterError


def _pose(rng) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = q, rng.normal(size=3) * 0.3
    return T


def test_simulated_hand_spring_damper_and_reading(rng):
    T = _pose(rng)
    offset = np.array([0.0, 0.0, 0.05])
    target = np.array([0.4, 0.1, 0.3])
    twist = np.concatenate([rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.5])
    hand = SimulatedHand(
        target, stiffness=200.0, damping=10.0, max_force=1e3, grip_offset=offset, handle_mass=0.3
    )
    w = hand.update(0.0, T, twist).copy()
    R, p = T[:3, :3], T[:3, 3]
    r = R @ offset
    x, xdot = p + r, twist[:3] + np.cross(twist[3:], r)
    F = 200.0 * (target - x) - 10.0 * xdot
    assert np.allclose(hand.x, x) and np.allclose(hand.applied_force, F, atol=1e-12)
    # the sense step's inverse (rehabctl.control.impedance): F̂ = −R f_s − m g, T̂ = −R t_s + r × R f_s
    g = np.array([0.0, 0.0, -9.81])
    F_hat = -R @ w[:3] - 0.3 * g
    T_hat = -R @ w[3:] + np.cross(r, R @ w[:3])
    assert np.allclose(F_hat, F, atol=1e-12) and np.allclose(T_hat, 0.0, atol=1e-12)
    assert hand.simulated and hand.sample_id is None and hand.fault is None


def test_simulated_hand_saturates_holds_and_follows(rng):
    T = np.eye(4)
    hand = SimulatedHand([1.0, 0.0, 0.0], stiffness=1000.0, damping=0.0, max_force=25.0)
    hand.update(0.0, T, np.zeros(6))
    assert np.linalg.norm(hand.applied_force) == pytest.approx(25.0, rel=1e-12)
    held = SimulatedHand(None, stiffness=100.0, damping=0.0)
    held.update(0.0, T, np.zeros(6))
    T2 = T.copy()
    T2[:3, 3] = [0.0, 0.02, 0.0]
    held.update(0.001, T2, np.zeros(6))
    assert np.allclose(held.applied_force, [0.0, -2.0, 0.0])  # pulls back to the first pose
    moving = SimulatedHand(lambda t: [t, 0.0, 0.0], stiffness=10.0, damping=0.0)
    moving.update(0.5, T, np.zeros(6))
    assert np.allclose(moving.applied_force, [5.0, 0.0, 0.0])
    bad = SimulatedHand(lambda t: [np.nan, 0, 0])
    with pytest.raises(ParameterError, match="'target'"):
        bad.update(0.0, T, np.zeros(6))
    with pytest.raises(ParameterError, match="'stiffness'"):
        SimulatedHand(stiffness=-1.0)


def test_robot_estimate_is_a_massless_handle_reading(rng):
    T = _pose(rng)
    est = np.array([1.0, -2.0, 3.0, 0.1, 0.2, -0.3])  # on the robot, base frame
    w = RobotEstimate().update(0.0, T, np.zeros(6), est)
    R = T[:3, :3]
    assert np.allclose(R @ w[:3], -est[:3]) and np.allclose(R @ w[3:], -est[3:])
    src = RobotEstimate()
    assert np.all(src.update(0.0, T, np.zeros(6), None) == 0.0)
    assert "no external-wrench estimate" in src.fault
    assert np.all(ZeroWrench().update(0.0, T, np.zeros(6)) == 0.0)


def test_rdt_packets_follow_the_manual():
    assert rdt_request(CMD_START_REALTIME, 0) == bytes([0x12, 0x34, 0x00, 0x02, 0, 0, 0, 0])
    assert rdt_request(CMD_STOP) == b"\x12\x34\x00\x00\x00\x00\x00\x00"
    rec = rdt_record(7, 9, 0, [1, -2, 3, -4, 5, -6])
    assert len(rec) == 36 and rec[:4] == b"\x00\x00\x00\x07"
    assert rec[12:16] == struct.pack(">i", 1) and rec[16:20] == struct.pack(">i", -2)
    assert parse_record(rec) == (7, 9, 0, (1, -2, 3, -4, 5, -6))
    with pytest.raises(ParameterError, match="36 bytes"):
        parse_record(rec[:-1])


class FakeNetFT:
    """A fake Net F/T on 127.0.0.1: waits for RDT requests and streams records at ~1 kHz."""

    def __init__(self, counts, status=0) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.counts, self.status = counts, status
        self.requests: list[tuple[int, int, int]] = []
        self.sent = 0
        self.streaming = None
        self.running = True
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while self.running:
            try:
                data, addr = self.sock.recvfrom(64)
                self.requests.append(struct.unpack("!HHI", data))
                cmd = self.requests[-1][1]
                self.streaming = addr if cmd == CMD_START_REALTIME else (
                    None if cmd == CMD_STOP else self.streaming)  # fmt: skip
            except TimeoutError:
                pass
            if self.streaming is not None:
                self.sent += 1
                rec = rdt_record(self.sent, 10 * self.sent, self.status, self.counts)
                self.sock.sendto(rec, self.streaming)
                time.sleep(0.001)

    def close(self) -> None:
        self.running = False
        self.thread.join(2)
        self.sock.close()


def _wait(pred, timeout=20.0):
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "condition not met"
        time.sleep(0.005)


def test_netft_client_streams_scales_and_stops():
    fake = FakeNetFT([1_500_000, -250_000, 10_000_000, 20_000, -30_000, 0])
    sensor = NetFTSensor("127.0.0.1", fake.port, counts_per_force=1e6, counts_per_torque=1e6,
                         bias=True, stale_after=30.0)  # fmt: skip
    try:
        sensor.start()
        _wait(lambda: sensor.received >= 5)
        w = sensor.update(0.0, np.eye(4), np.zeros(6))
        assert np.allclose(w, [1.5, -0.25, 10.0, 0.02, -0.03, 0.0])
        assert fake.requests[:2] == [(0x1234, CMD_SET_BIAS, 0), (0x1234, CMD_START_REALTIME, 0)]
        first = sensor.sample_id
        _wait(lambda: sensor.sample_id > first)  # the rdt_sequence advances with every record
        assert sensor.fault is None and sensor.status == 0
    finally:
        sensor.close()
        _wait(lambda: fake.streaming is None)
        fake.close()
    assert fake.requests[-1] == (0x1234, CMD_STOP, 0)


def test_netft_status_and_silence_are_faults():
    fake = FakeNetFT([0] * 6, status=0x80000000)
    sensor = NetFTSensor("127.0.0.1", fake.port, stale_after=30.0)
    try:
        sensor.start()
        _wait(lambda: sensor.received >= 1)
        assert "status 0x80000000" in sensor.fault
    finally:
        sensor.close()
        fake.close()
    quiet = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    quiet.bind(("127.0.0.1", 0))  # receives the request, never answers
    sensor = NetFTSensor("127.0.0.1", quiet.getsockname()[1], stale_after=0.05)
    try:
        sensor.start()
        assert sensor.sample_id == 0
        _wait(lambda: sensor.fault is not None)
        assert "no F/T record" in sensor.fault
    finally:
        sensor.close()
        quiet.close()
    with pytest.raises(ParameterError, match="'port'"):
        NetFTSensor("127.0.0.1", 0)
    with pytest.raises(ParameterError, match="'counts_per_force'"):
        NetFTSensor("127.0.0.1", counts_per_force=0.0)
