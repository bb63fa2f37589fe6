"""Checks of command-line values for every ``rehabctl`` command — run before any work.

Two parts:

* :class:`OneLineErrors`, the click group class of the ``rehabctl`` app: every user error — a
  bad option value (click's own type checks and the checks below), a ``typer.BadParameter``
  raised in a command, or a :class:`~rehabctl.errors.RehabctlError` (``ParameterError``, …)
  that escapes a command — is printed as ONE line on stderr, ``error: <what was wrong>``, with
  exit code 2 and no traceback. Anything else is a bug and keeps its traceback.
* option callbacks (``typer.Option(callback=...)``) that check one value while the command
  line is parsed, i.e. before the command starts: :func:`non_negative`, :func:`positive`,
  :func:`within`, :func:`one_of`, :func:`c_identifier`, :func:`output_folder`,
  :func:`not_a_file`, :func:`input_file`, :func:`input_folder`, :func:`increasing`. Each raises ``typer.BadParameter`` with what was
  expected; click adds the option's name.
* :func:`given`, for a command that refuses an option its other options would make it ignore
  (``live --bench --port 8090``): which of some options were given on the command line.

Use in a command::

    seed: Annotated[int, typer.Option(callback=cli_checks.non_negative)] = 0
    out: Annotated[Path, typer.Option(callback=cli_checks.output_folder)] = Path("results")
"""

from __future__ import annotations

import inspect
import os
import re
import sys
import tempfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import typer
from typer.core import TyperGroup

try:  # typer ≥ 0.20 ships its own copy of click; earlier versions use click itself
    from typer._click import exceptions as _cx
except ImportError:  # pragma: no cover - depends on the installed typer
    from click import exceptions as _cx

from .errors import RehabctlError

__all__ = [
    "OneLineErrors",
    "c_identifier",
    "call_on_exit",
    "given",
    "increasing",
    "input_file",
    "input_folder",
    "non_negative",
    "not_a_file",
    "one_of",
    "output_folder",
    "positive",
    "within",
]


def _one_line(message: str) -> str:
    lines = [ln.strip() for ln in str(message).splitlines() if ln.strip()]
    return lines[0] if lines else "unknown error"


_NoArgsIsHelp = getattr(_cx, "NoArgsIsHelpError", ())  # click ≥ 8.2

_ON_EXIT: list[Callable[[], Any]] = []


def call_on_exit(fn: Callable[[], Any]) -> None:
    """Run ``fn`` when the running ``rehabctl`` command ends, however it ends.

    For clean-up of executors and servers. Registered here rather than on click's context:
    typer ≥ 0.20 runs commands on its own copy of click, whose context stack the ``click``
    package does not see.

    Args:
        fn: Called once, without arguments.
    """
    _ON_EXIT.append(fn)


def _run_on_exit() -> None:
    while _ON_EXIT:  # last registered, first closed
        fn = _ON_EXIT.pop()
        try:
            fn()
        except Exception as exc:  # a clean-up that fails must not hide the command's result
            typer.echo(f"warning: clean-up failed: {_one_line(str(exc))}", err=True)


def reflow(text: str | None) -> str | None:
    """A docstring's paragraphs as one line each, list items (``* ``, ``- ``) on their own.

    Today's typer prints a help text's single line breaks as they are, so a docstring wrapped
    at 100 columns came out in an 80-column terminal as lines broken twice; rich wraps the
    joined lines to the terminal instead.

    Args:
        text: A docstring or help text, or None.

    Returns:
        The reflowed text; ``text`` itself when it is None or empty.
    """
    if not text:
        return text
    out = []
    for para in inspect.cleandoc(text).split("\n\n"):
        lines: list[str] = []
        for line in para.splitlines():
            if lines and not line.lstrip().startswith(("* ", "- ", "\b")):
                lines[-1] = f"{lines[-1]} {line.strip()}"
            else:
                lines.append(line.rstrip())
        out.append("\n".join(lines))
    return "\n\n".join(out)


def plain_help(text: str | None) -> str | None:
    """A help text as written, with its brackets escaped for rich: typer renders help as rich
    markup, where a unit such as ``[s]`` or ``[m]`` is a style tag and vanishes ("How long to
    hold the robot still ." instead of "… still [s].").

    Args:
        text: A help text, or None.

    Returns:
        The text for typer (rich prints it back as given); ``text`` itself when it is None or
        empty.
    """
    from rich.markup import escape

    return escape(text) if text else text


def _reflow_help(group: Any) -> None:
    """:func:`reflow` the help of ``group`` and of every command and sub-group under it, and
    make every command's and option's help print as written (:func:`plain_help`). Once per
    command: ``main`` runs again for every invocation in a process (tests), and escaping is not
    idempotent."""
    if getattr(group, "_rehabctl_help", False):
        return
    group.help = plain_help(reflow(group.help))
    for param in getattr(group, "params", []):
        if getattr(param, "help", None):
            param.help = plain_help(param.help)
    group._rehabctl_help = True
    for cmd in getattr(group, "commands", {}).values():
        _reflow_help(cmd)


class OneLineErrors(TyperGroup):
    """A typer group whose user errors are one line on stderr, exit code 2 (module doc), and
    whose clean-ups (:func:`call_on_exit`) run when a command ends."""

    def main(  # type: ignore[override]
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        """Run the command; user errors become one line on stderr and exit code 2.

        Args:
            args: The command line (default: ``sys.argv[1:]``).
            prog_name: The program's name in messages.
            complete_var: Click's shell-completion variable.
            standalone_mode: Exit rather than return (click's meaning).
            **extra: Passed on to click.

        Returns:
            What the command returns (outside standalone mode).
        """
        _reflow_help(self)
        try:
            try:
                rv = super().main(
                    args=args,
                    prog_name=prog_name,
                    complete_var=complete_var,
                    standalone_mode=False,
                    **extra,
                )
            finally:
                _run_on_exit()
        except _NoArgsIsHelp as exc:  # `rehabctl` alone: the help
            exc.show()
            code = exc.exit_code
        except _cx.ClickException as exc:
            typer.echo(f"error: {_one_line(exc.format_message())}", err=True)
            code = 2 if isinstance(exc, _cx.UsageError) else exc.exit_code
        except typer.Abort:
            typer.echo("error: aborted", err=True)
            code = 1
        except RehabctlError as exc:
            typer.echo(f"error: {_one_line(str(exc))}", err=True)
            code = 2
        else:
            code = rv if isinstance(rv, int) else 0
        if standalone_mode:
            sys.exit(code)
        return code


# ----------------------------------------------------------------------------- value checks
def non_negative(value: Any) -> Any:
    """A number (or each of a list of numbers) ≥ 0, e.g. a seed.

    Args:
        value: A seed or a count, or a list of them; None when the option is not given.

    Returns:
        ``value`` as given.

    Raises:
        typer.BadParameter: For a negative number.
    """
    for v in _values(value):
        if v < 0:
            raise typer.BadParameter(f"must be >= 0, got {v}")
    return value


def positive(value: Any) -> Any:
    """A number (or each of a list or tuple of numbers) > 0: steps, workers, grid sizes.

    Args:
        value: Steps, workers, a grid size — a number, list or tuple (None: not given).

    Returns:
        The same ``value``.

    Raises:
        typer.BadParameter: For zero or a negative number.
    """
    for v in _values(value):
        if not v > 0:
            raise typer.BadParameter(f"must be > 0, got {v}")
    return value


def within(low: float, high: float):
    """A callback accepting numbers (or each of a list of numbers) in [low, high], e.g. a port.

    Args:
        low: The smallest value allowed.
        high: The largest value allowed.

    Returns:
        The callback.
    """

    def check(value: Any) -> Any:
        for v in _values(value):
            if not low <= v <= high:
                raise typer.BadParameter(f"must be in [{low:g}, {high:g}], got {v}")
        return value

    return check


def increasing(value: Any) -> Any:
    """A (low, high) pair with low ≤ high, e.g. a coordinate range (equal: one layer).

    Args:
        value: The pair, or None.

    Returns:
        The pair unchanged.

    Raises:
        typer.BadParameter: When low > high.
    """
    if value is not None and not value[0] <= value[1]:
        raise typer.BadParameter(f"must be LOW HIGH with LOW ≤ HIGH, got {value[0]} {value[1]}")
    return value


def one_of(choices: Iterable[str] | Callable[[], Iterable[str]], what: str = "value"):
    """A callback accepting only ``choices`` (or each entry of a repeated option).

    Args:
        choices: The names allowed, or a function returning them, called when the option is
            checked (lazy imports).
        what: The option's name in the message.

    Returns:
        The callback.
    """

    def check(value: Any) -> Any:
        known = list(choices() if callable(choices) else choices)
        for v in [] if value is None else value if isinstance(value, list | tuple) else [value]:
            if v not in known:
                raise typer.BadParameter(f"unknown {what} {v!r}; known: {', '.join(known)}")
        return value

    return check


_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split()
)


def c_identifier(value: str) -> str:
    """A C99 identifier that is not a keyword (a prefix of exported C symbols and file names).

    Args:
        value: The prefix.

    Returns:
        ``value``, a valid C identifier.

    Raises:
        typer.BadParameter: For a digit first, another character than letters, digits and
            ``_``, or a C keyword.
    """
    if value is None:
        return value
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", value) or value in _C_KEYWORDS:
        raise typer.BadParameter(
            f"must be a C identifier (letters, digits, '_', not starting with a digit, "
            f"not a C keyword), got {value!r}"
        )
    return value


def output_folder(value: Path | None) -> Path | None:
    """A folder that exists and is writable, or can be created.

    Not a file, and its nearest existing parent a folder where a file can be created (tried:
    permission bits do not tell for root or for a read-only file system). Nothing is left
    behind.

    Args:
        value: The folder (None: not given).

    Returns:
        The folder, not created yet if missing.

    Raises:
        typer.BadParameter: For a file, or a place where nothing can be written.
    """
    if value is None:
        return value
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise typer.BadParameter(f"{str(path)!r} is a file, not a folder")
    probe = path.absolute()
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise typer.BadParameter(f"cannot create {str(path)!r}: {str(probe)!r} is a file")
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        where = "folder" if probe == path.absolute() else f"cannot create {str(path)!r}: folder"
        raise typer.BadParameter(
            f"{where} {str(probe)!r} is not writable ({exc.strerror})"
        ) from exc
    return value


def not_a_file(value: Path | None) -> Path | None:
    """A folder that may not exist yet, but is not a file (a folder read or created later,
    e.g. where a database keeps its series files).

    Args:
        value: The path (None: not given).

    Returns:
        The path, unchecked beyond that.

    Raises:
        typer.BadParameter: When the path is an existing file.
    """
    if value is not None and Path(value).exists() and not Path(value).is_dir():
        raise typer.BadParameter(f"{str(value)!r} is a file, not a folder")
    return value


def input_file(value: Path | None) -> Path | None:
    """An existing, readable file.

    Args:
        value: The file (None: not given).

    Returns:
        The file.

    Raises:
        typer.BadParameter: When it is missing, a folder or not readable.
    """
    if value is None:
        return value
    path = Path(value)
    if not path.exists():
        raise typer.BadParameter(f"file {str(path)!r} does not exist")
    if not path.is_file():
        raise typer.BadParameter(f"{str(path)!r} is not a file")
    if not os.access(path, os.R_OK):
        raise typer.BadParameter(f"file {str(path)!r} is not readable")
    return value


def input_folder(value: Path | None) -> Path | None:
    """An existing, readable folder.

    Args:
        value: The folder; None when it is not given.

    Returns:
        That folder.

    Raises:
        typer.BadParameter: When it is missing, a file, or cannot be listed.
    """
    if value is None:
        return value
    path = Path(value)
    if not path.is_dir():
        raise typer.BadParameter(f"folder {str(path)!r} does not exist")
    if not os.access(path, os.R_OK | os.X_OK):
        raise typer.BadParameter(f"folder {str(path)!r} is not readable")
    return value


def given(ctx: typer.Context, *names: str) -> list[str]:
    """The options among ``names`` that were given (on the command line or by an environment
    variable, not left at their defaults), in that order, each as a message names it:
    ``'--port'``; a flag as given, ``'--no-realtime'``.

    For a command that refuses an option which its other options would make it ignore::

        if bench is not None and (ignored := check.given(ctx, "host", "port")):
            raise ParameterError(f"{ignored[0]} is not used with '--bench': …")

    Args:
        ctx: The command's context (a ``ctx: typer.Context`` parameter of the command).
        *names: The options' parameter names (``"port"``, ``"json_out"``).

    Returns:
        The given ones' names, quoted; empty when none was given.
    """
    params = {p.name: p for p in ctx.command.params}
    out = []
    for name in names:
        source = ctx.get_parameter_source(name)
        if source is None or source.name not in ("COMMANDLINE", "ENVIRONMENT"):
            continue
        opts, off = params[name].opts, params[name].secondary_opts
        out.append(f"'{off[0] if off and not ctx.params[name] else opts[0]}'")
    return out


def _values(value: Any) -> list:
    if value is None:
        return []
    if isinstance(value, list | tuple):
        return [v for v in value if v is not None]
    return [value]


def progress_bar(console, unit: str = "", *, thousands: bool = False):
    """The progress bar of long commands: description, bar, done/total [unit], elapsed.

    Args:
        console: The rich console to draw on.
        unit: The unit of the counts (e.g. "points"); none by default.
        thousands: Group the counts' digits in thousands (1,000,000: for cycle counts).

    Returns:
        A rich ``Progress``, to be used as a context manager.
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    n = "{task.completed:,}/{task.total:,}" if thousands else "{task.completed}/{task.total}"
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn(n + (f" {unit}" if unit else "")),
        TimeElapsedColumn(),
        console=console,
    )
