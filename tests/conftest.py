from pathlib import Path

import pytest

from tests.support import SHARED_DATA


@pytest.fixture
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.fail(f"shared data folder not found at {SHARED_DATA} (set HRI_SHARED_DATA)")
    return SHARED_DATA
