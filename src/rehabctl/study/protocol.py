"""A study protocol as data: conditions (controller parameters), their order, repetitions per
condition, the questionnaire, and the virtual participant's settings — a YAML or JSON file,
or a preset shipped with rehabctl (:data:`PRESETS`, ``rehabctl study presets``).

A complete protocol (docs/study.md explains every key)::

    study: paper002                 # the study's name in the database
    title: Paper 002 user study
    exercise: figure-eight          # the base exercise (built-in or stored)
    controller: {mass: 5, damping: 15, f_assist: 0}     # common to every condition
    repetitions: 3                  # laps per condition
    conditions:
      - {id: C1, label: "χ = 100 N/m, δ = 0.01 m", params: {chi: 100, delta: 0.01}}
      - …
    order: {design: fixed}          # fixed (sequence: [...]) | latin | random (seed: 0)
    questionnaire: paper002         # a preset, or {name, scale, score, items: [...]}
    virtual: {rating_noise: 0.3}    # optional: the virtual participant's settings

Each condition becomes an exercise of its own (``<study>.<id>``: the base exercise with the
common and the condition's parameters, no adaptation), so every repetition is an ordinary
session record and its measures use that condition's channel. Parameters are validated
against the base exercise's controller when the protocol is bound (:meth:`Protocol.bind`):
an unknown name or a bad value is a :class:`~rehabctl.errors.ParameterError` naming the
condition.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from ..sessions.exercises import Exercise
from .design import DESIGNS, order_for
from .questionnaire import Questionnaire

_STUDY = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,39}$")
_COND = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,15}$")
KEYS = (
    "study",
    "title",
    "description",
    "exercise",
    "controller",
    "repetitions",
    "conditions",
    "order",
    "questionnaire",
    "virtual",
)
REQUIRED = ("study", "exercise", "repetitions", "conditions", "questionnaire")
#: symbol and unit of the controller parameters a condition may set (the report's axis
#: captions, the live app's study panel)
SYMBOLS = {
    "chi": ("χ", "N/m"),
    "delta": ("δ", "m"),
    "gamma": ("γ", "-"),
    "f_assist": ("F_a", "N"),
    "mass": ("m", "kg"),
    "damping": ("b", "N·s/m"),
    "kappa": ("κ", "N/m"),
    "max_force": ("F_max", "N"),
}


@dataclass(frozen=True)
class Condition:
    """One condition: ``id`` (short identifier), ``label`` (for tables and figures) and the
    controller parameters it sets."""

    id: str
    label: str
    params: dict[str, float]


@dataclass(frozen=True)
class Order:
    design: str = "fixed"
    sequence: tuple[str, ...] | None = None  # fixed only
    seed: int = 0  # random only


@dataclass(frozen=True)
class Protocol:
    """A parsed and checked protocol (module doc). Build with :func:`load` or
    :meth:`from_dict`."""

    study: str
    title: str
    description: str
    exercise: str
    controller: dict[str, float]
    repetitions: int
    conditions: tuple[Condition, ...]
    order: Order
    questionnaire: Questionnaire
    virtual: dict[str, float]

    # ------------------------------------------------------------------ parsing
    @classmethod
    def from_dict(cls, d: Any) -> Protocol:
        """Parse and check a protocol (module doc).

        Args:
            d: the protocol's keys, as parsed from YAML or JSON.

        Returns:
            The protocol.

        Raises:
            ParameterError: a missing or unknown key or a bad value (the message names it).
        """
        if not isinstance(d, Mapping):
            raise ParameterError("a study protocol must be a mapping of keys (YAML or JSON)")
        unknown = [k for k in d if k not in KEYS]
        if unknown:
            raise ParameterError(f"unknown protocol key {unknown[0]!r}; known: {', '.join(KEYS)}")
        for k in REQUIRED:
            if k not in d:
                raise ParameterError(f"the protocol lacks {k!r}")
        name = d["study"]
        if not isinstance(name, str) or not _STUDY.match(name):
            raise ParameterError(
                f"'study' must be 1-40 letters, digits, '_', '.' or '-', got {name!r}"
            )
        if not isinstance(d["exercise"], str):
            raise ParameterError(f"'exercise' must be an exercise name, got {d['exercise']!r}")
        reps = d["repetitions"]
        if not isinstance(reps, int) or isinstance(reps, bool) or reps < 1:
            raise ParameterError(f"'repetitions' must be an integer >= 1, got {reps!r}")
        controller = _params("controller", d.get("controller") or {})
        conds = _conditions(d["conditions"])
        ids = [c.id for c in conds]
        order = _order(d.get("order") or {"design": "fixed"}, ids)
        q = Questionnaire.from_spec(d["questionnaire"])
        virtual = d.get("virtual") or {}
        if not isinstance(virtual, Mapping):
            raise ParameterError(
                "'virtual' must be a mapping of the virtual participant's settings"
            )
        from .virtual import AnswerModel

        AnswerModel.check_settings(virtual)
        return cls(
            name,
            str(d.get("title") or name),
            str(d.get("description") or ""),
            d["exercise"],
            controller,
            reps,
            tuple(conds),
            order,
            q,
            {str(k): float(v) for k, v in virtual.items()},
        )

    # ------------------------------------------------------------------ data
    def to_dict(self) -> dict[str, Any]:
        """The normalised protocol (what is snapshotted and hashed).

        Returns:
            Every key, JSON-ready (:meth:`from_dict` reads it back).
        """
        order: dict[str, Any] = {"design": self.order.design}
        if self.order.design == "fixed":
            order["sequence"] = list(self.order.sequence)
        if self.order.design == "random":
            order["seed"] = self.order.seed
        return {
            "study": self.study,
            "title": self.title,
            "description": self.description,
            "exercise": self.exercise,
            "controller": dict(self.controller),
            "repetitions": self.repetitions,
            "conditions": [
                {"id": c.id, "label": c.label, "params": dict(c.params)} for c in self.conditions
            ],
            "order": order,
            "questionnaire": self.questionnaire.to_dict(),
            "virtual": dict(self.virtual),
        }

    @property
    def sha256(self) -> str:
        blob = json.dumps(self.to_dict(), sort_keys=True, ensure_ascii=False).encode()
        return hashlib.sha256(blob).hexdigest()

    @property
    def condition_ids(self) -> list[str]:
        return [c.id for c in self.conditions]

    def condition(self, cid: str) -> Condition:
        """One condition by id.

        Args:
            cid: the condition's id.

        Returns:
            The condition.

        Raises:
            ParameterError: the protocol defines no such condition.
        """
        for c in self.conditions:
            if c.id == cid:
                return c
        raise ParameterError(
            f"unknown condition {cid!r}; the protocol defines {', '.join(self.condition_ids)}"
        )

    def order_for(self, sequence_index: int, participant: str) -> list[str]:
        """The condition ids in the order participant ``sequence_index`` meets them.

        Args:
            sequence_index: the participant's enrolment number, from 0.
            participant: the participant's code (seeds the ``random`` design).

        Returns:
            The condition ids (:func:`~.design.order_for` with this protocol's order).
        """
        return order_for(
            self.order.design,
            self.condition_ids,
            sequence_index=sequence_index,
            participant=participant,
            seed=self.order.seed,
            sequence=list(self.order.sequence) if self.order.sequence else None,
        )

    def exercise_name(self, cid: str) -> str:
        """The name of a condition's exercise.

        Args:
            cid: the condition's id.

        Returns:
            ``"<study>.<cid>"``.
        """
        return f"{self.study}.{cid}"

    def bind(self, base: Exercise) -> dict[str, Exercise]:
        """Each condition's exercise (module doc), validated against ``base``'s controller:
        an unknown parameter or a bad value names the condition.

        Args:
            base: the protocol's exercise (its name must be the protocol's ``exercise``).

        Returns:
            Condition id → its exercise: ``base`` with the protocol's controller and the
            condition's parameters, named :meth:`exercise_name`, nothing adaptable.

        Raises:
            ParameterError: another exercise, an unknown parameter or a bad value.
        """
        if not isinstance(base, Exercise):
            raise ParameterError(f"'base' must be an Exercise, got {base!r}")
        if base.name != self.exercise:
            raise ParameterError(f"the protocol's exercise is {self.exercise!r}, got {base.name!r}")
        out = {}
        for where, params in [("controller", self.controller)] + [
            (f"condition {c.id!r}", c.params) for c in self.conditions
        ]:
            for k in params:
                if k not in base.controller:
                    raise ParameterError(
                        f"{where}: unknown {base.kind} parameter {k!r} for exercise "
                        f"{base.name!r}; known: {', '.join(sorted(base.controller))}"
                    )
        for c in self.conditions:
            spec = base.to_dict()
            spec.update(
                name=self.exercise_name(c.id),
                controller={**base.controller, **self.controller, **c.params},
                bounds={},
                schedules={},
                repetitions=self.repetitions,
                description=f"study {self.study}, condition {c.id}: {c.label}",
            )
            if base.kind == "fixture":
                spec["channel"] = None  # the condition's δ
            try:
                out[c.id] = Exercise.from_dict(spec)
            except ParameterError as exc:
                raise ParameterError(f"condition {c.id!r}: {exc}") from exc
        return out


def _conditions(raw: Any) -> list[Condition]:
    """The protocol's ``conditions`` list parsed and checked (unique ids).

    Args:
        raw: the list, as parsed from YAML or JSON.

    Returns:
        The conditions.

    Raises:
        ParameterError: not a non-empty list, a bad condition or a repeated id.
    """
    if not isinstance(raw, list) or not raw:
        raise ParameterError("'conditions' must be a non-empty list")
    conds = []
    for k, c in enumerate(raw):
        if not isinstance(c, Mapping):
            raise ParameterError(f"condition {k + 1} must be a mapping {{id, label, params}}")
        bad = set(c) - {"id", "label", "params"}
        if bad:
            raise ParameterError(
                f"condition {k + 1}: unknown key {sorted(bad)[0]!r} (use id, label, params)"
            )
        cid = c.get("id")
        if not isinstance(cid, str) or not _COND.match(cid):
            raise ParameterError(
                f"condition {k + 1}: 'id' must be 1-16 letters, digits, '_' or '-', got {cid!r}"
            )
        conds.append(
            Condition(
                cid,
                str(c.get("label") or cid),
                _params(f"condition {cid!r}", c.get("params") or {}),
            )
        )
    ids = [c.id for c in conds]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise ParameterError(f"condition ids must be unique, repeated: {', '.join(dup)}")
    return conds


def _params(where: str, p: Any) -> dict[str, float]:
    if not isinstance(p, Mapping):
        raise ParameterError(f"{where}: 'params' must map parameter names to numbers")
    out = {}
    for k, v in p.items():
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ParameterError(f"{where}: parameter {k!r} must be a number, got {v!r}")
        out[str(k)] = float(v)
    return out


def _order(o: Any, ids: list[str]) -> Order:
    if isinstance(o, str):
        o = {"design": o}
    if not isinstance(o, Mapping):
        raise ParameterError("'order' must be fixed, latin, random or a mapping {design, …}")
    bad = set(o) - {"design", "sequence", "seed"}
    if bad:
        raise ParameterError(f"'order': unknown key {sorted(bad)[0]!r} (design, sequence, seed)")
    design = o.get("design", "fixed")
    if design not in DESIGNS:
        raise ParameterError(f"order 'design' must be one of {', '.join(DESIGNS)}, got {design!r}")
    seq = o.get("sequence")
    if seq is not None:
        if design != "fixed":
            raise ParameterError("order 'sequence' is for the fixed design only")
        if not isinstance(seq, list):
            raise ParameterError("order 'sequence' must be a list of condition ids")
        for s in seq:
            if s not in ids:
                raise ParameterError(
                    f"order 'sequence' names condition {s!r}, which the protocol does not "
                    f"define (conditions: {', '.join(ids)})"
                )
        missing = [i for i in ids if i not in seq]
        if missing:
            raise ParameterError(f"order 'sequence' lacks condition {missing[0]!r}")
        if len(seq) != len(ids):
            raise ParameterError("order 'sequence' must list every condition exactly once")
        seq = tuple(seq)
    if design == "fixed" and seq is None:
        seq = tuple(ids)  # the listed order
    seed = o.get("seed", 0)
    if "seed" in o and design != "random":
        raise ParameterError("order 'seed' is for the random design only")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f"order 'seed' must be an integer >= 0, got {seed!r}")
    return Order(design, seq, seed)


# ----------------------------------------------------------------------------- loading
def _presets_dir():
    return resources.files("rehabctl.study") / "presets"


def presets() -> dict[str, str]:
    """Preset name → its title (the protocol files shipped in the package).

    Returns:
        The presets by name.
    """
    out = {}
    for f in sorted(_presets_dir().iterdir(), key=lambda p: p.name):
        if f.name.endswith(".yaml"):
            out[f.name[: -len(".yaml")]] = str(_parse(f.read_text(), f.name).get("title", ""))
    return out


def _parse(text: str, where: str) -> Any:
    import yaml

    try:
        if where.endswith(".json"):
            return json.loads(text)
        return yaml.safe_load(text)
    except (ValueError, yaml.YAMLError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ParameterError(f"protocol {where} cannot be parsed: {first}") from exc


def load_text(source: str | Path) -> tuple[str, str]:
    """(text, where) of a protocol file or a preset name.

    Args:
        source: a ``.yaml``, ``.yml`` or ``.json`` file, or a preset name.

    Returns:
        The file's text and where it came from (the path, or ``"preset <name>"``).

    Raises:
        ParameterError: the file cannot be read, or no such preset.
    """
    p = Path(source)
    if p.suffix in (".yaml", ".yml", ".json"):
        try:
            return p.read_text(encoding="utf-8"), str(p)
        except OSError as exc:
            raise ParameterError(f"protocol file {p} cannot be read: {exc.strerror}") from exc
    name = str(source)
    f = _presets_dir() / f"{name}.yaml"
    if not f.is_file():
        known = ", ".join(presets())
        raise ParameterError(
            f"protocol {name!r} is neither a .yaml/.yml/.json file nor a preset ({known})"
        )
    return f.read_text(encoding="utf-8"), f"preset {name}"


def load(source: str | Path) -> Protocol:
    """A protocol from a YAML/JSON file or a preset name.

    Args:
        source: a ``.yaml``, ``.yml`` or ``.json`` file, or a preset name.

    Returns:
        The parsed and checked protocol.

    Raises:
        ParameterError: unreadable, unparsable or invalid (the message says where).
    """
    text, where = load_text(source)
    try:
        return Protocol.from_dict(_parse(text, where))
    except ParameterError as exc:
        raise ParameterError(f"protocol {where}: {exc}") from exc


def from_snapshot(spec: dict) -> Protocol:
    """The protocol stored with a study (its normalised dict).

    Args:
        spec: :meth:`Protocol.to_dict` as stored; not changed.

    Returns:
        The protocol.
    """
    d = copy.deepcopy(spec)
    return Protocol.from_dict(d)
