"""Who answers the questionnaire after a condition: one small interface, several
implementations.

* :class:`TerminalRespondent` — a person at the terminal (rich prompts). Interactive (a TTY)
  it asks again after an invalid answer; fed from a pipe or a file it stops at the first
  invalid or missing answer (:class:`~rehabctl.study.questionnaire.AnswerError`: one line),
  and since nothing of that condition's questionnaire was stored the study resumes at it.
* :class:`VirtualRespondent` — the virtual participant's answer model
  (:mod:`rehabctl.study.virtual`).
* :class:`rehabctl.study.page.PageRespondent` — on a viser page, the live app's
  (``LiveApp.questionnaire()``): a modal with one button per rating (sliders for long
  scales) and Submit.

Every implementation returns raw answers; the runner validates them
(:meth:`~rehabctl.study.questionnaire.Questionnaire.validate`) before anything is stored.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from rich.console import Console
from rich.markup import escape

from ..errors import RehabctlError
from .protocol import Condition
from .questionnaire import AnswerError, Questionnaire
from .virtual import AnswerModel


class StudyStopped(RehabctlError):
    """The person (or the operator) stopped the study — on the live page's *Stop study*, say.
    What was committed stays; the condition in progress is run again on resume (as the next
    attempt) and an unanswered questionnaire is asked again."""


@dataclass(frozen=True)
class ConditionContext:
    """What a respondent may know about the condition just finished."""

    study: str
    participant: str
    condition: Condition
    position: int  # 0-based position in the participant's order
    total: int  # number of conditions
    measures: list[dict] = field(default_factory=list)  # of the condition's repetitions


class Respondent(Protocol):
    #: stored with every answer: "terminal", "virtual", "live", …
    kind: str

    def answer(self, questionnaire: Questionnaire, context: ConditionContext) -> Mapping[str, Any]:
        """One rating per item (validated by the caller).

        Args:
            questionnaire: the questionnaire to answer.
            context: the condition just finished.

        Returns:
            Item key → raw answer.
        """
        ...


class VirtualRespondent:
    """Answers from the measured effort and error (:class:`~rehabctl.study.virtual.AnswerModel`)."""

    kind = "virtual"

    def __init__(self, model: AnswerModel) -> None:
        self.model = model

    def answer(self, questionnaire: Questionnaire, context: ConditionContext) -> dict[str, float]:
        """The answer model's ratings for the condition's measured repetitions.

        Args:
            questionnaire: the questionnaire to answer.
            context: the condition just finished (its measures and id are used).

        Returns:
            Item key → rating on the scale.
        """
        return self.model.answer(questionnaire, context.measures, context.condition.id)


class TerminalRespondent:
    """Asks each item on the terminal (module doc).

    Args:
        console: where the questions go (default: a rich console on stdout).
        read: reads one answer line given the prompt (default: ``console.input``, i.e. stdin);
            EOFError means no more input.
        retry: ask again after an invalid answer (default: whether stdin is a terminal).
    """

    kind = "terminal"

    def __init__(
        self,
        console: Console | None = None,
        read: Callable[[str], str] | None = None,
        retry: bool | None = None,
    ) -> None:
        self.console = console or Console()
        self.read = read or (lambda prompt: self.console.input(prompt))
        self.retry = sys.stdin.isatty() if retry is None else bool(retry)

    def answer(self, questionnaire: Questionnaire, context: ConditionContext) -> dict[str, float]:
        """Ask every item in turn (module doc).

        Args:
            questionnaire: the questionnaire to ask.
            context: the condition just finished (shown in the heading).

        Returns:
            Item key → rating on the scale.

        Raises:
            AnswerError: end of input, or an invalid answer when not retrying.
        """
        c, sc = self.console, questionnaire.scale
        c.print(
            f"\n[bold]Questionnaire[/] after condition {context.position + 1}/{context.total} "
            f"({escape(context.condition.label)}) — participant {escape(context.participant)}",
            highlight=False,
        )
        c.print(f"Rate each item on {sc.describe()}.", highlight=False)
        out: dict[str, float] = {}
        for it in questionnaire.items:
            lo, hi = it.anchors
            c.print(
                f"[bold]{escape(it.label)}[/]: {escape(it.question)}  "
                f"({sc.low:g} = {escape(lo)}, {sc.high:g} = {escape(hi)})",
                highlight=False,
            )
            while True:
                try:
                    line = self.read(f"  {it.key} > ")
                except EOFError:
                    raise AnswerError(
                        f"no answer for {it.key!r} (end of input): nothing of this questionnaire "
                        "was stored; run the same command again to answer it"
                    ) from None
                try:
                    out[it.key] = sc.check(it.key, line.strip())
                    break
                except AnswerError as exc:
                    if not self.retry:
                        raise
                    c.print(f"  [red]{escape(str(exc))}[/] — try again", highlight=False)
        return out


def _page_respondent(page, timeout, cancel):
    """The questionnaire on a live page (:class:`rehabctl.study.page.PageRespondent`)."""
    from .page import PageRespondent

    return PageRespondent(page, timeout, cancel)


def _register_with_the_live_app() -> None:
    """The live app asks a study's questionnaire through this hook (it never imports study)."""
    from ..live.hooks import register_respondent

    register_respondent(_page_respondent)


_register_with_the_live_app()
