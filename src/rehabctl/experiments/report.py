"""The reports of experiment results: Markdown and HTML sections, the index rows."""

from __future__ import annotations

import html
from typing import TYPE_CHECKING

from .claims import Claim, _num

if TYPE_CHECKING:
    from .results import ExperimentResult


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


def _claim_row(result: ExperimentResult, c: Claim, about: str, spread: bool) -> str:
    """One claim's row of a report's claims table (the spread over seeds for paper claims)."""
    k, over = _seed_cells(result, c)
    seeds = f"{k} | {_cell(over)}" if spread else f"{k}"
    return (
        f"| {_cell(c.text)} | {_cell(about)} | {_cell(_holds_md(c))} | "
        f"{_cell(_figure_cell(c))} | {seeds} | {_cell(c.evidence)} |"
    )


def markdown_section(result: ExperimentResult, level: int = 2, image_prefix: str = "") -> str:
    """A result as a Markdown section: title, summary, the paper claims' table (with their
    spread over seeds), the own checks' table, the extra sections, figures and notes.

    Args:
        result: The experiment's result.
        level: Heading level of the title (its subsections one deeper).
        image_prefix: Prefix of the figures' and data files' paths (the folder of the
            result relative to the Markdown file).

    Returns:
        The section's Markdown text.
    """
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
    lines += [_claim_row(result, c, str(c.source), spread=True) for c in result.paper_claims]
    lines.append("")
    if result.own_checks:
        lines += [
            f"{h}# Own checks (not claims of the papers; not counted above)",
            "",
            "| check | about | holds | figure (criterion) | holds over seeds | evidence |",
            "|---|---|---|---|---|---|",
        ]
        lines += [_claim_row(result, c, c.source.where, spread=False) for c in result.own_checks]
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
