"""Argument checking shared by the public classes (errors name the parameter)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import NonFiniteInputError, ParameterError


def vector(name: str, value: ArrayLike, size: int | None = None, *, finite: bool = True) -> NDArray:
    """``value`` as a float64 1-D array (a copy), checked for length and finiteness.

    Args:
        name: The parameter's name, used in the error message.
        value: The value to convert; a scalar becomes a length-1 array.
        size: The required length, or None for any length.
        finite: Whether NaN/inf are rejected.

    Returns:
        A new float64 array of shape (size,) (or the value's own length).

    Raises:
        ParameterError: ``value`` is not numeric, not 1-D, of the wrong length, or not finite.
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name!r} must be an array of numbers, got {value!r}") from exc
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ParameterError(f"{name!r} must be a 1-D array, got shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise ParameterError(f"{name!r} must have length {size}, got length {arr.shape[0]}")
    if finite and not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name!r} must be finite, got {arr}")
    return arr


def positive_vector(name: str, value: ArrayLike, size: int | None = None) -> NDArray:
    """``value`` as a float64 1-D array (a copy), finite and > 0 element-wise.

    Args:
        name: The parameter's name, used in the error message.
        value: The value to convert.
        size: The required length, or None for any length.

    Returns:
        A new float64 array, every element > 0.

    Raises:
        ParameterError: As :func:`vector`, or an element is ≤ 0.
    """
    arr = vector(name, value, size)
    if np.any(arr <= 0.0):
        raise ParameterError(f"{name!r} must be > 0 element-wise, got {arr}")
    return arr


def scalar(
    name: str,
    value: Any,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
    high_open: bool = False,
    allow_inf: bool = False,
) -> float:
    """``value`` as a float within [low, high] (open ends where asked).

    Args:
        name: The parameter's name, used in the error message.
        value: The value to convert with ``float()``.
        low: The lower bound.
        high: The upper bound.
        low_open: Whether ``low`` itself is excluded.
        high_open: Whether ``high`` itself is excluded.
        allow_inf: Whether ±inf is accepted (NaN never is).

    Returns:
        The value as a float.

    Raises:
        ParameterError: ``value`` is not a number, is NaN (or inf unless allowed), or is out of
            range.
    """
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name!r} must be a number, got {value!r}") from exc
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise ParameterError(f"{name!r} must be finite, got {x}")
    below = x <= low if low_open else x < low
    above = x >= high if high_open else x > high
    if below or above:
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        raise ParameterError(f"{name!r} must be in {lo}{low}, {high}{hi}, got {x}")
    return x


def time_step(value: Any, name: str = "dt") -> float:
    """A time step [s]: a finite number > 0, else a ParameterError naming it (run-time path:
    one float conversion and one comparison).

    Args:
        value: The time step [s].
        name: The parameter's name, used in the error message.

    Returns:
        The time step as a float [s].

    Raises:
        ParameterError: ``value`` is not a finite number > 0.
    """
    try:
        h = float(value)
    except (TypeError, ValueError):
        h = math.nan
    if not 0.0 < h < math.inf:
        raise ParameterError(f"{name!r} must be a finite time step > 0 s, got {value!r}")
    return h


def positive(name: str, value: Any, *, allow_inf: bool = False) -> float:
    """``value`` as a float > 0.

    Args:
        name: The parameter's name, used in the error message.
        value: The value to convert with ``float()``.
        allow_inf: Whether +inf is accepted.

    Returns:
        The value as a float.

    Raises:
        ParameterError: ``value`` is not a number, is NaN (or inf unless allowed), or is ≤ 0.
    """
    return scalar(name, value, low=0.0, low_open=True, allow_inf=allow_inf)


def runtime_vector(name: str, value: ArrayLike, size: int) -> NDArray:
    """A run-time input: wrong shape is a ParameterError, NaN/inf a NonFiniteInputError.

    Args:
        name: The input's name, used in the error message.
        value: The input; not copied when it already is a float64 array.
        size: The required length.

    Returns:
        ``value`` as a float64 array of shape (size,).

    Raises:
        ParameterError: The shape is not (size,).
        NonFiniteInputError: An element is NaN or inf.
    """
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (size,):
        raise ParameterError(f"{name!r} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteInputError(name, f"got {arr}")
    return arr


class Checked(property):
    """A float attribute checked on every set by :func:`scalar` (a value out of ``low``/``high``,
    NaN or a non-number raises :class:`~rehabctl.errors.ParameterError` naming it, and the old
    value stays) — a property, so ``fget``/``fset`` work as on any other.

    The value lives where its owner keeps it: in the instance attribute ``slot`` when given
    (e.g. a buffer the hot path reads directly), otherwise through the owner's ``_get(name)`` /
    ``_set(name, value)`` (a slot of a kernel's parameter vector). Document it with an attribute
    docstring under the assignment::

        class Spring:
            stiffness = Checked("stiffness", low=0.0, slot="_k")
            \"\"\"K [N/m].\"\"\"

    Args:
        name: The parameter's name (in error messages, and the owner's key for ``_get``/``_set``).
        low, high, low_open: The accepted range, as in :func:`scalar`.
        slot: The instance attribute holding the value, or None for ``_get``/``_set``.
    """

    def __init__(
        self,
        name: str,
        *,
        low: float = -math.inf,
        high: float = math.inf,
        low_open: bool = False,
        slot: str | None = None,
    ) -> None:
        def check(value: Any) -> float:
            return scalar(name, value, low=low, high=high, low_open=low_open)

        if slot is None:

            def fget(obj: Any) -> float:
                return obj._get(name)

            def fset(obj: Any, value: Any) -> None:
                obj._set(name, check(value))

        else:

            def fget(obj: Any) -> float:
                return getattr(obj, slot)

            def fset(obj: Any, value: Any) -> None:
                setattr(obj, slot, check(value))

        super().__init__(fget, fset)
        self.name, self.slot = name, slot
