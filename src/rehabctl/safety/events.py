"""Typed safety events and a log that counts every one of them.

The compiled kernels report, each cycle, one activity flag and one value per
:class:`EventKind` (the ``flags`` output port: ``K`` flags then ``K`` values). Python turns
them into :class:`SafetyEvent` records. Consecutive cycles of the same kind form one *episode*
(one event with ``cycles`` ≥ 1 and ``value`` = the peak), so a limit that binds for 300 cycles
is one event, not 300 — but :class:`EventLog` also counts the cycles, so both numbers are exact.

Nothing is dropped silently: the log keeps the most recent ``capacity`` events in a ring
buffer; older ones are counted in :attr:`EventLog.dropped`, and the per-kind counts stay exact.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import IntEnum, IntFlag
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError


def _run_peaks(x: NDArray, starts: NDArray, ends: NDArray) -> NDArray:
    """max of x over each run [starts[i], ends[i]) (runs sorted, disjoint, non-empty)."""
    idx = np.empty(2 * len(starts), dtype=np.int64)
    idx[0::2] = starts
    idx[1::2] = ends
    if idx[-1] == len(x):
        idx = idx[:-1]
    return np.maximum.reduceat(x, idx)[0::2]


class EventKind(IntEnum):
    """What the safety filter did (the value's meaning is in brackets)."""

    WRENCH_NONFINITE = 0  # a reading held NaN/±inf; last good value held [non-finite entries]
    WRENCH_OUT_OF_RANGE = 1  # |w_i| > sensor range; last good value held [entries]
    WRENCH_CLIPPED = 2  # |w_i| > rated force, clipped [entries clipped]
    WRENCH_RATE_LIMITED = 3  # change > max_force_change per cycle, slew-limited [entries]
    SAMPLE_STALE = 4  # no new sample id this cycle; last value held [cycles without a sample]
    READING_REJECTED = 5  # joint reading non-finite or off the command [bad readings in a row]
    GAMMA_REJECTED = 6  # constraint strength outside [0, 1] or NaN; last good γ kept [1]
    SOFT_START = 7  # extra damping of the soft start acting [b(t)/b₀]
    TANK_DAMPING = 8  # energy tank empty: damping added to the correction [power withheld, W]
    CORRECTION_SATURATED = 9  # ‖u − τ‖ > max_correction, scaled down [‖u − τ‖ before]
    CONTROLLER_FAULT = 10  # the controller produced a non-finite correction or state [1]
    VELOCITY_LIMITED = 11  # velocity envelope bound [‖a_proposed − a_command‖₁]
    ACCELERATION_LIMITED = 12  # |a| ≤ A bound (or the RK4 position slack) [same]
    JERK_LIMITED = 13  # |Δa| ≤ J bound [same]
    POSITION_LIMITED = 14  # approach to a position bound braked [same]
    POSITION_CLAMPED = 15  # last-resort clamp into the bounds (should never be needed) [amount]
    BRAKING = 16  # controlled stop in progress: operator ignored, motion braked [‖v‖₁]
    STOP_TRIGGERED = 17  # a controlled stop began [StopReason bits]
    STOPPED = 18  # the command reached rest (v = 0) [cycles since the stop began]
    RESET = 19  # the reset input restarted the filter from rest [1]
    RESET_IGNORED = 20  # the reset input was set while not at rest [mode]
    SPEED_LIMITED = 21  # the controller's speed rule slowed the tangential motion [σ ∈ (0, 1]]
    TORQUE_RATE_LIMITED = 22  # torque limiter: |Δτ| > τ̇_max Δt, ramped [‖τ_desired − τ‖₁]
    TORQUE_LIMITED = 23  # torque limiter: |τ| > τ_max, clipped [amount clipped, ‖·‖₁]
    KERNEL_FAULT = 24  # Python side: the kernel returned an error; command frozen [status]


#: Kinds reported by the compiled kernels (the flags port has 2·N_KERNEL_KINDS entries).
N_KERNEL_KINDS = 24


class StopReason(IntFlag):
    """Why a controlled stop began (bits of the STOP_TRIGGERED value)."""

    SENSOR = 1  # more than hold_cycles invalid wrench samples in a row
    STALE = 2  # more than stale_cycles cycles without a new sample
    READING = 4  # more than hold_cycles invalid joint readings in a row
    CONTROLLER = 8  # the controller produced a non-finite correction or state
    REQUESTED = 16  # the stop input (soft stop by the user)


class Mode(IntEnum):
    """State of the filter's stop machine."""

    RUN = 0
    STOPPING = 1  # braking to rest; the operator is ignored
    STOPPED = 2  # at rest; the command is frozen until a reset


@dataclass(slots=True)
class SafetyEvent:
    """One episode of one kind of intervention.

    Attributes:
        kind: what happened.
        cycle: the first cycle (0 = the first step after a reset of the Python object).
        time: ``cycle · cycle_time`` [s].
        cycles: how many consecutive cycles it lasted.
        value: the peak value over the episode (meaning per :class:`EventKind`).
    """

    kind: EventKind
    cycle: int
    time: float
    cycles: int
    value: float

    @property
    def detail(self) -> str:
        if self.kind == EventKind.STOP_TRIGGERED:
            bits = int(self.value)
            return "|".join(r.name for r in StopReason if r & bits)
        return ""

    def as_dict(self) -> dict[str, Any]:
        """The event as JSON values.

        Returns:
            Its kind's name and its fields.
        """
        out = {
            "kind": self.kind.name,
            "cycle": self.cycle,
            "time_s": self.time,
            "cycles": self.cycles,
            "value": self.value,
        }
        if self.detail:
            out["detail"] = self.detail
        return out


class EventLog:
    """Every safety event, coalesced into episodes, with exact counts.

    Args:
        cycle_time: seconds per cycle (for the event times).
        capacity: events kept in the ring buffer (older ones are counted in :attr:`dropped`).
    """

    def __init__(self, cycle_time: float, capacity: int = 10_000) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 1:
            raise ParameterError(f"'capacity' must be a positive integer, got {capacity!r}")
        self.cycle_time = float(cycle_time)
        self.capacity = capacity
        self.clear()

    def clear(self) -> None:
        k = len(EventKind)
        self._ring: deque[SafetyEvent] = deque(maxlen=self.capacity)
        self._open: list[SafetyEvent | None] = [None] * k
        self._episodes = np.zeros(k, dtype=np.int64)
        self._cycles = np.zeros(k, dtype=np.int64)
        self._peak = np.zeros(k)
        self._total = 0  # = _episodes.sum(), kept where an episode is counted
        self.dropped = 0

    # ------------------------------------------------------------------ recording
    def record(self, kind: EventKind, cycle: int, value: float) -> None:
        """Kind ``kind`` was active in ``cycle`` with ``value`` (extends a running episode).

        Args:
            kind: The event.
            cycle: The cycle it was active in.
            value: Its value there (the episode keeps the peak).
        """
        i = int(kind)
        self._cycles[i] += 1
        self._peak[i] = max(self._peak[i], value)
        ev = self._open[i]
        if ev is not None and ev.cycle + ev.cycles == cycle:
            ev.cycles += 1
            ev.value = max(ev.value, value)
            return
        self._new(EventKind(i), cycle, 1, value)

    def record_flags(self, flags: NDArray, cycle: int) -> None:
        """Record one cycle's kernel ``flags`` port.

        Args:
            flags: K activity flags, then K values.
            cycle: The cycle.
        """
        # A kernel's value is 0 wherever its flag is, so a quiet cycle is an all-zero port:
        # counting the whole port makes no view (a quiet cycle makes no array); anything else
        # goes on to the exact per-kind check below.
        if not np.count_nonzero(flags):
            return
        k = N_KERNEL_KINDS
        act = flags[:k]
        for i in np.flatnonzero(act):
            self.record(EventKind(int(i)), cycle, float(flags[k + i]))

    def ingest(self, flags: NDArray, cycle0: int) -> None:
        """Record a block of cycles at once, from a rollout.

        Vectorised: episodes are found with numpy; only the newest ``capacity`` become objects.

        Args:
            flags: (steps, 2K): each cycle's activity flags, then its values.
            cycle0: The cycle of the first row.
        """
        k = N_KERNEL_KINDS
        steps = flags.shape[0]
        if steps == 0:
            return
        active = flags[:, :k] != 0
        values = flags[:, k : 2 * k]
        cols: list[tuple[int, NDArray, NDArray, NDArray]] = []
        for i in np.flatnonzero(active.any(axis=0)):
            a = active[:, i]
            self._cycles[i] += int(a.sum())
            self._peak[i] = max(self._peak[i], float(values[a, i].max()))
            edges = np.diff(np.concatenate([[0], a.astype(np.int8), [0]]))
            starts = np.flatnonzero(edges == 1)
            ends = np.flatnonzero(edges == -1)
            peaks = _run_peaks(values[:, i], starts, ends)
            ev = self._open[i]
            runs_on = False
            if starts[0] == 0 and ev is not None and ev.cycle + ev.cycles == cycle0:
                ev.cycles += int(ends[0])  # the block continues the open episode
                ev.value = max(ev.value, float(peaks[0]))
                runs_on = int(ends[0]) == steps
                starts, ends, peaks = starts[1:], ends[1:], peaks[1:]
            self._open[i] = ev if runs_on else None  # still running at the end of the block
            if len(starts):
                cols.append((int(i), starts, ends, peaks))
        if not cols:
            return
        kinds = np.concatenate([np.full(len(c[1]), c[0]) for c in cols])
        starts = np.concatenate([c[1] for c in cols])
        ends = np.concatenate([c[2] for c in cols])
        peaks = np.concatenate([c[3] for c in cols])
        np.add.at(self._episodes, kinds, 1)
        self._total += len(kinds)
        order = np.lexsort((kinds, starts))
        self.dropped += max(0, len(order) - self.capacity)
        keep = set(order[-self.capacity :].tolist())
        made: dict[int, SafetyEvent] = {}
        for j in order[-self.capacity :]:
            made[int(j)] = self._event(
                int(kinds[j]), cycle0 + int(starts[j]), int(ends[j] - starts[j]), float(peaks[j])
            )
            self._push(made[int(j)])
        for i, st, en, pk in cols:  # the newest episode of a kind stays open if it runs on
            if en[-1] != steps:
                continue
            j = int(np.flatnonzero((kinds == i) & (starts == st[-1]))[0])
            ev = made.get(j) if j in keep else None
            self._open[i] = ev or self._event(
                i, cycle0 + int(st[-1]), int(en[-1] - st[-1]), float(pk[-1])
            )

    def _event(self, kind: int, cycle: int, cycles: int, value: float) -> SafetyEvent:
        return SafetyEvent(EventKind(kind), cycle, cycle * self.cycle_time, cycles, value)

    def _new(self, kind: EventKind, cycle: int, cycles: int, value: float) -> None:
        ev = self._event(int(kind), cycle, cycles, value)
        self._episodes[int(kind)] += 1
        self._total += 1
        self._open[int(kind)] = ev
        self._push(ev)

    def _push(self, ev: SafetyEvent) -> None:
        if len(self._ring) == self.capacity:
            self.dropped += 1
        self._ring.append(ev)

    # ------------------------------------------------------------------ reading
    @property
    def events(self) -> list[SafetyEvent]:
        """The kept events, oldest first."""
        return sorted(self._ring, key=lambda e: (e.cycle, int(e.kind)))

    def count(self, kind: EventKind) -> int:
        """Episodes of ``kind`` so far (exact, including dropped ones).

        Args:
            kind: The event.

        Returns:
            The number of episodes.
        """
        return int(self._episodes[int(kind)])

    def cycles(self, kind: EventKind) -> int:
        """Cycles in which ``kind`` was active (exact).

        Args:
            kind: The event kind counted.

        Returns:
            The number of cycles.
        """
        return int(self._cycles[int(kind)])

    @property
    def total(self) -> int:
        """Episodes of all kinds so far (exact, including dropped ones): a counter kept as
        events are recorded, so reading it costs nothing."""
        return self._total

    def summary(self) -> dict[str, Any]:
        """Counts per kind (episodes, cycles, peak value) for experiment outputs.

        Returns:
            By kind name (only the kinds that occurred): ``events``, ``cycles`` and ``peak``.
        """
        kinds = {
            k.name: {
                "events": int(self._episodes[k]),
                "cycles": int(self._cycles[k]),
                "peak": float(self._peak[k]),
            }
            for k in EventKind
            if self._episodes[k] or self._cycles[k]
        }
        return {"events": self.total, "dropped_from_buffer": self.dropped, "by_kind": kinds}

    def __len__(self) -> int:
        return len(self._ring)

    def __repr__(self) -> str:
        parts = [f"{k.name}={int(self._episodes[k])}" for k in EventKind if self._episodes[k]]
        return f"EventLog({', '.join(parts) or 'empty'}, dropped={self.dropped})"
