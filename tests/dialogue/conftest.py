"""Fixtures of the dialogue tests: the HuRIC corpus and one shared parser."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support import SHARED_DATA

HURIC_EN = SHARED_DATA / "huric" / "en"
GOLDEN = Path(__file__).parent / "golden"


@pytest.fixture(scope="session")
def huric_en() -> Path:
    if not HURIC_EN.is_dir():
        pytest.fail(f"HuRIC corpus not found at {HURIC_EN} (set HRI_SHARED_DATA)")
    return HURIC_EN


@pytest.fixture(scope="session")
def parser():  # type: ignore[no-untyped-def]
    from dialogue.nlu import FrameParser

    return FrameParser.load()
