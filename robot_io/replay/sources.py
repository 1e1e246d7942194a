"""Replay sources: anything that yields time-ordered observations from a start time.

``open_source`` detects the kind of ``path``: an MCAP file (ours or anybody's, read with a
crash-tolerant reader and decoded from its embedded ros2msg schemas), a rosbag2 folder
(``metadata.yaml``; through rosbags), a ROS 1 ``.bag`` (through rosbags), or an RGB-D folder
(see :mod:`robot_io.replay.folders`). Problems are reported through ``report`` with the file
and the position; playback goes on past whatever can be skipped.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..messages import Observation
from ..ros_decode import KNOWN_TYPES, RosDecoder, TopicMap, detect_topic_map, norm_topic
from .config import ReplayConfig, ReplayError

log = logging.getLogger(__name__)

Report = Callable[[str], None]


@dataclass(frozen=True, kw_only=True)
class Item:
    """One observation due at ``t_s`` (source time, seconds); ``where`` locates it in the file."""

    t_s: float
    observation: Observation
    where: str


@dataclass(kw_only=True)
class SourceInfo:
    path: Path
    kind: str
    start_s: float
    end_s: float
    topics: list[tuple[str, str, int]] = field(default_factory=list)  # (topic, type, count)
    topic_map: TopicMap | None = None
    frames: int = 0

    def describe(self) -> str:
        lines = [f"replay {self.kind}: {self.path} ({self.end_s - self.start_s:.1f} s)"]
        if self.topic_map is not None:
            lines.append(f"  topic map: {self.topic_map.describe() or '(nothing playable)'}")
            used = self.topic_map.used_topics()
            skipped = [f"{t} ({k})" for t, k, _ in self.topics if norm_topic(t) not in used]
            if skipped:
                lines.append(f"  not played: {', '.join(skipped)}")
        return "\n".join(lines)


class Source(ABC):
    info: SourceInfo

    @abstractmethod
    def items(self, start_s: float, report: Report) -> Iterator[Item]:
        """Observations from source time ``start_s`` on, in file order."""


class _Limited:
    """Report each kind of problem a few times, then count silently."""

    def __init__(self, report: Report, limit: int = 3) -> None:
        self._report, self._limit = report, limit
        self._counts: dict[str, int] = {}

    def __call__(self, key: str, text: str) -> None:
        n = self._counts.get(key, 0) + 1
        self._counts[key] = n
        if n <= self._limit:
            self._report(text + ("" if n < self._limit else " (further such problems not shown)"))


class McapSource(Source):
    """A single ``.mcap`` file with ROS 2 (CDR, ros2msg schema) channels."""

    def __init__(self, path: Path, config: ReplayConfig, report: Report) -> None:
        from ..recording.mcap_io import scan_mcap

        scan = scan_mcap(path)
        for problem in scan.problems:
            report(problem)
        if scan.messages == 0:
            raise ReplayError(f"{path}: no readable messages")
        topics = [(t, name, n) for t, (name, n) in scan.topics.items()]
        playable = [(t, k, n) for t, k, n in topics if k in KNOWN_TYPES]
        topic_map = config.topic_map(detect_topic_map(playable))
        self.path = path
        self.info = SourceInfo(
            path=path,
            kind="mcap",
            start_s=(scan.start_ns or 0) * 1e-9,
            end_s=(scan.end_ns or 0) * 1e-9,
            topics=topics,
            topic_map=topic_map,
            frames=scan.topics.get("/" + norm_topic(topic_map.depth or ""), ("", 0))[1]
            if topic_map.depth
            else 0,
        )
        self.decoder = RosDecoder(topic_map, default_intrinsics=config.camera)
        self._decoders: dict[tuple[str, bytes], Any] = {}
        self._state_topics = {norm_topic(t) for t in (*topic_map.tf, topic_map.camera_info or "")}

    def _decode_fn(self, schema_name: str, encoding: str, data: bytes) -> Any:
        key = (schema_name, data)
        fn = self._decoders.get(key)
        if fn is None:
            from mcap.records import Schema
            from mcap_ros2.decoder import DecoderFactory

            fn = DecoderFactory().decoder_for(
                "cdr", Schema(id=1, name=schema_name, encoding=encoding, data=data)
            )
            self._decoders[key] = fn
        return fn

    def items(self, start_s: float, report: Report) -> Iterator[Item]:
        from ..recording.mcap_io import iter_mcap

        used = self.info.topic_map.used_topics() if self.info.topic_map else set()
        limited = _Limited(report)
        self.decoder.reset()
        start_ns = int(start_s * 1e9)
        for message in iter_mcap(self.path, problems=None):
            topic = norm_topic(message.topic)
            if topic not in used:
                continue
            if message.log_time_ns < start_ns and topic not in self._state_topics:
                continue
            where = f"{self.path} byte {message.offset} ({message.topic})"
            if message.message_encoding != "cdr" or message.schema_encoding != "ros2msg":
                limited(
                    topic,
                    f"{where}: encoding {message.message_encoding}/{message.schema_encoding} is not ROS 2 CDR; skipped",
                )
                continue
            try:
                msg = self._decode_fn(message.schema_name, message.schema_encoding, message.schema_data)(
                    message.data
                )
                observations = self.decoder.decode(
                    topic, message.schema_name, msg, log_time_s=message.log_time_ns * 1e-9
                )
            except Exception as exc:  # a bad message is skipped, playback goes on
                limited(topic, f"{where}: cannot decode {message.schema_name}: {exc}; skipped")
                continue
            if message.log_time_ns < start_ns:
                continue
            for obs in observations:
                yield Item(t_s=message.log_time_ns * 1e-9, observation=obs, where=where)


class BagSource(Source):
    """A ROS 1 ``.bag`` or a rosbag2 folder, read with rosbags' AnyReader."""

    def __init__(self, path: Path, config: ReplayConfig, report: Report) -> None:
        self.path = path
        reader = self._open()
        try:
            topics = [(c.topic, c.msgtype, c.msgcount) for c in reader.connections]
            start, end = reader.start_time, reader.end_time
        finally:
            reader.close()
        playable = [(t, k, n) for t, k, n in topics if k in KNOWN_TYPES]
        topic_map = config.topic_map(detect_topic_map(playable))
        kind = "ros1 bag" if path.suffix == ".bag" else "rosbag2"
        counts = {norm_topic(t): n for t, _, n in topics}
        self.info = SourceInfo(
            path=path,
            kind=kind,
            start_s=start * 1e-9,
            end_s=end * 1e-9,
            topics=topics,
            topic_map=topic_map,
            frames=counts.get(norm_topic(topic_map.depth or ""), 0),
        )
        self.decoder = RosDecoder(topic_map, default_intrinsics=config.camera)

    def _open(self) -> Any:
        try:
            from rosbags.highlevel import AnyReader
        except ImportError as exc:
            raise ReplayError("replaying bags needs the 'rosbags' package: pip install rosbags") from exc
        try:
            reader = AnyReader([self.path])
            reader.open()
        except Exception as exc:
            raise ReplayError(f"{self.path}: cannot open as a bag: {exc}") from exc
        return reader

    def items(self, start_s: float, report: Report) -> Iterator[Item]:
        assert self.info.topic_map is not None
        used = self.info.topic_map.used_topics()
        state = {norm_topic(t) for t in (*self.info.topic_map.tf, self.info.topic_map.camera_info or "")}
        limited = _Limited(report)
        self.decoder.reset()
        start_ns = int(start_s * 1e9)
        reader = self._open()
        try:
            conns = [c for c in reader.connections if norm_topic(c.topic) in used]
            index = 0
            try:
                for conn, t_ns, raw in reader.messages(connections=conns):
                    index += 1
                    topic = norm_topic(conn.topic)
                    if t_ns < start_ns and topic not in state:
                        continue
                    where = f"{self.path} message {index} ({conn.topic}, t={t_ns * 1e-9:.3f} s)"
                    try:
                        msg = reader.deserialize(raw, conn.msgtype)
                        observations = self.decoder.decode(topic, conn.msgtype, msg, log_time_s=t_ns * 1e-9)
                    except Exception as exc:
                        limited(topic, f"{where}: cannot decode {conn.msgtype}: {exc}; skipped")
                        continue
                    if t_ns < start_ns:
                        continue
                    for obs in observations:
                        yield Item(t_s=t_ns * 1e-9, observation=obs, where=where)
            except Exception as exc:  # a damaged bag: play what came before
                report(f"{self.path}: unreadable after message {index}: {exc}; stopped there")
        finally:
            reader.close()


def open_source(config: ReplayConfig, report: Report) -> Source:
    """The source for ``config.source`` (see the module docstring)."""
    from . import folders

    path = config.source
    if not path.exists():
        raise ReplayError(f"replay source not found: {path}")
    if path.is_file():
        suffix = path.suffix.lower()
        if suffix == ".mcap":
            return McapSource(path, config, report)
        if suffix == ".bag":
            return BagSource(path, config, report)
        if suffix == ".pcd":
            return folders.PcdSource(path.parent, config, report)
        raise ReplayError(f"{path}: unknown file type {suffix!r}; expected .mcap, .bag or a folder")
    if (path / "metadata.yaml").is_file():
        return BagSource(path, config, report)
    mcaps = sorted(path.glob("*.mcap"))
    if len(mcaps) == 1:
        return McapSource(mcaps[0], config, report)
    return folders.open_folder(path, config, report)
