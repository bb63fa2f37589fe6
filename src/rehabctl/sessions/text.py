"""Numbers and counts in words, for the reports and the command line of sessions and studies."""

from __future__ import annotations

import math


def counted(n: int, word: str) -> str:
    """``"1 session"``, ``"3 sessions"``: a count with its noun in the right number.

    Args:
        n: the count.
        word: the noun in the singular (the plural adds ``s``).

    Returns:
        ``"<n> <word>"`` or ``"<n> <word>s"``.
    """
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def fmt(v: float | None, digits: int = 3) -> str:
    """``v`` to ``digits`` significant digits; ``—`` for a missing or non-finite value.

    Args:
        v: the value, or None.
        digits: significant digits (``g`` format).

    Returns:
        The formatted value, or ``"—"``.
    """
    return "—" if v is None or not math.isfinite(v) else f"{v:.{digits}g}"
