"""Cutting the live loop's records into repetitions: one lap of the exercise path each.

The rule is the sessions layer's (:mod:`rehabctl.sessions.simulate`,
:func:`rehabctl.sessions.measures.completion_time`): a repetition covers the distance
D = L (one lap of a path of length L) along the path, and it is complete when the progress
s(t) − s(0) of the fixture's proxy reaches D − ``tolerance`` (5 mm, the measures'
completion tolerance). Here s is the proxy's arc length from the loop's records (wrapped to
[0, L) on a closed path; it is unwrapped by taking each 1 ms step Δs modulo L into
(−L/2, L/2] — at most 0.5 mm per step at the safety layer's 0.5 m/s, far below L/2).

* A repetition counts only while the robot *runs* in *exercise* mode: a row that is
  stopping or stopped (Stop, Pause, the watchdog, a mode switch) or in another mode ends
  the lap in progress without recording it (``interruptions`` counts them); the next
  lap starts at the next running exercise row. So every recorded lap is continuous motion
  under one controller, uniformly sampled.
* A lap ends on the first row at or past the goal whose distance from the lap's first row
  is a multiple of ``every`` rows (10: at most 9 ms later), so that the repetition's 100 Hz
  series (every 10th row, :mod:`rehabctl.sessions.simulate`'s rate) holds both its first
  and its last row and the measures find the completion inside it.
* Laps follow one another: the row that completes lap k also starts lap k + 1 (a person
  goes round and round; nothing between two laps is lost).
* On a closed path a lap may start anywhere; on an open path at its start (s ≤
  ``tolerance``), since only a pass from one end to the other covers D = L.
* Progress is net: going backwards along the path undoes progress.
* :meth:`LapCutter.arm` starts cutting after a given wall-clock time and only once the
  records have shown the robot *stopped* after it — the controlled stop through which every
  mode, path or condition switch passes — so no row of a previous controller is counted.
* A lap longer than ``max_lap_s`` (10 min) is given up (bounded memory; counted).

:meth:`LapCutter.feed` takes blocks of record rows (the app's row taps, in the order the
loop wrote them) and returns the completed laps as arrays of rows (1 kHz, the
:data:`rehabctl.live.loop.RECORD` layout).
"""

from __future__ import annotations

import math
import threading

import numpy as np
from numpy.typing import NDArray

from .._validate import positive, scalar
from ..errors import ParameterError
from ..safety import Mode as SafetyMode
from ..sessions.measures import compute
from .controller import LiveMode
from .loop import RECORD

#: the sessions measures' completion tolerance [m] (``compute``'s default)
LAP_TOLERANCE = float(compute.__kwdefaults__["completion_tolerance"])
EXERCISE = int(LiveMode.EXERCISE)
RUNNING, STOPPED = int(SafetyMode.RUN), int(SafetyMode.STOPPED)


class LapCutter:
    """Cuts record rows into laps (module doc).

    Args:
        length: path length L [m].
        closed: whether the path is closed.
        tolerance: completion tolerance [m] (lap done at progress ≥ L − tolerance).
        max_lap_s: a lap taking longer is given up [s].
        every: the repetition's series keeps every ``every``-th row (10: 100 Hz, the
            sessions' rate); a lap ends on such a row (module doc).
    """

    def __init__(
        self,
        length: float,
        closed: bool,
        tolerance: float = LAP_TOLERANCE,
        max_lap_s: float = 600.0,
        every: int = 10,
    ) -> None:
        self.length = positive("length", length)
        self.closed = bool(closed)
        self.tolerance = scalar("tolerance", tolerance, low=0.0, high=0.5 * self.length)
        self.max_rows = round(positive("max_lap_s", max_lap_s) * 1e3)
        self.goal = self.length - self.tolerance
        if not isinstance(every, int) or isinstance(every, bool) or every < 1:
            raise ParameterError(f"'every' must be an integer >= 1, got {every!r}")
        self.every = every
        self._lock = threading.Lock()
        self.state = "idle"  # idle | armed | ready | lap
        self._after = math.inf
        self._rows: list[NDArray] = []
        self._n = 0
        self._s_prev = 0.0
        self.progress = 0.0  # net progress of the lap in progress [m]
        self.interruptions = 0  # laps given up (a stop, another mode, too long)
        self.laps = 0  # laps completed since arm()

    # ------------------------------------------------------------------ control
    def arm(self, after_wall: float) -> None:
        """Cut laps from the rows after ``after_wall`` (perf_counter seconds, the records'
        ``wall`` clock), once a stopped row has been seen after it (module doc).

        Args:
            after_wall: the start [s, perf_counter].
        """
        with self._lock:
            self._after = float(after_wall)
            self.state = "armed"
            self._drop()
            self.laps = 0
            self.interruptions = 0

    def disarm(self) -> None:
        """Stop cutting (the lap in progress is dropped)."""
        with self._lock:
            self.state = "idle"
            self._drop()

    @property
    def fraction(self) -> float:
        """Progress of the lap in progress in [0, 1] (0 when none is)."""
        return min(1.0, max(0.0, self.progress / self.goal)) if self.state == "lap" else 0.0

    def _drop(self) -> None:
        self._rows, self._n, self.progress = [], 0, 0.0

    def _begin(self, first: NDArray, s0: float) -> None:
        self.state, self._rows, self._n = "lap", [first], len(first)
        self._s_prev, self.progress = s0, 0.0

    def _give_up(self) -> None:
        """The lap in progress is not recorded; counted if it had got anywhere."""
        if abs(self.progress) > self.tolerance:
            self.interruptions += 1
        self.state = "ready"
        self._drop()

    # ------------------------------------------------------------------ rows
    def feed(self, rows: NDArray) -> list[NDArray]:
        """The laps completed by these rows (module doc).

        Args:
            rows: records of the loop (:data:`rehabctl.live.loop.RECORD`), shape (n, size).

        Returns:
            The rows of each lap completed, oldest first.
        """
        rows = np.asarray(rows, dtype=np.float64)
        if rows.ndim != 2 or rows.shape[1] != RECORD.size or len(rows) == 0:
            return []
        R = RECORD.slices
        out: list[NDArray] = []
        with self._lock:
            if self.state == "idle":
                return out
            wall = rows[:, R["wall"].start]
            if self.state == "armed":
                seen = np.flatnonzero(
                    (wall > self._after) & (rows[:, R["safety_mode"].start] == STOPPED)
                )
                if len(seen) == 0:
                    return out
                self.state = "ready"
                rows = rows[seen[0] :]
            ok = (rows[:, R["mode"].start] == EXERCISE) & (
                rows[:, R["safety_mode"].start] == RUNNING
            )
            s = rows[:, R["s"].start]
            i, n = 0, len(rows)
            while i < n:
                if self.state == "ready":
                    start = self._first_start(ok, s, i)
                    if start is None:
                        break
                    self._begin(rows[start : start + 1], float(s[start]))
                    i = start + 1
                    continue
                # state "lap": the run of accepted rows from i
                bad = np.flatnonzero(~ok[i:])
                stop = n if len(bad) == 0 else i + int(bad[0])
                ds = np.diff(np.r_[self._s_prev, s[i:stop]])
                if self.closed:
                    ds -= self.length * np.round(ds / self.length)
                prog = self.progress + np.cumsum(ds)
                at = (self._n + np.arange(len(prog))) % self.every == 0  # sampled rows
                done = np.flatnonzero((prog >= self.goal) & at)
                if len(done):
                    j = i + int(done[0])  # the row completing the lap
                    self._rows.append(rows[i : j + 1])
                    out.append(np.concatenate(self._rows))
                    self.laps += 1
                    if self.closed:  # the completing row starts the next lap
                        self._begin(rows[j : j + 1], float(s[j]))
                    else:  # an open path: back to its start first
                        self.state = "ready"
                        self._drop()
                    i = j + 1
                    continue
                if stop > i:
                    self._rows.append(rows[i:stop])
                    self._n += stop - i
                    self.progress = float(prog[-1])
                    self._s_prev = float(s[stop - 1])
                if self._n > self.max_rows or stop < n:  # too long, or a row not running
                    self._give_up()
                    i = stop + 1
                else:
                    i = n
        return out

    def _first_start(self, ok: NDArray, s: NDArray, i: int) -> int | None:
        cand = ok[i:] if self.closed else ok[i:] & (s[i:] <= self.tolerance)
        idx = np.flatnonzero(cand)
        return None if len(idx) == 0 else i + int(idx[0])
