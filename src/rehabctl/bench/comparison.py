"""Compute per tick of every controller of the comparison study (``rehabctl bench``): the cells
of :mod:`rehabctl.experiments.comparison.timing` (how they are timed is said there), run and
shown as a table. Numbers depend on the machine and its load: compare methods within one run.
"""

from __future__ import annotations

from ..experiments.comparison.timing import CELLS, time_cell
from .rich_tables import new_table, number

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


#: The table's ns columns: header → key of a :func:`time_cell` row.
_NS_COLUMNS = {
    "median": "c_median_ns",
    "p99": "c_p99_ns",
    "worst": "c_worst_ns",
    "Python": "python_kernel_ns",
}


def table(results: list[dict]):
    """A rich table of :func:`run`'s results.

    Args:
        results: The rows of :func:`run`.

    Returns:
        A :class:`rich.table.Table` (ns per tick).
    """
    t = new_table(
        "comparison controllers — ns per tick from C (lower is better)",
        ("task", "method", *_NS_COLUMNS, "iterations"),
        left=2,
    )
    for r in results:
        its = (
            f"{r['iterations_mean']:.2f} (max {r['iterations_max']}/{r['iterations_cap']})"
            if "iterations_mean" in r
            else "0"
        )
        t.add_row(r["task"], r["method"], *(number(r[k]) for k in _NS_COLUMNS.values()), its)
    return t
