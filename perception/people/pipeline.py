"""One object for the console: detections from laser, depth and colour, fused per time step,
tracked, and (optionally) faces recognised and attached to the tracks they belong to.

    pipeline = PeoplePipeline.default()              # laser model + depth + HOG
    tracks = pipeline.step(stamp_s, scan=scan, frame=frame)   # either may be None

Tracks are in the world frame; each carries id, position, velocity, trail, confidence and,
once a face was recognised near it, ``identity`` (name or "unknown", with confidence).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from robot_io.messages import LaserScan, RgbdFrame

from .colour import box_to_person
from .fusion import fuse_detections
from .static_map import StaticMap, StaticMapConfig
from .tracking import PeopleTracker, TrackerConfig
from .types import Identity, PeopleInputError, PersonDetection, Track


class FrameDetector(Protocol):
    def detect(self, frame: RgbdFrame) -> list[PersonDetection]: ...


class ScanDetector(Protocol):
    def detect(self, scan: LaserScan) -> list[PersonDetection]: ...


class FaceRecogniser(Protocol):
    """Anything like :class:`perception.people.faces.FacePipeline`."""

    def recognise(self, rgb: np.ndarray, *, stamp_s: float = 0.0) -> Sequence[object]: ...


@dataclass(frozen=True, kw_only=True)
class PipelineConfig:
    fusion_radius_m: float = 0.5
    face_every_n_frames: int = 5
    """Faces are slow (~0.2 s per face on one core): run them on every n-th frame only."""
    face_to_track_max_m: float = 0.6
    static_before_track_m: float = 0.5
    static_margin_s: float = 1.0
    """A detection whose cells were static this long before its nearest track settled there
    is clutter the track was dragged onto (see ``PeoplePipeline._static_before_track``)."""
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    static_map: StaticMapConfig | None = field(default_factory=StaticMapConfig)
    """Refuse new tracks on laser returns that stay put (door frames, furniture legs); None: off.
    Needs scans in a fixed frame (``world_from_laser`` from localisation or a still robot)."""

    def __post_init__(self) -> None:
        if self.face_every_n_frames < 1 or self.fusion_radius_m <= 0 or self.face_to_track_max_m <= 0:
            raise PeopleInputError("face_every_n_frames >= 1 and positive radii are required")


class PeoplePipeline:
    """Detect -> fuse -> track -> identify. Not thread-safe: call from one worker."""

    def __init__(
        self,
        *,
        scan_detectors: Sequence[ScanDetector] = (),
        frame_detectors: Sequence[FrameDetector] = (),
        faces: FaceRecogniser | None = None,
        config: PipelineConfig | None = None,
    ) -> None:
        self.config = config or PipelineConfig()
        self.scan_detectors = list(scan_detectors)
        self.frame_detectors = list(frame_detectors)
        self.faces = faces
        self.tracker = PeopleTracker(self.config.tracker)
        self.static_map = None if self.config.static_map is None else StaticMap(self.config.static_map)
        self._frames = 0
        self.last_detections: list[PersonDetection] = []

    @classmethod
    def default(
        cls, *, faces: FaceRecogniser | None = None, config: PipelineConfig | None = None
    ) -> PeoplePipeline:
        """Shipped leg model, depth shape detector and OpenCV HOG."""
        from .colour import ColourPeopleDetector
        from .depth import DepthPeopleDetector
        from .laser_legs import LegDetector

        return cls(
            scan_detectors=[LegDetector.load()],
            frame_detectors=[DepthPeopleDetector(), ColourPeopleDetector()],
            faces=faces,
            config=config,
        )

    def step(
        self, stamp_s: float, *, scan: LaserScan | None = None, frame: RgbdFrame | None = None
    ) -> list[Track]:
        """Run the detectors on what arrived for this time step, fuse, track, identify."""
        dets: list[PersonDetection] = []
        if scan is not None:
            for sd in self.scan_detectors:
                dets.extend(sd.detect(scan))
        if frame is not None:
            for fd in self.frame_detectors:
                dets.extend(fd.detect(frame))
        fused = fuse_detections(dets, radius_m=self.config.fusion_radius_m, stamp_s=stamp_s)
        can_birth = None
        if self.static_map is not None:
            if scan is not None:
                self.static_map.add_scan(scan)
                self.static_map.mark_clutter(self.tracker.positions())
            xy = np.array([[d.x_m, d.y_m] for d in fused]).reshape(-1, 2)
            # Only laser-only detections can be clutter: a camera detector's shape test vouches.
            laser_only = [set(d.sources) - {"laser", "fused"} == set() for d in fused]
            clutter = self.static_map.is_clutter(xy, stamp_s) | self._static_before_track(xy, stamp_s)
            keep = [not (c and lo) for c, lo in zip(clutter, laser_only, strict=True)]
            fused = [d for d, k in zip(fused, keep, strict=True) if k]
            static = self.static_map.is_static(xy[np.asarray(keep, bool)], stamp_s)
            can_birth = [
                not st or not lo
                for st, lo in zip(
                    static, [lo for lo, k in zip(laser_only, keep, strict=True) if k], strict=True
                )
            ]
        self.last_detections = fused
        tracks = self.tracker.update(fused, stamp_s, can_birth=can_birth)
        if frame is not None and self.faces is not None:
            self._frames += 1
            if (self._frames - 1) % self.config.face_every_n_frames == 0:
                self._identify(frame, tracks)
                tracks = self.tracker.tracks
        return tracks

    def _static_before_track(self, xy: np.ndarray, stamp_s: float) -> np.ndarray:
        """True for detections on cells that were static before the nearest track (within
        ``static_before_track_m``) settled there: a track dragged onto a door frame or a table
        leg, not a person standing still (their cells turn static after they stopped)."""
        assert self.static_map is not None
        out = np.zeros(len(xy), bool)
        txy, settled = self.tracker.settled()
        if not len(xy) or not len(txy):
            return out
        d = np.hypot(*(xy[:, None, :] - txy[None, :, :]).transpose(2, 0, 1))
        near = d.argmin(axis=1)
        close = d[np.arange(len(xy)), near] <= self.config.static_before_track_m
        since = self.static_map.static_since(xy, stamp_s)
        return out | (close & (since < settled[near] - self.config.static_margin_s))

    def _identify(self, frame: RgbdFrame, tracks: list[Track]) -> None:
        assert self.faces is not None
        if not tracks:
            return
        xy = np.array([[t.x_m, t.y_m] for t in tracks])
        for face in self.faces.recognise(frame.rgb, stamp_s=frame.stamp_s):
            box = getattr(face, "box", None)
            identity = getattr(face, "identity", None)
            if box is None or not isinstance(identity, Identity):
                continue
            where = box_to_person(frame, box, centre_fraction=0.6)
            if where is None:
                continue
            d = np.hypot(xy[:, 0] - where.x_m, xy[:, 1] - where.y_m)
            i = int(np.argmin(d))
            if d[i] > self.config.face_to_track_max_m or not math.isfinite(float(d[i])):
                continue
            old = tracks[i].identity
            # A known name sticks until another known name replaces it; "unknown" only fills gaps.
            if identity.known or old is None or not old.known:
                self.tracker.set_identity(tracks[i].track_id, identity)
