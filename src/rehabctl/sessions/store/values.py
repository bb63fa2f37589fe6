"""What the store accepts: the vocabularies (sides, sources, assistance), the pseudonymous code
pattern, JSON-ready values (NaN/inf as null) and the checks of a repetition's series columns."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..._json import jsonable
from ...errors import ParameterError

SIDES = ("left", "right", "both", "none", "unknown")
SOURCES = ("cli", "cohort", "live", "api")
ASSISTANCE = ("fixed", "adaptive")
_CODE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.:/-]{0,63}$")


def _finite_json(d: Mapping[str, Any]) -> dict:
    """JSON-ready copy (numpy → Python) with NaN/±inf as None (JSON has no NaN; PostgreSQL
    refuses it)."""

    def conv(x):
        if isinstance(x, np.ndarray):
            x = x.tolist()
        elif isinstance(x, np.generic):
            x = x.item()
        if isinstance(x, dict):
            return {str(k): conv(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [conv(v) for v in x]
        if isinstance(x, float) and not math.isfinite(x):
            return None
        return jsonable(x)

    return conv(dict(d))


def _check_series(series: Mapping[str, Any]) -> dict[str, np.ndarray]:
    if not isinstance(series, Mapping) or not series:
        raise ParameterError("'series' must be a non-empty mapping of column name -> 1-D array")
    cols, n = {}, None
    for name, values in series.items():
        arr = np.asarray(values)
        if arr.ndim != 1 or arr.dtype.kind not in "fiub":
            raise ParameterError(f"series column {name!r} must be a 1-D numeric array")
        if n is None:
            n = len(arr)
        if len(arr) != n:
            raise ParameterError(f"series column {name!r} has {len(arr)} rows, expected {n}")
        cols[str(name)] = arr
    for need in ("t", "x_1", "x_2", "x_3"):
        if need not in cols:
            raise ParameterError(f"the series needs a {need!r} column")
    return cols
