"""``rehabctl bench`` as a library: every benchmark of one run, and its tables.

:func:`run` gathers the step timings (:mod:`.runner`), the whole trials (:mod:`.trials`), the
paper 002 controller tick (:mod:`.cobot`), the safety layer (:mod:`.safety_timing`), the
comparison's controllers (:mod:`.comparison`) and the cohort throughput
(:mod:`.cohort_throughput`); :func:`tables` renders them.
"""

from __future__ import annotations

from typing import Any

from rich.table import Table

from . import cobot, runner, trials
from . import cohort_throughput as sessions_bench
from . import comparison as comparison_bench
from . import safety_timing as safety_bench
from .rich_tables import number


def run(
    case: list[str] | None = None, quick: bool = False, comparison: bool = True
) -> dict[str, Any]:
    """Every benchmark of ``rehabctl bench``, on this machine, in one run.

    Args:
        case: Only these step cases (then nothing else is timed); None: every case and the
            trials, the cobot tick, the safety layer, the comparison and the cohorts.
        quick: Fewer iterations (a smoke run).
        comparison: Also time the comparison study's controllers (per tick).

    Returns:
        The results by part: ``steps``, ``overheads``, ``trials``, ``cobot_tick``, ``safety``,
        ``comparison``, ``cohort_throughput`` (the JSON of ``rehabctl bench --json``).
    """
    results = runner.run(case or None, quick=quick)
    trial_results = (
        [] if case else [fn(duration=3.0 if quick else 30.0) for fn in trials.TRIALS.values()]
    )
    cobot_step = {} if case else cobot.step_timing(number=500 if quick else 5000)
    safety_results = [] if case else safety_bench.run(quick=quick)
    compare = [] if case or not comparison else comparison_bench.run(quick=quick)
    sessions_results = [] if case else sessions_bench.run(quick=quick)
    return {
        "steps": results,
        "overheads": runner.overheads(results),
        "trials": trial_results,
        "cobot_tick": cobot_step,
        "safety": safety_results,
        "comparison": compare,
        "cohort_throughput": sessions_results,
    }


def tables(payload: dict[str, Any]) -> list:
    """The printable parts of a run, in order: the step table, the same-run overhead lines,
    then the tables of the parts that ran.

    Args:
        payload: The result of :func:`run`.

    Returns:
        Rich tables and text lines.
    """
    parts: list = [_step_table(payload["steps"])]
    parts += [runner.overhead_line(row) for row in payload["overheads"]]
    if payload["trials"]:
        parts.append(_trial_table(payload["trials"]))
    if payload["cobot_tick"]:
        parts.append(_cobot_table(payload["cobot_tick"]))
    if payload["safety"]:
        parts.append(safety_bench.table(payload["safety"]))
    if payload["comparison"]:
        parts.append(comparison_bench.table(payload["comparison"]))
    if payload["cohort_throughput"]:
        parts.append(sessions_bench.table(payload["cohort_throughput"]))
    return parts


def _step_table(results: list[dict]) -> Table:
    """ns per step of every case, with the targets and their verdicts."""
    table = Table(title="rehabctl bench — ns per step (lower is better)")
    for col in (
        "case",
        "n",
        "k",
        "backend",
        "C step",
        "C law",
        "Python kernel",
        "Python step()",
        "numpy oracle",
        "oracle/step",
        "targets",
    ):
        if col in ("case", "targets"):
            table.add_column(col, no_wrap=True, min_width=18 if col == "case" else 10)
        else:
            table.add_column(col, justify="left" if col == "backend" else "right")
    for r in results:
        table.add_row(
            r["case"],
            str(r["n"]),
            str(r["k"]),
            r["backend"],
            number(r["c_ns"]),
            number(r.get("c_law_ns")),
            f"{r['python_kernel_ns']:.0f}",
            f"{r['python_step_ns']:.0f}",
            number(r["numpy_oracle_ns"]),
            number(r["speedup_vs_oracle"], suffix="×"),
            _targets_cell(r),
        )
    return table


def _trial_table(trial_results: list[dict]) -> Table:
    """Wall time of the whole trials against simulated time."""
    tt = Table(title="whole trials (1 kHz)")
    for col in ("trial", "simulated [s]", "wall [s]", "× real time", "targets"):
        tt.add_column(col, justify="left" if col in ("trial", "targets") else "right")
    for r in trial_results:
        tt.add_row(
            r["trial"],
            f"{r['simulated_s']:g}",
            f"{r['wall_s']:.3f}",
            f"{r['x_real_time']:.0f}",
            _targets_cell(r),
        )
    return tt


def _cobot_table(cobot_step: dict) -> Table:
    """µs of the paper 002 controller tick and its parts."""
    ct = Table(title="paper 002 controller tick from Python (µs)")
    ct.add_column("part", no_wrap=True)
    ct.add_column("µs", justify="right")
    for key, val in cobot_step.items():
        if isinstance(val, float):
            ct.add_row(key.removesuffix("_us"), f"{val:.2f}")
    return ct


_TARGET_LABELS = {
    "c_ns": "C",
    "c_law_ns": "C law",
    "python_step_ns": "step()",
    "speedup_vs_oracle": "oracle",
    "x_real_time": "real time",
}


def _targets_cell(r: dict) -> str:
    """e.g. 'C ≤ 2000 ✓, step() ≤ 4000 ✓' from the case's targets and verdicts."""
    parts = []
    for key, bound in r.get("targets", {}).items():
        ok = r["meets_targets"].get(key)
        mark = "?" if ok is None else ("✓" if ok else "✗")
        op = "≥" if key in runner.LOWER_BOUNDS else "≤"
        unit = "×" if key in runner.LOWER_BOUNDS else ""
        parts.append(f"{_TARGET_LABELS.get(key, key)} {op} {bound:g}{unit} {mark}")
    return ", ".join(parts) or "—"
