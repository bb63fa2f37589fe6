"""``rehabctl bench``: ns per step from C, from Python, and of the numpy oracle, same run."""

from __future__ import annotations

import contextlib
import subprocess
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from ..kernels.codegen import _compiler
from ..kernels.timing import best_ns, compile_timing_program
from . import reference
from .cases import CASES, Case


def timing_main(
    buffers: str, n_in: str, inputs: str, loop: str, counters: str = "i, r", clock: str = "cpu_now"
) -> str:
    """The ``main`` of a C timing program: read the kernel's inputs from stdin, run ``reps``
    timed loops of ``n`` cycles (``argv[1]``, ``argv[2]``) and print the best ns per cycle.

    Args:
        buffers: The C declarations of the static buffers.
        n_in: The C name of the input count; ``inputs`` is the buffer they are read into.
        inputs: See ``n_in``.
        loop: The C text of one timed loop of ``n`` cycles (a nonzero kernel status returns
            from ``main``).
        counters: The loop counters declared with ``n`` and ``reps``.
        clock: The C clock: ``cpu_now`` (the process's CPU time) or ``now`` (wall time).

    Returns:
        The C source of ``main``.
    """
    return (
        f"\n{buffers}\n"
        "int main(int argc, char **argv) {\n"
        f"  long n = atol(argv[1]), reps = atol(argv[2]), {counters};\n"
        f'  for (i = 0; i < {n_in}; ++i) if (scanf("%lf", &{inputs}[i]) != 1) return 2;\n'
        "  double best = 1e300;\n"
        "  for (r = 0; r < reps; ++r) {\n"
        f"    double t0 = {clock}();\n"
        f"{loop}"
        f"    double dt = ({clock}() - t0) / n;\n"
        "    if (dt < best) best = dt;\n"
        "  }\n"
        '  printf("%.3f\\n", best);\n'
        "  return 0;\n"
        "}\n"
    )


# Both loops time with the process's CPU time (cpu_now): on a shared machine the time spent
# waiting for a core is not the kernel's cost; best of ``reps`` loops of ``n`` calls.
_STEP_MAIN = timing_main(
    "static double in_[BENCH_STEP_N_IN], out_[BENCH_STEP_N_OUT], work_[BENCH_STEP_SZ_WORK];",
    "BENCH_STEP_N_IN",
    "in_",
    r"""    for (i = 0; i < n; ++i) {
      if (bench_step(in_, bench_params, out_, work_)) return 3;
      for (j = 0; j < 2 * NDOF; ++j) in_[j] = out_[j]; /* feed the state back */
    }
""",
    counters="i, r, j",
)

# eq. (12) as a C user with their own integrator calls it: the ``law`` kernel on one state
_LAW_MAIN = timing_main(
    "static double in_[BENCH_LAW_N_IN], out_[BENCH_LAW_N_OUT], work_[BENCH_LAW_SZ_WORK];",
    "BENCH_LAW_N_IN",
    "in_",
    "    for (i = 0; i < n; ++i) if (bench_law(in_, bench_params, out_, work_)) return 3;\n",
)


@contextlib.contextmanager
def c_program(
    export, main: str, defines: dict[str, int], stdin: np.ndarray
) -> Iterator[Callable[[int, int], float] | None]:
    """A compiled timing program, as a context manager.

    Kernels exported with ``export(folder, "bench")``, ``main`` (after ``defines`` and
    :data:`C_HEAD`) compiled against them with the kernels' own flags.

    Args:
        export: Writes the kernels: ``export(folder, prefix)``.
        main: The C program's body.
        defines: ``#define`` values put before it.
        stdin: The numbers fed to the program.

    Yields:
        ``run(steps, repeat)`` → the ns the program prints for ``stdin`` (it may be run again
        and again, e.g. alternating with another program), or None without a C compiler.
    """
    comp = _compiler()
    if comp is None:
        yield None
        return
    with tempfile.TemporaryDirectory() as tmp:
        head = "".join(f"#define {k} {v}\n" for k, v in defines.items())
        exe = compile_timing_program(Path(tmp), comp[0], export, main, head)
        text_in = " ".join(repr(float(x)) for x in stdin)

        def run(steps: int, repeat: int) -> float:
            out = subprocess.run(
                [str(exe), str(steps), str(repeat)],
                input=text_in,
                capture_output=True,
                text=True,
                check=True,
            )
            return float(out.stdout.strip())

        yield run


def run_c(
    export, main: str, defines: dict[str, int], stdin: np.ndarray, steps: int, repeat: int
) -> float | None:
    """Export kernels, compile a timing program against them, run it once.

    Args:
        export: Writes the kernels: ``export(folder, "bench")``.
        main: The C program (after ``defines`` and :data:`C_HEAD`), compiled with the kernels'
            own flags.
        defines: ``#define`` values.
        stdin: The numbers fed to the program.
        steps: Calls per repetition.
        repeat: Repetitions (the program prints the best).

    Returns:
        The ns it prints (None without a C compiler).
    """
    with c_program(export, main, defines, stdin) as run:
        return None if run is None else run(steps, repeat)


def _step_program(case: Case):
    ctrl = case.controller
    k = ctrl.kernel("step")
    k.call(case.theta, case.dtheta, case.tau, ctrl.strength, case.dt)
    return c_program(ctrl.export_c, _STEP_MAIN, {"NDOF": ctrl.n}, k.in_buf.copy())


def _law_program(case: Case):
    ctrl = case.controller
    k = ctrl.kernel("law")
    k.call(case.theta, case.dtheta, case.tau, ctrl.strength)
    return c_program(ctrl.export_c, _LAW_MAIN, {}, k.in_buf.copy())


def time_c(case: Case, steps: int = 200_000, repeat: int = 5) -> float | None:
    """Best-of-``repeat`` ns per step of the exported step kernel in a C loop.

    Args:
        case: The benchmark case.
        steps: Steps per repetition.
        repeat: Repetitions.

    Returns:
        ns per step (None without a C compiler).
    """
    with _step_program(case) as run:
        return None if run is None else run(steps, repeat)


def time_c_law(case: Case, steps: int = 500_000, repeat: int = 5) -> float | None:
    """Best-of-``repeat`` ns per call of the exported ``law`` kernel at the case's state, in a
    C loop.

    Args:
        case: The case whose law is timed (its controller at its start state).
        steps: How many law calls one repetition makes.
        repeat: How many repetitions; the best counts.

    Returns:
        The time of one call [ns], or None when no C compiler is found.
    """
    with _law_program(case) as run:
        return None if run is None else run(steps, repeat)


def time_pair(case: Case, ref: Case, rounds: int = 3, quick: bool = False) -> dict[str, float]:
    """The C step and C law of ``case`` and ``ref`` timed in alternation, ``rounds`` times.

    (case step, ref step, case law, ref law, …): a change of the machine's load hits both
    alike.

    Args:
        case: The case.
        ref: The reference case (e.g. the law without the rules).
        rounds: Alternations.
        quick: Fewer iterations.

    Returns:
        The best of each, keys ``case/c_ns``, ``ref/c_ns``, ``case/c_law_ns``,
        ``ref/c_law_ns`` (empty without a C compiler).
    """
    steps, calls, repeat = (20_000, 50_000, 3) if quick else (200_000, 500_000, 5)
    best: dict[str, float] = {}
    with contextlib.ExitStack() as stack:
        progs = {
            ("case", "c_ns"): (stack.enter_context(_step_program(case)), steps),
            ("ref", "c_ns"): (stack.enter_context(_step_program(ref)), steps),
            ("case", "c_law_ns"): (stack.enter_context(_law_program(case)), calls),
            ("ref", "c_law_ns"): (stack.enter_context(_law_program(ref)), calls),
        }
        if any(run is None for run, _ in progs.values()):
            return {}
        for _ in range(rounds):
            for (who, key), (run, n) in progs.items():
                ns = run(n, repeat)
                name = f"{who}/{key}"
                best[name] = min(best.get(name, np.inf), ns)
    return best


def run_case(case: Case, quick: bool = False) -> dict:
    """Every figure of one case: the step kernel from Python, ``step()``, the numpy oracle,
    the C step and the C law, in the same run.

    Args:
        case: The benchmark case.
        quick: Fewer iterations.

    Returns:
        The row of the step table (ns figures, the oracle ratio, the targets and verdicts).
    """
    ctrl = case.controller
    th, dth, tau, dt = case.theta, case.dtheta, case.tau, case.dt
    n_py = 2_000 if quick else 20_000
    k = ctrl.kernel("step")
    k.call(th, dth, tau, ctrl.strength, dt)
    py_kernel = best_ns(k, n_py, 5, cpu=True)  # CPU time, as the C loops (_STEP_MAIN)
    py_step = best_ns(lambda: ctrl.step(th, dth, tau, dt), n_py, 5, cpu=True)
    ref_kw = dict(
        gamma=ctrl.strength,
        mass=case.mass,
        damping=case.damping,
        gains=case.gains,
        inverse=ctrl.inverse,
    )
    oracle = None
    if case.reference is not None:
        oracle = best_ns(
            lambda: reference.rk4_step(case.reference, th, dth, tau, dt, **ref_kw),
            max(n_py // 20, 100),
            3,
            cpu=True,
        )
    c_ns = time_c(case, steps=20_000 if quick else 200_000, repeat=3 if quick else 5)
    c_law_ns = time_c_law(case, steps=50_000 if quick else 500_000, repeat=3 if quick else 5)
    f = k.spec.function
    law = ctrl.kernel("law").spec
    out = {
        "case": case.name,
        "description": case.description,
        "n": ctrl.n,
        "k": ctrl.k,
        "backend": ctrl.backend,
        "instructions": int(f.n_instructions()),
        # the path the compiled step takes where the escape and the speed rule are 0
        "instructions_fast": None if k.spec.fast is None else int(k.spec.fast.n_instructions()),
        "c_ns": c_ns,
        "c_law_ns": c_law_ns,
        "python_kernel_ns": py_kernel,
        "python_step_ns": py_step,
        "numpy_oracle_ns": oracle,
        "law_instructions": int(law.function.n_instructions()),
        "law_instructions_fast": None if law.fast is None else int(law.fast.n_instructions()),
        "integrator": ctrl.integrator,
        "speedup_vs_oracle": None if oracle is None else oracle / py_step,
    }
    out["targets"] = dict(case.targets)
    out["meets_targets"] = meets(out, case.targets)
    return out


LOWER_BOUNDS = ("speedup_vs_oracle", "x_real_time")  # the other targets are upper bounds


def meets(result: dict, targets: dict[str, float]) -> dict[str, bool | None]:
    """Per target: met, missed, or None when the figure is unavailable (e.g. no C compiler).

    Args:
        result: A result row.
        targets: Bounds by figure (:data:`LOWER_BOUNDS` are lower bounds, the rest upper).

    Returns:
        The verdict per target.
    """
    verdict: dict[str, bool | None] = {}
    for key, bound in targets.items():
        value = result.get(key)
        if value is None:
            verdict[key] = None
        else:
            verdict[key] = value >= bound if key in LOWER_BOUNDS else value <= bound
    return verdict


def run(cases: list[str] | None = None, quick: bool = False) -> list[dict]:
    """Every case's figures (:func:`run_case`).

    For each pair of :data:`OVERHEADS` that ran, the C step and law are then timed again in
    alternation (:func:`time_pair`, 3 rounds, 2 with ``quick``) and each case reports its best
    C figures of the whole run, so the pair's ratios are same-run and best-of-N.

    Args:
        cases: Names of :data:`~rehabctl.bench.cases.CASES` (None: all).
        quick: Fewer iterations.

    Returns:
        One row per case.
    """
    names = cases or list(CASES)
    built = {name: CASES[name]() for name in names}
    results = {name: run_case(case, quick=quick) for name, case in built.items()}
    for a, b in OVERHEADS:
        if a in results and b in results:
            pair = time_pair(built[a], built[b], rounds=2 if quick else 3, quick=quick)
            for who, name in (("case", a), ("ref", b)):
                r = results[name]
                for key in ("c_ns", "c_law_ns"):
                    if f"{who}/{key}" in pair and r[key] is not None:
                        r[key] = min(r[key], pair[f"{who}/{key}"])
                r["meets_targets"] = meets(r, built[name].targets)
    return [results[name] for name in names]


#: (case, its reference case): the cost of the escape and the speed rule, on the C step, the
#: C law and the Python step; the reference is the same controller built without them
OVERHEADS = (("ellipse", "ellipse-no-rules"),)
#: the most the escape and the speed rule may add to the C step and to the C law (same run)
MAX_OVERHEAD = 0.10
_OVERHEAD_KEYS = {"c_ns": "C step", "c_law_ns": "C law", "python_step_ns": "Python step"}


def overheads(results: list[dict]) -> list[dict]:
    """Same-run ratios case/reference − 1 of the C step, C law and Python-step times.

    Args:
        results: The rows of :func:`run`.

    Returns:
        One row per pair where both ran (keys ``c_overhead``, ``c_law_overhead``,
        ``python_step_overhead``).
    """
    by = {r["case"]: r for r in results}
    out = []
    for case, ref in OVERHEADS:
        if case in by and ref in by:
            a, b = by[case], by[ref]
            row = {"case": case, "reference": ref}
            for key in _OVERHEAD_KEYS:
                if a.get(key) and b.get(key):
                    row[key.removesuffix("_ns") + "_overhead"] = a[key] / b[key] - 1.0
            out.append(row)
    return out


def overhead_line(row: dict) -> str:
    """One printed line of :func:`overheads`.

    E.g. ``ellipse / ellipse-no-rules (same run): C step 1.02× ✓, C law 1.04× ✓, Python step
    1.01×`` — the C ratios against 1 + :data:`MAX_OVERHEAD`.

    Args:
        row: A row of :func:`overheads`.

    Returns:
        The line.
    """
    parts = []
    for key, label in _OVERHEAD_KEYS.items():
        value = row.get(key.removesuffix("_ns") + "_overhead")
        if value is None:
            continue
        mark = ""
        if key != "python_step_ns":
            mark = " ✓" if value <= MAX_OVERHEAD else " ✗"
        parts.append(f"{label} {1.0 + value:.2f}×{mark}")
    limit = f"(≤ {1.0 + MAX_OVERHEAD:.2f}× in C)"
    return f"{row['case']} / {row['reference']} (same run): " + ", ".join(parts) + f" {limit}"


def trial_result(trial: str, simulated_s: float, wall_s: float, targets: dict) -> dict:
    """One row of the trial table, with its targets and the verdicts (see :func:`meets`).

    Args:
        trial: The trial's name.
        simulated_s: Simulated time [s].
        wall_s: Wall time [s].
        targets: Bounds by figure (e.g. ``x_real_time``).

    Returns:
        The row, with ``x_real_time`` and ``meets_targets``.
    """
    row = {
        "trial": trial,
        "simulated_s": simulated_s,
        "wall_s": wall_s,
        "x_real_time": simulated_s / wall_s,
        "targets": dict(targets),
    }
    row["meets_targets"] = meets(row, targets)
    return row
