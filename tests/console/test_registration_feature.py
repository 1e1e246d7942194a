"""RegistrationFeature: POST /api/register on the simulator's camera frames, and the 3D view."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fastapi import FastAPI, Header, HTTPException
from fastapi.testclient import TestClient

from console.auth import token_matches
from console.registration_feature import RegistrationFeature, default_models, scene_points_in_world
from perception.keypoints import pose_error
from robot_io.messages import Pose2D, RgbdFrame

TOKEN = "registration-test-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _world_from_object(obj) -> np.ndarray:  # sim ObjectState -> 4x4
    c, s = math.cos(obj.yaw_rad), math.sin(obj.yaw_rad)
    pose = np.eye(4)
    pose[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    pose[:3, 3] = (obj.x_m, obj.y_m, obj.z_m)
    return pose


@pytest.fixture(scope="module")
def sim_frames():
    """Frames of the mustard bottle on the dining table, and its ground-truth world_from_object."""
    from robot_io.sim import SimBackend

    sim = SimBackend(realtime=False, people=0)
    sim.connect()
    try:
        frames = []
        for x_m, yaw in ((4.7, math.pi / 2),):
            sim.set_pose(Pose2D(x_m=x_m, y_m=3.75, yaw_rad=yaw))
            sim.step(0.05)
            frames.append(sim.render_rgbd())
        obj = next(o for o in sim.objects() if o.name == "mustard bottle")
        return frames, _world_from_object(obj), obj.id
    finally:
        sim.disconnect()


def _app(feature: RegistrationFeature) -> FastAPI:
    app = FastAPI()

    def require_token(authorization: str | None = Header(default=None)) -> None:
        if not token_matches(TOKEN, authorization):
            raise HTTPException(status_code=401, detail="missing or wrong token")

    app.include_router(feature.router(require_token))
    return app


def _view_model(frame: RgbdFrame, instance: int, world_from_object: np.ndarray, path: Path) -> Path:
    """The object's points of one frame (ground-truth instance mask), in the object frame, as
    PLY: a model acquired from this very view (as PCL's milk.pcd was cut from its scene), so the
    object frame, not the identity, is the pose to find."""
    import open3d as o3d

    from perception.geometry import depth_to_points

    assert frame.ground_truth is not None
    pts, valid = depth_to_points(frame.depth_m, frame.intrinsics)
    mine = valid & (frame.ground_truth.instance_ids.ravel() == instance)
    world = pts[mine].astype(np.float64) @ frame.world_from_camera[:3, :3].T + frame.world_from_camera[:3, 3]
    inv = np.linalg.inv(world_from_object)
    local = world @ inv[:3, :3].T + inv[:3, 3]
    assert len(local) > 500
    o3d.io.write_point_cloud(str(path), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(local)))
    return path


def test_register_endpoint_finds_the_object_and_the_view_shows_it(sim_frames, tmp_path: Path) -> None:
    frames, truth, instance = sim_frames
    model = _view_model(frames[0], instance, truth, tmp_path / "mustard_view.ply")
    feature = RegistrationFeature(models={"MustardView": model} | default_models())
    client = TestClient(_app(feature))
    assert client.post("/api/register", json={"model": "MustardView"}).status_code == 401
    no_frame = client.post("/api/register", json={"model": "MustardView"}, headers=AUTH)
    assert no_frame.status_code == 409
    feature.process(frames[0])
    assert client.post("/api/register", json={"model": "teapot"}, headers=AUTH).status_code == 404
    assert (
        client.post("/api/register", json={"model": "x", "max_range_m": -1}, headers=AUTH).status_code == 422
    )
    reply = client.post("/api/register", json={"model": "mustard view", "max_range_m": 1.1}, headers=AUTH)
    assert reply.status_code == 200, reply.text
    body = reply.json()
    assert body["found"] and body["fitness"] > 0.5 and body["frame"] == "world"
    dt, dr = pose_error(np.array(body["pose"]), truth)
    assert dt < 0.02 and dr < 5.0, (dt, dr)
    status = client.get("/api/register").json()
    assert status["has_frame"] and status["registered"][0]["model"] == "MustardView"
    assert "YcbMustardBottle" in status["models"]

    import viser

    from tests.support import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        panel = feature.panel(server)
        panel.refresh()
        frame_handle, _, label = panel.handles["MustardView"]
        np.testing.assert_allclose(frame_handle.position, truth[:3, 3], atol=0.02)
        assert "fitness" in label.text
        panel.refresh()  # unchanged result: nothing re-added
        assert len(panel.handles) == 1
    finally:
        server.stop()


def test_mesh_models_load_centred_and_the_scene_is_in_world(sim_frames) -> None:
    frames, truth, _ = sim_frames
    feature = RegistrationFeature()
    assert feature.resolve("mustard bottle") == "YcbMustardBottle"
    model = feature.model("YcbMustardBottle")
    assert abs(float(model.points_m[:, 2].min())) < 1e-3 and len(model.faces) > 0
    scene = scene_points_in_world(frames[0], max_range_m=2.5)
    # Points of the bottle's ground-truth box are in the world frame near the truth.
    near = np.linalg.norm(scene[:, :2] - truth[:2, 3], axis=1) < 0.05
    assert near.sum() > 100
    assert 0.7 < scene[near, 2].min() < truth[2, 3] + 0.02


def _add_s(model_m: np.ndarray, estimate: np.ndarray, truth: np.ndarray) -> float:
    """ADD-S (Hinterstoisser et al. 2012): mean distance from each model point under the
    estimate to the nearest model point under the truth. It forgives poses that differ by a
    symmetry of the shape: the sim's mustard bottle is nearly the same turned 180 deg."""
    from scipy.spatial import cKDTree

    a = model_m @ estimate[:3, :3].T + estimate[:3, 3]
    b = model_m @ truth[:3, :3].T + truth[:3, 3]
    return float(np.mean(cKDTree(b).query(a)[0]))


@pytest.fixture(scope="module")
def object_views():
    """Frames of the dining table (mustard bottle) and the kitchen counter (cracker box, with
    banana, soup and coffee cans further along), with every object's world_from_object."""
    from robot_io.sim import SimBackend

    sim = SimBackend(realtime=False, people=0)
    sim.connect()
    try:
        frames = {}
        for name, (x_m, y_m) in {"table": (4.7, 3.75), "counter": (0.3, 4.35)}.items():
            sim.set_pose(Pose2D(x_m=x_m, y_m=y_m, yaw_rad=math.pi / 2))
            sim.step(0.05)
            frames[name] = sim.render_rgbd()
        return frames, {o.name: _world_from_object(o) for o in sim.objects()}
    finally:
        sim.disconnect()


@pytest.mark.parametrize(("view", "key", "name"), [("table", "YcbMustardBottle", "mustard bottle"),
                                                   ("counter", "YcbCrackerBox", "cracker box")])  # fmt: skip
def test_whole_mesh_model_registers_into_a_partial_view(object_views, view: str, key: str, name: str) -> None:
    """The YCB mesh (the whole object) into one depth view of a room: segmented, camera-facing
    LRFs in the view, outward ones on the mesh, fitness on the mesh's visible side."""
    frames, truth = object_views
    feature = RegistrationFeature()
    feature.process(frames[view])
    result = feature.register(key)
    assert result.found and result.fitness > 0.8, result
    model = feature.model(key).points_m
    assert _add_s(model, result.world_from_model, truth[name]) < 0.005
    dt, dr = pose_error(result.world_from_model, truth[name])
    assert dt < 0.01
    if key == "YcbCrackerBox":  # a box has no near-symmetry that ADD-S would forgive here
        assert dr < 5.0


@pytest.mark.parametrize("key", ["YcbTomatoSoupCan", "YcbBanana"])
def test_a_model_that_is_not_in_view_is_not_found(object_views, key: str) -> None:
    """On the dining table there is only the mustard bottle (and the mug): a soup can fits on
    the bottle's side, but explains only half of its segment, so it is not reported."""
    frames, _ = object_views
    feature = RegistrationFeature()
    feature.process(frames["table"])
    assert not feature.register(key).found
