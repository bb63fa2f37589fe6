"""What the live benchmark (:mod:`.latency`) makes of its numbers, without a browser: the
cause of every loop period late by > 2 ms (:class:`OverrunTap` keeps them, :func:`classify`
names the cause), each of the benchmark's targets met or missed (:func:`verdict`), and the plain
lines the CLI prints (:func:`summary`)."""

from __future__ import annotations

import numpy as np

#: the live app's timing targets (docs/live.md): p99 of the loop's period error, periods late
#: by > 2 ms, drag-to-display latency (median) [ms]
TARGET_P99_MS = 0.2
TARGET_OVER_2MS = 0
TARGET_LATENCY_MS = 100.0


class OverrunTap:
    """Keeps, from the loop's records, every cycle that started > ``limit_ms`` late and the
    cycle before it (fed by :attr:`rehabctl.live.app.LiveApp.row_taps`)."""

    def __init__(self, limit_ms: float = 2.0) -> None:
        self.limit_ms = float(limit_ms)
        self.pairs: list[tuple[np.ndarray, np.ndarray]] = []
        #: records of ticks in [start_tick, end_tick) are looked at (None: none yet / no end)
        self.start_tick: int | None = None
        self.end_tick: float = float("inf")
        self._last: np.ndarray | None = None

    def __call__(self, rows: np.ndarray) -> None:
        from .loop import RECORD

        if len(rows) == 0:
            return
        if self.start_tick is not None:
            err = rows[:, RECORD["period_error_ms"].start]
            tick = rows[:, RECORD["tick"].start]
            inside = (tick >= self.start_tick) & (tick < self.end_tick)
            for i in np.flatnonzero((err > self.limit_ms) & inside):
                prev = rows[i - 1] if i > 0 else self._last
                if prev is not None:
                    self.pairs.append((rows[i].copy(), prev.copy()))
        self._last = rows[-1].copy()


#: why a period was late, in the order they are tested (:func:`classify`)
CAUSES = {
    "long_compute": "the cycle before computed > 1 ms of CPU time (interrupts included)",
    "not_running": "the cycle before was not running for > 1 ms (preempted, or the "
    "hypervisor ran something else)",
    "waited_for_cpu": "the sleep ended on time but the thread waited > 0.5 ms for a CPU",
    "late_wakeup": "the sleep's timer fired > 1 ms late while nothing else ran "
    "(the timer interrupt or the virtual CPU itself was delayed)",
    "other": "none of these (a stall between two measured points)",
}


def classify(row: np.ndarray, prev: np.ndarray) -> str:
    """The cause (a key of :data:`CAUSES`) of a late period, from its cycle's record and the
    one before (:data:`rehabctl.live.loop.RECORD`).

    Args:
        row: the late cycle's record.
        prev: the record of the cycle before it.

    Returns:
        The cause.
    """
    from .loop import RECORD

    def v(r, name):
        return float(r[RECORD[name].start])

    busy, cpu = v(prev, "busy_ms"), v(prev, "cpu_ms")
    if busy > 1.0 and cpu > 1.0 and cpu >= 0.5 * busy:
        return "long_compute"
    if busy > 1.0:
        return "not_running"
    if v(row, "run_delay_ms") > 0.5:
        return "waited_for_cpu"
    if v(row, "wake_late_ms") > 1.0:
        return "late_wakeup"
    return "other"


def _causes(tap) -> dict:
    """The count of each cause among the tapped late periods."""
    counts = dict.fromkeys(CAUSES, 0)
    for row, prev in tap.pairs:
        counts[classify(row, prev)] += 1
    return counts


def verdict(result: dict) -> dict:
    """Each timing target (:data:`TARGET_P99_MS` …): the value measured and whether it is met.

    Args:
        result: the benchmark's results (:func:`run`).

    Returns:
        Per target measured: ``target``, ``measured`` and ``met``.
    """
    t = result.get("timing", {})
    lat = result.get("latency", {}).get("total_ms", {})
    out = {}
    if "p99_ms" in t:
        out["period_p99"] = {
            "target": f"<= {TARGET_P99_MS} ms",
            "measured": t["p99_ms"],
            "met": t["p99_ms"] <= TARGET_P99_MS,
        }
        out["overruns_over_2ms"] = {
            "target": f"{TARGET_OVER_2MS}",
            "measured": t["over_2ms"],
            "met": t["over_2ms"] <= TARGET_OVER_2MS,
        }
    if lat:
        out["drag_to_display"] = {
            "target": f"<= {TARGET_LATENCY_MS:g} ms (median)",
            "measured": lat["median"],
            "met": lat["median"] <= TARGET_LATENCY_MS,
        }
    return out


def summary(result: dict) -> str:
    """A few plain lines: each target met or missed, and why (printed by the CLI).

    Args:
        result: the benchmark's results (:func:`run`).

    Returns:
        The lines, joined by newlines.
    """
    lines = [
        f"rehabctl live benchmark: robot {result['robot']}, {result['seconds']:g} s, "
        f"{result['scheduler']}, memory {result.get('realtime', {}).get('memory', '?')}",
    ]
    la = result.get("load_average")
    if la:
        lines.append(
            f"machine: load average {la[0]:.2f} (1 min) / {la[1]:.2f} (5 min), "
            f"hypervisor steal {result.get('hypervisor_steal_s', 0):.2f} s"
        )
    t, f = result.get("timing", {}), result.get("floor", {})
    names = {
        "period_p99": "loop period error p99",
        "overruns_over_2ms": "loop periods > 2 ms late",
        "drag_to_display": "drag -> display latency",
    }
    for key, v in result.get("verdict", {}).items():
        m = v["measured"]
        ms = (
            f"{m:.3f} ms"
            if key == "period_p99"
            else (f"{m:.0f} ms" if key != "overruns_over_2ms" else f"{m}")
        )
        lines.append(
            f"  {'MET   ' if v['met'] else 'MISSED'} {names[key]}: {ms} (target {v['target']})"
        )
    if t:
        lines.append(
            f"loop: {t.get('periods', 0)} periods, p50 {t.get('p50_ms', 0):.3f} / p99 "
            f"{t.get('p99_ms', 0):.3f} / p99.9 {t.get('p999_ms', 0):.3f} ms, max "
            f"{t.get('max_ms', 0):.1f} ms; > 0.2 ms {t.get('over_0.2ms', 0)}, > 1 ms "
            f"{t.get('over_1ms', 0)}, > 2 ms {t.get('over_2ms', 0)}; slowest cycle "
            f"{t.get('busy_max_ms', 0):.1f} ms"
        )
    if f:
        lines.append(
            f"platform floor (same schedule, fixed 0.2 ms of work, same time): p99 "
            f"{f.get('p99_ms', 0):.3f} ms, > 1 ms {f.get('over_1ms', 0)}, > 2 ms "
            f"{f.get('over_2ms', 0)}, max {f.get('max_ms', 0):.1f} ms; sleeps > 1 ms late "
            f"{f.get('wake_late_over_1ms', 0)}, work stalls > 1 ms "
            f"{f.get('work_stalls_over_1ms', 0)}"
        )
    c = result.get("over_2ms_causes")
    if c and sum(c.values()):
        lines.append("loop periods > 2 ms late, by cause:")
        lines += [f"  {n:4d}  {k}: {CAUSES[k]}" for k, n in c.items() if n]
    lat = result.get("latency", {})
    if lat.get("parts_ms"):
        p = lat["parts_ms"]
        lines.append(
            f"latency ({lat['measured']}/{lat['drags']} drags; median ms): "
            + ", ".join(f"{k.replace('_', ' ')} {v['median']:.1f}" for k, v in p.items())
        )
        fr = lat.get("browser_frame_ms", {})
        lines.append(
            f"browser: {lat.get('browser_frames_per_s', 0):.1f} frames/s, frame time median "
            f"{fr.get('median', 0):.0f} ms, p90 {fr.get('p90', 0):.0f} ms"
        )
    if lat.get("skipped"):
        lines.append(f"latency trials skipped: {'; '.join(lat['skipped'])}")
    return "\n".join(lines)
