"""Compute per tick of every controller of the comparison study (its "computation" measure).

For a method on a task, the controller's step kernel (its law and the integration of the
virtual dynamics; not the operator or the safety filter, which are the same for every method)
is exported as C99 and timed call by call in a C loop on the inputs of a recorded trial (each
row: the state, the internal state the controller had, the guarded force), so the iterative
methods meet the warm starts and the hard cases (the figure-eight's crossing) they meet in the
loop. Each row is timed ``passes`` times and its best is kept (interrupts hit single calls);
the result is the median, the 99th percentile and the worst row, minus the timer's own cost
measured in the same run — and, for the nearest-point search, the iterations it used
(mean, max). The graphs are unrolled: a Newton search costs its iteration cap on every call
(a hand-written loop would stop at convergence; the iterations used say how much of it a
tick needs). ``rehabctl bench`` shows the same cells (:mod:`rehabctl.bench.comparison`).
"""

from __future__ import annotations

import numpy as np

from ...kernels.timing import best_ns, time_rows


def input_rows(ctrl, trace, dt: float) -> np.ndarray:
    """The step kernel's packed inputs per tick of a recorded trial: (θ, θ̇, z_before, τ, dt)
    for a baseline, (θ, θ̇, τ, γ, dt) for VCAC.

    Args:
        ctrl: The tick controller that recorded the trial (a ``VCACTick`` or a baseline).
        trace: The trial's trace.
        dt: Control period [s].

    Returns:
        One row of kernel inputs per tick, shape (T, n_in).
    """
    steps = len(trace.t)
    dt_col = np.full((steps, 1), dt)
    if hasattr(ctrl, "gamma"):  # VCACTick
        return np.column_stack(
            [trace.theta, trace.dtheta, trace.tau, np.full((steps, 1), ctrl.gamma), dt_col]
        )
    z0 = np.asarray(ctrl.initial_state(trace.theta[0]), dtype=float).reshape(1, -1)
    z_before = np.vstack([z0, trace.z[:-1]])
    return np.column_stack([trace.theta, trace.dtheta, z_before, trace.tau, dt_col])


def time_controller(ctrl, trace, dt: float, max_rows: int = 20_000, passes: int = 5) -> dict:
    """C timing (median, p99, worst) and Python call time of ``ctrl``'s step on ``trace``.

    Args:
        ctrl: The tick controller.
        trace: A trial it ran (its inputs are replayed).
        dt: Control period [s].
        max_rows: At most this many rows are timed (evenly spread over the trial).
        passes: Each row is timed this many times; its best is kept.

    Returns:
        ``c_median_ns``, ``c_p99_ns``, ``c_worst_ns``, ``timer_overhead_ns`` (None without a C
        compiler), ``python_kernel_ns``, ``instructions``, ``rows``, ``backend`` (and
        ``iterations_mean``/``_max``/``_cap`` for an iterative search).
    """
    rows = input_rows(ctrl, trace, dt)
    if len(rows) > max_rows:
        rows = rows[np.linspace(0, len(rows) - 1, max_rows).astype(int)]
    inner = ctrl.controller if hasattr(ctrl, "gamma") else ctrl
    timing = time_rows(inner.export_c, rows, passes)
    k = inner.kernel("step")
    k.in_buf[:] = rows[len(rows) // 2]
    out = {
        "c_median_ns": None if timing is None else timing.median_ns,
        "c_p99_ns": None if timing is None else timing.p99_ns,
        "c_worst_ns": None if timing is None else timing.worst_ns,
        "timer_overhead_ns": None if timing is None else timing.timer_overhead_ns,
        "python_kernel_ns": best_ns(k, 2000, 3),
        "instructions": int(k.spec.function.n_instructions()),
        "rows": len(rows),
        "backend": inner.backend,
    }
    if "iterations" in trace.info:
        it = trace.info["iterations"]
        out["iterations_mean"] = float(np.mean(it))
        out["iterations_max"] = int(np.max(it))
        out["iterations_cap"] = int(getattr(inner, "iterations", 0))
    return out


#: (task, method) pairs timed: every method on the tasks it can express (VCAC's cost does
#: not depend on γ, so it is timed at γ = 1).
CELLS = (
    *[
        (t, m)
        for t in ("ellipse", "figure8")
        for m in ("nearest-point", "tunnel", "proxy", "penalty", "admittance", "vcac-1")
    ],
    *[(t, m) for t in ("sphere",) for m in ("nearest-point", "penalty", "vcac-1")],
    *[(t, m) for t in ("bimanual",) for m in ("penalty", "admittance", "vcac-1")],
)


def time_cell(task_name: str, method: str, cfg=None, quick: bool = False) -> dict:
    """Record a trial of ``method`` on ``task_name`` (the study's first seed) and time the
    controller on it.

    Args:
        task_name: The task's name (one of :data:`CELLS`).
        method: The method's name.
        cfg: The study's configuration; default ``ComparisonConfig()``. The seed is
            ``cfg.seed·1000 + cfg.seeds[0]`` (0 by default).
        quick: Short trials, 2000 rows and 3 passes (a smoke run).

    Returns:
        ``task``, ``method`` and the timing of :func:`time_controller`.
    """
    from . import config as ccfg
    from . import grid, methods

    cfg = cfg or ccfg.ComparisonConfig()
    if quick:
        from dataclasses import replace

        cfg = replace(
            cfg, ellipse_duration=3.0, figure8_duration=6.0, sphere_duration=3.0, settle=0.5
        )
    key = grid.TrialKey(task_name, method, cfg.seed * 1000 + cfg.seeds[0])
    if task_name == "bimanual":
        trace, _ = grid._bimanual(key, cfg)
    else:
        task = methods.task(task_name, cfg)
        _, loop = methods.loop(method, task_name, cfg)
        trace = loop.run(task.theta0, task.duration, key.seed, noise=task.data(key.seed, cfg.dt))
    ctrl, _ = methods.loop(method, task_name, cfg)
    res = time_controller(
        ctrl, trace, cfg.dt, max_rows=2000 if quick else 20_000, passes=3 if quick else 5
    )
    return {"task": task_name, "method": method, **res}
