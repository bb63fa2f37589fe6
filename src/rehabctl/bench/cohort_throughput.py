"""Cohort throughput: simulated repetitions per core-second (issue 13).

For each loop — the guiding fixture in the virtual loop, VCAC in the virtual loop, and the
fixture with the Franka Panda in MuJoCo — one process runs a virtual patient through ``n``
repetitions (one lap each, ~12–16 s simulated at 1 kHz) exactly as a cohort worker does
(plan, loop, measures, learning), after building the loop (not timed). Reported:

* ``reps_per_core_s`` — repetitions per CPU-second of this process (``time.process_time``: one
  core), the figure that scales with the number of workers;
* ``reps_per_core_s_with_db`` — the same including the parent's share: writing each repetition
  to a temporary SQLite store (Parquet file + fsync + one transaction);
* ``x_real_time`` — simulated seconds per wall second of the simulation alone.

Numbers depend on the machine and its load (other processes steal CPU time less than wall
time, which is why the per-core figure uses CPU time); compare ratios within one run.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

MODES = {
    "fixture-virtual": ("figure-eight", False),
    "vcac-virtual": ("ellipse", False),
    "fixture-panda": ("figure-eight", True),
}


def throughput(mode: str, repetitions: int) -> dict:
    """One mode of the module doc.

    Args:
        mode: One of ``MODES``: ``"fixture-virtual"``, ``"vcac-virtual"`` or
            ``"fixture-panda"``.
        repetitions: The number of timed repetitions (after one untimed warm-up).

    Returns:
        The mode's row: ``reps_per_core_s``, ``reps_per_core_s_with_db`` and ``x_real_time``
        (module doc), with the CPU and wall times [s], the simulated seconds per repetition
        and the database write's CPU and wall ms per repetition.
    """
    from ..sessions.exercises import BUILTIN
    from ..sessions.simulate import ExerciseRuntime, practice
    from ..sessions.store import SessionStore
    from ..sim.patient import VirtualPatient

    name, robot = MODES[mode]
    ex = BUILTIN[name]
    runtime = ExerciseRuntime.create(ex, robot)
    vp = VirtualPatient.sample(1)
    assistance = ex.assistance()
    runtime.run(VirtualPatient.sample(2), assistance)  # warm caches (paths, kernels)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    results, simulated = [], 0.0
    for _ in range(repetitions):
        r = runtime.run(vp, assistance)
        practice(vp, r)
        results.append(r)
        simulated += r.measures["duration_s"]
    cpu = time.process_time() - cpu0
    wall = time.perf_counter() - wall0
    with tempfile.TemporaryDirectory() as d:
        with SessionStore.open(Path(d) / "bench.db") as st:
            st.add_patient("B-1")
            rec = st.start_session("B-1", name, source="api")
            cpu1, wall1 = time.process_time(), time.perf_counter()
            for r in results:
                rec.add_repetition(r.series, r.params, r.measures, r.events)
            cpu_db = time.process_time() - cpu1
            wall_db = time.perf_counter() - wall1
    return {
        "mode": mode,
        "repetitions": repetitions,
        "simulated_s_per_rep": simulated / repetitions,
        "cpu_s": cpu,
        "wall_s": wall,
        "reps_per_core_s": repetitions / cpu,
        "reps_per_core_s_with_db": repetitions / (cpu + cpu_db),
        "db_write_cpu_ms_per_rep": 1e3 * cpu_db / repetitions,
        "db_write_wall_ms_per_rep": 1e3 * wall_db / repetitions,  # includes the fsyncs
        "x_real_time": simulated / wall,
    }


def run(quick: bool = False, modes: list[str] | None = None) -> list[dict]:
    """The modes of the module doc, each with its own number of repetitions.

    Args:
        quick: Fewer repetitions (4, 4, 1 instead of 20, 20, 3).
        modes: The modes to run; None for all of ``MODES``.

    Returns:
        One :func:`throughput` row per mode.
    """
    n = {"fixture-virtual": 20, "vcac-virtual": 20, "fixture-panda": 3}
    if quick:
        n = {"fixture-virtual": 4, "vcac-virtual": 4, "fixture-panda": 1}
    return [throughput(m, n[m]) for m in (modes or list(MODES))]


def table(results: list[dict]):
    """A rich table of :func:`run` results (for ``rehabctl bench``).

    Args:
        results: The rows of :func:`run`.

    Returns:
        A :class:`rich.table.Table`.
    """
    from rich.table import Table

    t = Table(title="cohort throughput — one lap per repetition, 1 kHz (higher is better)")
    cols = (
        "loop",
        "reps",
        "sim. s/rep",
        "reps per core-s",
        "with DB write",
        "DB wall ms/rep",
        "× real time",
    )
    for col in cols:
        t.add_column(col, justify="left" if col == "loop" else "right", no_wrap=col == "loop")
    for r in results:
        t.add_row(
            r["mode"],
            str(r["repetitions"]),
            f"{r['simulated_s_per_rep']:.1f}",
            f"{r['reps_per_core_s']:.2f}",
            f"{r['reps_per_core_s_with_db']:.2f}",
            f"{r['db_write_wall_ms_per_rep']:.0f}",
            f"{r['x_real_time']:.0f}",
        )
    return t
