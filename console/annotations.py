"""Commands the operator annotates: the frames a command should have had, kept for training.

When the parser gets a command wrong, the operator corrects its CFR line in the dialogue log
(or confirms a right one); the label goes to ``<data dir>/annotations.sqlite`` (WAL, committed
per label, so what was acknowledged survives a crash) with what the parser said at the time
and the semantic map the command was given in. ``hri nlu annotations export`` writes the
labels as JSONL or HuRIC ``.hrc`` files, which ``hri nlu train --corpus`` reads back::

    hri nlu annotations export --out labels.jsonl
    hri nlu train --corpus ../shared/data/huric/en --corpus labels.jsonl --out my-model
    hri run --nlu-model my-model
"""

from __future__ import annotations

import io
import json
import os
import sqlite3
import threading
import time
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from dialogue.frames import CommandFrame, format_cfr
from dialogue.grounding import Entity
from dialogue.huric import format_hrc
from dialogue.nlu.data import AnnotatedCommand, annotate, from_json_object, to_huric, to_json_object

__all__ = ["DB_NAME", "MAX_LABELS", "AnnotationError", "AnnotationStore", "CommandLabel"]

DB_NAME = "annotations.sqlite"
#: A bound on the table, so that a runaway client cannot fill the disk (HuRIC has 527 commands).
MAX_LABELS = 100_000

_SCHEMA = """
CREATE TABLE IF NOT EXISTS command_labels (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    created_s REAL NOT NULL,
    text TEXT NOT NULL,
    frames TEXT NOT NULL,        -- JSON: [{"frame", "elements", "lexical_unit"?}], the operator's
    parsed_cfr TEXT NOT NULL,    -- what the parser said when the label was made
    source TEXT NOT NULL,        -- "text", "voice", "3D view", "cli"
    entities TEXT NOT NULL,      -- JSON: the semantic map then, [{"id", "type", "names", "position_m"}]
    heard TEXT                   -- what the recogniser heard, where the operator corrected the text
);
"""


class AnnotationError(ValueError):
    """A label was refused: its frames do not fit its sentence, or the store is full."""


@dataclass(frozen=True, kw_only=True)
class CommandLabel:
    """One stored label: the command as the operator says it should be understood."""

    id: int
    created_s: float
    command: AnnotatedCommand
    parsed_cfr: str
    source: str
    heard: str | None = None
    """What speech recognition heard, where the operator corrected the sentence (an ASR error:
    `parsed_cfr` is then the parse of the corrected sentence)."""

    @property
    def cfr(self) -> str:
        return format_cfr(self.command.command_frames())

    def to_dict(self) -> dict[str, Any]:
        """The JSON of the API: id, text, frames, cfr, parsed_cfr (the parser's), source, created_s."""
        return {
            "id": self.id,
            "text": self.command.text,
            "frames": [f.to_dict() for f in self.command.command_frames()],
            "cfr": self.cfr,
            "parsed_cfr": self.parsed_cfr,
            "corrected": self.cfr != self.parsed_cfr,
            "source": self.source,
            "heard": self.heard,
            "created_s": self.created_s,
        }


def _frames_json(command: AnnotatedCommand) -> list[dict[str, Any]]:
    """A label's frames as stored: the JSONL objects plus the lexical unit's exact character
    spans (JSONL names it by one phrase, which "pick the mug up" is not)."""
    frames = to_json_object(command)["frames"]
    assert isinstance(frames, list)
    for obj, fr in zip(frames, command.frames, strict=True):
        if fr.lexical_unit:
            obj["lexical_unit_spans"] = [list(span) for span in fr.lexical_unit]
    return frames


def _entity_json(e: Entity) -> dict[str, Any]:
    return {"id": e.id, "type": e.type, "names": list(e.lexical_references), "position_m": e.position_m}


def _entity_of(d: dict[str, Any]) -> Entity:
    pos = d.get("position_m")
    return Entity(str(d["id"]), str(d["type"]), tuple(d.get("names") or ()), tuple(pos) if pos else None)


def connect_labels_db(path: Path | str, schema: str) -> sqlite3.Connection:
    """The labels' SQLite file, opened for any thread, in WAL mode with every commit on disk
    (a label is on disk when it is acknowledged), with `schema` made. sqlite3.DatabaseError if
    the file is not a database."""
    conn = sqlite3.connect(str(path), check_same_thread=False, isolation_level=None)
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA synchronous=FULL")
    conn.executescript(schema)
    return conn


class AnnotationStore:
    """The SQLite file of command labels. Thread-safe; every call that writes commits."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        if str(path) != ":memory:":
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if not self.path.exists():  # operators' words: readable by this user only
                os.close(os.open(self.path, os.O_CREAT | os.O_WRONLY, 0o600))
        self._lock = threading.Lock()
        try:
            self._conn = connect_labels_db(path, _SCHEMA)
        except sqlite3.DatabaseError as exc:
            raise AnnotationError(f"{path}: not an annotations database ({exc})") from None

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    def __enter__(self) -> AnnotationStore:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def add(
        self,
        text: str,
        frames: Sequence[CommandFrame],
        *,
        parsed: Sequence[CommandFrame] = (),
        source: str = "text",
        entities: Iterable[Entity] = (),
        heard: str | None = None,
    ) -> CommandLabel:
        """Store the frames `text` should be understood as; `parsed`: what the parser says of it
        (its frames lend their lexical units to same-named corrected ones); `heard`: what speech
        recognition heard, where `text` corrects it. AnnotationError when the frames do not fit
        the sentence."""
        lemmas = {p.frame: p.lexical_unit for p in reversed(parsed) if p.lexical_unit}
        frames = [
            f
            if f.lexical_unit or f.frame not in lemmas
            else CommandFrame(f.frame, f.items, lexical_unit=lemmas[f.frame])
            for f in frames
        ]
        entities = tuple(entities)
        try:
            command = annotate(text, frames, group="console", entities=entities)
        except ValueError as exc:
            raise AnnotationError(str(exc)) from None
        created = time.time()
        heard = " ".join(heard.split()) if heard else None
        row = (
            created,
            command.text,
            json.dumps(_frames_json(command)),
            format_cfr(parsed),
            source,
            json.dumps([_entity_json(e) for e in entities]),
            heard if heard != command.text else None,
        )
        with self._lock:
            (count,) = self._conn.execute("SELECT COUNT(*) FROM command_labels").fetchone()
            if count >= MAX_LABELS:
                raise AnnotationError(f"the annotations database holds {MAX_LABELS} labels already")
            cur = self._conn.execute(
                "INSERT INTO command_labels (created_s, text, frames, parsed_cfr, source, entities, heard) "
                "VALUES (?, ?, ?, ?, ?, ?, ?)",
                row,
            )
        label_id = cur.lastrowid
        assert label_id is not None
        return CommandLabel(
            id=label_id,
            created_s=created,
            command=self._command(label_id, row[1], row[2], row[5]),
            parsed_cfr=row[3],
            source=source,
            heard=row[6],
        )

    def _command(self, label_id: int, text: str, frames_json: str, entities_json: str) -> AnnotatedCommand:
        """A stored label as a training command: the JSONL reading of its frames (spans located
        the way `read_jsonl` locates them) with the map it was given in."""
        stored = json.loads(frames_json)
        obj = {"text": text, "frames": stored, "group": "console"}
        command = from_json_object(obj, f"{self.path}#{label_id}")
        frames = tuple(
            replace(f, lexical_unit=tuple((s, e) for s, e in d["lexical_unit_spans"]))
            if "lexical_unit_spans" in d
            else f
            for f, d in zip(command.frames, stored, strict=True)
        )
        entities = tuple(_entity_of(d) for d in json.loads(entities_json))
        return AnnotatedCommand(command.text, frames, command.source, command.group, entities)

    def labels(self, *, limit: int | None = None) -> list[CommandLabel]:
        """The labels, newest first (all, or the `limit` newest)."""
        sql = (
            "SELECT id, created_s, text, frames, parsed_cfr, source, entities, heard "
            "FROM command_labels ORDER BY id DESC"
        )
        with self._lock:
            rows = self._conn.execute(
                sql + (" LIMIT ?" if limit else ""), (limit,) if limit else ()
            ).fetchall()
        return [
            CommandLabel(
                id=r[0],
                created_s=r[1],
                command=self._command(r[0], r[2], r[3], r[6]),
                parsed_cfr=r[4],
                source=r[5],
                heard=r[7],
            )
            for r in rows
        ]

    def count(self) -> int:
        with self._lock:
            (n,) = self._conn.execute("SELECT COUNT(*) FROM command_labels").fetchone()
        return int(n)

    def revision(self) -> tuple[int, int]:
        """(how many labels, the newest id): it changes whenever a label is added or deleted,
        by this console or by ``hri nlu annotations`` on the same file."""
        with self._lock:
            n, newest = self._conn.execute("SELECT COUNT(*), MAX(id) FROM command_labels").fetchone()
        return int(n), int(newest or 0)

    def sentences(self, *, limit: int = 5000) -> list[str]:
        """The labelled sentences (what was said), each once, newest first, at most `limit`:
        what the recogniser's domain LM takes from the labels."""
        with self._lock:
            rows = self._conn.execute(
                "SELECT text FROM command_labels GROUP BY text ORDER BY MAX(id) DESC LIMIT ?", (limit,)
            ).fetchall()
        return [r[0] for r in rows]

    def delete(self, label_id: int) -> bool:
        """Remove one label; False when there was none with that id."""
        with self._lock:
            cur = self._conn.execute("DELETE FROM command_labels WHERE id = ?", (label_id,))
        return cur.rowcount > 0

    # --- export: what `hri nlu train --corpus` reads ------------------------------------

    def _hrc_files(self) -> list[tuple[str, str]]:
        """(file name, HuRIC XML) per label, oldest first: ``console-<id>.hrc``."""
        files = []
        for lab in reversed(self.labels()):
            name = f"console-{lab.id}"
            files.append((f"{name}.hrc", format_hrc(to_huric(lab.command, name))))
        return files

    def to_jsonl(self, labels: Sequence[CommandLabel] | None = None) -> str:
        """These labels (newest first, as :meth:`labels` gives them; default: all) oldest first,
        one ``{"text", "frames", "group"}`` line each."""
        chosen = self.labels() if labels is None else labels
        return "".join(json.dumps(to_json_object(lab.command)) + "\n" for lab in reversed(chosen))

    def to_huric_zip(self) -> bytes:
        """All labels as HuRIC examples (with the map each was given in), in a zip archive under
        ``console/`` (the subcorpus name ``hri nlu eval`` reports)."""
        buffer = io.BytesIO()
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
            for name, xml in self._hrc_files():
                archive.writestr(f"console/{name}", xml)
        return buffer.getvalue()

    def export(self, out: Path, *, fmt: str = "jsonl") -> int:
        """Write the labels to `out`: a ``.jsonl`` file (fmt "jsonl") or a directory of ``.hrc``
        files (fmt "huric"); returns how many."""
        if fmt == "jsonl":
            text = self.to_jsonl()
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(text, encoding="utf-8")
            return text.count("\n")
        if fmt == "huric":
            files = self._hrc_files()
            out.mkdir(parents=True, exist_ok=True)
            for name, xml in files:
                (out / name).write_text(xml, encoding="utf-8")
            return len(files)
        raise ValueError(f"unknown export format {fmt!r}; choose jsonl or huric")
