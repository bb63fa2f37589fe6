"""``rehabctl cohort simulate|report|list``: virtual-patient cohorts (the options and the store
as in :mod:`rehabctl.sessions.cli`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .. import cli_checks as check
from ..errors import NotFoundError, ParameterError
from .cli import DbOpt, SeriesOpt, _open, clean_errors, console, write_report
from .text import counted

cohort_app = typer.Typer(
    help="Virtual-patient cohorts: simulate and compare.", no_args_is_help=True
)


@cohort_app.command("simulate")
@clean_errors
def cohort_simulate(
    patients: Annotated[
        int, typer.Option("--patients", help="Virtual patients.", callback=check.positive)
    ] = 20,
    sessions: Annotated[
        int, typer.Option("--sessions", help="Sessions per patient.", callback=check.positive)
    ] = 10,
    repetitions: Annotated[
        int | None,
        typer.Option(help="Per session (default: exercise's).", callback=check.positive),
    ] = None,
    assistance: Annotated[
        str,
        typer.Option(
            help="fixed, adaptive or both.",
            callback=check.one_of(("fixed", "adaptive", "both"), "assistance"),
        ),
    ] = "both",
    exercise: Annotated[str, typer.Option(help="Exercise name.")] = "figure-eight",
    robot: Annotated[bool, typer.Option("--robot/--virtual", help="Panda in the loop.")] = False,
    cohort: Annotated[
        str, typer.Option("--cohort", help="Cohort name (resumes if it exists).")
    ] = "default",
    seed: Annotated[
        int, typer.Option(help="Root seed of the patients.", callback=check.non_negative)
    ] = 0,
    engine: Annotated[str, typer.Option(help="Executor: local or ray.")] = "local",
    address: Annotated[
        str | None, typer.Option(help="Ray cluster address (with --engine ray).")
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(help="Parallel tasks (default: the cores available)."),
    ] = None,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Simulate a cohort of virtual patients through sessions into the database."""
    from ..cli_engine import executor_or_exit
    from .cohort import CONDITIONS, simulate_cohort

    conds = list(CONDITIONS) if assistance == "both" else [assistance]
    executor = executor_or_exit(engine, address, workers)  # started before the progress bar
    with executor, _open(db, series_dir, write=True) as store:
        ex = store.exercise(exercise)
        if robot and ex.kind != "fixture":
            raise ParameterError(f"'--robot' needs a fixture exercise; {ex.name!r} is {ex.kind}")
        reps = repetitions or ex.repetitions
        with check.progress_bar(console, "courses") as bar:
            # one course = one patient's sessions in one condition
            task = bar.add_task(
                f"cohort {cohort}: {counted(patients, 'patient')} × "
                f"{counted(len(conds), 'condition')}",
                total=patients * len(conds),
            )
            res = simulate_cohort(
                store,
                cohort,
                ex,
                patients=patients,
                sessions=sessions,
                repetitions=reps,
                conditions=conds,
                seed=seed,
                robot=robot,
                executor=executor,
                progress=lambda t: bar.update(
                    task, advance=1, description=f"cohort {cohort}: {t.code}"
                ),
            )
    console.print(
        f"cohort [bold]{cohort}[/]: {res['written']} courses written ({res['repetitions']} "
        f"repetitions), {res['skipped']} already complete → `rehabctl cohort report --cohort {cohort}`"
    )


@cohort_app.command("report")
@clean_errors
def cohort_report_cmd(
    cohort: Annotated[str, typer.Option("--cohort", help="Cohort name.")] = "default",
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Folder (default cohort-NAME).", callback=check.output_folder),
    ] = None,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Fixed vs adaptive: figures over sessions and a table with 95 % confidence intervals."""
    from .reports import cohort_report

    write_report(cohort_report, cohort, out or Path(f"cohort-{cohort}"), db, series_dir)


@cohort_app.command("list")
@clean_errors
def cohort_list(db: DbOpt = None, series_dir: SeriesOpt = None) -> None:
    """List cohorts."""
    with _open(db, series_dir) as store:
        cs = store.cohorts()
    if not cs:
        raise NotFoundError("no cohorts in this database (run `rehabctl cohort simulate`)")
    for c in cs:
        console.print(
            f"{c['id']}: {c['name']} (seed {c['seed']}, {c['created_at']:%Y-%m-%d %H:%M})"
        )
