"""A person runs a study in the live app: ``rehabctl study run PROTOCOL --participant ID
--live`` (docs/study.md, "Running").

:class:`LiveSource` is the runner's :class:`~rehabctl.study.runner.RepetitionSource` for a
person on the live app's robot (:class:`rehabctl.live.app.LiveApp`):

1. at a condition's first repetition it waits for a driving tab, applies the condition's
   parameters χ, δ, m, b and F_a and *holds* them (:meth:`LiveApp.hold`: sliders disabled,
   changes from the page refused, mode and path fixed), switches the robot to the exercise on
   the protocol's path (through the controlled stop every switch takes) and starts it;
2. it cuts the person's movement into repetitions — one lap of the path each, the sessions
   layer's rule (:mod:`rehabctl.live.laps`) — from the loop's records, and hands each lap to
   the runner as the sessions' series (100 Hz) with the measures computed as for a simulated
   repetition (:func:`rehabctl.sessions.measures.compute` and the study's force measures), so
   the runner records it exactly as it records a simulated one (series + measures, one
   transaction);
3. after the condition's last repetition it stops the robot (held at rest while the person
   answers) and the questionnaire is asked on the page (:class:`LiveRespondent`, the page's
   modal, :class:`~rehabctl.study.page.PageRespondent`).

The page gets a *Study* folder (:class:`StudyPanel`): study, participant, condition i of n
and its parameters, repetition j of k and the lap's progress, *Pause* / *Resume* (a stop:
the lap in progress is not recorded and starts again on resume) and *Stop study* (the robot
stops; the condition in progress is given up — its recorded repetitions stay — and is run
again as the next attempt when the study resumes; an open questionnaire closes unanswered).

Where the path is: the protocol's exercise path is moved rigidly (translated, not rotated)
so that it is centred in the live workspace (the centre of its constraints and safety box)
and passes through the handle's home position, where the robot starts (the live
constraints pass through it too): centred first, then shifted by the few centimetres that
put its point nearest to the home position on it. It must fit the safety box. The series are
stored in the exercise's own frame (the translation subtracted; stated in each repetition's
parameters), so the measures use the exercise's reference as for every repetition of that
exercise.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import RehabctlError
from ..sessions import measures as _measures
from ..sessions.exercises import Exercise
from ..sessions.simulate import RECORD_HZ, RepetitionResult
from .in_app_data import (  # noqa: F401  (re-exported: where they were)
    LIVE_NAMES,
    MARGIN,
    SYMBOLS,
    check_live,
    lap_series,
    live_parameters,
    place,
)
from .measures import force_measures
from .protocol import Protocol
from .questionnaire import Questionnaire
from .respondents import ConditionContext, StudyStopped
from .runner import Progress, run_participant
from .store import ParticipantRecord, StudyStore


# ----------------------------------------------------------------------------- the page
class StudyPanel:
    """The *Study* folder on the live page (module doc): progress, Pause/Resume, Stop."""

    def __init__(self, app: Any, title: str, on_pause: Callable, on_stop: Callable) -> None:
        gui = app.server.gui
        self.app = app
        with gui.add_folder("Study", order=-100.0):
            self.title = gui.add_markdown(title)
            self.progress = gui.add_markdown("preparing…")
            self.lap = gui.add_markdown("")
            self.pause_btn = gui.add_button("Pause")
            self.stop_btn = gui.add_button("Stop study", color="red")
        self._pause, self._stop = on_pause, on_stop
        self.pause_btn.on_click(self._on_pause)
        self.stop_btn.on_click(self._on_stop)
        self._shown_pct = -1

    def _driver(self, event) -> bool:
        ok = event.client_id is not None and event.client_id == self.app.driver
        if not ok and event.client is not None:
            event.client.add_notification(
                "Watching", "Only the driving tab runs the study.", auto_close_seconds=4.0
            )
        return ok

    def _on_pause(self, event) -> None:
        if self._driver(event):
            self._pause()

    def _on_stop(self, event) -> None:
        if self._driver(event):
            self._stop()

    def show(self, text: str) -> None:
        """Show the study's progress.

        Args:
            text: Markdown.
        """
        self.progress.content = text

    def show_lap(self, fraction: float | None, note: str = "") -> None:
        """Show the lap in progress (updated every 5 %) or a note.

        Args:
            fraction: how much of the lap is done, in [0, 1]; None: no lap, show ``note``.
            note: Markdown shown with (or, without a lap, instead of) the percentage.
        """
        if fraction is None:
            self._shown_pct = -1
            if self.lap.content != note:  # the data thread calls this at 10 Hz
                self.lap.content = note
            return
        pct = int(100 * fraction)
        if pct // 5 != self._shown_pct // 5:  # every 5 %: few messages to the page
            self._shown_pct = pct
            self.lap.content = f"lap {pct} %" + (f" · {note}" if note else "")


def describe_params(values: dict[str, float]) -> str:
    """Live parameter values in words, for the page.

    Args:
        values: live app parameter name (a key of :data:`SYMBOLS`) → value.

    Returns:
        ``"<symbol> = <value> <unit>"`` per parameter, comma-separated.
    """
    return ", ".join(f"{SYMBOLS[k][0]} = {v:g} {SYMBOLS[k][1]}" for k, v in values.items())


# ----------------------------------------------------------------------------- the source
class LiveSource:
    """A person's repetitions in the live app (module doc).

    Args:
        app: the running :class:`rehabctl.live.app.LiveApp`.
        protocol: the study's protocol.
        exercises: the conditions' exercises (:meth:`Protocol.bind`).
        participant: the enrolment (code, order).
        poll: seconds between checks of the stop request while waiting.
    """

    session_source = "live"

    def __init__(
        self,
        app: Any,
        protocol: Protocol,
        exercises: dict[str, Exercise],
        participant: ParticipantRecord,
        poll: float = 0.1,
    ) -> None:
        from ..live.laps import LapCutter

        cfg = app.loop.cfg
        self.app, self.protocol, self.exercises = app, protocol, exercises
        self.participant, self.poll = participant, float(poll)
        self.values = check_live(exercises, cfg.kappa, cfg.fixture_max_force)
        base = next(iter(exercises.values())).arc_path
        half = np.asarray(cfg.workspace_half)
        self.path, self.offset = place(base, app.loop.home_grip, app.loop.center, half)
        self.every = round(1000.0 / RECORD_HZ)
        self.cutter = LapCutter(self.path.length, self.path.closed, every=self.every)
        self.stopped = threading.Event()
        self.paused = False
        self._laps: queue.Queue[NDArray] = queue.Queue()
        self._where = ""
        self.panel = StudyPanel(
            app,
            f"**Study {protocol.study}** · participant {participant.code}",
            self.toggle_pause,
            self.stop,
        )
        app.row_taps.append(self._tap)

    # ------------------------------------------------------------------ page actions
    def toggle_pause(self) -> None:
        """Pause (a controlled stop; the lap in progress starts again) or resume."""
        if self.stopped.is_set():
            return
        self.paused = not self.paused
        self.app.loop.send("stop" if self.paused else "start")
        self.panel.pause_btn.label = "Resume" if self.paused else "Pause"
        self.panel.show_lap(
            None, "paused: the lap in progress starts again on Resume" if self.paused else ""
        )

    def stop(self) -> None:
        """Stop the study (module doc)."""
        self.stopped.set()
        self.app.loop.send("stop")
        self.cutter.disarm()
        self.panel.show(
            f"{self._where}  \n**study stopped**: what was recorded is kept; run the same "
            "command again to resume"
        )
        self.panel.show_lap(None)

    def _tap(self, rows: NDArray) -> None:
        """The app's data thread: new records → laps."""
        for lap in self.cutter.feed(rows):
            self._laps.put(lap)
        if self.cutter.state == "lap":
            self.panel.show_lap(self.cutter.fraction)
        elif self.cutter.state == "ready" and not self.paused:
            self.panel.show_lap(None, "press Start to go on" if self._robot_stopped() else "")

    def _robot_stopped(self) -> bool:
        s = self.app.loop.snapshot()
        return s is not None and s["safety_mode"][0] != 0 and not s["pending"][0]

    # ------------------------------------------------------------------ the runner's side
    def _wait(self, cond: Callable[[], Any], what: str):
        while True:
            v = cond()  # None or False: not yet
            if v is not None and v is not False:
                return v
            if self.stopped.is_set():
                raise StudyStopped(f"the study was stopped on the page {what}")
            time.sleep(self.poll)

    def _begin(self, cid: str, position: int) -> None:
        n = len(self.participant.order)
        cond = self.protocol.condition(cid)
        values = self.values[cid]
        self._where = (
            f"condition **{position + 1} of {n}**: {cid} ({cond.label})  \n"
            f"{describe_params(values)} — fixed for this condition"
        )
        if self.app.driver is None:
            self.panel.show(f"{self._where}  \nwaiting for a tab to drive…")
        self._wait(lambda: self.app.driver is not None, "while waiting for a driving tab")
        while not self._laps.empty():
            self._laps.get_nowait()
        self.cutter.arm(time.perf_counter())  # before the switch: its stop is after this
        self.app.hold(values, f"study {self.protocol.study}, condition {cid}")
        self.app.exercise_on(self.path)
        self.paused = False
        self.panel.pause_btn.label = "Pause"
        reply = self.app.loop.send("start")
        if reply[0] != "ok":
            raise RehabctlError(f"the robot did not start: {reply[1]}")

    def run(self, condition: str, position: int, index: int) -> RepetitionResult:
        """Repetition ``index`` of ``condition``: the person's next lap (module doc).

        Args:
            condition: the condition's id.
            position: the condition's 0-based position in the participant's order.
            index: the repetition's 0-based index (0 sets the condition up on the page).

        Returns:
            The lap as a repetition: series, parameters, measures, safety events.

        Raises:
            StudyStopped: the study was stopped on the page.
            RehabctlError: the robot did not start.
        """
        if self.stopped.is_set():
            raise StudyStopped("the study was stopped on the page")
        k = self.protocol.repetitions
        if index == 0:
            self._begin(condition, position)
        self.panel.show(f"{self._where}  \nrepetition **{index + 1} of {k}**")
        t0 = time.perf_counter()
        lap = self._wait(self._next_lap, "during a repetition")
        ex = self.exercises[condition]
        values = self.values[condition]
        series = lap_series(lap, self.path, self.offset, values["assist"], self.every)
        meas = _measures.compute(series, ex.reference, channel=ex.channel, travel=ex.travel)
        meas.update(force_measures(series))
        if index == k - 1:  # the condition's last: hold the robot for the questionnaire
            self.cutter.disarm()
            self.app.loop.send("stop")
            self.panel.show(f"{self._where}  \ndone: **questionnaire** (the robot is held)")
            self.panel.show_lap(None)
        patient_share = float(np.mean(series["hand"] > 0.5))
        c = ex.controller
        params = {
            "mode": "live",
            "controller": {
                "kind": "fixture",
                **{key: c[key] for key in c},
                "loop": f"live app, {self.app.loop.robot_name} (rehabctl.live)",
            },
            "live": {
                "robot": self.app.loop.robot_name,
                "offset_m": self.offset.tolist(),
                "driver": "mouse"
                if patient_share == 0
                else ("simulated patient" if patient_share == 1 else "mixed"),
                "simulated_patient_share": patient_share,
                "lap": {
                    "rule": "one lap: net proxy progress >= L - tolerance (rehabctl.live.laps)",
                    "length_m": self.path.length,
                    "tolerance_m": self.cutter.tolerance,
                    "rows_1khz": len(lap),
                    "interruptions": self.cutter.interruptions,
                },
                "waited_s": time.perf_counter() - t0,
            },
            "dt_s": 1e-3,
            "record_hz": RECORD_HZ,
            "study": {"position": position, "repetition": index},
        }
        events = []
        n_ev = int(np.sum(series["safety_event"]))
        if n_ev:
            k0 = int(np.argmax(series["safety_event"] > 0.5))
            events.append(
                {
                    "kind": "safety",
                    "message": f"safety filter events in {n_ev} samples, first at "
                    f"t = {series['t'][k0]:.2f} s",
                    "t": float(series["t"][k0]),
                    "data": {"samples": n_ev},
                }
            )
        return RepetitionResult(series, params, meas, events, time.perf_counter() - t0)

    def _next_lap(self) -> NDArray | None:
        try:
            return self._laps.get(timeout=self.poll)
        except queue.Empty:
            return None

    def close(self, text: str | None = None) -> None:
        """Stop cutting, give the page its controls back, say how it ended.

        Args:
            text: Markdown for the panel; None: leave it as it is.
        """
        self.cutter.disarm()
        if self._tap in self.app.row_taps:
            self.app.row_taps.remove(self._tap)
        self.app.release()
        if text:
            self.panel.show(text)
            self.panel.show_lap(None)
        self.panel.pause_btn.disabled = True
        self.panel.stop_btn.disabled = True


class LiveRespondent:
    """The questionnaire on the live page (:meth:`LiveApp.questionnaire`, asked on the tab
    driving at the time), cancelled by the source's *Stop study*."""

    kind = "live"

    def __init__(self, source: LiveSource, timeout: float | None = None) -> None:
        self.source, self.timeout = source, timeout

    def answer(self, questionnaire: Questionnaire, context: ConditionContext) -> dict[str, float]:
        """Ask the questionnaire on the page (:class:`~rehabctl.study.page.PageRespondent`).

        Args:
            questionnaire: the questionnaire to ask.
            context: the condition just finished.

        Returns:
            Item key → rating on the scale.

        Raises:
            StudyStopped: the study was stopped on the page.
            AnswerError: no answer within the timeout.
        """
        src = self.source
        if src.stopped.is_set():
            raise StudyStopped("the study was stopped on the page")
        src.panel.show(
            f"condition **{context.position + 1} of {context.total}**: "
            f"{context.condition.id} ({context.condition.label})  \n**questionnaire**"
        )
        page = src.app.questionnaire(self.timeout, cancel=src.stopped)
        return page.answer(questionnaire, context)


def run_live(
    studies: StudyStore,
    protocol: Protocol,
    participant: ParticipantRecord,
    app: Any,
    exercises: dict[str, Exercise],
    progress: Callable[[Progress], None] | None = None,
    timeout: float | None = None,
) -> list[dict]:
    """Run (or resume) ``participant`` in the live ``app`` (module doc).

    Args:
        studies: the study tables.
        protocol: the study's protocol.
        participant: the enrolment.
        app: the running :class:`rehabctl.live.app.LiveApp`.
        exercises: condition id → its exercise (:meth:`Protocol.bind`).
        progress: called with each step (:func:`~rehabctl.study.runner.run_participant`).
        timeout: seconds the page waits for each questionnaire (None: as long as it
            takes).

    Returns:
        :func:`~rehabctl.study.runner.run_participant`'s summaries.

    Raises:
        StudyStopped: stopped on the page.
    """
    source = LiveSource(app, protocol, exercises, participant)
    end = "the study was interrupted: run the same command again to resume"
    try:
        out = run_participant(
            studies, protocol, participant, source, LiveRespondent(source, timeout), progress
        )
        end = (
            f"**study {protocol.study} complete** for {participant.code}: "
            f"{len(participant.order)} conditions — thank you"
        )
        return out
    except StudyStopped:
        end = None  # the panel already says so
        raise
    finally:
        source.close(end)
