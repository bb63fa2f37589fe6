"""The sweep commands' executors are closed when the command ends, however it ends.

typer ≥ 0.20 runs commands on its own copy of click, so ``click.get_current_context()`` sees no
context there and a clean-up registered on it never ran; the app's group class runs the
clean-ups itself (``cli_checks.call_on_exit``)."""

from __future__ import annotations

import typer
from typer.testing import CliRunner

from rehabctl import cli_checks, cli_engine
from rehabctl.errors import ParameterError


class FakeExecutor:
    def __init__(self):
        self.events: list[str] = []

    def start(self):
        self.events.append("start")

    def close(self):
        self.events.append("close")


def _app(fake: FakeExecutor, fail: bool) -> typer.Typer:
    app = typer.Typer(cls=cli_checks.OneLineErrors, add_completion=False)

    @app.command()
    def sweep() -> None:
        ex = cli_engine.executor_or_exit("local", None, 1)
        assert ex is fake
        fake.events.append("work")
        if fail:
            raise ParameterError("'grid' must be > 0, got 0")

    @app.command()
    def other() -> None:  # a second command, so `sweep` is a subcommand as in rehabctl
        pass

    return app


def test_the_executor_is_closed_after_the_command(monkeypatch):
    fake = FakeExecutor()
    monkeypatch.setattr("rehabctl.engine.executor_from_options", lambda *a: fake)
    result = CliRunner().invoke(_app(fake, fail=False), ["sweep"])
    assert result.exit_code == 0, result.output
    assert fake.events == ["start", "work", "close"]


def test_the_executor_is_closed_when_the_command_fails(monkeypatch):
    fake = FakeExecutor()
    monkeypatch.setattr("rehabctl.engine.executor_from_options", lambda *a: fake)
    result = CliRunner().invoke(_app(fake, fail=True), ["sweep"])
    assert result.exit_code == 2
    assert "error: 'grid' must be > 0, got 0" in result.output
    assert fake.events == ["start", "work", "close"]
    assert cli_checks._ON_EXIT == []  # nothing left for the next command
