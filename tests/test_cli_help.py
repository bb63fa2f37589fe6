"""The commands' help reads as paragraphs in any terminal width: a docstring's single line
breaks are joined (today's typer prints them as they are), list items stay on their own."""

from __future__ import annotations

from typer.testing import CliRunner

from rehabctl.cli import app
from rehabctl.cli_checks import reflow


def test_reflow_joins_a_paragraphs_lines_and_keeps_list_items():
    text = """First line
    goes on.

    Second paragraph
    wrapped here:
    * an item
      continued
    - another item"""
    assert reflow(text) == (
        "First line goes on.\n\nSecond paragraph wrapped here:\n* an item continued\n- another item"
    )
    assert reflow(None) is None and reflow("") == ""


def test_a_commands_help_is_wrapped_by_the_terminal_not_the_docstring():
    res = CliRunner().invoke(app, ["reproduce", "--help"], env={"COLUMNS": "200"})
    assert res.exit_code == 0, res.output
    # one line at 200 columns: the docstring breaks after "Sweeps run on"
    line = next(ln for ln in res.output.splitlines() if "Sweeps run on" in ln)
    assert "Sweeps run on --engine (finished tasks" in line


def _options_with_brackets(group, path=()):
    """(command path, option help) of every option whose help has a bracket, e.g. a unit."""
    for p in getattr(group, "params", []):
        if "[" in (getattr(p, "help", None) or ""):
            yield path, p.help
    for name, cmd in getattr(group, "commands", {}).items():
        yield from _options_with_brackets(cmd, (*path, name))


def test_units_in_brackets_print_as_written():
    """typer renders help as rich markup, where "[s]" is the strike-through tag and "[m]" a
    style: "How long to hold the robot still [s]." printed as "… still ." until the help was
    escaped (cli_checks.plain_help). Every bracketed option help of every command prints."""
    import typer

    found = list(_options_with_brackets(typer.main.get_command(app)))
    assert len(found) >= 7  # the units of exercise add, device check, placement map/optimise
    runner = CliRunner()
    for path, text in found:
        res = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "300"})
        assert res.exit_code == 0, res.output
        assert text in " ".join(res.output.split()), (path, text)
