"""SQLite persistence of the lifelong map (WAL, one transaction per map update)."""

from __future__ import annotations

import json
import math
import sqlite3
import threading
from pathlib import Path

from .types import HistoryEvent, MapObject

_SCHEMA = """
CREATE TABLE IF NOT EXISTS map_objects (
  id INTEGER PRIMARY KEY, semantic_class TEXT NOT NULL,
  x_m REAL NOT NULL, y_m REAL NOT NULL, z_m REAL NOT NULL,
  extent_json TEXT NOT NULL, probability REAL NOT NULL,
  first_seen_s REAL NOT NULL, last_seen_s REAL NOT NULL, n_seen INTEGER NOT NULL,
  active INTEGER NOT NULL DEFAULT 1, detected_as TEXT
);
CREATE TABLE IF NOT EXISTS map_history (
  object_id INTEGER NOT NULL, stamp_s REAL NOT NULL, event TEXT NOT NULL, probability REAL NOT NULL,
  x_m REAL NOT NULL, y_m REAL NOT NULL, z_m REAL NOT NULL
);
CREATE INDEX IF NOT EXISTS map_history_object ON map_history (object_id);
"""


class MapStoreError(RuntimeError):
    """The map database cannot be opened or written."""


class MapStore:
    """Map objects and their history in one SQLite file. Thread-safe; every write commits."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._conn = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
            self._conn.execute("PRAGMA journal_mode=WAL")
            self._conn.execute("PRAGMA synchronous=NORMAL")
            self._conn.executescript(_SCHEMA)
            columns = {r[1] for r in self._conn.execute("PRAGMA table_info(map_objects)")}
            if "detected_as" not in columns:  # a map stored before operators could relabel
                self._conn.execute("ALTER TABLE map_objects ADD COLUMN detected_as TEXT")
        except sqlite3.DatabaseError as exc:
            raise MapStoreError(f"cannot open the map database {self.path}: {exc}") from exc
        self._lock = threading.Lock()

    def write(self, objects: list[MapObject], events: list[HistoryEvent], removed: list[int]) -> None:
        """Upsert ``objects``, mark ``removed`` inactive and append ``events``, atomically.
        Objects with non-finite fields are refused (the transaction is rolled back)."""
        for o in objects:
            vals = (*o.position_m, *o.extent_m, o.probability, o.first_seen_s, o.last_seen_s)
            if not all(math.isfinite(v) for v in vals):
                raise MapStoreError(f"refusing to store map object {o.id} with non-finite fields")
        with self._lock:
            try:
                self._conn.execute("BEGIN IMMEDIATE")
                self._conn.executemany(
                    "INSERT INTO map_objects (id, semantic_class, x_m, y_m, z_m, extent_json, probability, "
                    "first_seen_s, last_seen_s, n_seen, active, detected_as) VALUES (?,?,?,?,?,?,?,?,?,?,1,?) "
                    "ON CONFLICT(id) DO UPDATE SET "
                    "semantic_class=excluded.semantic_class, x_m=excluded.x_m, y_m=excluded.y_m, z_m=excluded.z_m, "
                    "extent_json=excluded.extent_json, probability=excluded.probability, "
                    "last_seen_s=excluded.last_seen_s, n_seen=excluded.n_seen, active=1, "
                    "detected_as=excluded.detected_as",
                    [
                        (
                            o.id,
                            o.semantic_class,
                            *o.position_m,
                            json.dumps(list(o.extent_m)),
                            o.probability,
                            o.first_seen_s,
                            o.last_seen_s,
                            o.n_seen,
                            o.detected_as,
                        )
                        for o in objects
                    ],
                )
                self._conn.executemany("UPDATE map_objects SET active=0 WHERE id=?", [(i,) for i in removed])
                self._conn.executemany(
                    "INSERT INTO map_history VALUES (?,?,?,?,?,?,?)",
                    [(e.object_id, e.stamp_s, e.event, e.probability, *e.position_m) for e in events],
                )
                self._conn.execute("COMMIT")
            except sqlite3.DatabaseError as exc:
                self._conn.execute("ROLLBACK")
                raise MapStoreError(f"map write failed: {exc}") from exc

    def load(self) -> list[MapObject]:
        """The active map objects."""
        with self._lock:
            rows = self._conn.execute(
                "SELECT id, semantic_class, x_m, y_m, z_m, extent_json, probability, first_seen_s, last_seen_s, n_seen, "
                "detected_as FROM map_objects WHERE active=1 ORDER BY id"
            ).fetchall()
        return [
            MapObject(
                id=r[0],
                semantic_class=r[1],
                position_m=(r[2], r[3], r[4]),
                extent_m=tuple(json.loads(r[5])),
                probability=r[6],
                first_seen_s=r[7],
                last_seen_s=r[8],
                n_seen=r[9],
                detected_as=r[10],
            )
            for r in rows
        ]

    def history(self, object_id: int, *, limit: int = 50) -> list[HistoryEvent]:
        """The latest ``limit`` events of one object, oldest first."""
        with self._lock:
            rows = self._conn.execute(
                "SELECT object_id, stamp_s, event, probability, x_m, y_m, z_m FROM map_history "
                "WHERE object_id=? ORDER BY rowid DESC LIMIT ?",
                (object_id, limit),
            ).fetchall()
        return [HistoryEvent(r[0], r[1], r[2], r[3], (r[4], r[5], r[6])) for r in reversed(rows)]

    def max_id(self) -> int:
        with self._lock:
            row = self._conn.execute("SELECT COALESCE(MAX(id), 0) FROM map_objects").fetchone()
        return int(row[0])

    def close(self) -> None:
        with self._lock:
            self._conn.close()
