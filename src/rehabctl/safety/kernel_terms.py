"""Symbolic pieces every safety kernel shares: branch-free selects, the per-cycle event flags,
the mode bits, the latched start of a controlled stop, and the guard's stop bits and wrench
events."""

from __future__ import annotations

import casadi as ca

from .events import N_KERNEL_KINDS, EventKind, Mode, StopReason


# ----------------------------------------------------------------------------- helpers
def _b(c: ca.SX) -> ca.SX:
    """A condition as 0/1."""
    return ca.if_else(c, 1.0, 0.0)


def _min(a, b) -> ca.SX:
    """min(a, b) as a compare and select (C99 ``fmin`` is a libm call, ~10× slower here).

    Unlike ``fmin`` it propagates a NaN in ``a``; the filter only applies it to finite values,
    or to raw inputs whose result is discarded by a guard.
    """
    return ca.if_else(a < b, a, b)


def _max(a, b) -> ca.SX:
    return ca.if_else(a > b, a, b)


def _clip(x, lo, hi) -> ca.SX:
    return _min(_max(x, lo), hi)


class Flags:
    """The per-cycle (active, value) pair of each :class:`EventKind` reported by a kernel."""

    def __init__(self) -> None:
        self.active: dict[int, ca.SX] = {}
        self.value: dict[int, ca.SX] = {}

    def set(self, kind: EventKind, cond: ca.SX, value: ca.SX | float = 1.0) -> None:
        """Report event ``kind`` this cycle when ``cond`` holds, with ``value``.

        Args:
            kind: The event.
            cond: Whether it happens (a CasADi condition).
            value: Its value (0 where ``cond`` is false; a dead branch never leaks).
        """
        self.active[int(kind)] = _b(cond)
        self.value[int(kind)] = ca.if_else(cond, value, 0.0)  # dead branch never leaks

    def merge(self, kind: EventKind, cond: ca.SX, value: ca.SX | float = 1.0) -> None:
        """Like :meth:`set`, but adds to an earlier setting of ``kind`` in the same cycle.

        Args:
            kind: The event.
            cond: Whether it happens.
            value: The value to add.
        """
        i = int(kind)
        if i not in self.active:
            self.set(kind, cond, value)
            return
        self.active[i] = _max(self.active[i], _b(cond))
        self.value[i] = self.value[i] + ca.if_else(cond, value, 0.0)

    def vector(self) -> ca.SX:
        """The flags as one vector: the activity of every kind, then every value.

        Returns:
            2 · ``N_KERNEL_KINDS`` entries, in the order of :class:`EventKind`.
        """
        k = N_KERNEL_KINDS
        act = [self.active.get(i, ca.SX(0.0)) for i in range(k)]
        val = [self.value.get(i, ca.SX(0.0)) for i in range(k)]
        return ca.vertcat(*act, *val)


def _mode_bits(mode: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    return mode < 0.5, ca.logic_and(mode > 0.5, mode < 1.5), mode > 1.5


def supervise(st: dict[str, ca.SX], bits: ca.SX, flags: Flags) -> dict[str, ca.SX]:
    """Start a controlled stop when any stop bit is set while running (latched).

    Args:
        st: The state by name.
        bits: The stop reasons (:class:`StopReason` bits) of this cycle.
        flags: The cycle's events.

    Returns:
        The state with the mode and the stop reason updated.
    """
    run, _, _ = _mode_bits(st["mode"])
    trigger = ca.logic_and(run, bits > 0.5)
    out = dict(st)
    out["mode"] = ca.if_else(trigger, float(Mode.STOPPING), st["mode"])
    out["reason"] = ca.if_else(trigger, bits, st["reason"])
    out["stop_count"] = ca.if_else(trigger, 0.0, st["stop_count"])
    flags.merge(EventKind.STOP_TRIGGERED, trigger, bits)  # at most one call triggers
    return out


def guard_stop_bits(P: dict[str, ca.SX], out: dict[str, ca.SX], stop: ca.SX) -> ca.SX:
    """The stop reasons of a guard's counters, as :class:`StopReason` bits.

    Args:
        P: The parameters (``hold``, ``stale`` cycles).
        out: The guard's counters after this cycle (``bad_w``, ``stale``, ``bad_q``).
        stop: The stop request (NaN requests a stop).

    Returns:
        Σ reason · [condition] over sensor, stale sample, reading and request.
    """
    return (
        float(StopReason.SENSOR) * _b(out["bad_w"] > P["hold"])
        + float(StopReason.STALE) * _b(out["stale"] > P["stale"])
        + float(StopReason.READING) * _b(out["bad_q"] > P["hold"])
        + float(StopReason.REQUESTED) * _b(ca.logic_not(stop < 0.5))  # NaN requests a stop
    )


def guard_events(
    flags: Flags,
    P: dict[str, ca.SX],
    out: dict[str, ca.SX],
    mag: ca.SX,
    step: ca.SX,
    new: ca.SX,
    good: ca.SX,
    n_bad: ca.SX,
    n_out: ca.SX,
    ok_q: ca.SX,
) -> None:
    """Set the guard's events of one cycle: a non-finite or out-of-range wrench in a new
    sample, clipped or rate-limited components of a good one, a stale sample, a rejected
    reading.

    Args:
        flags: The cycle's event flags (set in place).
        P: The parameters (``F`` force bound, ``dF`` change bound per cycle).
        out: The guard's counters after this cycle.
        mag: |wrench| per component.
        step: The wrench's change per component.
        new: Whether the sample is new.
        good: Whether the sample is new and finite and in range.
        n_bad: Non-finite components.
        n_out: Out-of-range components.
        ok_q: Whether the joint reading is usable.
    """
    clipped = ca.sum1(_b(mag > P["F"]))
    limited = ca.sum1(_b(ca.fabs(step) > P["dF"]))
    flags.set(EventKind.WRENCH_NONFINITE, ca.logic_and(new, n_bad > 0.5), n_bad)
    flags.set(
        EventKind.WRENCH_OUT_OF_RANGE,
        ca.logic_and(new, ca.logic_and(n_bad < 0.5, n_out > 0.5)),
        n_out,
    )
    flags.set(EventKind.WRENCH_CLIPPED, ca.logic_and(good, clipped > 0.5), clipped)
    flags.set(EventKind.WRENCH_RATE_LIMITED, ca.logic_and(good, limited > 0.5), limited)
    flags.set(EventKind.SAMPLE_STALE, ca.logic_not(new), out["stale"])
    flags.set(EventKind.READING_REJECTED, ca.logic_not(ok_q), out["bad_q"])
