"""`hri people` commands (in-process through typer's runner)."""

import json
from pathlib import Path

from typer.testing import CliRunner

from console.commands.people import app

runner = CliRunner()


def test_help_lists_commands() -> None:
    res = runner.invoke(app, ["--help"])
    assert res.exit_code == 0
    assert "train-laser" in res.output and "eval-laser" in res.output


def test_eval_laser_json(leg_bags: Path) -> None:
    res = runner.invoke(app, ["eval-laser", "--data", str(leg_bags), "--bag", "positive_2", "--json"])
    assert res.exit_code == 0, res.output
    report = json.loads(res.output)
    assert {"precision", "recall", "n"} <= report.keys()
    assert report["n"] == 83
    entry = report["bags"]["positive_2_extracted.bag"]
    assert entry["held_out"] is False  # the shipped model was trained on it, and says so
    assert 0 <= entry["tracking"]["mota"] <= 1
    assert entry["empty_room"]["n_scans"] == 435 and entry["empty_room"]["people_per_scan"] >= 0


def test_eval_laser_missing_bag_is_a_clear_error(leg_bags: Path) -> None:
    res = runner.invoke(app, ["eval-laser", "--data", str(leg_bags), "--bag", "positive_9"])
    assert res.exit_code != 0
    assert "bag not found" in res.output
