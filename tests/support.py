"""Helpers shared by tests: paths, ports, the installed `hri` executable."""

import json
import os
import socket
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("HRI_SHARED_DATA", ROOT.parent / "shared" / "data"))
ARTIFACTS = ROOT / "artifacts"
HRI = str(Path(sys.executable).with_name("hri"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: HTTP timeout of the helpers below. Generous: a console that is still loading its models (ONNX,
#: spaCy) on a loaded 2-core CI machine answered a teleop in more than 2 s (test_link failed so);
#: the tests measure latency where it matters, from the robot's side.
HTTP_TIMEOUT_S = 15.0


def api_status(port: int) -> dict:
    """``GET /api/status`` of a console on 127.0.0.1:``port``."""
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status", timeout=HTTP_TIMEOUT_S) as r:
        return json.loads(r.read())


def api_post(port: int, path: str, body: dict, token: str) -> dict:
    """POST ``body`` as JSON with the bearer ``token``; the decoded JSON reply."""
    request = urllib.request.Request(
        f"http://127.0.0.1:{port}{path}",
        data=json.dumps(body).encode(),
        headers={"Authorization": f"Bearer {token}", "Content-Type": "application/json"},
    )
    with urllib.request.urlopen(request, timeout=HTTP_TIMEOUT_S) as r:
        return json.loads(r.read())


def wait_until(cond, timeout_s: float) -> bool:
    """Poll ``cond`` every 0.1 s until it is true; connection errors (a server still starting
    or restarting) count as not yet."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if cond():
                return True
        except OSError:
            pass
        time.sleep(0.1)
    return False
