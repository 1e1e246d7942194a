"""Every `hri` command and group answers --help with a description, without side effects."""

from typing import Any

import pytest
import typer.main
from typer.testing import CliRunner

from console.cli import app


def _commands(group: Any, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Any]]:
    found = [(path, group)]
    if hasattr(group, "commands"):  # a group (typer may carry its own click)
        for name, sub in group.commands.items():
            found += _commands(sub, (*path, name))
    return found


COMMANDS = _commands(typer.main.get_command(app))


def test_there_are_commands():
    names = {" ".join(p) for p, _ in COMMANDS}
    assert {"run", "nlu parse"} <= names


@pytest.mark.parametrize(("path", "command"), COMMANDS, ids=[" ".join(p) or "hri" for p, _ in COMMANDS])
def test_help_describes_the_command(path, command):
    result = CliRunner().invoke(app, [*path, "--help"])
    assert result.exit_code == 0, result.output
    assert "Usage" in result.output
    description = (command.help or command.short_help or "").strip()
    assert len(description) >= 15, f"`hri {' '.join(path)}` has no useful description"
