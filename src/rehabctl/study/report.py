"""A study's report folder (``rehabctl study report STUDY``; the figures are drawn by
:mod:`.report_figures`):

* ``questionnaire.png`` — one panel per questionnaire item, a box plot per condition in the
  protocol's order with every participant's rating on it (the layout of paper 002's Fig. 14:
  Physical Demand, Performance, Effort, Frustration against the conditions);
* ``objective.png`` — the objective measures per condition (deviation, forces, time,
  smoothness; each participant's median over the condition's repetitions);
* ``report.md`` and ``index.html`` — protocol, participants, the table of medians and IQRs,
  the Friedman tests and the pairs that differ after Holm's correction, the methods;
* CSV for other tools: ``answers.csv`` (one row per rating), ``repetitions.csv`` (one row
  per repetition, every measure), ``participant_conditions.csv`` (the values tested: one
  row per participant and condition), ``summary.csv`` (per variable and condition: n,
  median, Q1, Q3, IQR), ``tests.csv`` (every Friedman and Wilcoxon test, raw and
  Holm-adjusted p); ``summary.json``.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

from .._json import jsonable
from ..errors import NotFoundError
from ..sessions.text import counted, fmt
from .analysis import ALPHA, Analysis, StudyData, Variable, analyse, collect
from .design import balance, williams
from .protocol import SYMBOLS  # noqa: F401  (where it was)
from .report_figures import objective_figure, questionnaire_figure
from .store import StudyStore


def _p_eq(v: float) -> str:
    s = _p(v)
    return f"p {s}" if s.startswith("<") else f"p = {s}"


def _p(v: float) -> str:
    if v is None or not math.isfinite(v):
        return "—"
    return "< 0.001" if v < 1e-3 else f"{v:.3f}"


def _superscript(n: int) -> str:
    return str(n).translate(str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻"))


def scale_words(scale) -> str:
    """A rating scale in words: ``"1–6 scale"``, ``"0–100 scale in steps of 5"``.

    Args:
        scale: the questionnaire's :class:`~rehabctl.study.questionnaire.Scale`.

    Returns:
        The words.
    """
    span = f"{scale.low:g}–{scale.high:g} scale"
    return span if scale.step == 1 else f"{span} in steps of {scale.step:g}"


def questionnaire_words(q) -> str:
    """``"4 items — Physical Demand, Performance, Effort, Frustration — on a 1–6 scale"``.

    Args:
        q: the :class:`~rehabctl.study.questionnaire.Questionnaire`.

    Returns:
        The words.
    """
    labels = ", ".join(it.label for it in q.items)
    return f"{counted(len(q.items), 'item')} — {labels} — on a {scale_words(q.scale)}"


# ----------------------------------------------------------------------------- tables
def _write_csv(path: Path, rows: list[dict]) -> None:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})
    os.replace(tmp, path)


def _summary_rows(an: Analysis) -> list[dict]:
    rows = []
    for v in an.data.variables():
        for c in an.data.conditions:
            s = an.summaries[v.key][c]
            rows.append({"variable": v.key, "label": v.label, "kind": v.kind, "condition": c,
                         "n": s["n"], "median": s["median"], "q1": s["q1"], "q3": s["q3"],
                         "iqr": s["iqr"]})  # fmt: skip
    return rows


def _test_rows(an: Analysis) -> list[dict]:
    rows = []
    for v in an.data.variables():
        f = an.omnibus[v.key]
        rows.append({"variable": v.key, "test": f["test"], "pair": "all", "n": f["n"],
                     "statistic": f["statistic"], "df": f["df"], "p": f["p"], "p_holm": "",
                     "effect": f["kendall_w"], "effect_name": "Kendall W",
                     "note": f.get("note", "")})  # fmt: skip
        for r in an.pairs[v.key]:
            rows.append({"variable": v.key, "test": r["test"], "pair": f"{r['a']}-{r['b']}",
                         "n": r["n"], "statistic": r["statistic"], "df": "", "p": r["p"],
                         "p_holm": r["p_holm"], "effect": r["median_difference"],
                         "effect_name": "median difference (b - a)",
                         "note": r.get("note", "")})  # fmt: skip
    return rows


def _value_rows(data: StudyData) -> list[dict]:
    keys = [v.key for v in data.variables()]
    rows = []
    for p in data.participants:
        order = data.orders[p]
        for c in data.conditions:
            vals = data.values.get((p, c))
            if vals is None:
                continue
            rows.append({"participant": p, "condition": c, "position": order.index(c) + 1,
                         **{k: vals.get(k) for k in keys}})  # fmt: skip
    return rows


# ----------------------------------------------------------------------------- report.md
# Each _md_ section returns its lines of report.md, from the study's data (StudyData) or its
# analysis (Analysis, with ``files``: the figures' file names by figure).
def _md_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _md_header(data: StudyData) -> list[str]:
    """The title, the virtual-participants note, the description and the study in one line."""
    pr = data.protocol
    q = pr.questionnaire
    L = [f"# {pr.title}", ""]
    if data.any_virtual():
        L += [
            "> **Virtual participants.** "
            + ("All" if data.all_virtual() else "Some")
            + " participants of this study are virtual (rehabctl.study.virtual): a seeded "
            "test device that moves as the sessions layer's virtual patients and answers from "
            "its measured effort and error. Their numbers show what the model implies; they "
            "are not data about people.",
            "",
        ]
    if pr.description:
        L += [pr.description.strip(), ""]
    n_done = len(data.participants) - len(data.incomplete)
    L += [
        f"Study `{pr.study}`: exercise `{pr.exercise}`, {pr.repetitions} repetitions per "
        f"condition, order `{pr.order.design}`, questionnaire `{q.name}` "
        f"({questionnaire_words(q)}). {counted(len(data.participants), 'participant')} "
        f"enrolled, {n_done} complete.",
        "",
    ]
    return L


def _md_conditions(data: StudyData) -> list[str]:
    """The conditions' table, their common parameters, the orders and who is incomplete."""
    pr = data.protocol
    L = [
        "## Conditions",
        "",
        _md_table(
            ["id", "label", "parameters"],
            [
                [c.id, c.label, ", ".join(f"{k} = {v:g}" for k, v in c.params.items())]
                for c in pr.conditions
            ],
        ),
        "",
    ]
    if pr.controller:
        L += [
            "Common to all: " + ", ".join(f"{k} = {v:g}" for k, v in pr.controller.items()) + ".",
            "",
        ]
    L += _md_orders(data)
    if data.incomplete:
        L += [
            "Incomplete participants (left out of the tests, kept in the summaries): "
            + "; ".join(f"{p} ({', '.join(c)} missing)" for p, c in data.incomplete.items()),
            "",
        ]
    return L


def _md_orders(data: StudyData) -> list[str]:
    """The order design in words, with the balance a Williams design reached."""
    pr, conds = data.protocol, data.conditions
    bal = balance([data.orders[p] for p in data.participants])
    if pr.order.design == "latin":
        rows = len(williams(len(conds)))
        return [
            f"Orders: Williams design with {rows} sequences; "
            + (
                "positions and first-order carry-over are balanced over these participants."
                if bal["positions_balanced"] and bal["carryover_balanced"]
                else f"with {len(data.participants)} participants (not a multiple of {rows}) "
                "the balance is incomplete."
            ),
            "",
        ]
    if pr.order.design == "fixed":
        return [
            "Order: fixed, "
            + " → ".join(pr.order.sequence or conds)
            + " for everyone (condition and position are confounded: learning or fatigue "
            "shows up as a condition effect).",
            "",
        ]
    return [f"Order: random per participant (seed {pr.order.seed}).", ""]


def _md_summary_table(an: Analysis, measures: bool) -> str:
    """The table (Markdown) of medians [Q1, Q3] per condition with Friedman's p and Kendall's
    W: of the objective measures if ``measures``, else of the questionnaire's variables."""
    conds = an.data.conditions
    header = ["variable", *[f"{c}" for c in conds], "Friedman p", "Kendall W"]

    def row(v: Variable) -> list[str]:
        cells = [v.label]
        for c in conds:
            s = an.summaries[v.key][c]
            cells.append(
                f"{fmt(s['median'] * v.scale)} [{fmt(s['q1'] * v.scale)}, {fmt(s['q3'] * v.scale)}]"
            )
        f = an.omnibus[v.key]
        return [*cells, _p(f["p"]), fmt(f["kendall_w"], 2)]

    variables = an.data.variables()
    return _md_table(header, [row(v) for v in variables if (v.kind == "measure") == measures])


def _md_questionnaire(an: Analysis, files: dict[str, str]) -> list[str]:
    """The questionnaire's figure, its items and the table of its ratings."""
    pr, conds = an.data.protocol, an.data.conditions
    q = pr.questionnaire
    labels = {c.id: c.label for c in pr.conditions}
    L = [
        "## Questionnaire",
        "",
        f"![questionnaire]({files['questionnaire']})",
        "",
        f"Items ({q.reference or q.name}):",
        "",
    ]
    L += [
        f"* **{it.label}** — {it.question} ({q.scale.low:g} = {it.anchors[0]}, "
        f"{q.scale.high:g} = {it.anchors[1]})"
        for it in q.items
    ]
    L += ["", "### Medians [Q1, Q3] per condition", ""]
    L += [_md_summary_table(an, measures=False), ""]
    L += ["Conditions: " + "; ".join(f"{c} = {labels[c]}" for c in conds) + ".", ""]
    return L


def _md_comparison(an: Analysis, v: Variable) -> str:
    """The list item of variable ``v``: its Friedman test and the pairs that differ after
    Holm's correction."""
    f = an.omnibus[v.key]
    sig = [r for r in an.pairs[v.key] if r["significant"]]
    head = (
        f"* **{v.label}** — Friedman χ²({f['df']}) = {fmt(f['statistic'])}, "
        f"{_p_eq(f['p'])}, W = {fmt(f['kendall_w'], 2)}, n = {f['n']}"
    )
    if f.get("note"):
        head += f" ({f['note']})"
    if not sig:
        head += "; no pair differs after Holm's correction"
    elif v.kind == "measure":
        head += f"; {len(sig)} of {len(an.pairs[v.key])} pairs differ after Holm's correction"
    else:
        head += "; pairs that differ: " + ", ".join(
            f"{r['a']}–{r['b']} (Δ median {fmt(r['median_difference'] * v.scale)}, "
            f"p_Holm {_p(r['p_holm'])})"
            for r in sig
        )
    return head


def _md_comparisons(an: Analysis, files: dict[str, str]) -> list[str]:
    """The objective measures' figure and table, and the paired comparisons."""
    conds = an.data.conditions
    variables = an.data.variables()
    L = [
        "## Objective measures",
        "",
        f"![objective measures]({files['objective']})",
        "",
        _md_summary_table(an, measures=True),
        "",
        "## Paired comparisons",
        "",
        f"Friedman test across the {len(conds)} conditions (n = complete participants), then "
        f"the Wilcoxon signed-rank test for each of the {len(conds) * (len(conds) - 1) // 2} "
        f"pairs, p-values adjusted by Holm's method per variable (α = {ALPHA}). Pairs that "
        "differ after the correction are listed (Δ median: second − first).",
        "",
    ]
    L += [_md_comparison(an, v) for v in variables]
    n_min = min((an.omnibus[v.key]["n"] for v in variables), default=0)
    pairs = len(conds) * (len(conds) - 1) // 2
    if 0 < n_min <= 25 and pairs > 1:
        floor = pairs * 2.0 ** (1 - n_min)
        L += [
            "",
            f"With n = {n_min} participants the smallest two-sided signed-rank p-value is "
            f"2/2{_superscript(n_min)} = {_p(2.0 ** (1 - n_min))}, so no Holm-adjusted p over "
            f"{pairs} pairs "
            f"can fall below {_p(min(1.0, floor))}; pairs at that value differed in every "
            "participant the same way.",
        ]
    return L


#: the closing sections (tests.csv, methods, files), the same for every study
_MD_METHODS = (
    "",
    "Every test, with raw and adjusted p-values, is in `tests.csv`.",
    "",
    "## Methods",
    "",
    "Each participant contributes one value per condition: the questionnaire rating, and "
    "for each objective measure the median over that condition's repetitions. Summaries "
    "are medians and quartiles (linear interpolation). Ratings are ordinal and the "
    "measures need not be normal, and the design is within-subject, so the tests are "
    "rank-based and paired: the Friedman test (χ² approximation with ties corrected; "
    "Kendall's W = χ²/(n(k−1)) as effect size) across all conditions and Wilcoxon "
    "signed-rank tests (SciPy, two-sided; zero differences discarded; exact or "
    "permutation null distribution for small n) for the pairs, with Holm's step-down "
    "adjustment, which controls the family-wise error rate over a variable's pairs "
    "without assuming independence.",
    "",
    "## Files",
    "",
    "`answers.csv` (one row per rating), `repetitions.csv` (one row per repetition, every "
    "measure), `participant_conditions.csv` (the values tested), `summary.csv` (n, median, "
    "Q1, Q3, IQR per variable and condition), `tests.csv`, `summary.json`.",
    "",
)


def _markdown(an: Analysis, files: dict[str, str]) -> str:
    return "\n".join(
        [
            *_md_header(an.data),
            *_md_conditions(an.data),
            *_md_questionnaire(an, files),
            *_md_comparisons(an, files),
            *_MD_METHODS,
        ]
    )


_STYLE = (
    "body{font-family:sans-serif;max-width:1150px;margin:auto;padding:1em;color:#222}"
    "table{border-collapse:collapse;margin:1em 0;font-size:85%}"
    "td,th{border:1px solid #ccc;padding:3px 7px;text-align:right}th{background:#f3f3f3}"
    "td:first-child,th:first-child{text-align:left}img{max-width:100%}"
    "blockquote{border-left:4px solid #b00;margin:1em 0;padding:.2em 1em;background:#fff4f4}"
)


def _html(md: str, title: str) -> str:
    import markdown

    body = markdown.markdown(md, extensions=["tables"])
    import html as _h

    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{_h.escape(title)}</title>"
        f"<style>{_STYLE}</style></head><body>{body}</body></html>"
    )


def study_report(studies: StudyStore, name: str, out: Path) -> Path:
    """Write the report folder of study ``name`` (module doc).

    Args:
        studies: the study tables.
        name: the study's name.
        out: the folder to write into (created if needed).

    Returns:
        The path of ``out/report.md``.

    Raises:
        NotFoundError: no such study, or no condition answered yet.
    """
    data = collect(studies, name)
    if not any(data.values):
        raise NotFoundError(
            f"study {name!r} has no answered condition yet (run `rehabctl study run` first)"
        )
    an = analyse(data)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"questionnaire": "questionnaire.png", "objective": "objective.png"}
    questionnaire_figure(data, out / files["questionnaire"])
    objective_figure(data, [v for v in data.variables() if v.kind == "measure"],
                     out / files["objective"])  # fmt: skip
    _write_csv(out / "answers.csv", data.answers)
    _write_csv(out / "repetitions.csv", data.repetitions)
    _write_csv(out / "participant_conditions.csv", _value_rows(data))
    _write_csv(out / "summary.csv", _summary_rows(an))
    _write_csv(out / "tests.csv", _test_rows(an))
    summary = {
        "study": data.protocol.study,
        "protocol": data.protocol.to_dict(),
        "participants": data.participants,
        "virtual": data.virtual,
        "orders": data.orders,
        "incomplete": data.incomplete,
        "summaries": an.summaries,
        "friedman": an.omnibus,
        "wilcoxon_holm": an.pairs,
    }
    (out / "summary.json").write_text(json.dumps(jsonable(summary), indent=1, ensure_ascii=False))
    md = _markdown(an, files)
    (out / "report.md").write_text(md, encoding="utf-8")
    (out / "index.html").write_text(_html(md, data.protocol.title), encoding="utf-8")
    return out / "report.md"
