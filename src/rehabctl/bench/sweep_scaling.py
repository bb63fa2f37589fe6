"""The sweep engine measured (``rehabctl bench --case engine``): scaling and per-task overhead.

* :func:`scaling` — wall time of the cobot-fixture sweep (:mod:`rehabctl.experiments.
  cobot_fixture`: the χ × δ grid, the light proxy and the assist/resist trials; ``quick``: 2
  repetitions of shortened trials) on 1 worker (in this process) and on 2 local worker
  processes, for each start method, and on a local Ray with 2 CPUs (started before the
  timing, as a running cluster), best of ``repeat`` rounds that run every variant in turn
  (so a change of the machine's load hits all variants alike; the load is recorded). The time includes starting and
  stopping the pool and every worker's set-up (building its trial runner — MuJoCo model,
  controller, kernels loaded from the cache — and, for spawn and Ray, importing rehabctl),
  i.e. what a user waits for. The speed-up is t(1) / t(2) from the same run. On a loaded
  machine wall times measure the scheduler more than the engine, so the CPU time of each
  local run (this process and its workers) is recorded too: CPU(1) / (CPU(2) / 2) is the
  speed-up an idle 2-core machine would show if the workers' work divided evenly.
* :func:`overhead` — the cost of the engine itself: ``n`` empty tasks on a warm pool (local:
  fork and spawn; Ray: a local Ray with 2 CPUs), per task, and the time to start each engine.
* :func:`extrapolate` — the wall time of a sweep of ``n`` tasks of ``task_s`` seconds on ``W``
  workers from those numbers: ``start + ceil(n / W) · (task_s + overhead)``.

The machine is shared: run it when it is quiet, repeat, and compare the ratios of one run.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from typing import Any

from ..engine import LocalExecutor, RayExecutor, Task, per_worker, ray_available
from ..engine.task import clear_worker_state
from .rich_tables import new_table, number

_CPU_FIELDS = ("user", "system", "children_user", "children_system")


def noop(i: int) -> int:
    """An empty task.

    Args:
        i: Any value.

    Returns:
        ``i``.
    """
    return i


def _sweep_config(quick: bool):
    from ..experiments import cobot_fixture as cf

    cfg = cf.default_config()
    if quick:
        cfg = replace(cfg, repetitions=2, laps=0.3)
    return replace(cfg, convergence_check=False)


def scaling(
    quick: bool = False, repeat: int = 2, methods: tuple[str, ...] = ("fork", "spawn")
) -> dict[str, Any]:
    """t(1 worker) / t(2 workers) of the cobot-fixture sweep (module doc).

    Args:
        quick: 2 repetitions of shortened trials instead of the full sweep.
        repeat: Rounds of every variant; the best counts.
        methods: The local pools' start methods.

    Returns:
        The sweep's description, trial count, simulated seconds, the 1-worker times [s], the
        load averages, ``two_workers`` (one row per start method and Ray: times [s],
        ``speedup``, ``cpu_bound_speedup``), ``cores``, ``repeat`` and ``ray_error`` (None
        when Ray was measured).
    """
    from ..experiments import cobot_fixture as cf

    cfg = _sweep_config(quick)
    specs = cf.trial_specs(cfg)
    tasks = [Task(s.label, cf.run_trial, (cfg, s)) for s in specs]
    per_worker(cf.TrialRunner, cfg)  # kernels compiled (and the runner built) before timing

    timer = _SweepTimer(tasks, repeat)
    local = {"1 worker": lambda: LocalExecutor(1)}
    local.update({m: (lambda m=m: LocalExecutor(2, start_method=m)) for m in methods})
    times, load = timer.rounds(local)
    out = timer.rows(times)
    t1, t1_first = min(times["1 worker"]), times["1 worker"][0]
    ray_rows, ray_load, ray_error = _ray_rounds(timer)
    load += ray_load
    out += ray_rows
    sim = len(specs) * cf.trial_duration(cfg, per_worker(cf.TrialRunner, cfg).path.length)
    return {
        "sweep": f"cobot-fixture, {len(specs)} trials ({'quick' if quick else 'full'})",
        "trials": len(specs),
        "simulated_s": sim,
        "t1_s": t1,
        "t1_first_s": t1_first,
        "load_average_1min": load,
        "trial_s": t1 / len(specs),
        "two_workers": out,
        "cores": os.cpu_count(),
        "repeat": repeat,
        "ray_error": ray_error,
    }


class _SweepTimer:
    """Times the sweep's ``tasks`` on executors, in ``repeat`` rounds, and keeps the CPU time
    of every run (per variant, over all rounds) for the CPU-bound speed-up."""

    def __init__(self, tasks: list[Task], repeat: int) -> None:
        self.tasks = tasks
        self.repeat = repeat
        self.cpu: dict[str, list[float]] = {}

    def once(self, make, name: str = "") -> float:
        """One run of the sweep on the executor ``make()`` builds: its wall time [s]."""
        clear_worker_state()  # every run builds its runners inside the timing
        c0, t0 = os.times(), time.perf_counter()
        with make() as ex:
            ex.map(self.tasks)
        wall, c1 = time.perf_counter() - t0, os.times()
        # CPU seconds of this process and of its (joined) worker processes; Ray's workers are
        # not children of this process, so their CPU time is not in it
        used = sum(getattr(c1, f) - getattr(c0, f) for f in _CPU_FIELDS)
        self.cpu.setdefault(name, []).append(used)
        return wall

    def rounds(self, variants: dict) -> tuple[dict[str, list[float]], list[float]]:
        """``repeat`` rounds of every variant in turn, so that a change of the machine's load
        hits all of them alike; the 1-minute load average after each round."""
        times: dict[str, list[float]] = {k: [] for k in variants}
        load = []
        for _ in range(self.repeat):
            for name, make in variants.items():
                times[name].append(self.once(make, name))
            load.append(os.getloadavg()[0])
        return times, load

    def rows(self, times: dict[str, list[float]]) -> list[dict[str, Any]]:
        """One row per variant other than "1 worker": its times and speed-ups against it."""
        t1 = min(times["1 worker"])
        c1 = min(self.cpu["1 worker"][-self.repeat :])
        return [
            {
                "start_method": name,
                "t1_s": t1,
                "t2_s": min(ts),
                "t2_first_s": ts[0],
                "speedup": t1 / min(ts),
                "runs_s": ts,
                "t1_runs_s": times["1 worker"],
                # load-independent: CPU of 1 worker / (CPU of the 2-worker run / 2) — the
                # speed-up on an idle 2-core machine if the workers' work divides evenly
                "cpu_bound_speedup": None if name == "ray" else c1 / (min(self.cpu[name]) / 2),
            }
            for name, ts in times.items()
            if name != "1 worker"
        ]


def _ray_rounds(timer: _SweepTimer) -> tuple[list[dict[str, Any]], list[float], str | None]:
    """The Ray rounds, after the local pools (no fork with Ray's threads): 1 worker and a
    running local Ray with 2 CPUs (started outside the timing, shut down after if started
    here). Returns (rows, load averages, error); no rows when Ray is missing or cannot start.
    """
    if not ray_available():
        return [], [], "Ray is not installed"
    import ray

    started, error = _start_ray()
    if error is not None:
        return [], [], error
    try:
        # the Ray workers live on between rounds: the first builds their runners, the
        # later ones find them built (as on a long-running cluster); both are reported
        times, load = timer.rounds(
            {"1 worker": lambda: LocalExecutor(1), "ray": lambda: RayExecutor(workers=2)}
        )
        return timer.rows(times), load, None
    finally:
        if started:
            ray.shutdown()


def _start_ray() -> tuple[bool, str | None]:
    """Start a local Ray with 2 CPUs unless one runs: (started here, error). Ray's start can
    time out on an overloaded machine; the bench then reports the error in its results and
    tables and keeps the local numbers, instead of losing the whole run."""
    import ray

    if ray.is_initialized():
        return False, None
    try:
        ray.init(num_cpus=2, include_dashboard=False, logging_level="warning")
    except Exception as exc:  # Ray raises a bare Exception on a start-up timeout
        text = str(exc).strip()
        return False, f"{type(exc).__name__}: {text.splitlines()[0] if text else ''}"
    return True, None


def _per_task(ex, n: int) -> tuple[float, float]:
    """(start-up s: the first map of 2 tasks, per-task ms of ``n`` empty tasks on the warm
    engine)."""
    t0 = time.perf_counter()
    ex.map([Task(f"w{i}", noop, (i,)) for i in range(2)])
    start = time.perf_counter() - t0
    t0 = time.perf_counter()
    ex.map([Task(f"t{i}", noop, (i,)) for i in range(n)])
    return start, 1e3 * (time.perf_counter() - t0) / n


def overhead(n: int = 400) -> list[dict[str, Any]]:
    """Per-task overhead and start-up of the engines on empty tasks (module doc).

    Args:
        n: The number of empty tasks timed on each warm engine.

    Returns:
        One row per engine (local fork, local spawn, in process, Ray when installed):
        ``start_s``, ``per_task_ms``, ``total_s``, or ``error`` when Ray could not start.
    """
    rows = []
    for method in ("fork", "spawn"):
        t0 = time.perf_counter()
        with LocalExecutor(2, start_method=method) as ex:
            start, per = _per_task(ex, n)
        rows.append(
            {
                "engine": f"local ({method})",
                "workers": 2,
                "start_s": start,
                "per_task_ms": per,
                "total_s": time.perf_counter() - t0,
            }
        )
    rows.append(
        {
            "engine": "in process",
            "workers": 1,
            "start_s": 0.0,
            "per_task_ms": _per_task(LocalExecutor(1), n)[1],
            "total_s": None,
        }
    )
    if ray_available():
        import ray

        t0 = time.perf_counter()
        started, error = _start_ray()
        init = time.perf_counter() - t0
        if error is not None:
            rows.append({"engine": "ray (local, 2 CPUs)", "workers": 2, "error": error})
            return rows
        try:
            start, per = _per_task(RayExecutor(workers=2), n)
        finally:
            if started:
                ray.shutdown()
        rows.append(
            {
                "engine": "ray (local, 2 CPUs)",
                "workers": 2,
                "start_s": init + start,
                "per_task_ms": per,
                "total_s": time.perf_counter() - t0,
            }
        )
    return rows


def extrapolate(n: int, task_s: float, workers: int, per_task_ms: float, start_s: float) -> float:
    """Wall time [s] of ``n`` tasks of ``task_s`` s on ``workers`` (module doc).

    Args:
        n: The number of tasks.
        task_s: Each task's duration [s].
        workers: The number of workers.
        per_task_ms: The engine's overhead per task [ms].
        start_s: The engine's start-up [s].

    Returns:
        start_s + ceil(n / workers) · (task_s + per_task_ms / 1000) [s].
    """
    return start_s + math.ceil(n / workers) * (task_s + per_task_ms / 1e3)


#: the cohort of the docs' extrapolation: patients, trials per patient, cluster sizes
COHORT = (1000, 10, (2, 16, 64, 256))


def cohort(result: dict[str, Any]) -> list[dict[str, Any]]:
    """A 1000-patient cohort (10 cobot-fixture trials per patient, one task per patient) on W
    Ray workers, from this run: τ = the wall time per trial on each of the 2 Ray workers of the
    scaling run (everything included: the trial, the engine, the workers' set-up spread over
    the sweep), the Ray start-up of the overhead run, ``extrapolate`` with that τ. Assumes each
    added worker as fast as these two (no shared-memory contention beyond what 2 showed).

    Args:
        result: ``{"scaling": scaling(...), "overhead": overhead(...)}``.

    Returns:
        One row per cluster size of ``COHORT`` (``trial_s``, ``wall_s`` [s]); [] when Ray
        was not measured.
    """
    s = result["scaling"]
    ray_row = next((r for r in s["two_workers"] if r["start_method"] == "ray"), None)
    ray_over = next((r for r in result["overhead"] if r["engine"].startswith("ray")), None)
    if ray_row is None or ray_over is None or "error" in ray_over:
        return []
    patients, trials, sizes = COHORT
    tau = 2 * ray_row["t2_first_s"] / s["trials"]  # cold workers: set-up included
    return [
        {
            "patients": patients,
            "trials_per_patient": trials,
            "workers": w,
            "trial_s": tau,
            "wall_s": extrapolate(patients, trials * tau, w, 0.0, ray_over["start_s"]),
        }
        for w in sizes
    ]


def run(quick: bool = False) -> dict[str, Any]:
    """:func:`scaling`, :func:`overhead` and the :func:`cohort` extrapolation.

    Args:
        quick: The quick sweep and 100 instead of 400 empty tasks.

    Returns:
        ``{"scaling": ..., "overhead": ..., "cohort": ...}``.
    """
    out = {"scaling": scaling(quick=quick), "overhead": overhead(100 if quick else 400)}
    out["cohort"] = cohort(out)
    return out


def tables(result: dict[str, Any]):
    """The tables ``rehabctl bench --case engine`` prints.

    Args:
        result: The result of :func:`run`.

    Returns:
        Three rich tables: the scaling, the engine overhead and the cohort extrapolation.
    """
    from rich.table import Table

    s = result["scaling"]
    t = new_table(
        f"engine scaling: {s['sweep']}, best of {s['repeat']} rounds (first)",
        ("2 workers on", "1 worker [s]", "2 workers [s]", "speed-up", "CPU-bound", "≥ 1.7×"),
    )
    for row in s["two_workers"]:
        t.add_row(
            row["start_method"],
            f"{row['t1_s']:.1f}",
            f"{row['t2_s']:.1f} ({row['t2_first_s']:.1f})",
            f"{row['speedup']:.2f}×",
            number(row["cpu_bound_speedup"], ".2f", "×"),
            "✓" if row["speedup"] >= 1.7 else "✗",
        )
    o = new_table(
        "engine overhead: empty tasks on a warm engine",
        ("engine", "workers", "start-up [s]", "per task [ms]"),
    )
    for row in result["overhead"]:
        if "error" in row:  # the engine could not start (the reason is in the last column)
            o.add_row(row["engine"], str(row["workers"]), "—", f"— ({row['error']})")
            continue
        o.add_row(
            row["engine"], str(row["workers"]), f"{row['start_s']:.2f}", f"{row['per_task_ms']:.3f}"
        )
    if s.get("ray_error"):
        t.caption = f"ray: not measured ({s['ray_error']})"
    c = Table(title="a 1000-patient cohort (10 trials each) on Ray, extrapolated from this run")
    for col in ("workers", "s per trial", "wall"):
        c.add_column(col, justify="right")
    for row in result.get("cohort", []):
        c.add_row(str(row["workers"]), f"{row['trial_s']:.2f}", f"{row['wall_s'] / 3600:.2f} h")
    return t, o, c
