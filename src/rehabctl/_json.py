"""numpy-aware conversion of nested results to JSON-ready Python objects."""

from __future__ import annotations

from typing import Any

import numpy as np


def jsonable(x: Any) -> Any:
    """Dicts, lists, numpy arrays and scalars → plain Python; non-finite floats → strings.

    Args:
        x: The object to convert; dicts, lists and tuples are converted recursively (dict keys
            become strings, tuples lists).

    Returns:
        The same structure made of plain Python objects; anything else is returned unchanged.
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.generic):
        return jsonable(x.item())
    if isinstance(x, float) and not np.isfinite(x):
        return str(x)
    return x
