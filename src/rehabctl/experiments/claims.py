"""Claims: where they come from (Source), their verdicts (Claim), their declarations (ClaimSpec) and their verdicts over seeds."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

PAPERS = {
    "000": "Sun, Foroutani & Rosen, Virtually Constrained Admittance Control using Feedback "
    "Linearization",
    "002": "Onfiani, Caramaschi, Biagiotti & Pini, Optimizing design and control methods for "
    "using collaborative robots in upper-limb rehabilitation",
}


@dataclass(frozen=True)
class Source:
    """Where a claim comes from: a statement of a paper, or a check of our own.

    Build one with :meth:`paper` (``Source.paper("000", "§IV-A, Fig. 4")``) or :meth:`own`
    (``Source.own("the safety layer")``). Only paper claims count in "N/M claims hold".
    """

    paper_id: str | None  #: "000" or "002"; None for an own check
    where: str  #: section / figure / equation of the paper, or what the own check is about

    @classmethod
    def paper(cls, paper_id: str, where: str) -> Source:
        """A statement of one of the :data:`PAPERS`.

        Args:
            paper_id: ``"000"`` or ``"002"`` (a key of :data:`PAPERS`).
            where: The section, figure or equation, e.g. ``"§IV-A, Fig. 4"``; not empty.

        Returns:
            The source.

        Raises:
            ValueError: an unknown paper or an empty ``where``.
        """
        if paper_id not in PAPERS:
            raise ValueError(f"'paper_id' must be one of {sorted(PAPERS)}, got {paper_id!r}")
        if not where:
            raise ValueError("'where' must name the section, figure or equation")
        return cls(paper_id, where)

    @classmethod
    def own(cls, about: str) -> Source:
        """A check of our own.

        Args:
            about: What the check is about, e.g. ``"the safety layer"``; not empty.

        Returns:
            The source (``paper_id`` None).

        Raises:
            ValueError: an empty ``about``.
        """
        if not about:
            raise ValueError("'about' must say what the own check is about")
        return cls(None, about)

    @property
    def is_paper(self) -> bool:
        return self.paper_id is not None

    def __str__(self) -> str:
        return (
            f"paper {self.paper_id} {self.where}" if self.is_paper else f"own check: {self.where}"
        )

    def as_dict(self) -> dict:
        """The source for the JSON results.

        Returns:
            {"kind": "paper" or "own", "paper": the paper's id or None, "where": ...}.
        """
        return {
            "kind": "paper" if self.is_paper else "own",
            "paper": self.paper_id,
            "where": self.where,
        }


@dataclass
class Claim:
    """A statement (from a paper, or an own check) tested against the numbers.

    ``figure`` is the one number the criterion compares with its bound (``criterion``, e.g.
    "≤ 1e-06 m"); it is what the multi-seed table summarises (median and 5–95 %). ``key`` names
    the claim across seeds.

    A claim that could not be evaluated (no trial the criterion speaks of, a metric that is
    NaN, …) carries the reason in ``why_not`` and never holds: build it with
    :meth:`not_evaluated`. A NaN figure makes a claim not evaluated as well ("its figure is
    NaN"), whatever ``holds`` was given: NaN fails.
    """

    key: str
    text: str
    holds: bool
    evidence: str
    source: Source
    figure: float | None = None
    unit: str = ""
    criterion: str = ""
    why_not: str = ""  #: non-empty: not evaluated, and why

    def __post_init__(self) -> None:
        if not isinstance(self.source, Source):
            raise TypeError(f"'source' must be a Source, got {self.source!r}")
        if self.figure is not None:
            self.figure = float(self.figure)
            if math.isnan(self.figure):
                self.figure = None
                if not self.why_not:
                    self.why_not = "its figure is NaN"
        self.holds = bool(self.holds) and not self.why_not

    @classmethod
    def not_evaluated(
        cls,
        key: str,
        text: str,
        source: Source,
        why: str,
        unit: str = "",
        criterion: str = "",
        evidence: str = "",
    ) -> Claim:
        """A claim that could not be evaluated: it does not hold, and says why.

        Args:
            key: the claim's key (as when it is evaluated).
            text: the statement.
            source: where it comes from.
            why: the reason it could not be evaluated (e.g. "no γ = 1 trial"); required.
            unit: the figure's unit, as when it is evaluated.
            criterion: the criterion, as when it is evaluated.
            evidence: what numbers there are, if any (default: the reason).

        Returns:
            The claim, ``holds`` False, ``figure`` None.
        """
        if not why:
            raise ValueError("'why' must say why the claim could not be evaluated")
        return cls(key, text, False, evidence or why, source, None, unit, criterion, why)

    @property
    def evaluated(self) -> bool:
        return not self.why_not

    @property
    def status(self) -> str:
        """ "holds", "fails" or "not evaluated (why)"."""
        if self.why_not:
            return f"not evaluated ({self.why_not})"
        return "holds" if self.holds else "fails"

    def as_dict(self) -> dict:
        """The claim for the JSON results.

        Returns:
            Its fields (the statement under ``claim``, ``source`` as :meth:`Source.as_dict`), with
            ``evaluated`` and ``not_evaluated_why`` (None when evaluated).
        """
        return {
            "key": self.key,
            "claim": self.text,
            "holds": self.holds,
            "evaluated": self.evaluated,
            "not_evaluated_why": self.why_not or None,
            "evidence": self.evidence,
            "source": self.source.as_dict(),
            "figure": self.figure,
            "unit": self.unit,
            "criterion": self.criterion,
        }


@dataclass(frozen=True)
class ClaimSpec:
    """A claim an experiment declares up front: it is in every report of the experiment,
    evaluated or "not evaluated (why)", so the count "N/M hold" never loses a claim.

    ``text``, ``unit`` and ``criterion`` are what the report shows when the evaluation
    produced nothing for the claim (the evaluated claim brings its own, with the numbers of
    the run).
    """

    key: str
    source: Source
    text: str
    unit: str = ""
    criterion: str = ""

    def __post_init__(self) -> None:
        if not self.key:
            raise ValueError("'key' must name the claim")
        if not isinstance(self.source, Source):
            raise TypeError(f"'source' must be a Source, got {self.source!r}")

    def not_evaluated(self, why: str, evidence: str = "") -> Claim:
        """This claim, not evaluated, for the reason ``why``.

        Args:
            why: The reason it could not be evaluated; required.
            evidence: What numbers there are, if any (default: the reason).

        Returns:
            The claim (:meth:`Claim.not_evaluated` with this spec's key, text, source, unit and
            criterion).
        """
        return Claim.not_evaluated(
            self.key, self.text, self.source, why, self.unit, self.criterion, evidence
        )


def nan_why(what: str, values: Mapping[str, object]) -> str:
    """Why a claim over ``values`` cannot be evaluated: "<what> is NaN for <name>, …" for the
    values that are NaN, "" when none is.

    Python's ``max``/``min`` skip a NaN that is not first and every comparison with NaN is
    False, so a criterion over values with a NaN among them can come out true; a claim passes
    this reason as its ``why_not`` (NaN fails, and says which value).

    Args:
        what: the quantity, e.g. "the RMS deviation".
        values: name → value, e.g. ``{"γ = 1": …}``; None and non-numbers are not NaN.

    Returns:
        The reason, or "".
    """
    bad = [k for k, v in values.items() if isinstance(v, float | np.floating) and math.isnan(v)]
    return f"{what} is NaN for {', '.join(bad)}" if bad else ""


#: the reason given for a declared claim that an evaluation did not produce at all
NOT_PRODUCED = "the evaluation produced no result for it"


def settle(
    declared: Sequence[ClaimSpec], claims: Iterable[Claim], why: str = NOT_PRODUCED
) -> list[Claim]:
    """The declared claims, in the declared order: each evaluated claim under its key, and a
    "not evaluated" one (reason ``why``) for every declared key the evaluation left out.

    Args:
        declared: the experiment's claims (:class:`ClaimSpec`), unique keys.
        claims: the claims an evaluation produced; each key at most once and declared.
        why: the reason given for a declared claim missing from ``claims``.

    Returns:
        One claim per declared key.

    Raises:
        ValueError: a claim whose key is not declared, a key given twice, or a claim whose
            source kind (paper or own) differs from its declaration.
    """
    specs = {s.key: s for s in declared}
    if len(specs) != len(declared):
        raise ValueError("'declared' must not name a claim twice")
    got: dict[str, Claim] = {}
    for c in claims:
        if c.key not in specs:
            raise ValueError(f"claim {c.key!r} is not declared (declared: {', '.join(specs)})")
        if c.key in got:
            raise ValueError(f"claim {c.key!r} was evaluated twice")
        if c.source.is_paper != specs[c.key].source.is_paper:
            raise ValueError(f"claim {c.key!r}: its source kind differs from its declaration")
        got[c.key] = c
    return [got.get(k) or s.not_evaluated(why) for k, s in specs.items()]


@dataclass(frozen=True)
class ClaimOverSeeds:
    """One claim evaluated on several seeds: how many hold, and the spread of its figure."""

    key: str
    seeds: tuple[int, ...]
    holds: tuple[bool, ...]
    figures: tuple[float | None, ...]
    unit: str = ""
    mode: str = ""  #: what ran per seed (e.g. "virtual", "robot in the loop")
    not_evaluated: int = 0  #: seeds on which the claim could not be evaluated (not holding)

    @property
    def n(self) -> int:
        return len(self.seeds)

    @property
    def k(self) -> int:
        return int(sum(self.holds))

    def _finite(self) -> np.ndarray:
        v = np.array([f for f in self.figures if f is not None], dtype=float)
        return v[np.isfinite(v)]

    @property
    def median(self) -> float | None:
        v = self._finite()
        return float(np.median(v)) if len(v) else None

    @property
    def p5(self) -> float | None:
        v = self._finite()
        return float(np.percentile(v, 5)) if len(v) else None

    @property
    def p95(self) -> float | None:
        v = self._finite()
        return float(np.percentile(v, 95)) if len(v) else None

    def as_dict(self) -> dict:
        """The claim over seeds for the JSON results.

        Returns:
            Its fields, with ``holds_count``, ``n`` and the figure's ``median``, ``p5`` and ``p95``
            (None without a finite figure).
        """
        return {
            "key": self.key,
            "mode": self.mode,
            "seeds": list(self.seeds),
            "holds": list(self.holds),
            "figures": list(self.figures),
            "unit": self.unit,
            "holds_count": self.k,
            "n": self.n,
            "not_evaluated": self.not_evaluated,
            "median": self.median,
            "p5": self.p5,
            "p95": self.p95,
        }

    def spread(self) -> str:
        """The figure's spread over the seeds.

        Returns:
            "median [5 % – 95 %] unit" of the finite figures, or "—" when there is none.
        """
        if self.median is None:
            return "—"
        u = f" {self.unit}" if self.unit else ""
        return f"{_num(self.median)} [{_num(self.p5)} – {_num(self.p95)}]{u}"


def _num(x: float | None) -> str:
    if x is None:
        return "—"
    a = abs(x)
    return f"{x:.3g}" if a == 0 or 1e-3 <= a < 1e4 else f"{x:.2e}"


def over_seeds(
    per_seed: dict[int, list[Claim]], mode: str = "", keys: list[str] | None = None
) -> dict[str, ClaimOverSeeds]:
    """Gather the same claims evaluated on several seeds (seed -> claims), by claim key.

    A claim missing for a seed, or not evaluated there, counts as not holding there (figure
    None) and is counted in ``not_evaluated``.

    Args:
        per_seed: seed → the claims of that seed.
        mode: The study's mode (e.g. ``virtual``, ``robot``).
        keys: The claim keys to gather (default: those of the first seed).

    Returns:
        Claim key → its verdict over the seeds.
    """
    seeds = tuple(sorted(per_seed))
    by_seed = {s: {c.key: c for c in per_seed[s]} for s in seeds}
    order = keys or list(dict.fromkeys(c.key for s in seeds for c in per_seed[s]))
    out = {}
    for key in order:
        cs = [by_seed[s].get(key) for s in seeds]
        unit = next((c.unit for c in cs if c is not None), "")
        out[key] = ClaimOverSeeds(
            key,
            seeds,
            tuple(bool(c is not None and c.holds) for c in cs),
            tuple(None if c is None else c.figure for c in cs),
            unit,
            mode,
            sum(c is None or not c.evaluated for c in cs),
        )
    return out
