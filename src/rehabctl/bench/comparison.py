"""Compute per tick of every controller of the comparison study (``rehabctl bench``): the cells
of :mod:`rehabctl.experiments.comparison.timing` (how they are timed is said there), run and
shown as a table. Numbers depend on the machine and its load: compare methods within one run.
"""

from __future__ import annotations

from ..experiments.comparison.timing import CELLS, time_cell

__all__ = ["CELLS", "run", "table", "time_cell"]


def run(quick: bool = False, cells=CELLS) -> list[dict]:
    """Time every cell of the comparison (:func:`time_cell`).

    Args:
        quick: Shorter trials and timings (passed to :func:`time_cell`).
        cells: The (task, method) pairs to time; default all of ``CELLS``.

    Returns:
        One :func:`time_cell` row per cell.
    """
    return [time_cell(t, m, quick=quick) for t, m in cells]


def table(results: list[dict]):
    """A rich table of :func:`run`'s results.

    Args:
        results: The rows of :func:`run`.

    Returns:
        A :class:`rich.table.Table` (ns per tick).
    """
    from rich.table import Table

    t = Table(title="comparison controllers — ns per tick from C (lower is better)")
    for col in ("task", "method", "median", "p99", "worst", "Python", "iterations"):
        t.add_column(col, justify="left" if col in ("task", "method") else "right")

    def f(x):
        return "—" if x is None else f"{x:.0f}"

    for r in results:
        its = (
            f"{r['iterations_mean']:.2f} (max {r['iterations_max']}/{r['iterations_cap']})"
            if "iterations_mean" in r
            else "0"
        )
        t.add_row(
            r["task"],
            r["method"],
            f(r["c_median_ns"]),
            f(r["c_p99_ns"]),
            f(r["c_worst_ns"]),
            f(r["python_kernel_ns"]),
            its,
        )
    return t
