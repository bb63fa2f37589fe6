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
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .._json import jsonable
from .claims import (
    NOT_PRODUCED,
    PAPERS,
    Claim,
    ClaimOverSeeds,
    ClaimSpec,
    Source,
    over_seeds,
    settle,
)
from .report import _html_section, _index_rows, markdown_section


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
    """Write a result to ``folder`` (created); returns the report path.

    Args:
        result: The result.
        folder: The folder (created).

    Returns:
        The report's path.
    """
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
    a ``workers`` setting.

    Args:
        module: The experiment module.
        cfg: Its configuration.
        folder: The results folder.
        progress: Called after each finished trial or seed.
        executor: Where the sweeps run (default: local processes).
        workers: The local processes (default: the configuration's).

    Returns:
        The result.
    """
    import shutil
    from dataclasses import fields, replace

    if workers is not None and any(f.name == "workers" for f in fields(cfg)):
        cfg = replace(cfg, workers=workers)
    ckpt = folder / CHECKPOINT
    result = module.run(cfg, progress=progress, executor=executor, checkpoint=ckpt)
    write(result, folder)
    shutil.rmtree(ckpt, ignore_errors=True)
    return result


def write_index(results: list[ExperimentResult], root: Path) -> tuple[Path, Path]:
    """``index.md`` and ``index.html`` over the results written below ``root``: per
    experiment the paper claims holding and, apart, the own checks holding.

    Args:
        results: The results.
        root: The folder they were written below.

    Returns:
        (index.md, index.html).
    """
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


__all__ = [
    "CHECKPOINT",
    "NOT_PRODUCED",
    "PAPERS",
    "Claim",
    "ClaimOverSeeds",
    "ClaimSpec",
    "ExperimentResult",
    "Source",
    "_provenance",
    "markdown_section",
    "over_seeds",
    "run_experiment",
    "settle",
    "write",
    "write_index",
]
