"""Rooms the operator labels as they see them: a range of the live camera's frames, as a room.

The operator names a room and presses **Label** (the page's Room labels, or ``POST
/api/annotations/rooms {"room": "kitchen"}``). From then on the console keeps the camera's
RGB-D frames, at most ``rate_hz`` a second (colour PNG, 16-bit depth PNG in mm), under
``<data dir>/room_frames/``, each a row of ``annotations.sqlite``'s ``room_frames`` table
committed with the frame, until **Stop** (``{"room": null}``). One such range is one sequence.

``hri scene labels export --out DIR`` (or ``GET /api/annotations/rooms/export``, a zip) writes
them as a scene dataset, ``labels.csv`` (frame, label, sequence, depth) and
``intrinsics.json``, which ``hri scene train --data DIR`` and ``hri scene eval`` read::

    hri scene labels export --out my-rooms
    hri scene train --data my-rooms --out my-rooms.npz
"""

from __future__ import annotations

import csv
import io
import logging
import os
import re
import shutil
import sqlite3
import tempfile
import threading
import time
import uuid
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, Field

from robot_io.messages import RgbdFrame

from .annotations import DB_NAME, connect_labels_db
from .features import Feature

if TYPE_CHECKING:
    from fastapi import APIRouter

log = logging.getLogger(__name__)

__all__ = ["FRAMES_DIR", "MAX_FRAMES", "RoomLabelError", "RoomLabelFeature", "RoomLabelStore"]

FRAMES_DIR = "room_frames"
#: A bound on the store, so that a label left running cannot fill the disk (about 2.5 GB of
#: 320x240 frames; 2 a second for an hour is 7,200).
MAX_FRAMES = 20_000
#: A room's name: words of letters, digits, spaces, "-" and "'" ("living room", "Annie's bedroom").
_ROOM = re.compile(r"^[\w][\w '\-]{0,47}$")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS room_frames (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    created_s REAL NOT NULL,
    stamp_s REAL NOT NULL,       -- the frame's own stamp
    room TEXT NOT NULL,
    sequence TEXT NOT NULL,      -- one range of frames labelled at once
    rgb TEXT NOT NULL,           -- paths relative to the frames folder
    depth TEXT,
    intrinsics TEXT NOT NULL     -- JSON: fx, fy, cx, cy, width, height
);
"""


class RoomBody(BaseModel):
    """``POST /api/annotations/rooms``: the room to label the frames as from now; null stops."""

    room: str | None = Field(default=None, max_length=200)


class RoomLabelError(ValueError):
    """A room label was refused (a bad name, a full store) or cannot be exported."""


def check_room(room: str) -> str:
    name = " ".join(room.split()).lower()
    if not _ROOM.match(name):
        raise RoomLabelError(
            f"a room is 1-48 letters, digits, spaces, - or ' (for example 'kitchen'), got {room[:60]!r}"
        )
    return name


class RoomLabelStore:
    """The labelled frames: image files under ``frames_dir``, a row each in SQLite. A row is
    written after its files, so a crash never leaves a row without its images."""

    def __init__(self, db_path: Path | str, frames_dir: Path) -> None:
        self.frames_dir = Path(frames_dir)
        self._lock = threading.Lock()
        if str(db_path) != ":memory:":
            Path(db_path).parent.mkdir(parents=True, exist_ok=True)
        try:
            self._conn = connect_labels_db(db_path, _SCHEMA)
        except sqlite3.DatabaseError as exc:
            raise RoomLabelError(f"{db_path}: not an annotations database ({exc})") from None

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    def add(self, frame: RgbdFrame, room: str, sequence: str) -> int:
        """Keep `frame` as a frame of `room` in `sequence`; its row id."""
        from perception.scene.dataset import intrinsics_json, write_rgbd

        room = check_room(room)
        if self.count() >= MAX_FRAMES:
            raise RoomLabelError(
                f"the store holds {MAX_FRAMES} labelled frames: export and delete some first"
            )
        folder = self.frames_dir / sequence
        folder.mkdir(parents=True, exist_ok=True)
        stem = f"{time.time_ns()}"
        rgb, depth = f"{sequence}/{stem}.png", f"{sequence}/{stem}_depth.png"
        write_rgbd(self.frames_dir / rgb, self.frames_dir / depth, frame.rgb, frame.depth_m)
        with self._lock:
            cur = self._conn.execute(
                "INSERT INTO room_frames (created_s, stamp_s, room, sequence, rgb, depth, intrinsics)"
                " VALUES (?, ?, ?, ?, ?, ?, ?)",
                (time.time(), frame.stamp_s, room, sequence, rgb, depth, intrinsics_json(frame.intrinsics)),
            )
            return int(cur.lastrowid or 0)

    def count(self) -> int:
        with self._lock:
            return int(self._conn.execute("SELECT COUNT(*) FROM room_frames").fetchone()[0])

    def by_room(self) -> dict[str, int]:
        with self._lock:
            rows = self._conn.execute("SELECT room, COUNT(*) FROM room_frames GROUP BY room ORDER BY room")
            return {str(room): int(n) for room, n in rows}

    def sequences(self) -> list[dict[str, Any]]:
        """Each labelled range: its sequence name, room, number of frames, first and last stamps."""
        with self._lock:
            rows = self._conn.execute(
                "SELECT sequence, room, COUNT(*), MIN(stamp_s), MAX(stamp_s), MIN(id) FROM room_frames"
                " GROUP BY sequence, room ORDER BY MIN(id)"
            ).fetchall()
        return [
            {"sequence": s, "room": r, "frames": int(n), "first_stamp_s": a, "last_stamp_s": b}
            for s, r, n, a, b, _ in rows
        ]

    def delete_sequence(self, sequence: str) -> int:
        """Forget a range and its images; how many frames it had."""
        with self._lock:
            n = self._conn.execute("DELETE FROM room_frames WHERE sequence = ?", (sequence,)).rowcount
        folder = self.frames_dir / sequence
        if n and folder.is_dir() and folder.resolve().parent == self.frames_dir.resolve():
            shutil.rmtree(folder, ignore_errors=True)
        return int(n)

    def _dataset(self) -> tuple[list[dict[str, str]], str]:
        """The rows of ``labels.csv`` and the text of ``intrinsics.json``; RoomLabelError when
        no frame is labelled or the frames come from cameras of different intrinsics."""
        with self._lock:
            rows = self._conn.execute(
                "SELECT room, sequence, rgb, depth, intrinsics FROM room_frames ORDER BY id"
            ).fetchall()
        if not rows:
            raise RoomLabelError("no frames are labelled yet: label a room from the page first")
        cameras = {intr for *_, intr in rows}
        if len(cameras) > 1:
            raise RoomLabelError(
                f"the labelled frames come from {len(cameras)} camera set-ups (sizes or intrinsics);"
                " a dataset holds one: delete the ranges of the others first"
            )
        lines = [
            {"frame": rgb, "label": room, "sequence": sequence, "depth": depth or ""}
            for room, sequence, rgb, depth, _ in rows
        ]
        return lines, next(iter(cameras))

    @staticmethod
    def _labels_csv(lines: list[dict[str, str]]) -> str:
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=["frame", "label", "sequence", "depth"], lineterminator="\n")
        writer.writeheader()
        writer.writerows(lines)
        return text.getvalue()

    @staticmethod
    def _files(lines: list[dict[str, str]]) -> list[str]:
        """The image files of the rows, relative to the frames folder."""
        return [rel for line in lines for rel in (line["frame"], line["depth"]) if rel]

    def export(self, out: Path) -> int:
        """Write the labelled frames to `out` as a scene dataset (labels.csv, intrinsics.json,
        the images); how many frames. RoomLabelError when there are none, when `out` holds a
        dataset already, or when the frames come from cameras of different intrinsics."""
        if (out / "labels.csv").exists():
            raise RoomLabelError(f"{out / 'labels.csv'}: a dataset is already there; choose an empty folder")
        lines, intrinsics = self._dataset()
        out.mkdir(parents=True, exist_ok=True)
        for rel in self._files(lines):
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(self.frames_dir / rel, out / rel)
        (out / "labels.csv").write_text(self._labels_csv(lines))
        (out / "intrinsics.json").write_text(intrinsics)
        return len(lines)

    def to_zip(self, path: Path) -> int:
        """Write the export as a zip archive to `path` (the page's download), the images read
        from where they are kept; how many frames."""
        lines, intrinsics = self._dataset()
        with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:  # PNGs are compressed already
            z.writestr("room-labels/labels.csv", self._labels_csv(lines))
            z.writestr("room-labels/intrinsics.json", intrinsics)
            for rel in self._files(lines):
                z.write(self.frames_dir / rel, f"room-labels/{rel}")
        return len(lines)


class RoomLabelFeature(Feature):
    """Keeps the camera's frames, labelled with the room the operator named, while labelling."""

    name = "room_labels"
    kinds = (RgbdFrame,)

    def __init__(
        self, data_dir: Path | None, *, rate_hz: float = 2.0, clock: Callable[[], float] = time.monotonic
    ) -> None:
        if data_dir is None:
            self._tmp: tempfile.TemporaryDirectory[str] | None = tempfile.TemporaryDirectory(
                prefix="hri-rooms-"
            )
            data_dir = Path(self._tmp.name)
        else:
            self._tmp = None
        self.store = RoomLabelStore(Path(data_dir) / DB_NAME, Path(data_dir) / FRAMES_DIR)
        self._period_s = 1.0 / rate_hz
        self._clock = clock
        self._lock = threading.Lock()
        self._room: str | None = None
        self._sequence: str | None = None
        self._frames = 0  # of the running range
        self._last_s = -float("inf")
        self.error: str | None = None

    def start(self, room: str) -> dict[str, Any]:
        """Label the frames from now on as `room` (a new range; one running is ended)."""
        name = check_room(room)
        with self._lock:
            self._room = name
            slug = re.sub(r"\W+", "_", name)
            self._sequence = f"{time.strftime('%Y%m%d-%H%M%S')}-{slug}-{uuid.uuid4().hex[:4]}"
            self._frames, self._last_s, self.error = 0, -float("inf"), None
        log.info("room labels: labelling frames as %r", name)
        return self.status()

    def stop(self) -> dict[str, Any]:
        with self._lock:
            self._room = None
        return self.status()

    def process(self, observation: Any) -> None:
        if not isinstance(observation, RgbdFrame):
            return
        with self._lock:
            room, sequence = self._room, self._sequence
            now = self._clock()
            if room is None or sequence is None or now - self._last_s < self._period_s:
                return
            self._last_s = now
        try:
            self.store.add(observation, room, sequence)
        except (RoomLabelError, OSError) as exc:  # the store is full, the disk is: stop and say so
            with self._lock:
                self._room, self.error = None, str(exc)
            log.warning("room labels stopped: %s", exc)
            return
        with self._lock:
            self._frames += 1

    def status(self) -> dict[str, Any]:
        with self._lock:
            labelling, frames, error = self._room, self._frames, self.error
        by_room = self.store.by_room()  # one query per status poll: the count is its sum
        return {
            "labelling": labelling,
            "frames": frames,
            "count": sum(by_room.values()),
            "by_room": by_room,
            "error": error,
        }

    def close(self) -> None:
        self.store.close()
        if self._tmp is not None:
            self._tmp.cleanup()

    def router(self, require_token: Callable[..., None]) -> APIRouter:
        from fastapi import APIRouter, Depends, HTTPException
        from fastapi.responses import FileResponse
        from starlette.background import BackgroundTask

        router = APIRouter()
        auth = [Depends(require_token)]

        @router.post("/api/annotations/rooms", dependencies=auth)
        def label_rooms(body: RoomBody) -> dict[str, Any]:
            """Start labelling the camera's frames as `room`; `null` stops."""
            if body.room is None:
                return self.stop()
            try:
                return self.start(body.room)
            except RoomLabelError as exc:
                raise HTTPException(422, str(exc)) from None

        @router.get("/api/annotations/rooms", dependencies=auth)
        def list_rooms() -> dict[str, Any]:
            return {**self.status(), "sequences": self.store.sequences()}

        @router.get("/api/annotations/rooms/export", dependencies=auth, response_class=FileResponse)
        def export_rooms():  # no return annotation: FastAPI would read it as the body's model
            """The labelled frames as a zip of the dataset (written to a temporary file, which
            goes once it is sent: a long labelling is gigabytes, not held in memory)."""
            fd, name = tempfile.mkstemp(prefix="hri-room-labels-", suffix=".zip")
            os.close(fd)
            try:
                self.store.to_zip(Path(name))
            except RoomLabelError as exc:
                os.unlink(name)
                raise HTTPException(409, str(exc)) from None
            return FileResponse(
                name,
                media_type="application/zip",
                filename="room-labels.zip",
                background=BackgroundTask(os.unlink, name),
            )

        @router.delete("/api/annotations/rooms/{sequence}", dependencies=auth)
        def delete_range(sequence: str) -> dict[str, Any]:
            n = self.store.delete_sequence(sequence)
            if not n:
                raise HTTPException(404, f"no labelled range {sequence!r}")
            return {"deleted": n}

        return router
