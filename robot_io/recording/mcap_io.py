"""MCAP files: a crash-tolerant writer of ROS 2 (CDR) and JSON channels, and a reader that
recovers what a crashed writer left.

The writer writes through an unbuffered file descriptor and closes a chunk at least every
``flush_interval_s``, so a ``kill -9`` loses at most the chunk being filled. Schemas are
embedded: ``ros2msg`` text for ROS channels (what ``ros2 bag`` and Foxglove read) and JSON
Schema for JSON channels. The reader walks the records in order, so it needs no summary
section; a truncated tail or a corrupt chunk is reported (file, byte offset) and skipped.
"""

from __future__ import annotations

import json
import logging
import os
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from .. import ros_msgs as rm

log = logging.getLogger(__name__)

Compression = Literal["zstd", "lz4", "none"]


class RecordingError(RuntimeError):
    """A recording could not be written or read."""


class _DirectFile:
    """Just enough of a binary file for mcap's Writer: every write reaches the OS at once."""

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._offset = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
            self._offset += n
        return len(data)

    def tell(self) -> int:
        return self._offset

    def flush(self) -> None:
        """Nothing is buffered here."""

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclass(frozen=True, kw_only=True)
class McapConfig:
    """Chunking and compression of a recording."""

    compression: Compression = "zstd"
    chunk_size_bytes: int = 1024 * 1024
    flush_interval_s: float = 1.0

    def __post_init__(self) -> None:
        if self.compression not in ("zstd", "lz4", "none"):
            raise ValueError(f"compression must be zstd, lz4 or none, got {self.compression!r}")
        if not 1024 <= self.chunk_size_bytes <= 256 * 1024 * 1024:
            raise ValueError(f"chunk_size_bytes must be in [1 KiB, 256 MiB], got {self.chunk_size_bytes}")
        if not 0 < self.flush_interval_s <= 60:
            raise ValueError(f"flush_interval_s must be in (0, 60], got {self.flush_interval_s}")


class McapWriter:
    """Thread-safe writer; topics are written as given (ROS convention: a leading slash)."""

    def __init__(
        self,
        path: str | Path,
        *,
        config: McapConfig | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.config = config or McapConfig()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = _DirectFile(self.path)
        except OSError as exc:
            raise RecordingError(f"cannot write {self.path}: {exc.strerror}") from exc
        compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        self._writer = Writer(
            self._file,  # type: ignore[arg-type]
            chunk_size=self.config.chunk_size_bytes,
            compression=compression[self.config.compression],
        )
        self._writer.start(profile="ros2", library="hri-console")
        self._lock = threading.Lock()
        self._schemas: dict[tuple[str, str], int] = {}
        self._channels: dict[str, int] = {}
        self._clock = clock
        self._last_flush = clock()
        self.messages = 0
        self.closed = False

    def _channel(
        self, topic: str, schema_name: str, schema_encoding: str, schema: bytes, message_encoding: str
    ) -> int:
        channel = self._channels.get(topic)
        if channel is not None:
            return channel
        key = (schema_name, schema_encoding)
        if key not in self._schemas:
            self._schemas[key] = self._writer.register_schema(
                name=schema_name, encoding=schema_encoding, data=schema
            )
        channel = self._writer.register_channel(
            topic=topic, message_encoding=message_encoding, schema_id=self._schemas[key]
        )
        self._channels[topic] = channel
        return channel

    def _add(self, channel: int, stamp_s: float, data: bytes) -> None:
        stamp_ns = max(0, round(stamp_s * 1e9))
        self._writer.add_message(channel_id=channel, log_time=stamp_ns, publish_time=stamp_ns, data=data)
        self.messages += 1
        now = self._clock()
        if now - self._last_flush >= self.config.flush_interval_s:
            self._writer.flush()
            self._last_flush = now

    def write_ros(self, message: rm.RosMessage) -> None:
        """Write one ROS message on ``/<message.topic>`` (CDR, ros2msg schema)."""
        data = rm.serialize(message.msg, message.msgtype)
        with self._lock:
            if self.closed:
                return
            channel = self._channel(
                "/" + message.topic, message.msgtype, "ros2msg", rm.msgdef(message.msgtype).encode(), "cdr"
            )
            self._add(channel, message.stamp_s, data)

    def write_json(
        self, topic: str, schema_name: str, schema: dict[str, Any], stamp_s: float, payload: dict[str, Any]
    ) -> None:
        """Write a JSON message on a channel with a JSON Schema."""
        data = json.dumps(payload, separators=(",", ":"), default=_json_default).encode()
        with self._lock:
            if self.closed:
                return
            channel = self._channel(topic, schema_name, "jsonschema", json.dumps(schema).encode(), "json")
            self._add(channel, stamp_s, data)

    def close(self) -> None:
        """Write the summary (index, statistics) and close; safe to call twice."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            try:
                self._writer.finish()
            finally:
                self._file.close()


def _json_default(value: Any) -> Any:
    try:
        import numpy as np

        if isinstance(value, np.generic):
            return value.item()
        if isinstance(value, np.ndarray):
            return value.tolist()
    except ImportError:  # pragma: no cover
        pass
    return str(value)


# --- reading --------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class McapMessage:
    """One message as stored: ``topic`` as written, ``schema_name`` (the ROS type for ROS
    channels), encodings, ``log_time_ns`` and the raw ``data``; ``offset`` is the byte offset of
    the record (or of its chunk) in the file."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str
    log_time_ns: int
    data: bytes
    offset: int


@dataclass(kw_only=True)
class McapScan:
    """What a full pass over a file found (see :func:`scan_mcap`)."""

    path: Path
    messages: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    topics: dict[str, tuple[str, int]] = field(default_factory=dict)  # topic -> (schema name, count)
    complete: bool = False
    problems: list[str] = field(default_factory=list)


def iter_mcap(path: str | Path, *, problems: list[str] | None = None) -> Iterator[McapMessage]:
    """Every message in file order, recovering from a missing summary (crashed writer), a
    truncated tail and corrupt chunks. Each problem is logged and appended to ``problems`` as a
    message naming the file and the byte offset; iteration goes on past what it can."""
    from mcap.records import Channel, Chunk, Footer, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    path = Path(path)

    def report(text: str) -> None:
        message = f"{path}: {text}"
        log.warning(message)
        if problems is not None:
            problems.append(message)

    try:
        handle = open(path, "rb")  # noqa: SIM115 - closed in the finally below
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror}") from exc
    size = path.stat().st_size
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    try:
        reader = StreamReader(handle, emit_chunks=True, record_size_limit=size + 1)
        records = reader.records
        stream = reader._stream  # byte counter, for error positions
        while True:
            offset = stream.count
            try:
                record = next(records)
            except StopIteration:
                return
            except Exception as exc:  # any damage ends the readable part
                if offset >= size - 8 or "EndOfFile" in type(exc).__name__ or isinstance(exc, EOFError):
                    report(
                        f"truncated at byte {offset} of {size} (no summary: the writer stopped early); recovered everything before it"
                    )
                else:
                    report(
                        f"unreadable record at byte {offset}: {type(exc).__name__}: {exc}; stopped reading"
                    )
                return
            records_in = [record]
            if isinstance(record, Chunk):
                try:
                    records_in = list(breakup_chunk(record, validate_crc=True))
                except Exception as exc:  # a bad chunk is skipped, not fatal
                    report(f"corrupt chunk at byte {offset} ({type(exc).__name__}: {exc}); skipped it")
                    continue
            for item in records_in:
                if isinstance(item, Schema):
                    schemas[item.id] = item
                elif isinstance(item, Channel):
                    channels[item.id] = item
                elif isinstance(item, Message):
                    channel = channels.get(item.channel_id)
                    if channel is None:
                        report(f"message at byte {offset} on unknown channel {item.channel_id}; skipped")
                        continue
                    schema = schemas.get(channel.schema_id)
                    yield McapMessage(
                        topic=channel.topic,
                        schema_name="" if schema is None else schema.name,
                        schema_encoding="" if schema is None else schema.encoding,
                        schema_data=b"" if schema is None else schema.data,
                        message_encoding=channel.message_encoding,
                        log_time_ns=item.log_time,
                        data=item.data,
                        offset=offset,
                    )
                elif isinstance(item, Footer):
                    return
    finally:
        handle.close()


def scan_mcap(path: str | Path) -> McapScan:
    """One pass over the file: topics, counts, time range, and whether it was closed cleanly."""
    scan = McapScan(path=Path(path))
    for message in iter_mcap(path, problems=scan.problems):
        scan.messages += 1
        t = message.log_time_ns
        scan.start_ns = t if scan.start_ns is None else min(scan.start_ns, t)
        scan.end_ns = t if scan.end_ns is None else max(scan.end_ns, t)
        name, count = scan.topics.get(message.topic, (message.schema_name, 0))
        scan.topics[message.topic] = (name, count + 1)
    scan.complete = not scan.problems
    return scan
