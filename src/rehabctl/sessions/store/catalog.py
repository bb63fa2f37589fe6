"""Patients, exercises and cohorts in the store: adding them and reading them back (a mixin of
:class:`SessionStore`)."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session as OrmSession

from ...errors import NotFoundError, ParameterError
from .. import models as m
from ..exercises import BUILTIN, Exercise
from .records import PatientRecord
from .values import _CODE, SIDES, _finite_json


class _Catalog:
    """:class:`SessionStore`'s patients, exercises and cohorts (needs ``_session``)."""

    # ------------------------------------------------------------------ patients
    def add_patient(
        self,
        code: str,
        *,
        affected_side: str = "unknown",
        notes: str = "",
        model: dict | None = None,
        cohort_id: int | None = None,
    ) -> PatientRecord:
        """A new patient under a pseudonymous ``code`` (never a name).

        Args:
            code: 1-64 letters, digits or ``_.:/-``, starting with a letter or digit; unique.
            affected_side: one of ``left``, ``right``, ``both``, ``none``, ``unknown``.
            notes: free text.
            model: a virtual patient's model parameters (stored as JSON; NaN/inf as null).
            cohort_id: the cohort the patient belongs to (from :meth:`add_cohort`).

        Returns:
            The stored patient.

        Raises:
            ParameterError: a bad code or side, or a patient with this code exists.
        """
        if not isinstance(code, str) or not _CODE.match(code):
            raise ParameterError(
                f"'patient' must be a pseudonymous code of 1-64 letters, digits or _.:/-, got "
                f"{code!r}"
            )
        if affected_side not in SIDES:
            raise ParameterError(f"'affected_side' must be one of {SIDES}, got {affected_side!r}")
        with self._session(write=True) as s:
            if s.scalar(select(m.Patient).where(m.Patient.code == code)) is not None:
                raise ParameterError(f"patient {code!r} already exists")
            p = m.Patient(
                code=code,
                affected_side=affected_side,
                notes=str(notes),
                model=_finite_json(model) if model is not None else None,
                cohort_id=cohort_id,
            )
            s.add(p)
            s.flush()
            return self._patient_record(p)

    @staticmethod
    def _patient_record(p: m.Patient) -> PatientRecord:
        return PatientRecord(
            p.id, p.code, p.affected_side, p.notes, p.model, p.cohort_id, p.created_at
        )

    def _get_patient(self, s: OrmSession, patient: str | int) -> m.Patient:
        q = select(m.Patient)
        q = (
            q.where(m.Patient.id == patient)
            if isinstance(patient, int)
            else q.where(m.Patient.code == str(patient))
        )
        p = s.scalar(q)
        if p is None:
            raise NotFoundError(f"unknown patient {patient!r} (see `rehabctl patient list`)")
        return p

    def patient(self, patient: str | int) -> PatientRecord:
        """One patient.

        Args:
            patient: the patient's code (str) or database id (int).

        Returns:
            The patient.

        Raises:
            NotFoundError: no such patient.
        """
        with self._session() as s:
            return self._patient_record(self._get_patient(s, patient))

    def patients(self, cohort_id: int | None = None) -> list[PatientRecord]:
        """The patients in id order.

        Args:
            cohort_id: only this cohort's patients; None: all.

        Returns:
            The patients.
        """
        with self._session() as s:
            q = select(m.Patient).order_by(m.Patient.id)
            if cohort_id is not None:
                q = q.where(m.Patient.cohort_id == cohort_id)
            return [self._patient_record(p) for p in s.scalars(q)]

    # ------------------------------------------------------------------ exercises
    def add_exercise(self, exercise: Exercise) -> Exercise:
        """Store an exercise under its name.

        Args:
            exercise: the exercise; its name must not be stored yet.

        Returns:
            ``exercise``.

        Raises:
            ParameterError: not an Exercise, or an exercise of this name is stored.
        """
        if not isinstance(exercise, Exercise):
            raise ParameterError(f"'exercise' must be an Exercise, got {exercise!r}")
        with self._session(write=True) as s:
            if s.scalar(select(m.Exercise).where(m.Exercise.name == exercise.name)):
                raise ParameterError(f"exercise {exercise.name!r} already exists")
            s.add(m.Exercise(name=exercise.name, kind=exercise.kind, spec=exercise.to_dict()))
        return exercise

    @staticmethod
    def _unknown_exercise(s: OrmSession, name: str) -> NotFoundError:
        known = sorted(set(BUILTIN) | set(s.scalars(select(m.Exercise.name))))
        return NotFoundError(f"unknown exercise {name!r}; known: {', '.join(known)}")

    def _get_exercise(self, s: OrmSession, name: str) -> m.Exercise:
        """The stored exercise; a built-in one is stored on first use."""
        e = s.scalar(select(m.Exercise).where(m.Exercise.name == str(name)))
        if e is None and name in BUILTIN:
            b = BUILTIN[name]
            e = m.Exercise(name=b.name, kind=b.kind, spec=b.to_dict())
            s.add(e)
            s.flush()
        if e is None:
            raise self._unknown_exercise(s, name)
        return e

    def exercise(self, name: str) -> Exercise:
        """The stored exercise (a built-in one if it was never stored).

        Args:
            name: the exercise's name.

        Returns:
            The exercise.

        Raises:
            NotFoundError: neither stored nor built in (the message lists the known names).
        """
        with self._session() as s:
            e = s.scalar(select(m.Exercise).where(m.Exercise.name == str(name)))
            if e is not None:
                return Exercise.from_dict(e.spec)
            if name in BUILTIN:
                return BUILTIN[name]
            raise self._unknown_exercise(s, name)

    def exercises(self) -> list[Exercise]:
        """All exercises: the built-in ones (a stored version replacing each), then the other
        stored ones by name.

        Returns:
            The exercises.
        """
        with self._session() as s:
            stored = {e.name: Exercise.from_dict(e.spec) for e in s.scalars(select(m.Exercise))}
        return [stored.get(n, b) for n, b in BUILTIN.items()] + [
            e for n, e in sorted(stored.items()) if n not in BUILTIN
        ]

    # ------------------------------------------------------------------ cohorts
    def add_cohort(self, name: str, seed: int, spec: dict) -> int:
        """Store a cohort of virtual patients.

        Args:
            name: the cohort's name; unique.
            seed: the root seed its patients are drawn from.
            spec: what the cohort was made with (stored as JSON; NaN/inf as null).

        Returns:
            The cohort's database id.

        Raises:
            ParameterError: a cohort of this name exists.
        """
        with self._session(write=True) as s:
            if s.scalar(select(m.Cohort).where(m.Cohort.name == name)) is not None:
                raise ParameterError(f"cohort {name!r} already exists")
            c = m.Cohort(name=name, seed=int(seed), spec=_finite_json(spec))
            s.add(c)
            s.flush()
            return c.id

    def cohort(self, name: str) -> dict | None:
        """One cohort.

        Args:
            name: the cohort's name.

        Returns:
            ``id``, ``name``, ``seed`` and the keys of its spec; None if there is no such
            cohort.
        """
        with self._session() as s:
            c = s.scalar(select(m.Cohort).where(m.Cohort.name == name))
            return None if c is None else {"id": c.id, "name": c.name, "seed": c.seed, **c.spec}

    def cohorts(self) -> list[dict]:
        """All cohorts in id order.

        Returns:
            One dict per cohort: ``id``, ``name``, ``seed``, ``created_at``.
        """
        with self._session() as s:
            return [
                {"id": c.id, "name": c.name, "seed": c.seed, "created_at": c.created_at}
                for c in s.scalars(select(m.Cohort).order_by(m.Cohort.id))
            ]
