"""The scene model that ships with the project (trained on the simulated home)."""

from __future__ import annotations

from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parent / "models"
DEFAULT_MODEL = "sim_home.npz"


def default_model_path() -> Path:
    """``perception/scene/models/sim_home.npz`` (see ``models/README.md`` for how it was made)."""
    return MODELS_DIR / DEFAULT_MODEL
