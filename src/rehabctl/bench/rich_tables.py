"""The bench tables' common form: labels left-aligned, numbers right-aligned, and "—" for a
number that was not measured (None: no C compiler, no oracle, an engine that did not start)."""

from __future__ import annotations

from collections.abc import Iterable


def new_table(title: str, columns: Iterable[str], left: int = 1):
    """An empty rich table with its columns.

    Args:
        title: The table's title.
        columns: The column headers, in order.
        left: How many leading columns are labels (left-aligned); the others are numbers.

    Returns:
        The :class:`rich.table.Table`.
    """
    from rich.table import Table

    t = Table(title=title)
    for i, col in enumerate(columns):
        t.add_column(col, justify="left" if i < left else "right")
    return t


def number(x: float | None, spec: str = ".0f", suffix: str = "") -> str:
    """A number's cell: ``x`` formatted with ``spec`` and ``suffix``, or "—" if it is None.

    Args:
        x: The number, or None where it was not measured.
        spec: The format spec.
        suffix: Appended to the number (a unit, "×").

    Returns:
        The cell's text.
    """
    return "—" if x is None else f"{x:{spec}}{suffix}"
