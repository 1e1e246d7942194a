"""A tiny simulated-home dataset (3 short sequences, 96x72 images), made once per session."""

from pathlib import Path

import pytest

from perception.scene.simdata import SimDatasetConfig, generate_sim_dataset


@pytest.fixture(scope="session")
def tiny_sim(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("scene_sim") / "data"
    cfg = SimDatasetConfig(frames=24, frames_per_sequence=8, image_size=(96, 72), frame_every_s=1.5, seed=3)
    return generate_sim_dataset(out, cfg)
