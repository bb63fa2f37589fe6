"""Running a study: a participant steps through their conditions in their order; every
repetition is a session record (one transaction each), and after each condition the
questionnaire is asked, validated and stored (one transaction for all its answers).

Resuming: a condition whose answers are stored is done; one whose repetitions are all
recorded but whose questionnaire is not (an interrupted questionnaire) is asked again; one
interrupted while recording is given up (``aborted``, its repetitions kept) and run again
from its first repetition as a new attempt. So a study stopped at any moment continues at the
next condition not yet done, and nothing committed is deleted.

Where repetitions come from is a :class:`RepetitionSource`:

* :class:`SimulatedSource` — the participant's virtual patient on the exercise's loop (the
  virtual fixture/VCAC loops, or the Franka Panda in MuJoCo), as ``rehabctl session run``;
* :class:`ReplaySource` — repetitions simulated elsewhere (a worker of
  :func:`simulate_participants`), written here;
* :class:`rehabctl.study.in_app.LiveSource` — a person in the live app: each condition's
  parameters held on the page, the person's laps cut from the loop's records.

:func:`simulate_participants` runs many virtual participants in parallel on a
:mod:`rehabctl.engine` executor: each participant's course is one task (deterministic in its
seed), the parent writes it through :func:`run_participant`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol as TypingProtocol

from ..engine import Executor, LocalExecutor, Task, per_worker, task_seed
from ..errors import ParameterError, SweepError
from ..sessions.exercises import Exercise
from ..sessions.patients import restore_patient  # noqa: F401  (importable from here)
from ..sessions.simulate import ExerciseRuntime, RepetitionResult, practice
from ..sim.patient import VirtualPatient
from .measures import force_measures
from .protocol import Protocol, from_snapshot
from .respondents import ConditionContext, Respondent, VirtualRespondent
from .store import ParticipantRecord, StudyStore
from .virtual import VirtualParticipant


class RepetitionSource(TypingProtocol):
    def run(self, condition: str, position: int, index: int) -> RepetitionResult:
        """Repetition ``index`` of the condition at ``position`` (series, params, measures).

        Args:
            condition: the condition's id.
            position: the condition's 0-based position in the participant's order.
            index: the repetition's 0-based index in the condition.

        Returns:
            The repetition.
        """
        ...


class SimulatedSource:
    """The participant's virtual patient on each condition's loop (``runtimes``: condition id
    → :class:`~rehabctl.sessions.simulate.ExerciseRuntime`). The patient practises with every
    repetition (learning and slacking carry over from condition to condition)."""

    def __init__(self, patient: VirtualPatient, runtimes: dict[str, ExerciseRuntime]) -> None:
        self.patient, self.runtimes = patient, runtimes

    def run(self, condition: str, position: int, index: int) -> RepetitionResult:
        """Simulate one repetition; the patient then practises from it.

        Args:
            condition: the condition's id (a key of ``runtimes``).
            position: the condition's 0-based position in the participant's order.
            index: the repetition's 0-based index in the condition.

        Returns:
            The repetition, with the force measures added and ``params["study"]`` set.
        """
        res = self.runtimes[condition].run(self.patient, {})
        practice(self.patient, res)
        res.measures.update(force_measures(res.series))
        res.params["study"] = {"position": position, "repetition": index}
        return res


class ReplaySource:
    """Repetitions computed beforehand: ``results[position][index]``."""

    def __init__(self, results: dict[int, list[RepetitionResult]]) -> None:
        self.results = results

    def run(self, condition: str, position: int, index: int) -> RepetitionResult:
        """The stored repetition.

        Args:
            condition: the condition's id (not used: the position identifies it).
            position: the condition's 0-based position in the participant's order.
            index: the repetition's 0-based index in the condition.

        Returns:
            ``results[position][index]``.
        """
        return self.results[position][index]


@dataclass(frozen=True)
class Progress:
    """One step of :func:`run_participant`, for progress bars: ``kind`` is ``repetition``,
    ``answered``, ``skipped`` (done before) or ``aborted`` (an interrupted attempt given up)."""

    kind: str
    position: int
    condition: str
    index: int | None = None
    measures: dict | None = None
    answers: dict | None = None


def run_participant(
    studies: StudyStore,
    protocol: Protocol,
    participant: ParticipantRecord,
    source: RepetitionSource,
    respondent: Respondent,
    progress: Callable[[Progress], None] | None = None,
) -> list[dict]:
    """Run (or resume) one participant (module doc).

    Args:
        studies: the study tables.
        protocol: the study's protocol.
        participant: the enrolment (:meth:`StudyStore.enrol`).
        source: where the repetitions come from.
        respondent: who answers the questionnaire.
        progress: called with each step (repetition recorded, answered, skipped, aborted).

    Returns:
        One summary per position: ``position``, ``condition``, ``status`` (``"answered"``
        or ``"done before"``) and, when answered now, ``answers``.

    Raises:
        AnswerError: the respondent's answers are invalid (nothing of that questionnaire is
            stored).
    """
    say = progress or (lambda _p: None)
    store = studies.sessions
    runs = studies.runs(participant.id)
    out = []
    for pos, cid in enumerate(participant.order):
        attempts = [r for r in runs if r.position == pos]
        last = attempts[-1] if attempts else None
        if last is not None and last.status == "answered":
            say(Progress("skipped", pos, cid, answers=last.answers))
            out.append({"position": pos, "condition": cid, "status": "done before"})
            continue
        if last is not None and last.status == "recorded":
            run_id, session_id = last.id, last.session_id
        else:
            if last is not None and last.status == "running":
                studies.abort_run(last)
                say(Progress("aborted", pos, cid))
            run, rec = studies.start_run(
                protocol,
                participant,
                pos,
                len(attempts) + 1,
                source=getattr(source, "session_source", "cli"),
            )
            with rec:
                for k in range(protocol.repetitions):
                    res = source.run(cid, pos, k)
                    r = rec.add_repetition(res.series, res.params, res.measures, res.events)
                    say(Progress("repetition", pos, cid, k, r.measures))
            studies.mark_recorded(run.id)
            run_id, session_id = run.id, run.session_id
        measures = [r.measures for r in store.repetitions(session_id)]
        ctx = ConditionContext(
            protocol.study,
            participant.code,
            protocol.condition(cid),
            pos,
            len(participant.order),
            measures,
        )
        answers = protocol.questionnaire.validate(respondent.answer(protocol.questionnaire, ctx))
        studies.store_answers(run_id, answers, respondent.kind)
        say(Progress("answered", pos, cid, answers=answers))
        out.append({"position": pos, "condition": cid, "status": "answered", "answers": answers})
    return out


# ----------------------------------------------------------------------------- preparing
def condition_runtimes(
    exercises: dict[str, Exercise], robot: bool = False
) -> dict[str, ExerciseRuntime]:
    """One loop per condition, built (and its controller's parameters checked) before any
    repetition: a bad value fails here, before anything is written.

    Args:
        exercises: condition id → its exercise (:meth:`Protocol.bind`).
        robot: the Franka Panda in MuJoCo instead of the virtual loops.

    Returns:
        Condition id → its runtime (one per process and exercise).

    Raises:
        ParameterError: a bad controller value (the message names the condition).
    """
    out = {}
    for cid, ex in exercises.items():
        try:
            out[cid] = per_worker(_make_runtime, json.dumps(ex.to_dict(), sort_keys=True), robot)
        except ParameterError as exc:
            raise ParameterError(f"condition {cid!r}: {exc}") from exc
    return out


def _make_runtime(exercise_json: str, robot: bool) -> ExerciseRuntime:
    return ExerciseRuntime.create(Exercise.from_dict(json.loads(exercise_json)), robot)


def participant_seed(root_seed: int, index: int) -> int:
    """Seed of virtual participant ``index`` of a simulated study.

    Args:
        root_seed: the study's ``--seed``.
        index: the participant's 0-based number.

    Returns:
        :func:`~rehabctl.engine.task_seed` of the root seed and ``"participant/<index>"``.
    """
    return task_seed(int(root_seed), f"participant/{int(index)}")


def virtual_code(study: str, index: int) -> str:
    """The code of a study's virtual participant.

    Args:
        study: the study's name.
        index: the participant's 0-based number.

    Returns:
        ``"<study>/v01"`` for index 0, and so on.
    """
    return f"{study}/v{index + 1:02d}"


# ----------------------------------------------------------------------------- in parallel
@dataclass(frozen=True)
class ParticipantTask:
    """One virtual participant's whole course (picklable; the unit of parallel work)."""

    code: str
    seed: int
    protocol: dict  # Protocol.to_dict()
    exercises: dict  # condition id → Exercise.to_dict()
    order: tuple[str, ...]
    robot: bool = False


def simulate_participant(task: ParticipantTask) -> dict[int, list[RepetitionResult]]:
    """Every repetition of the participant's course, from its first condition (deterministic
    in the task; touches no database).

    Args:
        task: the participant's seed, protocol, exercises and order.

    Returns:
        Position → the condition's repetitions, in order.
    """
    protocol = from_snapshot(task.protocol)
    exercises = {cid: Exercise.from_dict(d) for cid, d in task.exercises.items()}
    vp = VirtualParticipant.sample(task.seed, protocol.virtual)
    source = SimulatedSource(vp.patient, condition_runtimes(exercises, task.robot))
    return {
        pos: [source.run(cid, pos, k) for k in range(protocol.repetitions)]
        for pos, cid in enumerate(task.order)
    }


def simulate_participants(
    studies: StudyStore,
    protocol: Protocol,
    exercises: dict[str, Exercise],
    participants: int,
    *,
    seed: int = 0,
    robot: bool = False,
    source_text: str = "",
    executor: Executor | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Enrol (or resume) ``participants`` virtual participants (codes ``<study>/v01`` …,
    seeds from ``seed`` and their number) and run them; the courses are simulated in
    parallel, in batches of twice the executor's workers, and written by the parent.

    Args:
        studies: the study tables.
        protocol: the study's protocol.
        exercises: condition id → its exercise (:meth:`Protocol.bind`).
        participants: how many virtual participants, >= 1.
        seed: the root seed of their seeds (:func:`participant_seed`).
        robot: the Franka Panda in MuJoCo instead of the virtual loops.
        source_text: the protocol's text, stored with a new study.
        executor: where to simulate; None: in this process.
        progress: called with each participant's code once written.

    Returns:
        A summary: ``study``, ``participants``, ``written`` and ``skipped`` (done before).

    Raises:
        ParameterError: ``participants`` < 1, a bad controller value, or an enrolment
            refused (:meth:`StudyStore.enrol`).
        SweepError: some courses failed (the finished ones are written first).
    """
    if not isinstance(participants, int) or isinstance(participants, bool) or participants < 1:
        raise ParameterError(f"'--participants' must be an integer >= 1, got {participants!r}")
    condition_runtimes(exercises, robot)  # fail before any write; compile once, here
    enrolled = _enrol_virtual(studies, protocol, exercises, participants, seed, source_text)
    todo = [(p, vp) for p, vp in enrolled if _unfinished(studies, p)]
    ex = executor or LocalExecutor(1)
    written = _simulate_and_write(studies, protocol, exercises, todo, robot, ex, progress)
    return {
        "study": protocol.study,
        "participants": participants,
        "written": written,
        "skipped": participants - len(todo),
    }


def _enrol_virtual(
    studies: StudyStore,
    protocol: Protocol,
    exercises: dict[str, Exercise],
    participants: int,
    seed: int,
    source_text: str,
) -> list[tuple[ParticipantRecord, VirtualParticipant]]:
    """Enrol (or resume) the virtual participants 0 … ``participants`` − 1, each with the
    model sampled from its seed: (enrolment, virtual participant) in order."""
    enrolled = []
    for i in range(participants):
        s = participant_seed(seed, i)
        vp = VirtualParticipant.sample(s, protocol.virtual)
        code = virtual_code(protocol.study, i)
        p = studies.enrol(
            protocol, code, exercises, virtual=True, model=vp.describe(), source=source_text
        )
        enrolled.append((p, vp))
    return enrolled


def _unfinished(studies: StudyStore, p: ParticipantRecord) -> bool:
    """Whether some of the participant's conditions are not answered yet."""
    runs = studies.runs(p.id)
    done = {r.position for r in runs if r.status == "answered"}
    return len(done) < len(p.order)


def _simulate_and_write(
    studies: StudyStore,
    protocol: Protocol,
    exercises: dict[str, Exercise],
    todo: list[tuple[ParticipantRecord, VirtualParticipant]],
    robot: bool,
    ex: Executor,
    progress: Callable[[str], None] | None,
) -> int:
    """Simulate the ``todo`` courses on ``ex`` in batches of twice its workers and write each
    batch's (on a failure: what finished, then the SweepError); the number written."""
    batch = max(1, 2 * ex.workers)
    proto_dict = protocol.to_dict()
    ex_dicts = {cid: e.to_dict() for cid, e in exercises.items()}
    written = 0
    for i in range(0, len(todo), batch):
        chunk = todo[i : i + batch]
        tasks = [
            Task(
                p.code,
                simulate_participant,
                (ParticipantTask(p.code, vp.seed, proto_dict, ex_dicts, tuple(p.order), robot),),
            )
            for p, vp in chunk
        ]
        try:
            results = ex.map(tasks)
        except SweepError as exc:  # write what finished, then report the failures
            results = [exc.results.get(t.key) for t in tasks]
            for (p, vp), res in zip(chunk, results, strict=True):
                if res is not None:
                    _write(studies, protocol, p, vp, res)
            raise
        for (p, vp), res in zip(chunk, results, strict=True):
            _write(studies, protocol, p, vp, res)
            written += 1
            if progress:
                progress(p.code)
    return written


def _write(studies, protocol, participant, vp: VirtualParticipant, results) -> None:
    run_participant(
        studies, protocol, participant, ReplaySource(results), VirtualRespondent(vp.answers)
    )
