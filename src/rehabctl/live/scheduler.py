"""What paces the live loop: the loop's own deadlines (a simulated device) or the robot's clock.

* :class:`DeadlineScheduler` — absolute deadlines t_k = t_0 + k·Δt: sleep until ~0.2 ms before
  t_k and spin the rest (``time.sleep`` alone wakes up 50–100 µs late and jitters). A cycle that
  starts more than one period late is counted as *missed* and the schedule re-anchored (the
  simulation then runs slower than real time for that moment — never faster).
* :class:`RobotClock` — a robot's ``read()`` blocks until its next sample (libfranka hands out
  one state per millisecond and wants the command within the same cycle): the loop neither
  sleeps nor spins, it reads, computes and writes. A period longer than two cycles counts as
  missed; the device itself latches ``Fault.LATE_CYCLE`` beyond its bound.
"""

from __future__ import annotations

import time

SPIN = 2e-4  # s spun before each deadline


class DeadlineScheduler:
    """The loop's own clock (module doc).

    Args:
        dt: the period [s].
    """

    robot_paced = False

    def __init__(self, dt: float) -> None:
        self.dt = float(dt)
        self.t_next = time.perf_counter() + self.dt
        self.missed = 0

    def wait(self) -> float:
        """Sleep and spin to the next deadline.

        Returns:
            How late the sleep returned [s] (0 when there was no time to sleep).
        """
        perf = time.perf_counter
        rem = self.t_next - perf()
        wake = 0.0
        if rem > SPIN + 1e-4:
            time.sleep(rem - SPIN)
            wake = perf() - (self.t_next - SPIN)
        while perf() < self.t_next:
            pass
        return wake

    def advance(self, period: float) -> None:
        """The next deadline; re-anchored (and counted as missed) when more than a period
        behind.

        Args:
            period: the last period [s] (unused: the deadlines are absolute).
        """
        self.t_next += self.dt
        now = time.perf_counter()
        if now > self.t_next + self.dt:
            self.missed += 1
            self.t_next = now + self.dt


class RobotClock:
    """The robot's clock paces the loop (module doc).

    Args:
        dt: the robot's period [s].
    """

    robot_paced = True

    def __init__(self, dt: float) -> None:
        self.dt = float(dt)
        self.missed = 0

    def wait(self) -> float:
        """No wait: the device's ``read()`` blocks.

        Returns:
            0.0.
        """
        return 0.0

    def advance(self, period: float) -> None:
        """Count a wall-clock period of more than two cycles as missed.

        Args:
            period: the last period [s].
        """
        if period > 2.0 * self.dt:
            self.missed += 1
