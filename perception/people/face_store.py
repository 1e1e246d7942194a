"""Enrolled faces in SQLite: identities and their embeddings, written per event (WAL).

Embeddings are biometric data: they stay in this file on this machine (created with mode
0600) and no API of this module sends them anywhere. Vectors are stored as 128 little-endian
float32 values.
"""

from __future__ import annotations

import os
import sqlite3
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from .faces import EMBEDDING_SIZE, UNKNOWN
from .types import PeopleInputError

_SCHEMA = """
CREATE TABLE IF NOT EXISTS identities (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    created_s REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS embeddings (
    id INTEGER PRIMARY KEY,
    identity_id INTEGER NOT NULL REFERENCES identities(id) ON DELETE CASCADE,
    vector BLOB NOT NULL,
    created_s REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS embeddings_identity ON embeddings(identity_id);
"""


class FaceStoreError(PeopleInputError):
    """An enrolment operation was refused (unknown name, name taken, bad embedding)."""


@dataclass(frozen=True, kw_only=True)
class EnrolledIdentity:
    name: str
    n_embeddings: int
    created_s: float


def _check_name(name: str) -> str:
    clean = name.strip()
    if not clean or clean.lower() == UNKNOWN or len(clean) > 100:
        raise FaceStoreError(f"invalid identity name {name!r}")
    return clean


class FaceStore:
    """SQLite store of enrolled identities. Thread-safe; every call commits."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not self.path.exists():
            fd = os.open(self.path, os.O_CREAT | os.O_WRONLY, 0o600)
            os.close(fd)
        self._lock = threading.Lock()
        self._conn = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA foreign_keys=ON")
        self._conn.execute("PRAGMA synchronous=NORMAL")
        self._conn.executescript(_SCHEMA)

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    def __enter__(self) -> FaceStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def enroll(self, name: str, embeddings: Iterable[npt.ArrayLike]) -> EnrolledIdentity:
        """Add embeddings to ``name`` (created when new). Returns the identity's new state."""
        name = _check_name(name)
        vecs = []
        for e in embeddings:
            arr = np.asarray(e, dtype=np.float64)
            if arr.shape != (EMBEDDING_SIZE,) or not np.all(np.isfinite(arr)):
                raise FaceStoreError(
                    f"embedding must be finite with shape ({EMBEDDING_SIZE},), got {arr.shape}"
                )
            vecs.append(arr.astype("<f4").tobytes())
        if not vecs:
            raise FaceStoreError("enroll needs at least one embedding")
        now = time.time()
        with self._lock, self._conn:
            self._conn.execute("BEGIN IMMEDIATE")
            self._conn.execute("INSERT OR IGNORE INTO identities(name, created_s) VALUES (?, ?)", (name, now))
            (ident,) = self._conn.execute("SELECT id FROM identities WHERE name = ?", (name,)).fetchone()
            self._conn.executemany(
                "INSERT INTO embeddings(identity_id, vector, created_s) VALUES (?, ?, ?)",
                [(ident, v, now) for v in vecs],
            )
        return self.get(name)

    def get(self, name: str) -> EnrolledIdentity:
        with self._lock:
            row = self._conn.execute(
                "SELECT i.name, COUNT(e.id), i.created_s FROM identities i "
                "LEFT JOIN embeddings e ON e.identity_id = i.id WHERE i.name = ? GROUP BY i.id",
                (name.strip(),),
            ).fetchone()
        if row is None:
            raise FaceStoreError(f"no enrolled identity {name!r}")
        return EnrolledIdentity(name=row[0], n_embeddings=int(row[1]), created_s=float(row[2]))

    def list(self) -> list[EnrolledIdentity]:
        """All identities, by name."""
        with self._lock:
            rows = self._conn.execute(
                "SELECT i.name, COUNT(e.id), i.created_s FROM identities i "
                "LEFT JOIN embeddings e ON e.identity_id = i.id GROUP BY i.id ORDER BY i.name"
            ).fetchall()
        return [EnrolledIdentity(name=r[0], n_embeddings=int(r[1]), created_s=float(r[2])) for r in rows]

    def rename(self, old: str, new: str) -> EnrolledIdentity:
        new = _check_name(new)
        with self._lock, self._conn:
            try:
                cur = self._conn.execute("UPDATE identities SET name = ? WHERE name = ?", (new, old.strip()))
            except sqlite3.IntegrityError as exc:
                raise FaceStoreError(f"an identity named {new!r} already exists") from exc
        if cur.rowcount == 0:
            raise FaceStoreError(f"no enrolled identity {old!r}")
        return self.get(new)

    def delete(self, name: str) -> None:
        """Forget an identity and all its embeddings."""
        with self._lock, self._conn:
            cur = self._conn.execute("DELETE FROM identities WHERE name = ?", (name.strip(),))
        if cur.rowcount == 0:
            raise FaceStoreError(f"no enrolled identity {name!r}")

    def embeddings(self) -> dict[str, npt.NDArray[np.float64]]:
        """name -> (K, 128) float64, for :class:`FaceRecognizer`."""
        with self._lock:
            rows = self._conn.execute(
                "SELECT i.name, e.vector FROM embeddings e JOIN identities i ON i.id = e.identity_id ORDER BY e.id"
            ).fetchall()
        out: dict[str, list[npt.NDArray[np.float64]]] = {}
        for name, blob in rows:
            out.setdefault(name, []).append(np.frombuffer(blob, dtype="<f4").astype(np.float64))
        return {k: np.stack(v) for k, v in out.items()}
