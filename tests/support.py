"""Helpers shared by tests: paths, ports, the installed `hri` executable."""

import os
import socket
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("HRI_SHARED_DATA", ROOT.parent / "shared" / "data"))
ARTIFACTS = ROOT / "artifacts"
HRI = str(Path(sys.executable).with_name("hri"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
