"""Benchmark of the safety layer: ns per cycle from C, same run, same compiler flags.

Three numbers per case (best of several repetitions of a C loop that feeds the state back):

* ``filter_c_ns`` — the standalone :class:`~rehabctl.safety.SafetyFilter` (guard + limit),
* ``controller_c_ns`` — the controller's own ``step`` kernel (as ``rehabctl bench`` times it),
* ``safe_controller_c_ns`` — the one-kernel :class:`~rehabctl.safety.SafeController` cycle;
  ``overhead_c_ns`` = safe − controller is what the safety layer adds to a controller step.

The loops change the sample id every cycle and pass the command back as the joint reading,
so the filter runs its normal path (the generated code is branch-free anyway: the time does not
depend on which limits bind).
"""

from __future__ import annotations

import numpy as np

from ..safety import SafeController, SafetyConfig, SafetyFilter
from ..safety.presets import PRESETS
from . import runner
from .cases import CASES
from .rich_tables import new_table, number

_CYCLE_MAIN = runner.timing_main(
    "static double in_[BENCH_CYCLE_N_IN], out_[BENCH_CYCLE_N_OUT], work_[BENCH_CYCLE_SZ_WORK];",
    "BENCH_CYCLE_N_IN",
    "in_",
    r"""    for (i = 0; i < n; ++i) {
      if (bench_cycle(in_, bench_params, out_, work_)) return 3;
      for (j = 0; j < NS; ++j) in_[j] = out_[j];                 /* state fed back */
      in_[BENCH_CYCLE_IN_SAMPLE_ID] += 1.0;                        /* a new sample */
      for (j = 0; j < NDOF; ++j) {                                 /* reading = command */
        in_[BENCH_CYCLE_IN_THETA_M + j] = out_[BENCH_CYCLE_OUT_THETA + j];
        in_[BENCH_CYCLE_IN_DTHETA_M + j] = out_[BENCH_CYCLE_OUT_DTHETA + j];
      }
    }
""",
    counters="i, r, j",
    clock="now",
)

_FILTER_MAIN = runner.timing_main(
    """static double gin[BENCH_GUARD_N_IN], gout[BENCH_GUARD_N_OUT], lin[BENCH_LIMIT_N_IN],
    lout[BENCH_LIMIT_N_OUT], work_[BENCH_GUARD_SZ_WORK > BENCH_LIMIT_SZ_WORK ?
                                    BENCH_GUARD_SZ_WORK : BENCH_LIMIT_SZ_WORK];""",
    "BENCH_GUARD_N_IN",
    "gin",
    r"""    for (i = 0; i < n; ++i) {
      if (bench_guard(gin, bench_params, gout, work_)) return 3;
      for (j = 0; j < NS; ++j) lin[j] = gout[j];
      for (j = 0; j < NDOF; ++j) {            /* proposal: a small step of the command */
        lin[BENCH_LIMIT_IN_THETA_P + j] = gout[XOFF + j] + 1e-3 * gout[VOFF + j];
        lin[BENCH_LIMIT_IN_DTHETA_P + j] = gout[VOFF + j] + 1e-4 * gout[BENCH_GUARD_OUT_TAU + j];
      }
      if (bench_limit(lin, bench_params, lout, work_)) return 4;
      for (j = 0; j < NS; ++j) gin[j] = lout[j];
      gin[BENCH_GUARD_IN_SAMPLE_ID] += 1.0;
      for (j = 0; j < NDOF; ++j) {
        gin[BENCH_GUARD_IN_THETA_M + j] = lout[BENCH_LIMIT_OUT_THETA + j];
        gin[BENCH_GUARD_IN_DTHETA_M + j] = lout[BENCH_LIMIT_OUT_DTHETA + j];
      }
    }
""",
    counters="i, r, j",
    clock="now",
)


def time_safe_controller(
    sc: SafeController, wrench: np.ndarray, steps: int = 200_000, repeat: int = 5
) -> float | None:
    """ns per cycle of the SafeController kernel in a C loop.

    Args:
        sc: The safe controller (reset; its state starts the loop).
        wrench: The operator's wrench fed every cycle, shape (n,).
        steps: Cycles per timed run.
        repeat: Timed runs; the fastest counts.

    Returns:
        ns per cycle, or None without a C compiler.
    """
    k = sc.kernel()
    x, v = sc.command
    k.call(sc.state, wrench, 0.0, x, v, float(sc.controller.strength), 0.0, 0.0)
    lay = sc.state_layout
    return runner.run_c(
        sc.export_c, _CYCLE_MAIN, {"NS": lay.size, "NDOF": sc.n}, k.in_buf.copy(), steps, repeat
    )


def time_filter(
    filt: SafetyFilter, wrench: np.ndarray, steps: int = 200_000, repeat: int = 5
) -> float | None:
    """ns per cycle of the standalone filter (guard + limit) in a C loop.

    Args:
        filt: The safety filter (reset; its state starts the loop).
        wrench, steps, repeat: As in :func:`time_safe_controller`.

    Returns:
        ns per cycle, or None without a C compiler.
    """
    lay = filt.state_layout
    kg = filt._k_guard
    x, v = filt.command
    kg.call(filt.state, wrench, 0.0, x, v, 0.0, 0.0)
    defines = {
        "NS": lay.size,
        "NDOF": filt.n,
        "XOFF": lay.slices["x"].start,
        "VOFF": lay.slices["v"].start,
    }
    return runner.run_c(filt.export_c, _FILTER_MAIN, defines, kg.in_buf.copy(), steps, repeat)


def run_case(name: str, quick: bool = False) -> dict:
    """Time the filter, the controller and the filtered controller of one preset case.

    Args:
        name: The case's name (a key of both ``CASES`` and ``PRESETS``).
        quick: Fewer cycles (20 000 × 3 runs instead of 200 000 × 5).

    Returns:
        The case's row: ``n``, ``k``, ns per cycle from C of the filter, the controller step
        and the safe controller (None without a C compiler) and the difference of the last
        two, the safe controller's Python step [ns], and the CasADi instruction counts.
    """
    case = CASES[name]()
    cfg: SafetyConfig = PRESETS[name]()
    ctrl = case.controller
    steps, repeat = (20_000, 3) if quick else (200_000, 5)
    sc = SafeController(ctrl, cfg)
    sc.reset(case.theta)
    filt = SafetyFilter(cfg)
    filt.reset(case.theta)
    wrench = np.clip(case.tau, -0.5 * cfg.max_force, 0.5 * cfg.max_force)
    ctrl_ns = runner.time_c(case, steps=steps, repeat=repeat)
    safe_ns = time_safe_controller(sc, wrench, steps, repeat)
    filt_ns = time_filter(filt, wrench, steps, repeat)
    counter = iter(range(10**9))
    py_ns = runner.best_ns(
        lambda: sc.step(None, None, wrench, next(counter)), 2_000 if quick else 20_000, 3
    )
    return {
        "case": name,
        "n": ctrl.n,
        "k": ctrl.k,
        "filter_c_ns": filt_ns,
        "controller_c_ns": ctrl_ns,
        "safe_controller_c_ns": safe_ns,
        "overhead_c_ns": None if safe_ns is None or ctrl_ns is None else safe_ns - ctrl_ns,
        "safe_controller_python_step_ns": py_ns,
        "instructions_controller_step": int(ctrl.function("step").n_instructions()),
        "instructions_safe_cycle": int(sc.function().n_instructions()),
    }


def run(cases: list[str] | None = None, quick: bool = False) -> list[dict]:
    """Benchmark the safety layer on the preset cases (default: all of them).

    Args:
        cases: The case names; None for every preset.
        quick: Fewer cycles per timing.

    Returns:
        One :func:`run_case` row per case.
    """
    return [run_case(name, quick) for name in (cases or list(PRESETS))]


#: The table's ns columns: header → key of a :func:`run_case` row.
_NS_COLUMNS = {
    "filter": "filter_c_ns",
    "controller step": "controller_c_ns",
    "safe controller": "safe_controller_c_ns",
    "overhead": "overhead_c_ns",
}


def table(results: list[dict]):
    """A rich table of :func:`run` results (for ``rehabctl bench``).

    Args:
        results: The rows of :func:`run`.

    Returns:
        A :class:`rich.table.Table` (ns per cycle).
    """
    t = new_table(
        "rehabctl bench — safety layer, ns per cycle from C (lower is better)",
        ("case", "n", *_NS_COLUMNS),
    )
    for r in results:
        t.add_row(r["case"], str(r["n"]), *(number(r[key]) for key in _NS_COLUMNS.values()))
    return t
