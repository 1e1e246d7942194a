"""The operator's access token.

Every command endpoint needs ``Authorization: Bearer <token>``. The token comes from the
``HRI_TOKEN`` environment variable, or is generated at the first start and stored with mode
0600 in the data directory, so it survives restarts without being printed to a shared log
more than once per start.
"""

from __future__ import annotations

import ipaddress
import os
import secrets
from pathlib import Path

TOKEN_ENV = "HRI_TOKEN"
DATA_DIR_ENV = "HRI_DATA_DIR"
TOKEN_FILE = "token"


class InsecureBindError(RuntimeError):
    """Refused to serve on a non-loopback interface without an explicit token."""


def default_data_dir() -> Path:
    env = os.environ.get(DATA_DIR_ENV)
    if env:
        return Path(env).expanduser()
    return Path.home() / ".local" / "share" / "hri-console"


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def load_token(data_dir: Path, *, host: str) -> str:
    """The token for this run; refuses a non-loopback ``host`` unless HRI_TOKEN is set."""
    env_token = os.environ.get(TOKEN_ENV, "").strip()
    if env_token:
        if len(env_token) < 16:
            raise InsecureBindError(f"{TOKEN_ENV} must be at least 16 characters long")
        return env_token
    if not is_loopback(host):
        raise InsecureBindError(
            f"refusing to listen on {host!r} without {TOKEN_ENV} set: anyone on that network "
            f"could drive the robot. Set {TOKEN_ENV} to a long random secret, or bind 127.0.0.1."
        )
    data_dir.mkdir(parents=True, exist_ok=True)
    path = data_dir / TOKEN_FILE
    if path.exists():
        token = path.read_text().strip()
        if token:
            return token
    token = secrets.token_urlsafe(24)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(token + "\n")
    os.chmod(path, 0o600)
    return token


def token_matches(expected: str, authorization: str | None) -> bool:
    """Constant-time check of an ``Authorization: Bearer <token>`` header value."""
    if not authorization:
        return False
    scheme, _, value = authorization.partition(" ")
    if scheme.lower() != "bearer":
        return False
    return secrets.compare_digest(value.strip().encode(), expected.encode())
