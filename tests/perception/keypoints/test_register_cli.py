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


def test_register_whole_mesh_into_one_sim_view_with_viewpoint(tmp_path: Path) -> None:
    """`--viewpoint`: the sim's mustard-bottle mesh (OBJ, its own frame) into a PLY of one depth
    view of the dining room (world frame), against the simulator's ground truth."""
    import math

    import open3d as o3d
    import trimesh
    from scipy.spatial import cKDTree

    from console.registration_feature import YCB_ASSETS, scene_points_in_world
    from robot_io.messages import Pose2D
    from robot_io.sim import SimBackend

    sim = SimBackend(realtime=False, people=0)
    sim.connect()
    try:
        sim.set_pose(Pose2D(x_m=4.7, y_m=3.75, yaw_rad=math.pi / 2))
        sim.step(0.05)
        frame = sim.render_rgbd()
        bottle = next(o for o in sim.objects() if o.name == "mustard bottle")
    finally:
        sim.disconnect()
    scene = tmp_path / "view.ply"
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(scene_points_in_world(frame, max_range_m=2.5)))
    o3d.io.write_point_cloud(str(scene), cloud)
    mesh_path = YCB_ASSETS / "YcbMustardBottle" / "model.obj"
    camera = ",".join(f"{v:.4f}" for v in frame.world_from_camera[:3, 3])
    args = [
        "register",
        "--model",
        str(mesh_path),
        "--scene",
        str(scene),
        "--viewpoint",
        camera,
        "--up",
        "0,0,1",
        "--json",
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output.strip().splitlines()[-1])
    assert payload["found"] and payload["segments"] >= 1 and payload["fitness"] > 0.8
    # Truth: the sim places the mesh centred in x/y with its bottom at z = 0, yawed, at the object.
    vertices = np.asarray(trimesh.load(mesh_path, force="mesh").vertices)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centred = np.eye(4)
    centred[:3, 3] = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    c, s = math.cos(bottle.yaw_rad), math.sin(bottle.yaw_rad)
    world = np.eye(4)
    world[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    world[:3, 3] = (bottle.x_m, bottle.y_m, bottle.z_m)
    truth = world @ centred
    pose = np.array(payload["pose"])
    a = vertices @ pose[:3, :3].T + pose[:3, 3]
    b = vertices @ truth[:3, :3].T + truth[:3, 3]
    assert float(np.mean(cKDTree(b).query(a)[0])) < 0.005  # ADD-S: the bottle is nearly symmetric
    bad = CliRunner().invoke(
        app, ["register", "--model", str(mesh_path), "--scene", str(scene), "--viewpoint", "1,2"]
    )
    assert bad.exit_code == 2 and "X,Y,Z" in bad.output
