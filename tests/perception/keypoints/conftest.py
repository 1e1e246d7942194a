"""Fixtures for the SBP tests: the shared data folder and a few real clouds."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

DATA = Path(os.environ.get("HRI_SHARED_DATA", Path(__file__).resolve().parents[3] / ".." / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not (DATA / "meshes").is_dir():
        pytest.fail(f"shared data folder missing at {DATA.resolve()} (set HRI_SHARED_DATA)")
    return DATA.resolve()


@pytest.fixture(scope="session")
def bunny_res3(shared_data: Path) -> np.ndarray:
    import trimesh

    mesh = trimesh.load(shared_data / "meshes" / "stanford_bunny" / "bun_zipper_res3.ply")
    return np.asarray(mesh.vertices, dtype=np.float64)
