"""Top-level `hri register` and `hri model-acquire` (console/commands/register.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from console.cli import app


def test_register_json_on_real_kinect_clouds(shared_data: Path) -> None:
    pcl = shared_data / "clouds" / "pcl"
    args = ["register", "--model", str(pcl / "milk.pcd"), "--scene", str(pcl / "milk_cartoon_all_small_clorox.pcd"), "--json"]  # fmt: skip
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output.strip().splitlines()[-1])
    assert set(payload) >= {"found", "pose", "fitness", "inlier_ratio", "ms"}
    assert payload["found"] and payload["fitness"] > 0.9
    # milk.pcd was cut out of this scene: the pose is the identity.
    np.testing.assert_allclose(np.array(payload["pose"]), np.eye(4), atol=0.01)


def test_register_bad_input_exits_with_a_message(tmp_path: Path) -> None:
    runner = CliRunner()
    nan_cloud = tmp_path / "nan.xyz"
    nan_cloud.write_text("nan nan nan\n" * 20)
    bad_suffix = tmp_path / "cloud.txt"
    bad_suffix.write_text("0 0 0\n")
    cases = [
        (tmp_path / "missing.ply", nan_cloud, "no such file"),
        (nan_cloud, nan_cloud, "no finite points"),
        (bad_suffix, nan_cloud, "unknown format"),
    ]
    for model, scene, message in cases:
        result = runner.invoke(app, ["register", "--model", str(model), "--scene", str(scene)])
        assert result.exit_code == 2, result.output
        assert message in result.output


def test_model_acquire_writes_a_ply(tmp_path: Path) -> None:
    import open3d as o3d
    import trimesh

    from perception.keypoints.acquisition import TurntableConfig, turntable_views

    mustard = Path(__file__).resolve().parents[3] / "robot_io/sim/assets/ycb/YcbMustardBottle/model.obj"
    mesh = trimesh.load(mustard, force="mesh")
    views = turntable_views(
        mesh.vertices, mesh.faces, TurntableConfig(n_views=4, step_deg=40.0, width_px=120)
    )
    paths = []
    for i, v in enumerate(views):
        paths.append(tmp_path / f"view_{i}.ply")
        o3d.io.write_point_cloud(
            str(paths[-1]), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(v.points_in_camera))
        )
    out = tmp_path / "model.ply"
    result = CliRunner().invoke(app, ["model-acquire", *map(str, paths), "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output.strip().splitlines()[-1])
    assert payload["views_used"] >= 3
    merged = np.asarray(o3d.io.read_point_cloud(str(out)).points)
    assert len(merged) == payload["points"] > 500
    bad = CliRunner().invoke(app, ["model-acquire", str(paths[0]), "--out", str(tmp_path / "m.txt")])
    assert bad.exit_code == 2 and ".ply" in bad.output
