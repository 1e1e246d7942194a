"""The `hri` command line: `hri run` starts the console; subcommand groups do the rest."""

from __future__ import annotations

import faulthandler
import importlib

import typer

from .commands.register import model_acquire as model_acquire_command
from .commands.register import register as register_command
from .commands.run import run as run_command

app = typer.Typer(
    name="hri",
    help="Operator console for a social service robot: live 3D view, perception, speech commands.\n\n"
    "Start with `hri run` (the simulated home) and open the URL it prints.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command("run")(run_command)
app.command("register")(register_command)
app.command("model-acquire")(model_acquire_command)
app.command("robot-agent")(importlib.import_module("console.commands.robot_agent").robot_agent)
app.command("fbm3")(importlib.import_module("console.commands.fbm3").fbm3)

# (module, group name): each module defines a typer `app`. Explicit, in one place.
SUBCOMMAND_GROUPS: list[tuple[str, str]] = [
    ("console.commands.nlu", "nlu"),
    ("console.commands.keypoints", "keypoints"),
    ("console.commands.people", "people"),
    ("console.commands.map", "map"),
    ("console.commands.models", "models"),
    ("console.commands.scene", "scene"),
    ("console.commands.asr", "asr"),
    ("console.commands.scenario", "scenario"),
]

for _module, _name in SUBCOMMAND_GROUPS:
    app.add_typer(importlib.import_module(_module).app, name=_name)


def main() -> None:
    # a crash in native code (onnxruntime, open3d, the GL renderer) prints the Python stacks of
    # every thread to stderr rather than dying silently with SIGSEGV
    faulthandler.enable(all_threads=True)
    app()
