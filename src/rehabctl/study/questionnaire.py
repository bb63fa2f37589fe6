"""Questionnaires asked after each condition of a study: items on one rating scale, answers
validated (every item, on the scale's grid, nothing else).

Two built in:

* ``nasa-tlx`` — the raw NASA Task Load Index: six subscales (Mental, Physical and Temporal
  Demand, Performance, Effort, Frustration) rated 0–100 in steps of 5 (the 21 marks of the
  paper-and-pencil scale), anchored "very low"/"very high" except Performance,
  "perfect"/"failure" (Hart & Staveland, *Development of NASA-TLX (Task Load Index): results
  of empirical and theoretical research*, in Human Mental Workload, Advances in Psychology 52,
  1988). Its score is the *raw TLX*: the unweighted mean of the six ratings, without the
  pairwise weighting step (Hart, *NASA-Task Load Index (NASA-TLX); 20 years later*, Proc.
  HFES 50, 2006, reviews its use and its agreement with the weighted score).
* ``paper002`` — the four subscales paper 002 kept (Physical Demand, Performance, Effort,
  Frustration) on a 6-point scale, 1 = low, 6 = high. Performance there is the *perceived
  quality of the execution* (high = good), unlike the TLX's (high = failure); the paper does
  not print its statements, so the questions' wording here is ours.

Each item names the ``construct`` it rates and its ``polarity`` (+1: the high anchor means
more of the construct, −1: less), which is what a virtual participant
(:mod:`rehabctl.study.virtual`) needs to answer it; constructs are
``mental_demand``, ``physical_demand``, ``temporal_demand``, ``performance`` (success),
``effort``, ``frustration``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from ..errors import ParameterError

CONSTRUCTS = (
    "mental_demand",
    "physical_demand",
    "temporal_demand",
    "performance",
    "effort",
    "frustration",
)
SCORES = ("none", "raw-tlx")
_KEY = re.compile(r"^[a-z][a-z0-9_]{0,31}$")


class AnswerError(ParameterError):
    """An answer is missing, unknown or off the scale; nothing was stored."""


@dataclass(frozen=True)
class Scale:
    """Ratings ``low, low + step, …, high`` (closed; ``(high − low)/step`` an integer)."""

    low: float
    high: float
    step: float = 1.0

    def __post_init__(self) -> None:
        for name in ("low", "high", "step"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
                raise ParameterError(f"questionnaire scale {name!r} must be a number, got {v!r}")
        if not self.step > 0 or not self.high > self.low:
            raise ParameterError(
                f"questionnaire scale needs high > low and step > 0, got {self.low}..{self.high} "
                f"step {self.step}"
            )
        n = (self.high - self.low) / self.step
        if abs(n - round(n)) > 1e-9:
            raise ParameterError(
                f"questionnaire scale: (high − low)/step must be an integer, got {n:g}"
            )

    @property
    def points(self) -> int:
        """Number of ratings on the scale."""
        return round((self.high - self.low) / self.step) + 1

    def values(self) -> list[float]:
        """Every rating on the scale.

        Returns:
            low, low + step, …, high.
        """
        return [self.low + k * self.step for k in range(self.points)]

    def describe(self) -> str:
        """The scale in words, for prompts and messages.

        Returns:
            The ratings listed (up to 7 of them), else ``"<low> to <high> in steps of
            <step>"``.
        """
        if self.points <= 7:
            return ", ".join(f"{v:g}" for v in self.values())
        return f"{self.low:g} to {self.high:g} in steps of {self.step:g}"

    def check(self, item: str, value: Any) -> float:
        """The rating as a float on the grid, or AnswerError naming the item.

        Args:
            item: the item's key (for the message).
            value: the answer; a number (not a bool) or a numeric string.

        Returns:
            The rating on the scale's grid.

        Raises:
            AnswerError: not a number, outside the scale, or between two ratings.
        """
        try:
            if isinstance(value, bool):
                raise TypeError
            x = float(value)
        except (TypeError, ValueError):
            raise AnswerError(
                f"answer for {item!r} must be a number ({self.describe()}), got {value!r}"
            ) from None
        k = (x - self.low) / self.step if math.isfinite(x) else math.nan
        if not (math.isfinite(k) and -1e-9 <= k <= self.points - 1 + 1e-9):
            raise AnswerError(
                f"answer for {item!r} must be within {self.low:g}..{self.high:g} "
                f"({self.describe()}), got {value!r}"
            )
        if abs(k - round(k)) > 1e-6:
            raise AnswerError(
                f"answer for {item!r} must be on the scale {self.describe()}, got {value!r}"
            )
        return self.low + round(k) * self.step

    def snap(self, fraction: float) -> float:
        """The rating nearest to ``low + fraction·(high − low)`` (fraction clipped to [0, 1]).

        Args:
            fraction: where on the scale, 0 = low, 1 = high.

        Returns:
            The rating.
        """
        f = min(1.0, max(0.0, float(fraction)))
        return self.low + round(f * (self.points - 1)) * self.step


@dataclass(frozen=True)
class Item:
    """One question: ``key`` (lower-case identifier), ``label`` (the subscale's name),
    ``question``, the two ``anchors`` (low end, high end), ``construct`` and ``polarity``
    (module doc)."""

    key: str
    label: str
    question: str
    anchors: tuple[str, str] = ("low", "high")
    construct: str | None = None
    polarity: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.key, str) or not _KEY.match(self.key):
            raise ParameterError(
                f"questionnaire item key must be a lower-case identifier (a-z, 0-9, _), got "
                f"{self.key!r}"
            )
        for name in ("label", "question"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name).strip():
                raise ParameterError(f"questionnaire item {self.key!r} needs a {name!r}")
        a = self.anchors
        if not isinstance(a, list | tuple) or len(a) != 2 or not all(isinstance(s, str) for s in a):
            raise ParameterError(
                f"questionnaire item {self.key!r}: 'anchors' must be [low text, high text]"
            )
        object.__setattr__(self, "anchors", (a[0], a[1]))
        if self.construct is not None and self.construct not in CONSTRUCTS:
            raise ParameterError(
                f"questionnaire item {self.key!r}: unknown construct {self.construct!r}; "
                f"known: {', '.join(CONSTRUCTS)}"
            )
        if self.polarity not in (1, -1):
            raise ParameterError(
                f"questionnaire item {self.key!r}: 'polarity' must be 1 or -1, got "
                f"{self.polarity!r}"
            )


@dataclass(frozen=True)
class Questionnaire:
    """Items on one scale; ``score``: ``none`` or ``raw-tlx`` (the mean of the items)."""

    name: str
    items: tuple[Item, ...]
    scale: Scale
    score: str = "none"
    reference: str = ""
    keys: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        items = tuple(self.items)
        if not items:
            raise ParameterError("a questionnaire needs at least one item")
        keys = tuple(i.key for i in items)
        dup = sorted({k for k in keys if keys.count(k) > 1})
        if dup:
            raise ParameterError(f"questionnaire items must be unique, repeated: {dup}")
        if self.score not in SCORES:
            raise ParameterError(f"questionnaire 'score' must be one of {SCORES}")
        object.__setattr__(self, "items", items)
        object.__setattr__(self, "keys", keys)

    def item(self, key: str) -> Item:
        """One item by key.

        Args:
            key: the item's key.

        Returns:
            The item.

        Raises:
            AnswerError: no such item.
        """
        for i in self.items:
            if i.key == key:
                return i
        raise AnswerError(f"unknown questionnaire item {key!r}; items: {', '.join(self.keys)}")

    def validate(self, answers: Mapping[str, Any]) -> dict[str, float]:
        """Every item answered on the scale and nothing else, or AnswerError (one line).

        Args:
            answers: item key → rating.

        Returns:
            Item key → rating on the scale's grid, in item order.

        Raises:
            AnswerError: not a mapping, an unknown item, an item not answered, or a rating
                not on the scale.
        """
        if not isinstance(answers, Mapping):
            raise AnswerError("answers must map each item to a rating")
        unknown = [k for k in answers if k not in self.keys]
        if unknown:
            raise AnswerError(
                f"unknown questionnaire item {unknown[0]!r}; items: {', '.join(self.keys)}"
            )
        missing = [k for k in self.keys if k not in answers or answers[k] is None]
        if missing:
            raise AnswerError(
                f"no answer for {', '.join(repr(k) for k in missing)} (every item must be answered)"
            )
        return {k: self.scale.check(k, answers[k]) for k in self.keys}

    def overall(self, answers: Mapping[str, float]) -> float | None:
        """The questionnaire's score (raw TLX: the unweighted mean), else None.

        Args:
            answers: item key → rating, every item answered (:meth:`validate`).

        Returns:
            The raw TLX score for ``score = "raw-tlx"``, else None.
        """
        if self.score == "raw-tlx":
            return float(sum(answers[k] for k in self.keys) / len(self.keys))
        return None

    # ------------------------------------------------------------------ data
    def to_dict(self) -> dict[str, Any]:
        """The full definition (:meth:`from_spec` reads it back).

        Returns:
            ``name``, ``scale``, ``score``, ``reference`` and ``items``, JSON-ready.
        """
        return {
            "name": self.name,
            "scale": asdict(self.scale),
            "score": self.score,
            "reference": self.reference,
            "items": [{**asdict(i), "anchors": list(i.anchors)} for i in self.items],
        }

    @classmethod
    def from_spec(cls, spec: Any) -> Questionnaire:
        """A preset name, ``{"preset": name}``, or a full definition::

        {name, scale: {low, high, step}, score, items: [{key, label, question, anchors,
         construct, polarity}, …]}

        Args:
            spec: the preset name or the mapping.

        Returns:
            The questionnaire.

        Raises:
            ParameterError: an unknown preset, an unknown key or a bad value.
        """
        if isinstance(spec, str):
            return preset(spec)
        if not isinstance(spec, Mapping):
            raise ParameterError("'questionnaire' must be a preset name or a mapping")
        if "preset" in spec:
            extra = set(spec) - {"preset"}
            if extra:
                raise ParameterError(
                    f"'questionnaire' with a preset takes no other keys, got {sorted(extra)}"
                )
            return preset(spec["preset"])
        allowed = {"name", "scale", "score", "reference", "items"}
        extra = set(spec) - allowed
        if extra:
            raise ParameterError(
                f"unknown questionnaire key {sorted(extra)[0]!r}; known: {', '.join(sorted(allowed))}"
            )
        sc = spec.get("scale")
        if not isinstance(sc, Mapping) or set(sc) - {"low", "high", "step"}:
            raise ParameterError("questionnaire 'scale' must be {low, high, step}")
        try:
            scale = Scale(**sc)
        except TypeError as exc:
            raise ParameterError(f"questionnaire 'scale': {exc}") from exc
        items = []
        for raw in spec.get("items") or []:
            if not isinstance(raw, Mapping):
                raise ParameterError("each questionnaire item must be a mapping")
            known = {"key", "label", "question", "anchors", "construct", "polarity"}
            bad = set(raw) - known
            if bad:
                raise ParameterError(
                    f"unknown questionnaire item key {sorted(bad)[0]!r}; known: "
                    f"{', '.join(sorted(known))}"
                )
            try:
                items.append(Item(**raw))
            except TypeError as exc:
                raise ParameterError(f"questionnaire item: {exc}") from exc
        return cls(
            str(spec.get("name", "custom")),
            tuple(items),
            scale,
            str(spec.get("score", "none")),
            str(spec.get("reference", "")),
        )


_TLX_REF = "Hart & Staveland 1988 (NASA-TLX); raw TLX score: unweighted mean (Hart 2006)"

NASA_TLX = Questionnaire(
    "nasa-tlx",
    (
        Item("mental_demand", "Mental Demand", "How mentally demanding was the task?",
             ("very low", "very high"), "mental_demand", 1),
        Item("physical_demand", "Physical Demand", "How physically demanding was the task?",
             ("very low", "very high"), "physical_demand", 1),
        Item("temporal_demand", "Temporal Demand", "How hurried or rushed was the pace of the task?",
             ("very low", "very high"), "temporal_demand", 1),
        Item("performance", "Performance",
             "How successful were you in accomplishing what you were asked to do?",
             ("perfect", "failure"), "performance", -1),
        Item("effort", "Effort",
             "How hard did you have to work to accomplish your level of performance?",
             ("very low", "very high"), "effort", 1),
        Item("frustration", "Frustration",
             "How insecure, discouraged, irritated, stressed, and annoyed were you?",
             ("very low", "very high"), "frustration", 1),
    ),
    Scale(0.0, 100.0, 5.0),
    "raw-tlx",
    _TLX_REF,
)  # fmt: skip

PAPER002 = Questionnaire(
    "paper002",
    (
        Item("physical_demand", "Physical Demand",
             "How physically demanding was the task?", ("low", "high"), "physical_demand", 1),
        Item("performance", "Performance",
             "How well did the system let you perform the task?", ("low", "high"),
             "performance", 1),
        Item("effort", "Effort",
             "How hard did you have to work to accomplish the task?", ("low", "high"),
             "effort", 1),
        Item("frustration", "Frustration",
             "How insecure, discouraged, irritated or stressed did you feel?", ("low", "high"),
             "frustration", 1),
    ),
    Scale(1.0, 6.0, 1.0),
    "none",
    "paper 002's four NASA-TLX subscales on a 6-point scale (1 = low, 6 = high)",
)  # fmt: skip

PRESETS = {q.name: q for q in (NASA_TLX, PAPER002)}


def preset(name: str) -> Questionnaire:
    """A questionnaire shipped with rehabctl.

    Args:
        name: ``"nasa-tlx"`` or ``"paper002"``.

    Returns:
        The questionnaire (:data:`NASA_TLX` or :data:`PAPER002`).

    Raises:
        ParameterError: no such preset.
    """
    if name not in PRESETS:
        raise ParameterError(
            f"unknown questionnaire preset {name!r}; known: {', '.join(sorted(PRESETS))}"
        )
    return PRESETS[name]
