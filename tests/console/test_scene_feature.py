"""The live room label: worker, smoothing, timeline, /api/status, the viser panel, the shipped model."""

import time
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from console.api import create_api
from console.runtime import ConsoleRuntime
from console.scene_feature import SceneFeature, ScenePanel, scene_features
from perception.scene.dataset import load_dataset
from perception.scene.descriptors import DescriptorSpec
from perception.scene.model import ModelFileError, SceneModel, train_model
from perception.scene.shipped import default_model_path
from perception.scene.simdata import SimDatasetConfig, generate_sim_dataset
from robot_io.messages import Pose2D
from robot_io.sim import SimBackend
from tests.support import free_port

TOKEN = "scene-test-token-0123456789"


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory: pytest.TempPathFactory) -> SceneModel:
    out = tmp_path_factory.mktemp("scene") / "data"
    cfg = SimDatasetConfig(frames=18, frames_per_sequence=6, image_size=(64, 48), frame_every_s=1.5, seed=1)
    ds = load_dataset(generate_sim_dataset(out, cfg))
    return train_model(ds, [DescriptorSpec.parse("rgb-dsift-D10-L1-xy")])


def frames_at(*poses: tuple[float, float, float], size: tuple[int, int] = (64, 48)) -> list:
    sim = SimBackend(realtime=False, image_size=size)
    out = []
    for x, y, yaw in poses:
        sim.set_pose(Pose2D(x_m=x, y_m=y, yaw_rad=yaw))
        sim.step(0.1)
        out.append(sim.render_rgbd())
    return out


def test_smoothing_timeline_and_rate_limit(tiny_model: SceneModel) -> None:
    feature = SceneFeature(tiny_model, smoothing_frames=3, rate_hz=1e6, timeline_frames=10)
    assert feature.status()["label"] is None
    frames = frames_at((1.5, 4.0, 1.6), (1.5, 4.0, 1.0), (3.5, 1.8, 3.1), (3.5, 1.8, 2.5), (3.0, 1.5, 3.0))
    expected = []
    for f in frames:
        feature.process(f)
        expected.append(np.array([tiny_model.predict(f).probabilities[c] for c in tiny_model.classes]))
    s = feature.status()
    smoothed = np.mean(expected[-3:], axis=0)
    assert s["probabilities"] == pytest.approx(dict(zip(tiny_model.classes, smoothed, strict=True)), abs=1e-3)
    assert s["label"] == tiny_model.classes[int(np.argmax(smoothed))]
    assert sum(s["probabilities"].values()) == pytest.approx(1.0, abs=1e-3)
    assert s["frames"] == 5 and s["ms"] is not None
    segments = feature.timeline()
    assert segments[-1].label == s["label"] and segments[0].start_s <= segments[-1].end_s
    strip = feature.strip_image(height=4)
    assert strip.shape == (4, 10, 3) and (strip[:, -5:] != 235).any() and (strip[:, :5] == 235).all()
    slow = SceneFeature(tiny_model, rate_hz=0.001)
    slow.process(frames[0])
    slow.process(frames[1])  # dropped by the rate limit
    assert slow.status()["frames"] == 1


def test_frames_of_another_size_are_resized(tiny_model: SceneModel) -> None:
    feature = SceneFeature(tiny_model, rate_hz=1e6)
    (big,) = frames_at((1.5, 4.0, 1.6), size=(128, 96))
    feature.process(big)
    assert feature.status()["frames"] == 1


def test_status_in_the_api_and_the_panel(tiny_model: SceneModel) -> None:
    import viser

    runtime = ConsoleRuntime.from_name("sim", image_size=(64, 48), camera_rate_hz=10.0)
    feature = SceneFeature(tiny_model, rate_hz=20.0)
    runtime.add_feature(feature)
    runtime.start()
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        deadline = time.monotonic() + 20
        while feature.status()["frames"] < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        with TestClient(create_api(runtime, token=TOKEN)) as client:
            scene = client.get("/api/status").json()["scene"]
        assert scene["label"] in tiny_model.classes
        assert set(scene["probabilities"]) == set(tiny_model.classes)
        panel = feature.panel(server)
        assert isinstance(panel, ScenePanel)
        panel.refresh()
        assert feature.status()["label"] in panel._label.content
    finally:
        server.stop()
        runtime.stop()


def test_bad_model_file_is_named(tmp_path: Path) -> None:
    junk = tmp_path / "junk.npz"
    junk.write_text("no")
    with pytest.raises(ModelFileError, match=r"junk.npz"):
        SceneFeature(model_path=junk)


def test_the_shipped_model_classifies_sim_frames() -> None:
    path = default_model_path()
    assert path.is_file(), f"the shipped scene model is missing: {path}"
    assert path.stat().st_size < 2_000_000
    (feature,) = scene_features(None)
    assert isinstance(feature, SceneFeature)
    # the benchmark's best combination under 30 ms (benchmarks/results/scene/report.md)
    assert feature.model.name == "dlc(rgb-cnn192+depth-dsift-D200-L1-xy)"
    assert (feature.model.params.depth_encoding, feature.model.params.depth_size_px) == ("log", 32.0)
    # standing well inside an area, facing into it: the kitchen counter, the dining table
    frames = frames_at((1.3, 4.4, 1.57), (4.3, 3.6, 1.57), size=(320, 240))
    labels = [feature.model.predict(f).label for f in frames]
    assert labels == ["kitchen", "dining"]
