"""The questionnaire on a viser page — the live app's (``LiveApp.questionnaire()``) or any
viser server — as a :class:`~rehabctl.study.respondents.Respondent`.

A modal window over the page shows each item (label, question, anchors) with one button per
rating for scales of up to 21 points (the paper's 6-point scale, the TLX's 21 marks 0, 5, …,
100) or a slider for longer ones, the answer chosen so far under each item, and *Submit*.
Buttons leave nothing pre-selected; a slider has to start somewhere, so it counts as an
answer only once it has been moved (to answer its start value, move it away and back).
Submit validates the answers (:meth:`~rehabctl.study.questionnaire.Questionnaire.validate`):
an item not yet answered keeps the modal open with the message in it; valid answers close the
modal and are returned.

The modal reaches the page in one piece, every callback already attached (it is built inside
the page's ``atomic()`` block): shown element by element, the centred modal grew and moved up
while it was built, so a click aimed at a rating during the build could land beside it, and a
click that arrived before its callback was attached was lost. The callbacks run on viser's
event loop (``async``), in the order the page sent the clicks: a rating clicked just before
*Submit* is counted by that Submit (thread-pool callbacks could run out of order). ``answer`` blocks
the calling thread (the study runner's) until then, or raises
:class:`~rehabctl.study.questionnaire.AnswerError` after ``timeout`` seconds (nothing
stored: the study resumes at this questionnaire). With ``cancel`` (an event: the live
study's *Stop study*) set meanwhile, the modal closes and
:class:`~rehabctl.study.respondents.StudyStopped` is raised (nothing stored either).
"""

from __future__ import annotations

import threading
import time
from typing import Any

from .questionnaire import AnswerError, Questionnaire
from .respondents import ConditionContext, StudyStopped

MAX_BUTTONS = 21  # ratings shown as buttons (the TLX's 21 marks); longer scales: a slider


class PageRespondent:
    """Asks on a viser page (module doc).

    Args:
        page: a ``viser.ViserServer`` (every tab sees the modal) or a ``viser.ClientHandle``
            (one tab: the live app's driving tab).
        timeout: seconds to wait for Submit (None: as long as it takes).
        cancel: an event that, once set, closes the modal and stops waiting (module doc).
    """

    kind = "live"

    def __init__(
        self, page: Any, timeout: float | None = None, cancel: threading.Event | None = None
    ) -> None:
        if not hasattr(page, "gui"):
            raise TypeError(f"'page' must be a viser server or client handle, got {page!r}")
        self.page, self.timeout, self.cancel = page, timeout, cancel
        self.modal = None  # the open modal (tests and the app may look at it)

    def answer(self, questionnaire: Questionnaire, context: ConditionContext) -> dict[str, float]:
        """Show the questionnaire as a modal and wait for a valid Submit.

        Args:
            questionnaire: the questionnaire to ask.
            context: the condition just finished (shown in the modal's title).

        Returns:
            Item key → rating on the scale.

        Raises:
            StudyStopped: ``cancel`` was set before Submit.
            AnswerError: no Submit within ``timeout``.
        """
        gui, sc = self.page.gui, questionnaire.scale
        chosen: dict[str, float] = {}
        result: dict[str, float] = {}
        done = threading.Event()
        lock = threading.Lock()
        # one piece: nothing is sent before the whole modal and its callbacks exist
        with self.page.atomic():
            modal = gui.add_modal(
                f"Questionnaire {context.position + 1}/{context.total}: {context.condition.label}"
            )
            self.modal = modal
            with modal:
                gui.add_markdown(
                    f"Rate each item ({sc.low:g} = low end, {sc.high:g} = high end), then *Submit*."
                )
                shown = {}
                for it in questionnaire.items:
                    lo, hi = it.anchors
                    gui.add_markdown(
                        f"**{it.label}** — {it.question} ({sc.low:g} = {lo}, {sc.high:g} = {hi})"
                    )
                    if sc.points <= MAX_BUTTONS:
                        options = [f"{v:g}" for v in sc.values()]
                        h = gui.add_button_group(it.label, options=options)
                        h.on_click(self._pick(it.key, chosen, lock, shown))
                    else:
                        h = gui.add_slider(it.label, sc.low, sc.high, sc.step, sc.low)
                        h.on_update(self._pick(it.key, chosen, lock, shown))
                    shown[it.key] = gui.add_markdown("*not answered yet*")
                status = gui.add_markdown("")
                submit = gui.add_button("Submit", color="green")

                @submit.on_click
                async def _(_event) -> None:
                    with lock:
                        if done.is_set():  # a second click on Submit before the modal closed
                            return
                        try:
                            valid = questionnaire.validate(chosen)
                        except AnswerError as exc:
                            status.content = f"**{exc}**"
                            return
                        result.update(valid)
                        done.set()
                    modal.close()

        if not self._wait(done):
            with lock:  # a Submit handled meanwhile wins; after this, a Submit does nothing
                answered = done.is_set() and bool(result)
                done.set()
            if answered:
                return result
            modal.close()
            if self.cancel is not None and self.cancel.is_set():
                raise StudyStopped(
                    "the study was stopped during the questionnaire: nothing of it was stored; "
                    "it is asked again when the study resumes"
                )
            raise AnswerError(
                f"no answer from the page within {self.timeout:g} s: nothing of this "
                "questionnaire was stored; it is asked again when the study resumes"
            )
        return result

    def _wait(self, done: threading.Event) -> bool:
        """Wait for Submit: False on timeout or cancel (checked every 0.1 s)."""
        if self.cancel is None:
            return done.wait(self.timeout)
        t_end = None if self.timeout is None else time.monotonic() + self.timeout
        while not done.wait(0.1):
            if self.cancel.is_set() or (t_end is not None and time.monotonic() > t_end):
                return done.is_set()
        return True

    @staticmethod
    def _pick(key: str, chosen: dict, lock: threading.Lock, shown: dict):
        """The callback of one item's buttons or slider: ``async``, so viser runs it on its
        event loop in the order of the page's messages (module doc)."""

        async def cb(event) -> None:
            value = float(event.target.value)
            with lock:
                chosen[key] = value
            shown[key].content = f"answer: **{value:g}**"

        return cb
