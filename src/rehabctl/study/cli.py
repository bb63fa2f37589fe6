"""``rehabctl study …``: user studies on the command line (docs/study.md).

* ``study presets`` / ``study check PROTOCOL`` — the shipped protocols; a protocol checked
  against its exercise (every condition's controller built) and its first orders shown;
* ``study run PROTOCOL --participant ID [--virtual]`` — one participant through the
  conditions (resumes where it stopped); the questionnaire on the terminal, or answered by the
  virtual participant;
* ``study simulate PROTOCOL --participants N`` — N virtual participants in parallel;
* ``study status STUDY`` / ``study list`` / ``study report STUDY``.

Bad input — an unknown or malformed protocol, an unknown parameter, a missing condition, an
answer off the scale, a participant id of another study — is one line on stderr and exit
code 2; nothing committed is lost, and what was checked before any work wrote nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import typer

from .. import cli_checks as check
from ..errors import ParameterError
from ..live.cli import wrench_sources
from ..sessions.cli import (
    DbOpt,
    SeriesOpt,
    _open,
    clean_errors,
    console,
    print_table,
    write_report,
)
from ..sessions.text import counted

study_app = typer.Typer(
    help="User studies: protocols, participants, questionnaires, reports.", no_args_is_help=True
)


def _protocol(source: str) -> str:
    """A protocol that loads and validates (a file or a preset), checked while parsing."""
    from .protocol import load

    try:
        load(source)
    except ParameterError as exc:
        raise typer.BadParameter(str(exc)) from exc
    return source


ProtocolArg = Annotated[
    str,
    typer.Argument(
        help="A protocol file (.yaml, .yml, .json) or a preset name.", callback=_protocol
    ),
]


def register(app: typer.Typer) -> None:
    """Add the ``study`` command group to the main ``rehabctl`` app.

    Args:
        app: the main app.
    """
    app.add_typer(study_app, name="study")


def _bound(store, source: str):
    """(protocol, its text, the condition exercises) — checked before any work."""
    from .protocol import load, load_text

    protocol = load(source)
    text, _ = load_text(source)
    return protocol, text, protocol.bind(store.exercise(protocol.exercise))


@study_app.command("presets")
@clean_errors
def study_presets() -> None:
    """The protocols shipped with rehabctl."""
    from .protocol import presets

    for name, title in presets().items():
        console.print(f"[bold]{name}[/]: {title}", highlight=False)


@study_app.command("check")
@clean_errors
def study_check(
    protocol: ProtocolArg,
    participants: Annotated[
        int, typer.Option(help="Show the orders of this many.", callback=check.positive)
    ] = 6,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Check a protocol (conditions against the exercise, every controller built) and show
    its conditions and the first participants' orders. A protocol on a built-in exercise is
    checked without a database when there is none (nothing is created)."""
    from ..errors import NotFoundError
    from ..sessions.cli import open_store
    from ..sessions.exercises import BUILTIN
    from ..sessions.store import describe_url
    from .design import balance
    from .protocol import load
    from .runner import condition_runtimes

    try:
        store = open_store(db, series_dir)
    except NotFoundError:
        p = load(protocol)
        if p.exercise not in BUILTIN:
            raise
        exercises = p.bind(BUILTIN[p.exercise])
        console.print(
            f"no database at {describe_url(db)} (none was created): checked against the "
            f"built-in exercise {p.exercise!r}",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
    else:
        with store:
            p, _, exercises = _bound(store, protocol)
    condition_runtimes(exercises)
    print_table(
        f"study {p.study}: {p.title}",
        ("id", "label", "exercise", "controller"),
        [
            (c.id, c.label, exercises[c.id].name, _controller_text(exercises[c.id]))
            for c in p.conditions
        ],
    )
    q = p.questionnaire
    console.print(
        f"{p.repetitions} repetitions per condition; questionnaire {q.name}: "
        f"{', '.join(q.keys)} on {q.scale.describe()}",
        highlight=False,
    )
    orders = [p.order_for(i, f"participant-{i + 1}") for i in range(participants)]
    for i, o in enumerate(orders):
        console.print(f"  participant {i + 1}: {' → '.join(o)}", highlight=False)
    b = balance(orders)
    console.print(
        f"order {p.order.design}: positions balanced {b['positions_balanced']}, carry-over "
        f"balanced {b['carryover_balanced']} (over these {participants})",
        highlight=False,
    )


def _controller_text(ex) -> str:
    """A condition's controller parameters, for ``study check``."""
    return ", ".join(f"{k}={v:g}" for k, v in ex.controller.items())


def _participant_seed(code: str, seed: int | None) -> int:
    from ..sessions.patients import code_seed

    return code_seed(code) if seed is None else int(seed)


@study_app.command("run")
@clean_errors
def study_run(
    ctx: typer.Context,
    protocol: ProtocolArg,
    participant: Annotated[str, typer.Option("--participant", help="Participant code.")],
    virtual: Annotated[
        bool,
        typer.Option(
            "--virtual/--person",
            help="A virtual participant moves and answers (test device); --person asks the "
            "questionnaire on the terminal.",
        ),
    ] = False,
    seed: Annotated[
        int | None,
        typer.Option(
            help="Virtual participant's seed, or a --person run's simulated movement's "
            "(default: from the code; not with --live).",
            callback=check.non_negative,
        ),
    ] = None,
    live: Annotated[
        bool,
        typer.Option(
            "--live",
            help="A person in the live app (the page of `rehabctl live`): their laps are the "
            "repetitions, the questionnaire is asked on the page.",
        ),
    ] = False,
    robot: Annotated[
        str | None,
        typer.Option(
            "--robot",
            help="With --live: the live app's robot (panda, ur10, point; default panda). "
            "Without: 'panda' runs the simulated movement on the Franka Panda in MuJoCo "
            "(default: the virtual loop).",
        ),
    ] = None,
    device: Annotated[
        str | None,
        typer.Option(
            "--device",
            help="With --live: the live app's device URL: sim:panda (default), sim:ur10, "
            "sim:point or franka://HOST (--robot NAME is --device sim:NAME).",
            show_default=False,
        ),
    ] = None,
    hand: Annotated[
        str,
        typer.Option(
            help="With --live on a robot: where the handle's wrench comes from: simulated "
            "(the simulated hand, for franka-sim), estimate (the robot's estimate) or sensor "
            "(an ATI Net F/T sensor, --sensor).",
            callback=check.one_of(wrench_sources, "hand"),
        ),
    ] = "simulated",
    sensor: Annotated[
        str | None, typer.Option(help="With --live --hand sensor: the F/T sensor's address.")
    ] = None,
    host: Annotated[str, typer.Option(help="With --live: address to serve on.")] = "127.0.0.1",
    port: Annotated[
        int,
        typer.Option(help="With --live: port (0: any free port).", callback=check.within(0, 65535)),
    ] = 8080,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="With --live: the live run's results folder (results/live/<time>).",
            callback=check.output_folder,
        ),
    ] = None,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Run (or resume) one participant: every condition in their order, each repetition
    recorded as it finishes, the questionnaire after each condition."""
    opts = _LiveOptions(robot, device, hand, sensor, host, port, out)
    if url := _check_run_options(ctx, live, virtual, opts):  # the live app's device
        return _run_live(protocol, participant, url, opts, db, series_dir)
    _run_simulated(protocol, participant, virtual, seed, robot, db, series_dir)


@dataclass(frozen=True)
class _LiveOptions:
    """The options of ``study run`` for the live app (``--robot`` also means the simulated
    movement's robot without ``--live``)."""

    robot: str | None
    device: str | None
    hand: str
    sensor: str | None
    host: str
    port: int
    out: Path | None


def _check_run_options(
    ctx: typer.Context, live: bool, virtual: bool, opts: _LiveOptions
) -> str | None:
    """Checks of ``study run`` (nothing started); the live app's device URL with --live, else
    None (the simulated movement)."""
    if live:
        if ignored := check.given(ctx, "seed"):
            raise ParameterError(
                f"{ignored[0]} seeds a virtual participant or a --person run's simulated "
                "movement; with '--live' a person moves and answers: leave it out"
            )
        return _check_live_options(virtual, opts)
    if opts.device is not None:
        raise ParameterError(
            "'--device' needs --live (a person in the live app on that device); "
            "`rehabctl session run --device` runs a simulated patient on one"
        )
    if ignored := check.given(ctx, "hand", "sensor", "host", "port", "out"):
        raise ParameterError(
            f"{ignored[0]} is an option of the live app: it needs '--live' (a person in the "
            "app); add --live, or leave it out"
        )
    if opts.robot not in (None, "panda"):
        raise ParameterError(
            f"'--robot' without --live must be 'panda' (the Franka Panda in MuJoCo) or left "
            f"out (the virtual loop), got {opts.robot!r}"
        )
    return None


def _run_simulated(
    protocol: str,
    participant: str,
    virtual: bool,
    seed: int | None,
    robot: str | None,
    db: str | None,
    series_dir: Path | None,
) -> None:
    """``study run`` without --live: the participant enrolled (or resumed), their conditions
    run on the simulated movement, answered by the virtual participant or at the terminal."""
    from ..sessions.patients import restore_patient
    from .respondents import TerminalRespondent, VirtualRespondent
    from .runner import SimulatedSource, condition_runtimes, run_participant
    from .store import StudyStore
    from .virtual import VirtualParticipant

    with _open(db, series_dir, write=True) as store:
        p, text, exercises = _bound(store, protocol)
        runtimes = condition_runtimes(exercises, robot == "panda")
        store.check_writable()
        vp = VirtualParticipant.sample(_participant_seed(participant, seed), p.virtual)
        studies = StudyStore(store)
        model = vp.describe() if virtual else {"simulated_movement": {"seed": vp.seed}}
        part = studies.enrol(p, participant, exercises, virtual=virtual, model=model, source=text)
        if not virtual and part.model and part.model.get("simulated_movement"):
            vp = VirtualParticipant.sample(part.model["simulated_movement"]["seed"], p.virtual)
        restore_patient(store, participant, vp.patient)
        respondent = VirtualRespondent(vp.answers) if virtual else TerminalRespondent(console)
        source = SimulatedSource(vp.patient, runtimes)
        line = _lines(participant, part, p)
        if not virtual:  # a person answers at the terminal: plain lines, no live display
            run_participant(studies, p, part, source, respondent, line)
        else:
            _run_with_bar(studies, p, part, source, respondent, participant, line)
    console.print(
        f"participant [bold]{participant}[/] complete: {len(part.order)} conditions of study "
        f"{p.study} → `rehabctl study report {p.study}`"
    )


def _run_with_bar(studies, p, part, source, respondent, participant: str, line) -> None:
    """A virtual participant's run under a live progress bar of its repetitions; the other
    events as plain lines."""
    from .runner import run_participant

    done = sum(1 for r in studies.runs(part.id) if r.status == "answered")
    total = len(part.order) * p.repetitions
    with check.progress_bar(console, "repetitions") as bar:
        task = bar.add_task(participant, total=total, completed=done * p.repetitions)

        def show(ev) -> None:
            if ev.kind == "repetition":
                bar.update(task, advance=1, description=f"{participant} {ev.condition}")
            else:
                line(ev)

        run_participant(studies, p, part, source, respondent, show)


def _lines(participant: str, part, p):
    """Plain progress lines (a person's run: no live display around their input)."""

    def line(ev) -> None:
        if ev.kind == "repetition":
            m = ev.measures
            console.print(
                f"{participant} {ev.condition} (condition {ev.position + 1}/"
                f"{len(part.order)}): repetition {ev.index + 1}/{p.repetitions} recorded, "
                f"RMS deviation {m['rms_deviation_m'] * 1e3:.1f} mm",
                highlight=False,
                markup=False,
            )
        elif ev.kind == "answered":
            console.print(
                f"{participant} {ev.condition}: "
                + ", ".join(f"{k} {v:g}" for k, v in ev.answers.items()),
                highlight=False,
                markup=False,
            )
        elif ev.kind == "aborted":
            console.print(
                f"{participant} {ev.condition}: an interrupted attempt was given up (its "
                "repetitions are kept); running the condition again",
                highlight=False,
                markup=False,
            )

    return line


def _check_live_options(virtual: bool, opts: _LiveOptions) -> str:
    """Checks of ``study run --live`` (nothing started); the device URL."""
    from ..devices import ROBOTS, parse_device_url
    from ..live.cli import check_port
    from ..live.loop import check_hand

    if virtual:
        raise ParameterError(
            "'--live' records a person in the live app; a virtual participant runs without it"
        )
    robot, device = opts.robot, opts.device
    if robot is not None and robot not in ROBOTS:
        raise ParameterError(f"'--robot' must be one of {', '.join(ROBOTS)}, got {robot!r}")
    if device is not None:
        try:
            parse_device_url(device)
        except ParameterError as exc:
            raise ParameterError(f"'--device': {exc}") from exc
        if robot is not None and device != f"sim:{robot}":
            raise ParameterError(f"'--robot' {robot} contradicts '--device' {device}")
    url = device or f"sim:{robot or 'panda'}"
    check_hand(url, opts.hand, opts.sensor)  # --port, --out: checked while parsing (as `live`)
    check_port(opts.host, opts.port)  # a taken port is an error, not a silent move to the next one
    return url


def _run_live(protocol, participant, url, opts: _LiveOptions, db, series_dir) -> None:
    """``study run --live``: checks (nothing written on bad input), the live app, the
    participant's conditions on its page (docs/study.md, "Running")."""
    from ..live.controller import LiveConfig
    from .in_app import check_live, place, run_live
    from .respondents import StudyStopped
    from .store import StudyStore

    cfg = LiveConfig()
    with _open(db, series_dir, write=True) as store:
        p, text, exercises = _bound(store, protocol)
        check_live(exercises, cfg.kappa, cfg.fixture_max_force)
        store.check_writable()
        studies = StudyStore(store)
        from ..live.app import LiveApp, default_out
        from ..live.cli import served_url
        from ..live.loop import LoopProcess

        robot = url[4:] if url.startswith("sim:") else "franka"
        console.print(f"starting the {url} loop (building kernels on first use)…")
        loop = LoopProcess(url, cfg=cfg, hand=opts.hand, sensor=opts.sensor)
        app = None
        try:
            app = LiveApp(loop, opts.host, opts.port, opts.out or default_out(robot))
            url = served_url(app, opts.host, opts.port)
            path = next(iter(exercises.values())).arc_path
            place(path, loop.home_grip, loop.center, cfg.workspace_half)  # before enrolling
            part = studies.enrol(
                p,
                participant,
                exercises,
                virtual=False,
                model={"live": robot, "device": url},
                source=text,
            )
            console.print(
                f"study {p.study}, participant {participant}: open {url} — the page "
                "steps through the conditions (Ctrl-C here stops too)",
                highlight=False,
                markup=False,
            )
            try:
                run_live(studies, p, part, app, exercises, _lines(participant, part, p))
            except StudyStopped as exc:
                console.print(
                    f"stopped: {exc}; run the same command again to resume",
                    highlight=False,
                    markup=False,
                )
                raise typer.Exit(1) from None
        finally:
            if app is not None:
                rec = app.close()
                console.print(f"live run recorded → {rec}", highlight=False, markup=False)
            else:
                loop.close()
    console.print(
        f"participant [bold]{participant}[/] complete: {len(part.order)} conditions of study "
        f"{p.study} → `rehabctl study report {p.study}`"
    )


@study_app.command("simulate")
@clean_errors
def study_simulate(
    protocol: ProtocolArg,
    participants: Annotated[
        int,
        typer.Option("--participants", help="Virtual participants.", callback=check.positive),
    ] = 10,
    seed: Annotated[
        int, typer.Option(help="Root seed of the participants.", callback=check.non_negative)
    ] = 0,
    robot: Annotated[
        bool, typer.Option("--robot/--virtual-loop", help="Panda in MuJoCo (fixture).")
    ] = False,
    engine: Annotated[str, typer.Option(help="Executor: local or ray.")] = "local",
    address: Annotated[str | None, typer.Option(help="Ray address (--engine ray).")] = None,
    workers: Annotated[int | None, typer.Option(help="Parallel participants.")] = None,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Run N virtual participants (codes STUDY/v01 …) through the study, in parallel;
    resumes if some are already done."""
    from ..engine import executor_from_options
    from .runner import simulate_participants
    from .store import StudyStore

    executor = executor_from_options(engine, address, workers)
    with executor, _open(db, series_dir, write=True) as store:
        p, text, exercises = _bound(store, protocol)
        store.check_writable()
        with check.progress_bar(console, "participants") as bar:
            task = bar.add_task(f"study {p.study}", total=participants)
            res = simulate_participants(
                StudyStore(store),
                p,
                exercises,
                participants,
                seed=seed,
                robot=robot,
                source_text=text,
                executor=executor,
                progress=lambda code: bar.update(task, advance=1, description=code),
            )
    console.print(
        f"study [bold]{p.study}[/]: {res['written']} virtual participants run, "
        f"{res['skipped']} already complete → `rehabctl study report {p.study}`"
    )


@study_app.command("status")
@clean_errors
def study_status(
    study: Annotated[str, typer.Argument(help="Study name.")],
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Each participant's conditions: done (✓), recorded but not answered (?), interrupted
    (!), to do (·)."""
    from .store import StudyStore

    with _open(db, series_dir) as store:
        studies = StudyStore(store)
        rec = studies.study(study)
        parts = studies.participants(study)
        runs = {p.code: studies.runs(p.id) for p in parts}
    n = len(rec.protocol.conditions)
    mark = {"answered": "✓", "recorded": "?", "running": "!", "aborted": "!"}
    rows = []
    for p in parts:
        last = {r.position: r for r in runs[p.code]}
        cells = [f"{c} {mark.get(last[k].status, '·') if k in last else '·'}"
                 for k, c in enumerate(p.order)]  # fmt: skip
        rows.append((p.code, "yes" if p.virtual else "", *cells))
    print_table(
        f"study {rec.name}: {counted(len(parts), 'participant')}",
        ("participant", "virtual", *(f"{k + 1}" for k in range(n))),
        rows,
    )


@study_app.command("list")
@clean_errors
def study_list(db: DbOpt = None, series_dir: SeriesOpt = None) -> None:
    """The studies in the database."""
    from .store import StudyStore

    with _open(db, series_dir) as store:
        studies = StudyStore(store)
        rows = [(s, len(studies.participants(s.name))) for s in studies.studies()]
    if not rows:
        console.print("no studies in this database (`rehabctl study run` creates one)")
    for s, n in rows:
        console.print(
            f"{s.name}: {s.title} — {counted(n, 'participant')}, protocol {s.sha256[:12]}",
            highlight=False,
        )


@study_app.command("report")
@clean_errors
def study_report_cmd(
    study: Annotated[str, typer.Argument(help="Study name.")],
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Folder (default study-NAME).", callback=check.output_folder),
    ] = None,
    db: DbOpt = None,
    series_dir: SeriesOpt = None,
) -> None:
    """Box plots per condition (paper 002 Fig. 14's layout), medians and IQRs, Friedman and
    Wilcoxon signed-rank tests with Holm's correction, CSV."""
    from .report import study_report
    from .store import StudyStore

    write_report(
        lambda store, name, folder: study_report(StudyStore(store), name, folder),
        study,
        out or Path(f"study-{study}"),
        db,
        series_dir,
        note=" (and index.html, PNG and CSV beside it)",
    )
