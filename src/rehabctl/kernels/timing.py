"""Timing of compiled kernels, shared by the benchmarks and the measures that report compute
per tick (the comparison study): the kernel exported as C99 and timed call by call in a C loop,
and the best-of-N wall time of a Python callable. Numbers depend on the machine and its load:
compare within one run."""

from __future__ import annotations

import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .codegen import _compiler, compile_flags

#: C prologue of a timing program: the kernel's header (``bench.h``) and a monotonic clock in ns
C_HEAD = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "bench.h"
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
                          return t.tv_sec * 1e9 + t.tv_nsec; }
/* the process's CPU time in ns: for loops of many calls on a shared machine, where the time
   the process waits for a core is not the kernel's cost (too coarse for one call) */
static double cpu_now(void) { struct timespec t; clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
                              return t.tv_sec * 1e9 + t.tv_nsec; }
"""

_PER_ROW_MAIN = r"""
static double in_[BENCH_STEP_N_IN], out_[BENCH_STEP_N_OUT], work_[BENCH_STEP_SZ_WORK];
static int cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y);
}
int main(int argc, char **argv) {
  long rows = atol(argv[1]), passes = atol(argv[2]), i, j, r;
  double *data = malloc(sizeof(double) * rows * BENCH_STEP_N_IN);
  double *best = malloc(sizeof(double) * rows), *empty = malloc(sizeof(double) * rows);
  for (i = 0; i < rows * BENCH_STEP_N_IN; ++i) if (scanf("%lf", &data[i]) != 1) return 2;
  for (i = 0; i < rows; ++i) { best[i] = 1e300; empty[i] = 1e300; }
  volatile double sink = 0.0;
  for (r = 0; r < passes; ++r) {
    for (i = 0; i < rows; ++i) {
      for (j = 0; j < BENCH_STEP_N_IN; ++j) in_[j] = data[i * BENCH_STEP_N_IN + j];
      double t0 = now();
      if (bench_step(in_, bench_params, out_, work_)) return 3;
      double t1 = now();
      double t2 = now();
      double e = now() - t2;
      sink += out_[0];
      if (t1 - t0 < best[i]) best[i] = t1 - t0;
      if (e < empty[i]) empty[i] = e;
    }
  }
  qsort(best, rows, sizeof(double), cmp);
  qsort(empty, rows, sizeof(double), cmp);
  double overhead = empty[rows / 2];
  printf("%.3f %.3f %.3f %.3f\n", best[rows / 2] - overhead,
         best[(long)(0.99 * (rows - 1))] - overhead, best[rows - 1] - overhead, overhead);
  return sink == 12345.678 ? 4 : 0;
}
"""


@dataclass
class TickTiming:
    median_ns: float
    p99_ns: float
    worst_ns: float
    timer_overhead_ns: float


def compile_timing_program(d: Path, compiler: str, export, main: str, defines: str = "") -> Path:
    """Export kernels into ``d`` and compile a timing program against them.

    The kernels are written by ``export(d, "bench")``; ``main.c`` is ``defines``, then
    :data:`C_HEAD`, then ``main``, compiled with the kernels' own flags.

    Args:
        d: The (temporary) folder to build in.
        compiler: The C compiler's command.
        export: Writes the kernels: ``export(folder, prefix) -> (c_path, h_path)``.
        main: The C program's body.
        defines: Text put before :data:`C_HEAD` (e.g. ``#define`` lines).

    Returns:
        The path of the executable.

    Raises:
        RuntimeError: The benchmark did not compile.
    """
    c_src, _ = export(d, "bench")
    (d / "main.c").write_text(defines + C_HEAD + main)
    exe = d / "bench"
    flags = compile_flags(c_src.read_text(), shared=False)
    proc = subprocess.run(
        [compiler, *flags, "-I", str(d), str(d / "main.c"), str(c_src), "-o", str(exe), "-lm"],
        capture_output=True,
        text=True,
    )
    if proc.returncode:
        raise RuntimeError(f"compiling the C benchmark failed:\n{proc.stderr[-2000:]}")
    return exe


def time_rows(export, rows: np.ndarray, passes: int = 5) -> TickTiming | None:
    """Per-call C timing of the step kernel that ``export(folder, "bench")`` writes, on the
    packed input ``rows`` (rows × n_in); None without a C compiler.

    Each row's time is the best over ``passes`` passes; the statistics are over the rows,
    less the median cost of an empty timer call.

    Args:
        export: ``export(folder, prefix) -> (c_path, h_path)``, e.g. a controller's
            ``export_c``; its ``bench_step`` kernel is timed.
        rows: The packed inputs, shape (rows, n_in).
        passes: How many times every row is timed.

    Returns:
        The median, 99th-percentile and worst time per call and the timer overhead [ns], or
        None without a C compiler.

    Raises:
        RuntimeError: The benchmark did not compile.
    """
    comp = _compiler()
    if comp is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        exe = compile_timing_program(Path(tmp), comp[0], export, _PER_ROW_MAIN)
        proc = subprocess.run(
            [str(exe), str(len(rows)), str(passes)],
            input=" ".join(repr(float(x)) for x in rows.ravel()),
            capture_output=True,
            text=True,
            check=True,
        )
    med, p99, worst, overhead = (float(x) for x in proc.stdout.split())
    return TickTiming(med, p99, worst, overhead)


def best_ns(fn, number: int, repeat: int, cpu: bool = False) -> float:
    """Best of ``repeat`` runs of ``number`` calls of ``fn``, in ns per call.

    Args:
        fn: the callable, called without arguments.
        number: calls per run.
        repeat: runs; the fastest counts.
        cpu: time with the process's CPU time (``time.process_time_ns``) instead of the wall
            clock: on a shared machine the time the process waits for a core is not ``fn``'s
            cost (a run of tens of ms at a load of 10 on 2 cores is always preempted).

    Returns:
        ns per call of the fastest run.
    """
    clock = time.process_time_ns if cpu else time.perf_counter_ns
    best = float("inf")
    for _ in range(repeat):
        t0 = clock()
        for _ in range(number):
            fn()
        best = min(best, (clock() - t0) / number)
    return best
