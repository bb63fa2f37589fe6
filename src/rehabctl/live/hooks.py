"""Hooks by which layers above the live app plug into it, so that the app never imports them.

* :func:`register_respondent` — a user study (:mod:`rehabctl.study`, a layer above) registers
  how its questionnaire is asked on the live page; :meth:`rehabctl.live.app.LiveApp.
  questionnaire` calls that factory. The study registers it when its respondents module is
  imported.

This module imports nothing (it is imported by the study package on its import).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

_respondent: list[Callable[..., Any]] = []


def register_respondent(factory: Callable[..., Any]) -> None:
    """Set the factory of the page's questionnaire respondent.

    Args:
        factory: ``factory(page, timeout, cancel)`` → a respondent, where ``page`` is a viser
            client or server handle, ``timeout`` [s] or None, and ``cancel`` an event or None.
    """
    if not callable(factory):
        raise TypeError(f"'factory' must be callable, got {factory!r}")
    _respondent[:] = [factory]


def respondent_factory() -> Callable[..., Any] | None:
    """The registered factory, or None when no study has registered one.

    Returns:
        The factory, or None.
    """
    return _respondent[0] if _respondent else None
