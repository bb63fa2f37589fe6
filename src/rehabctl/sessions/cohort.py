"""Virtual-patient cohorts: N seeded patients × S sessions × R repetitions, fixed or adaptive
assistance, everything written to the session database.

* A cohort has a name and a root seed; patient i's seed is
  :func:`rehabctl.engine.task_seed` (root seed, ``"patient/i"``) — from the task, never from
  the order in which workers pick tasks up — so patient i is the same virtual patient under
  both conditions (paired comparison on common random numbers), on every engine and in every
  run.
* Each patient's course is an independent task: :func:`patient_course` (a top-level function
  of a :class:`PatientTask`) simulates every session and repetition of one patient, with
  assist-as-needed between repetitions (``adaptive``) or the exercise's starting assistance
  throughout (``fixed``), and returns the records; it touches no database.
* :func:`run_tasks` hands the tasks to a :mod:`rehabctl.engine` executor (local processes or
  Ray) in batches of twice its workers, so memory stays bounded and each batch's courses are
  in the database before the next batch starts; the parent writes each returned course, one
  transaction per repetition (:meth:`~rehabctl.sessions.store.SessionRecorder.add_repetition`).
* A patient (of a condition) whose course is already complete in the database is skipped, so
  an interrupted ``cohort simulate`` resumes; an incomplete course is marked ``aborted`` and
  simulated again under a fresh patient record suffix (nothing committed is ever deleted).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass

from ..engine import Executor, LocalExecutor, Task, per_worker, task_seed
from ..errors import ParameterError, SweepError
from ..sim.patient import VirtualPatient
from .adaptation import AssistAsNeeded
from .exercises import Exercise
from .simulate import ExerciseRuntime, RepetitionResult, practice
from .store import SessionStore

CONDITIONS = ("fixed", "adaptive")


def patient_seed(root_seed: int, index: int) -> int:
    """Seed of patient ``index`` of a cohort with ``root_seed`` (from the task only; the same
    for both conditions).

    Args:
        root_seed: the cohort's seed.
        index: the patient's index in the cohort.

    Returns:
        The seed (:func:`~rehabctl.engine.task_seed` of the root seed and
        ``"patient/<index>"``).
    """
    return task_seed(int(root_seed), f"patient/{int(index)}")


@dataclass(frozen=True)
class PatientTask:
    """One patient's course under one condition (picklable; the unit of parallel work)."""

    cohort: str
    index: int
    seed: int
    condition: str  # "fixed" or "adaptive"
    exercise: dict  # Exercise.to_dict()
    sessions: int
    repetitions: int
    robot: bool = False

    @property
    def code(self) -> str:
        return f"{self.cohort}/{self.index:03d}/{self.condition}"


@dataclass
class SessionResult:
    index: int
    repetitions: list[RepetitionResult]
    events: list[dict]  # adaptation events (between repetitions)


@dataclass
class CourseResult:
    task: PatientTask
    patient: dict  # VirtualPatient.describe() at the start
    sessions: list[SessionResult]


def _make_runtime(exercise_json: str, robot: bool) -> ExerciseRuntime:
    return ExerciseRuntime.create(Exercise.from_dict(json.loads(exercise_json)), robot)


def _runtime(exercise: Exercise, robot: bool) -> ExerciseRuntime:
    """One runtime per (exercise, mode) and process (kernels compiled once; every run resets
    the loop's state, so results do not depend on what ran before)."""
    return per_worker(_make_runtime, json.dumps(exercise.to_dict(), sort_keys=True), robot)


def patient_course(task: PatientTask) -> CourseResult:
    """Simulate one patient's course (module doc). Deterministic in the task.

    Args:
        task: the patient, condition, exercise and course length.

    Returns:
        The patient's starting description and every session's repetitions.
    """
    ex = Exercise.from_dict(task.exercise)
    runtime = _runtime(ex, task.robot)
    patient = VirtualPatient.sample(task.seed)
    start = patient.describe()
    aan = AssistAsNeeded(ex)
    assistance = ex.assistance()
    sessions = []
    for k in range(task.sessions):
        reps, events = [], []
        for _ in range(task.repetitions):
            res = runtime.run(patient, assistance)
            practice(patient, res)
            res.params["assistance_level"] = aan.level(assistance)
            reps.append(res)
            if task.condition == "adaptive":
                up = aan.update(assistance, res.measures)
                assistance = up.assistance
                res.params["assistance_next"] = dict(assistance)
                res.events.extend(up.events)
        sessions.append(SessionResult(k, reps, events))
    return CourseResult(task, start, sessions)


def run_tasks(fn: Callable, tasks: list, executor: Executor | None = None) -> Iterator:
    """Results of ``fn(task)`` for every task (each with a ``code``), in batches of twice the
    executor's workers (default: in this process). The only parallel call of the cohort
    runner. If some tasks of a batch fail, the finished ones are still yielded, then the
    :class:`~rehabctl.errors.SweepError` listing the failures is raised.

    Args:
        fn: a top-level (picklable) function of one task.
        tasks: the tasks, each with a unique ``code`` (the sweep key).
        executor: where to run them; None: one after the other in this process.

    Yields:
        ``fn(task)`` for each task, in task order.
    """
    ex = executor or LocalExecutor(1)
    batch = max(1, 2 * ex.workers)
    for i in range(0, len(tasks), batch):
        chunk = [Task(t.code, fn, (t,)) for t in tasks[i : i + batch]]
        try:
            results = ex.map(chunk)
        except SweepError as exc:
            yield from (exc.results[t.key] for t in chunk if t.key in exc.results)
            raise
        yield from results


def cohort_tasks(
    name: str,
    seed: int,
    exercise: Exercise,
    patients: int,
    sessions: int,
    repetitions: int,
    conditions: Iterable[str],
    robot: bool = False,
) -> list[PatientTask]:
    """The tasks of a cohort: every patient under every condition.

    Args:
        name: the cohort's name.
        seed: the cohort's root seed (:func:`patient_seed`).
        exercise: the exercise practised.
        patients: patients per condition, >= 1.
        sessions: sessions per patient, >= 1.
        repetitions: repetitions per session, >= 1.
        conditions: ``"fixed"`` and/or ``"adaptive"``.
        robot: simulate with the robot in the loop.

    Returns:
        One task per (condition, patient), condition by condition.

    Raises:
        ParameterError: an unknown condition, or a count that is not an integer >= 1.
    """
    for c in conditions:
        if c not in CONDITIONS:
            raise ParameterError(f"'assistance' must be one of {CONDITIONS} or 'both', got {c!r}")
    for label, v in (("patients", patients), ("sessions", sessions), ("repetitions", repetitions)):
        if not isinstance(v, int) or v < 1:
            raise ParameterError(f"'{label}' must be an integer >= 1, got {v!r}")
    return [
        PatientTask(
            name, i, patient_seed(seed, i), c, exercise.to_dict(), sessions, repetitions, robot
        )
        for c in conditions
        for i in range(patients)
    ]


def write_course(store: SessionStore, cohort_id: int, course: CourseResult) -> str:
    """Write one course: the patient, then each session with one transaction per repetition.

    Args:
        store: the database.
        cohort_id: the cohort's database id.
        course: the simulated course.

    Returns:
        The patient code used: the task's code, with ``#2``, ``#3``, … when an earlier,
        incomplete attempt holds it.
    """
    t = course.task
    code = t.code
    existing = {p.code for p in store.patients(cohort_id)}
    suffix = 1
    while code in existing:  # an earlier, incomplete attempt: keep it, use a new record
        suffix += 1
        code = f"{t.code}#{suffix}"
    store.add_patient(
        code,
        affected_side="unknown",
        notes=f"virtual patient {t.index} of cohort {t.cohort!r}",
        model={
            "virtual": True,
            "task": asdict(t) | {"exercise": t.exercise["name"]},
            **course.patient,
        },
        cohort_id=cohort_id,
    )
    for sess in course.sessions:
        rec = store.start_session(
            code,
            t.exercise["name"],
            operator="cohort-simulator",
            assistance=t.condition,
            condition=t.condition,
            source="cohort",
            extra={"session_index": sess.index, "cohort": t.cohort, "robot": t.robot},
        )
        for rep in sess.repetitions:
            rec.add_repetition(rep.series, rep.params, rep.measures, rep.events)
        rec.end("complete")
    return code


def completed_codes(store: SessionStore, cohort_id: int, sessions: int, repetitions: int) -> set:
    """Task codes whose whole course is in the database (complete sessions, all repetitions).

    Args:
        store: the database.
        cohort_id: the cohort's database id.
        sessions: sessions per course.
        repetitions: repetitions per session.

    Returns:
        The task codes (without a ``#n`` suffix).
    """
    by_patient: dict[str, list[bool]] = {}
    for s in store.sessions(cohort_id=cohort_id):
        ok = s.status == "complete" and s.repetitions == repetitions
        by_patient.setdefault(s.patient, []).append(ok)
    return {
        code.split("#")[0] for code, oks in by_patient.items() if len(oks) == sessions and all(oks)
    }


def simulate_cohort(
    store: SessionStore,
    name: str,
    exercise: Exercise,
    *,
    patients: int,
    sessions: int,
    repetitions: int,
    conditions: Iterable[str] = CONDITIONS,
    seed: int = 0,
    robot: bool = False,
    executor: Executor | None = None,
    progress: Callable[[PatientTask], None] | None = None,
) -> dict:
    """Run (or resume) a cohort into ``store`` (module doc).

    Args:
        store: the database.
        name: the cohort's name; an existing cohort resumes (same settings required).
        exercise: the exercise practised.
        patients: patients per condition, >= 1.
        sessions: sessions per patient, >= 1.
        repetitions: repetitions per session, >= 1.
        conditions: ``"fixed"`` and/or ``"adaptive"``.
        seed: the cohort's root seed.
        robot: simulate with the robot in the loop.
        executor: where to run the courses; None: in this process.
        progress: called with each task once its course is written.

    Returns:
        A summary: ``cohort``, ``cohort_id``, ``tasks``, ``skipped`` (already complete),
        ``written`` and ``repetitions`` (written).

    Raises:
        ParameterError: bad settings, or a cohort of this name with other settings.
    """
    conditions = list(conditions)
    tasks = cohort_tasks(name, seed, exercise, patients, sessions, repetitions, conditions, robot)
    spec = {
        "exercise": exercise.name,
        "patients": patients,
        "sessions": sessions,
        "repetitions": repetitions,
        "robot": robot,
    }
    found = store.cohort(name)
    if found is None:
        cohort_id = store.add_cohort(name, seed, spec)
    else:
        if found["seed"] != seed or any(found.get(k) != v for k, v in spec.items()):
            raise ParameterError(
                f"cohort {name!r} exists with other settings (seed {found['seed']}, "
                f"{ {k: found.get(k) for k in spec} }); choose another --cohort name"
            )
        cohort_id = found["id"]
    done = completed_codes(store, cohort_id, sessions, repetitions)
    todo = [t for t in tasks if t.code not in done]
    store.check_writable()  # fail before any simulation if the database cannot take writes
    for s in store.sessions(cohort_id=cohort_id):
        if s.status == "open":  # an interrupted run: its committed repetitions stay
            store.end_session(s.id, "aborted")
    if todo and executor is not None and executor.workers > 1:
        _runtime(exercise, robot)  # compile every kernel once, here, before the workers
    written = 0
    for course in run_tasks(patient_course, todo, executor):
        write_course(store, cohort_id, course)
        written += 1
        if progress:
            progress(course.task)
    return {
        "cohort": name,
        "cohort_id": cohort_id,
        "tasks": len(tasks),
        "skipped": len(tasks) - len(todo),
        "written": written,
        "repetitions": written * sessions * repetitions,
    }
