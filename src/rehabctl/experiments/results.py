"""The results/report pattern shared by every reproduction.

An experiment is data (parameters from the papers, seeds) plus one function that returns an
:class:`ExperimentResult`; :func:`write` puts it in a folder as ``metrics.json`` (metrics,
parameters, claims), figures (PNG), per-trial time series (Parquet) and ``report.md``.
:func:`write_index` gathers several into ``index.md`` and ``index.html``.
"""

from __future__ import annotations

import datetime as _dt
import html
import json
import math
import platform
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .._json import jsonable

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
        if paper_id not in PAPERS:
            raise ValueError(f"'paper_id' must be one of {sorted(PAPERS)}, got {paper_id!r}")
        if not where:
            raise ValueError("'where' must name the section, figure or equation")
        return cls(paper_id, where)

    @classmethod
    def own(cls, about: str) -> Source:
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
        """This claim, not evaluated, for the reason ``why`` (``evidence``: what numbers
        there are, default the reason)."""
        return Claim.not_evaluated(
            self.key, self.text, self.source, why, self.unit, self.criterion, evidence
        )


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
        """ "median [5–95 %] unit" of the figure, or "—"."""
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


@dataclass
class ExperimentResult:
    name: str  # folder name, e.g. "vcac-ellipse"
    title: str
    summary: str  # one paragraph: what was reproduced and how
    parameters: dict[str, Any]
    metrics: dict[str, Any]
    claims: list[Claim]
    figures: dict[str, Any] = field(default_factory=dict)  # file stem -> matplotlib Figure
    captions: dict[str, str] = field(default_factory=dict)
    series: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # trial -> columns
    notes: list[str] = field(default_factory=list)  # deviations from the paper, caveats
    sections: dict[str, str] = field(default_factory=dict)  # heading -> Markdown (tables)
    files: dict[str, str] = field(default_factory=dict)  # file name -> text (e.g. a CSV)
    #: claim key -> the claim over seeds (empty: evaluated on one seed only)
    seed_study: dict[str, ClaimOverSeeds] = field(default_factory=dict)
    seed_note: str = ""  # what runs per seed, stated in the report
    #: the experiment's claims, declared up front (:class:`ClaimSpec`): ``claims`` is settled
    #: against them (:func:`settle`), so every declared claim is reported, evaluated or not
    declared: tuple[ClaimSpec, ...] = ()

    def __post_init__(self) -> None:
        if self.declared:
            self.declared = tuple(self.declared)
            self.claims = settle(self.declared, self.claims)

    @property
    def paper_claims(self) -> list[Claim]:
        return [c for c in self.claims if c.source.is_paper]

    @property
    def own_checks(self) -> list[Claim]:
        return [c for c in self.claims if not c.source.is_paper]

    @property
    def paper_claims_holding(self) -> tuple[int, int]:
        """(N, M): N of the M paper claims hold (own checks are not counted)."""
        pc = self.paper_claims
        return sum(c.holds for c in pc), len(pc)

    @property
    def not_evaluated(self) -> list[Claim]:
        """The claims (paper claims and own checks) that could not be evaluated."""
        return [c for c in self.claims if not c.evaluated]

    @property
    def all_hold(self) -> bool:
        """Every paper claim and every own check holds."""
        return all(c.holds for c in self.claims)


def _provenance() -> dict:
    import casadi
    import mujoco

    from .. import __version__

    return {
        "rehabctl": __version__,
        "casadi": casadi.__version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


def write(result: ExperimentResult, folder: Path) -> Path:
    """Write a result to ``folder`` (created); returns the report path."""
    folder.mkdir(parents=True, exist_ok=True)
    import matplotlib.pyplot as plt

    for stem, fig in result.figures.items():
        fig.savefig(folder / f"{stem}.png", dpi=130, bbox_inches="tight")
        plt.close(fig)  # written: free it (a full run makes dozens)
    series_dir = folder / "series"
    if result.series:
        series_dir.mkdir(exist_ok=True)
    for trial, cols in result.series.items():
        table = pa.table({k: np.asarray(v) for k, v in cols.items()})
        pq.write_table(table, series_dir / f"{trial}.parquet", compression="zstd")
    ok, total = result.paper_claims_holding
    payload = {
        "experiment": result.name,
        "title": result.title,
        "paper_claims_hold": f"{ok}/{total}",
        "all_paper_claims_hold": ok == total,
        "not_evaluated": {c.key: c.why_not for c in result.not_evaluated},
        "all_claims_hold": result.all_hold,
        "claims": [c.as_dict() for c in result.paper_claims],
        "own_checks": [c.as_dict() for c in result.own_checks],
        "seeds": {
            "note": result.seed_note,
            "claims": {k: v.as_dict() for k, v in result.seed_study.items()},
        },
        "metrics": result.metrics,
        "parameters": result.parameters,
        "notes": result.notes,
        "provenance": _provenance(),
    }
    (folder / "metrics.json").write_text(json.dumps(jsonable(payload), indent=2) + "\n")
    for name, text in result.files.items():
        (folder / name).write_text(text)
    report = folder / "report.md"
    report.write_text(markdown_section(result, level=1, image_prefix=""))
    return report


#: the folder, inside an experiment's results folder, that holds its finished tasks while it runs
CHECKPOINT = ".checkpoint"


def run_experiment(
    module, cfg, folder: Path, progress=None, executor=None, workers: int | None = None
) -> ExperimentResult:
    """Run an experiment module (``module.run``) with its sweeps on ``executor`` and write it
    to ``folder``. Finished tasks are checkpointed in ``folder/.checkpoint`` (an interrupted
    run started again resumes from them) and the checkpoint is removed once the results are
    written. ``workers`` (if given) is also recorded in the config of experiments that have
    a ``workers`` setting."""
    import shutil
    from dataclasses import fields, replace

    if workers is not None and any(f.name == "workers" for f in fields(cfg)):
        cfg = replace(cfg, workers=workers)
    ckpt = folder / CHECKPOINT
    result = module.run(cfg, progress=progress, executor=executor, checkpoint=ckpt)
    write(result, folder)
    shutil.rmtree(ckpt, ignore_errors=True)
    return result


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")  # a literal | would split the cell


def _figure_cell(c: Claim) -> str:
    if c.figure is None:
        return "—"
    u = f" {c.unit}" if c.unit else ""
    crit = f" ({c.criterion})" if c.criterion else ""
    return f"{_num(c.figure)}{u}{crit}"


def _seed_cells(result: ExperimentResult, c: Claim) -> tuple[str, str]:
    st = result.seed_study.get(c.key)
    if st is None:
        return "main seed only", "—"
    notes = [st.mode] if st.mode else []
    if st.not_evaluated:
        notes.append(f"{st.not_evaluated} not evaluated")
    mode = f" ({'; '.join(notes)})" if notes else ""
    return f"{st.k}/{st.n}{mode}", st.spread()


def _holds_text(c: Claim) -> str:
    """ "yes", "no" or "not evaluated (why)"."""
    if not c.evaluated:
        return f"not evaluated ({c.why_not})"
    return "yes" if c.holds else "no"


def _holds_md(c: Claim) -> str:
    return "yes" if c.holds else f"**{_holds_text(c)}**"


def _count_text(result: ExperimentResult, paper: bool = True) -> str:
    """ "N/M" of the paper claims (or own checks), with the not-evaluated ones named."""
    cs = result.paper_claims if paper else result.own_checks
    ne = sum(not c.evaluated for c in cs)
    return f"{sum(c.holds for c in cs)}/{len(cs)}" + (f", {ne} not evaluated" if ne else "")


def _heading_count(result: ExperimentResult) -> str:
    """ "N/M hold" (and "; k not evaluated") of the paper claims, for a heading."""
    ok, total = result.paper_claims_holding
    ne = sum(not c.evaluated for c in result.paper_claims)
    return f"{ok}/{total} hold" + (f"; {ne} not evaluated" if ne else "")


def markdown_section(result: ExperimentResult, level: int = 2, image_prefix: str = "") -> str:
    h = "#" * level
    lines = [f"{h} {result.title}", "", result.summary, ""]
    lines += [f"{h}# Claims of the papers ({_heading_count(result)})", ""]
    if result.seed_note:
        lines += [f"Seeds: {result.seed_note}", ""]
    lines += [
        "| claim | source | holds | figure (criterion) | holds over seeds | figure over seeds: "
        "median [5–95 %] | evidence |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in result.paper_claims:
        mark = _holds_md(c)
        k, spread = _seed_cells(result, c)
        lines.append(
            f"| {_cell(c.text)} | {_cell(str(c.source))} | {_cell(mark)} | "
            f"{_cell(_figure_cell(c))} | "
            f"{k} | {_cell(spread)} | {_cell(c.evidence)} |"
        )
    lines.append("")
    if result.own_checks:
        lines += [
            f"{h}# Own checks (not claims of the papers; not counted above)",
            "",
            "| check | about | holds | figure (criterion) | holds over seeds | evidence |",
            "|---|---|---|---|---|---|",
        ]
        for c in result.own_checks:
            mark = _holds_md(c)
            k, _ = _seed_cells(result, c)
            lines.append(
                f"| {_cell(c.text)} | {_cell(c.source.where)} | {_cell(mark)} | "
                f"{_cell(_figure_cell(c))} | {k} | {_cell(c.evidence)} |"
            )
        lines.append("")
    for heading, text in result.sections.items():
        lines += [f"{h}# {heading}", "", text, ""]
    for stem in result.figures:
        lines += [
            f"![{stem}]({image_prefix}{stem}.png)",
            "",
            f"*{result.captions.get(stem, stem)}*",
            "",
        ]
    if result.notes:
        lines += [f"{h}# Notes", ""] + [f"* {n}" for n in result.notes] + [""]
    lines += [
        f"Numbers: `{image_prefix}metrics.json`; time series: `{image_prefix}series/*.parquet`.",
        "",
    ]
    return "\n".join(lines)


def _html_section(result: ExperimentResult, prefix: str) -> str:
    e = html.escape

    def mark(c: Claim) -> str:
        return f"<td class={'ok' if c.holds else 'bad'}>{e(_holds_text(c))}</td>"

    paper_rows = "".join(
        f"<tr><td>{e(c.text)}</td><td>{e(str(c.source))}</td>{mark(c)}"
        f"<td>{e(_figure_cell(c))}</td>"
        + "".join(f"<td>{e(x)}</td>" for x in _seed_cells(result, c))
        + f"<td>{e(c.evidence)}</td></tr>"
        for c in result.paper_claims
    )
    own_rows = "".join(
        f"<tr><td>{e(c.text)}</td><td>{e(c.source.where)}</td>{mark(c)}"
        f"<td>{e(_figure_cell(c))}</td><td>{e(_seed_cells(result, c)[0])}</td>"
        f"<td>{e(c.evidence)}</td></tr>"
        for c in result.own_checks
    )
    own = (
        "<h3>Own checks (not claims of the papers; not counted above)</h3>"
        "<table><tr><th>check</th><th>about</th><th>holds</th><th>figure (criterion)</th>"
        f"<th>holds over seeds</th><th>evidence</th></tr>{own_rows}</table>"
        if own_rows
        else ""
    )
    figs = "".join(
        f"<figure><img src='{prefix}{stem}.png' alt='{e(stem)}'>"
        f"<figcaption>{e(result.captions.get(stem, stem))}</figcaption></figure>"
        for stem in result.figures
    )
    notes = "".join(f"<li>{e(n)}</li>" for n in result.notes)
    seeds = f"<p>Seeds: {e(result.seed_note)}</p>" if result.seed_note else ""
    return (
        f"<section><h2>{e(result.title)}</h2><p>{e(result.summary)}</p>"
        f"<h3>Claims of the papers ({e(_heading_count(result))})</h3>{seeds}"
        "<table><tr><th>claim</th><th>source</th><th>holds</th><th>figure (criterion)</th>"
        "<th>holds over seeds</th><th>figure over seeds: median [5–95 %]</th><th>evidence</th>"
        f"</tr>{paper_rows}</table>{own}"
        f"{figs}{f'<h3>Notes</h3><ul>{notes}</ul>' if notes else ''}"
        f"<p>Numbers: <a href='{prefix}metrics.json'>metrics.json</a></p></section>"
    )


def _seeds_per_claim(r: ExperimentResult) -> str:
    """The seed counts of an experiment's claims, as "n (mode)" (paper claims and own
    checks; a claim without a seed study counts 1): e.g. "10 (virtual)" or
    "10 (common random numbers); 1 (computation)"."""
    counts: dict[str, list[str]] = {}
    for c in r.claims:
        st = r.seed_study.get(c.key)
        label = (f"{st.n} ({st.mode})" if st.mode else f"{st.n}") if st else "1"
        counts.setdefault(label, []).append(c.key)
    if len(counts) <= 1:
        return next(iter(counts), "1")
    main = max(counts, key=lambda k: len(counts[k]))
    rest = [f"{k} ({', '.join(v)})" for k, v in counts.items() if k != main]
    return "; ".join([main, *rest])


def _index_rows(results: list[ExperimentResult]) -> list[tuple[str, str, str, str, str]]:
    """(name, title, paper claims holding, own checks holding, seeds) per result."""
    return [
        (r.name, r.title, _count_text(r), _count_text(r, paper=False), _seeds_per_claim(r))
        for r in results
    ]


def write_index(results: list[ExperimentResult], root: Path) -> tuple[Path, Path]:
    """``index.md`` and ``index.html`` over the results written below ``root``: per
    experiment the paper claims holding and, apart, the own checks holding."""
    root.mkdir(parents=True, exist_ok=True)
    md = ["# rehabctl reproductions", ""]
    md += [
        "Paper claims are statements of paper 000 (Sun, Foroutani & Rosen) or paper 002 "
        "(Onfiani et al.), each with its section, figure or equation; own checks are ours and "
        "are counted apart.",
        "",
        "| experiment | paper claims holding | own checks holding | seeds per claim |",
        "|---|---|---|---|",
    ]
    for name, title, pc, oc, seeds in _index_rows(results):
        md.append(f"| [{title}]({name}/report.md) | {pc} | {oc} | {seeds} |")
    md.append("")
    for r in results:
        md.append(markdown_section(r, level=2, image_prefix=f"{r.name}/"))
    (root / "index.md").write_text("\n".join(md))
    style = (
        "body{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px;"
        "vertical-align:top}.ok{color:#070}.bad{color:#b00;font-weight:bold}"
        "img{max-width:100%}figcaption{font-style:italic;color:#444}"
    )
    e = html.escape
    summary = "".join(
        f"<tr><td><a href='{e(name)}/report.md'>{e(title)}</a></td><td>{e(pc)}</td>"
        f"<td>{e(oc)}</td>"
        f"<td>{e(seeds)}</td></tr>"
        for name, title, pc, oc, seeds in _index_rows(results)
    )
    body = "".join(_html_section(r, f"{r.name}/") for r in results)
    page = (
        f"<!doctype html><html><head><meta charset='utf-8'><title>rehabctl reproductions</title>"
        f"<style>{style}</style></head><body><h1>rehabctl reproductions</h1>"
        "<table><tr><th>experiment</th><th>paper claims holding</th><th>own checks holding</th>"
        f"<th>seeds per claim</th></tr>{summary}</table>{body}</body></html>"
    )
    (root / "index.html").write_text(page)
    return root / "index.md", root / "index.html"
