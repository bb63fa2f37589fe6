"""An ATI Net F/T-style force/torque sensor streaming over UDP (the RDT protocol), as a
:class:`rehabctl.devices.base.WrenchSource`.

Paper 002's handle sits on an ATI Axia80; ATI's Ethernet sensors (Net F/T, Axia80-EtherNet)
stream with the Raw Data Transfer protocol their manual documents (ATI 9620-05-NET FT, "RDT"):

* request, to UDP port 49152, 8 bytes in network byte order: ``uint16 command_header = 0x1234``,
  ``uint16 command`` (0x0002 start real-time streaming, 0x0000 stop, 0x0042 set software bias),
  ``uint32 sample_count`` (0 = stream until stopped);
* record, 36 bytes in network byte order: ``uint32 rdt_sequence``, ``uint32 ft_sequence``,
  ``uint32 status`` (0 = healthy), then ``int32 Fx, Fy, Fz, Tx, Ty, Tz`` in counts; divide by the
  calibration's counts per force and counts per torque (``cfgcpf``/``cfgcpt`` of the sensor's
  ``netftapi2.xml``; 1 000 000 on most calibrations) for N and N·m.

:class:`NetFTSensor` receives on a background thread and keeps the newest record; the control
loop's :meth:`~NetFTSensor.update` never waits on the network. Its :attr:`~NetFTSensor.sample_id`
is the sensor's ``rdt_sequence``, so a silent sensor shows as a repeated id (which the safety
layer's stale-data watchdog counts); a non-zero status word latches :attr:`~NetFTSensor.fault`.
"""

from __future__ import annotations

import socket
import struct
import threading
import time

import numpy as np
from numpy.typing import NDArray

from .._validate import positive
from ..errors import ParameterError
from .base import WrenchSource

RDT_PORT = 49152
RDT_HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_REALTIME = 0x0002
CMD_SET_BIAS = 0x0042
_REQUEST = struct.Struct("!HHI")
RECORD = struct.Struct("!3I6i")


def rdt_request(command: int, sample_count: int = 0) -> bytes:
    """An RDT request packet (module doc).

    Args:
        command: The command word (``CMD_START_REALTIME``, ``CMD_STOP``, ``CMD_SET_BIAS``).
        sample_count: Records to stream; 0 streams until stopped.

    Returns:
        The 8-byte packet, network byte order.
    """
    return _REQUEST.pack(RDT_HEADER, command, sample_count)


def rdt_record(rdt_sequence: int, ft_sequence: int, status: int, counts) -> bytes:
    """An RDT record packet (what the sensor sends; for tests and fakes).

    Args:
        rdt_sequence: The RDT sequence number.
        ft_sequence: The sensor's internal sample number.
        status: The status word (0 = healthy).
        counts: Fx, Fy, Fz, Tx, Ty, Tz in counts (6 integers).

    Returns:
        The 36-byte packet, network byte order.
    """
    return RECORD.pack(rdt_sequence, ft_sequence, status, *(int(c) for c in counts))


def parse_record(packet: bytes) -> tuple[int, int, int, tuple[int, ...]]:
    """(rdt_sequence, ft_sequence, status, counts[6]) of one 36-byte RDT record.

    Args:
        packet: The received datagram.

    Returns:
        ``(rdt_sequence, ft_sequence, status, counts)``, counts the six signed integers
        Fx … Tz.

    Raises:
        ParameterError: The packet is not 36 bytes long.
    """
    if len(packet) != RECORD.size:
        raise ParameterError(f"an RDT record is {RECORD.size} bytes, got {len(packet)}")
    v = RECORD.unpack(packet)
    return v[0], v[1], v[2], v[3:]


class NetFTSensor(WrenchSource):
    """The RDT streaming client of the module doc.

    Args:
        host: the sensor's address.
        port: its RDT port (49152).
        counts_per_force: counts per N (the calibration's ``cfgcpf``).
        counts_per_torque: counts per N·m (``cfgcpt``).
        stale_after: seconds without a record before :attr:`fault` reports silence.
        bias: ask the sensor to zero itself (software bias) when streaming starts.
    """

    def __init__(
        self,
        host: str,
        port: int = RDT_PORT,
        *,
        counts_per_force: float = 1_000_000.0,
        counts_per_torque: float = 1_000_000.0,
        stale_after: float = 0.1,
        bias: bool = False,
    ) -> None:
        if not isinstance(host, str) or not host:
            raise ParameterError(f"'host' must be the sensor's address, got {host!r}")
        if not isinstance(port, int) or not 0 < port < 65536:
            raise ParameterError(f"'port' must be a UDP port 1–65535, got {port!r}")
        self.address = (host, port)
        self.cpf = positive("counts_per_force", counts_per_force)
        self.cpt = positive("counts_per_torque", counts_per_torque)
        self.stale_after = positive("stale_after", stale_after)
        self.bias = bool(bias)
        self._lock = threading.Lock()
        self._latest = np.zeros(6)
        self._w = np.zeros(6)
        self._rdt = 0
        self._status = 0
        self._received = 0
        self._last_rx = 0.0
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._running = False

    # ------------------------------------------------------------------ streaming
    def start(self) -> None:
        if self._running:
            return
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.settimeout(0.05)
        s.connect(self.address)
        self._sock = s
        if self.bias:
            s.send(rdt_request(CMD_SET_BIAS))
        s.send(rdt_request(CMD_START_REALTIME, 0))
        self._running = True
        self._last_rx = time.monotonic()
        self._thread = threading.Thread(target=self._receive, name="netft-rdt", daemon=True)
        self._thread.start()

    def _receive(self) -> None:
        s = self._sock
        while self._running:
            try:
                packet = s.recv(64)
            except TimeoutError:
                continue
            except OSError:
                break
            if len(packet) != RECORD.size:
                continue
            rdt, _ft, status, counts = parse_record(packet)
            with self._lock:
                self._latest[:3] = np.asarray(counts[:3], dtype=np.float64) / self.cpf
                self._latest[3:] = np.asarray(counts[3:], dtype=np.float64) / self.cpt
                self._rdt = rdt
                self._status |= status
                self._received += 1
                self._last_rx = time.monotonic()

    def close(self) -> None:
        if not self._running:
            return
        self._running = False
        try:
            self._sock.send(rdt_request(CMD_STOP))
        except OSError:
            pass
        if self._thread is not None:
            self._thread.join(1.0)
        self._sock.close()

    # ------------------------------------------------------------------ WrenchSource
    def update(self, t, pose, twist, estimate=None) -> NDArray:
        """The newest record's wrench (never waits on the network).

        Args:
            t: The device's time [s] (unused).
            pose: The flange pose (unused).
            twist: The flange twist (unused).
            estimate: The robot's own estimate (unused).

        Returns:
            (6,) force [N] then torque [N·m] in the sensor frame: the source's buffer,
            overwritten by the next call (zeros before the first record).
        """
        with self._lock:
            np.copyto(self._w, self._latest)
        return self._w

    @property
    def sample_id(self) -> int:
        """The newest record's ``rdt_sequence`` (0 before the first)."""
        return self._rdt

    @property
    def received(self) -> int:
        """How many records arrived."""
        return self._received

    @property
    def status(self) -> int:
        """The OR of every status word received (0: healthy)."""
        return self._status

    @property
    def fault(self) -> str | None:
        if self._status:
            return f"the F/T sensor reports status 0x{self._status:08x}"
        if self._running and time.monotonic() - self._last_rx > self.stale_after:
            return f"no F/T record for more than {self.stale_after:g} s"
        return None
