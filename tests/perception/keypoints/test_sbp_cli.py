"""`hri keypoints register` end to end on the real PCL clouds."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from console.commands.keypoints import app


def test_register_command_prints_pose_json(shared_data: Path) -> None:
    pcl = shared_data / "clouds" / "pcl"
    args = [
        "register",
        "--model",
        str(pcl / "milk.pcd"),
        "--scene",
        str(pcl / "milk_cartoon_all_small_clorox.pcd"),
        "--json",
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output.strip().splitlines()[-1])
    assert payload["found"] and payload["fitness"] > 0.9
    assert len(payload["pose"]) == 4


def test_register_command_missing_file(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app, ["register", "--model", str(tmp_path / "x.ply"), "--scene", str(tmp_path / "y.pcd")]
    )
    assert result.exit_code != 0
