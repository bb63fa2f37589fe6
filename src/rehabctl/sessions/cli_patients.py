"""``rehabctl patient …`` and ``rehabctl exercise …``: the records a session is of (the options
and the store as in :mod:`rehabctl.sessions.cli`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .. import cli_checks as check
from ..errors import ParameterError
from .cli import DbOpt, SeriesOpt, _open, clean_errors, console, print_table
from .text import counted

patient_app = typer.Typer(help="Patients (pseudonymous codes only).", no_args_is_help=True)
exercise_app = typer.Typer(
    help="Exercises: path, controller, assistance bounds.", no_args_is_help=True
)


def _sides() -> tuple[str, ...]:
    from .store import SIDES

    return SIDES


# ----------------------------------------------------------------------------- patients
@patient_app.command("add")
@clean_errors
def patient_add(
    code: Annotated[str, typer.Argument(help="Pseudonymous code, e.g. P-017 (never a name).")],
    side: Annotated[
        str,
        typer.Option(
            "--side",
            help="left, right, both, none, unknown.",
            callback=check.one_of(_sides, "side"),
        ),
    ] = "unknown",
    notes: Annotated[str, typer.Option(help="Free notes (no identifying data).")] = "",
    virtual_seed: Annotated[
        int | None,
        typer.Option(
            "--virtual-seed",
            help="Make it a seeded virtual patient (for `session run`).",
            callback=check.non_negative,
        ),
    ] = None,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Add a patient."""
    model = None
    if virtual_seed is not None:
        from ..sim.patient import VirtualPatient

        model = {"virtual": True, **VirtualPatient.sample(virtual_seed).describe()}
    with _open(db, series_dir, write=True) as store:
        p = store.add_patient(code, affected_side=side, notes=notes, model=model)
    console.print(f"patient [bold]{p.code}[/] added (id {p.id})")


@patient_app.command("list")
@clean_errors
def patient_list(db: DbOpt = None, series_dir: SeriesOpt = None) -> None:
    """List patients."""
    with _open(db, series_dir) as store:
        pats = store.patients()
        sessions = store.sessions()
    per = {}
    for s in sessions:
        per[s.patient] = per.get(s.patient, 0) + 1
    print_table(
        counted(len(pats), "patient"),
        ("id", "code", "side", "virtual", "sessions", "notes"),
        [
            (
                str(p.id),
                p.code,
                p.affected_side,
                "yes" if p.model else "",
                str(per.get(p.code, 0)),
                p.notes[:40],
            )
            for p in pats
        ],
    )


@patient_app.command("export")
@clean_errors
def patient_export(
    code: Annotated[str, typer.Argument(help="The patient's code.")],
    out: Annotated[
        Path, typer.Option("--out", help="Output folder.", callback=check.output_folder)
    ] = Path("export"),
    fmt: Annotated[
        str,
        typer.Option(
            "--format",
            help="csv, parquet or both.",
            callback=check.one_of(("csv", "parquet", "both"), "format"),
        ),
    ] = "both",
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Export a patient's repetitions (parameters, measures) and time series as CSV/Parquet."""
    from .reports import export_patient

    formats = ("csv", "parquet") if fmt == "both" else (fmt,)
    with _open(db, series_dir) as store:
        files = export_patient(store, code, out, formats)
    console.print("wrote " + ", ".join(str(f) for f in files))


# ----------------------------------------------------------------------------- exercises
def _pairs(items: list[str] | None, what: str) -> dict[str, str]:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ParameterError(f"'{what}' entries must be NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def _exercise_path_spec(kind: str, path: Path | None, ellipse: str | None) -> dict:
    """The exercise's path spec from '--path'/'--ellipse' (a fixture with neither gets the
    built-in figure-eight)."""
    import json

    if kind == "fixture" and path is None and ellipse is None:
        return {"builtin": "figure-eight"}
    if path is not None and ellipse is not None:
        raise ParameterError("give either '--path' or '--ellipse', not both")
    if path is not None:
        try:
            return {"path": json.loads(path.read_text())}
        except (OSError, ValueError) as exc:
            raise ParameterError(f"'--path' {path}: {exc}") from exc
    if ellipse is not None:
        return {"ellipse": _ellipse_spec(ellipse)}
    raise ParameterError("a vcac exercise needs '--ellipse cx,cy,a,b'")


def _ellipse_spec(ellipse: str) -> dict:
    """'cx,cy,a,b[,height]' as the ellipse part of a path spec."""
    try:
        v = [float(x) for x in ellipse.split(",")]
    except ValueError as exc:
        raise ParameterError(f"'--ellipse' must be cx,cy,a,b[,height], got {ellipse!r}") from exc
    if len(v) not in (4, 5):
        raise ParameterError(f"'--ellipse' must be cx,cy,a,b[,height], got {ellipse!r}")
    return {"center": v[:2], "semi_axes": v[2:4], "height": v[4] if len(v) == 5 else 0.0}


def _controller_params(param: list[str] | None) -> dict[str, float]:
    """'--param NAME=VALUE' entries as numbers."""
    ctrl = {}
    for k, v in _pairs(param, "--param").items():
        try:
            ctrl[k] = float(v)
        except ValueError as exc:
            raise ParameterError(f"'--param {k}' must be a number, got {v!r}") from exc
    return ctrl


def _assistance_bounds(bounds: list[str] | None) -> dict[str, tuple[float, float]]:
    """'--bounds NAME=LOW:HIGH' entries as (low, high) pairs."""
    bnds = {}
    for k, v in _pairs(bounds, "--bounds").items():
        try:
            lo, hi = (float(x) for x in v.split(":"))
        except ValueError as exc:
            raise ParameterError(f"'--bounds {k}' must be LOW:HIGH, got {v!r}") from exc
        bnds[k] = (lo, hi)
    return bnds


@exercise_app.command("add")
@clean_errors
def exercise_add(
    name: Annotated[str, typer.Argument(help="Exercise name.")],
    kind: Annotated[
        str,
        typer.Option(
            help="fixture (guiding fixture) or vcac.",
            callback=check.one_of(("fixture", "vcac"), "kind"),
        ),
    ] = "fixture",
    path: Annotated[
        Path | None,
        typer.Option(
            "--path",
            help="A rehabctl path file (.json) for a fixture.",
            callback=check.input_file,
        ),
    ] = None,
    ellipse: Annotated[
        str | None, typer.Option(help="cx,cy,a,b[,height] in metres (vcac, or a fixture path).")
    ] = None,
    param: Annotated[
        list[str] | None, typer.Option("--param", help="Controller parameter NAME=VALUE.")
    ] = None,
    bounds: Annotated[
        list[str] | None, typer.Option("--bounds", help="Assistance bounds NAME=LOW:HIGH.")
    ] = None,
    repetitions: Annotated[
        int, typer.Option(help="Repetitions per session.", callback=check.positive)
    ] = 5,
    speed: Annotated[
        float, typer.Option(help="Target speed along the path [m/s].", callback=check.positive)
    ] = 0.1,
    channel: Annotated[
        float | None, typer.Option(help="Channel radius [m] (vcac).", callback=check.positive)
    ] = None,
    description: Annotated[str, typer.Option(help="Free text.")] = "",
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Add an exercise (a taught path with the fixture, or an ellipse with VCAC)."""
    from .exercises import Exercise

    spec_path = _exercise_path_spec(kind, path, ellipse)
    ctrl = _controller_params(param)
    bnds = _assistance_bounds(bounds)
    ex = Exercise(
        name=name,
        kind=kind,
        path=spec_path,
        controller=ctrl,
        bounds=bnds,
        repetitions=repetitions,
        speed=speed,
        channel=channel,
        description=description,
    )
    with _open(db, series_dir, write=True) as store:
        store.add_exercise(ex)
    console.print(
        f"exercise [bold]{name}[/] added ({kind}, adaptable: {', '.join(ex.bounds) or 'none'})"
    )


@exercise_app.command("list")
@clean_errors
def exercise_list(db: DbOpt = None, series_dir: SeriesOpt = None) -> None:
    """List exercises (the built-in ones and those added)."""
    with _open(db, series_dir) as store:
        exs = store.exercises()
    print_table(
        "exercises",
        ("name", "kind", "assistance bounds (start)", "reps", "description"),
        [(e.name, e.kind, _bounds_text(e), str(e.repetitions), e.description[:60]) for e in exs],
    )


def _bounds_text(e) -> str:
    """An exercise's assistance bounds and starting values, for ``exercise list``."""
    return ", ".join(
        f"{k} ∈ [{lo:g}, {hi:g}] ({e.controller[k]:g})" for k, (lo, hi) in e.bounds.items()
    )
