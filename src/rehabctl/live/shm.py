"""Lock-free exchange between the 1 kHz loop process and the UI process (shared memory).

The loop never waits on the UI: it *publishes* and *polls*, nothing blocks.

* :class:`SeqLock` — a float64 block with a sequence counter (a seqlock): the single writer
  makes the counter odd, writes, makes it even; a reader copies the block and retries if the
  counter was odd or changed meanwhile. Used for the loop's snapshot (loop → UI) and for the
  hand set-point and heartbeat (UI → loop). On x86-64 stores are not reordered with other
  stores and loads not with other loads, which is what the protocol needs.
* :class:`Ring` — a single-producer single-consumer ring of fixed-width float64 rows (the
  per-cycle record): the loop writes row k at k mod capacity and then publishes k + 1; the
  consumer copies the rows it has not seen. A consumer that falls more than ``capacity`` rows
  behind loses the oldest ones — it sees that and counts them (nothing is lost silently).

Python's ``multiprocessing.shared_memory`` provides the memory; numpy views are the API.
"""

from __future__ import annotations

from multiprocessing import shared_memory

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError


class _Block:
    """A named shared-memory block of float64 (created by one side, attached by the other)."""

    def __init__(self, size: int, name: str | None, create: bool) -> None:
        nbytes = 8 * int(size)
        if create:
            self._shm = shared_memory.SharedMemory(create=True, size=nbytes)
        else:
            if name is None:
                raise ParameterError("'name' is needed to attach to a shared block")
            self._shm = shared_memory.SharedMemory(name=name)
        self._owner = create
        self.buf = np.ndarray((size,), dtype=np.float64, buffer=self._shm.buf)
        if create:
            self.buf[:] = 0.0

    @property
    def name(self) -> str:
        return self._shm.name

    def close(self) -> None:
        """Detach (and, on the creating side, free) the block."""
        self.buf = np.zeros(0)
        self._shm.close()
        if self._owner:
            self._shm.unlink()


class SeqLock(_Block):
    """``size`` float64 values behind a sequence counter (module doc)."""

    def __init__(self, size: int, name: str | None = None, create: bool = False) -> None:
        super().__init__(size + 1, name, create)
        self.size = int(size)
        self.data = self.buf[1:]
        self._copy = np.zeros(self.size)

    def write(self, values: NDArray | None = None) -> None:
        """Publish ``values`` (or, with ``None``, what the writer already put in :attr:`data`
        between :meth:`begin` and this call).

        Args:
            values: the values (at most :attr:`size`), or None.
        """
        if values is not None:
            self.begin()
            self.data[: len(values)] = values
        self.buf[0] += 1.0  # even: consistent

    def begin(self) -> None:
        """Start an in-place update of :attr:`data` (finish it with ``write()``)."""
        self.buf[0] += 1.0  # odd: being written

    def read(self, out: NDArray | None = None, tries: int = 1000) -> NDArray | None:
        """A consistent copy (into ``out`` or an internal buffer), or ``None`` if the writer
        kept it busy for ``tries`` attempts (it writes for microseconds, so this is rare).

        Args:
            out: where to copy (``size`` values), or None for the internal buffer.
            tries: the attempts before giving up.

        Returns:
            ``out`` or the internal buffer (overwritten by the next call), or None.
        """
        dst = self._copy if out is None else out
        for _ in range(tries):
            s0 = self.buf[0]
            if s0 % 2.0:
                continue
            dst[:] = self.data
            if self.buf[0] == s0:
                return dst
        return None

    @property
    def sequence(self) -> float:
        return float(self.buf[0])


class Ring(_Block):
    """SPSC ring of ``capacity`` rows × ``width`` float64 (module doc)."""

    def __init__(
        self, width: int, capacity: int, name: str | None = None, create: bool = False
    ) -> None:
        super().__init__(1 + int(width) * int(capacity), name, create)
        self.width, self.capacity = int(width), int(capacity)
        self.rows = self.buf[1:].reshape(self.capacity, self.width)
        self._next = 0  # consumer: next row index to read
        self.lost = 0

    # producer
    def slot(self, k: int) -> NDArray:
        """The row for record k (write it, then :meth:`publish` k + 1).

        Args:
            k: the record's index (0, 1, … ; wraps round the ring).

        Returns:
            The row, a view into the ring.
        """
        return self.rows[k % self.capacity]

    def publish(self, count: int) -> None:
        """Make the rows before ``count`` visible to the consumer.

        Args:
            count: the number of records written so far.
        """
        self.buf[0] = float(count)

    # consumer
    @property
    def written(self) -> int:
        return int(self.buf[0])

    def drain(self) -> NDArray:
        """The rows written since the last call, oldest first (a new array).

        Rows overwritten before they were read are counted in :attr:`lost`.

        Returns:
            The rows, shape (n, width).
        """
        end = self.written
        start = self._next
        if end - start > self.capacity:
            self.lost += end - start - self.capacity
            start = end - self.capacity
        if end <= start:
            return np.zeros((0, self.width))
        idx = np.arange(start, end) % self.capacity
        out = self.rows[idx].copy()
        # the producer may have overwritten the oldest rows while we copied: drop them
        over = self.written - start - self.capacity
        if over > 0:
            self.lost += over
            out = out[over:]
        self._next = end
        return out
