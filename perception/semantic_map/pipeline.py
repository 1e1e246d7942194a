"""Frames in, map updates out: one segmentation method feeding a :class:`SemanticMap`."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from perception.objects.cloud import FrameSkipped
from perception.objects.detectors import GroundTruthBoxes
from perception.objects.segmentation import Segmenter
from perception.objects.types import ObjectHypothesis
from robot_io.messages import RgbdFrame

from .lifelong import MapConfig, SemanticMap
from .types import MapUpdate

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FrameResult:
    hypotheses: tuple[ObjectHypothesis, ...]
    update: MapUpdate
    segment_ms: float
    total_ms: float


#: The map under relabelling (a detector's proposals named by a classifier): it finds objects
#: down to about 15 px, so a miss counts from 3% of the image height, and a miss is stronger
#: evidence than a plain detector's (odds x 0.4). Chosen on the selection tour with other
#: objects moved than the eval's (benchmarks/results/semantic_map/miss_selection.md).
RELABEL_MAP_CONFIG = MapConfig(miss_on_odds=True, miss_factor=0.4, min_miss_size_fraction=0.03)


def map_config_for(segmenter: Segmenter) -> MapConfig:
    """The map's tuning for a segmentation method: a learned 2D detector (the detector method
    without the simulator's oracle) misses much of what it sees, so a miss is weak evidence
    and lowers the odds (``miss_on_odds``), not the probability, and only for objects at least
    a tenth of the image tall; with relabelling (its boxes named by a classifier) misses count
    from smaller sizes and weigh more (RELABEL_MAP_CONFIG); the other methods keep the
    default."""
    detector = getattr(segmenter, "detector", None)
    if detector is not None and getattr(detector, "name", "") != GroundTruthBoxes.name:
        if getattr(segmenter, "namer", None) is not None:
            return RELABEL_MAP_CONFIG
        return MapConfig(miss_on_odds=True)
    return MapConfig()


class MapPipeline:
    """Runs ``segmenter`` on each frame and folds the result into ``semantic_map``. Frames
    without usable depth are skipped with a logged reason; the map is left untouched."""

    def __init__(self, segmenter: Segmenter, semantic_map: SemanticMap) -> None:
        self.segmenter = segmenter
        self.map = semantic_map
        self.frames = 0
        self.skipped = 0
        self.last_skip_reason: str | None = None
        self.segment_ms: list[float] = []

    def process(self, frame: RgbdFrame) -> FrameResult:
        t0 = time.perf_counter()
        depth = frame.depth_m
        finite = np.isfinite(depth) & (depth > 0)
        reason = None
        if not finite.any():
            reason = "frame has no depth (all zero or NaN)"
        if reason is None:
            try:
                hyps = self.segmenter.segment(frame)
            except FrameSkipped as exc:
                reason = str(exc)
        if reason is not None:
            self.skipped += 1
            self.last_skip_reason = reason
            if self.skipped <= 3 or self.skipped % 100 == 0:
                log.warning("semantic map: skipped a frame: %s", reason)
            ms = (time.perf_counter() - t0) * 1000
            return FrameResult((), MapUpdate(skipped=reason), ms, ms)
        t1 = time.perf_counter()
        update = self.map.update(frame, hyps)
        self.frames += 1
        seg_ms = (t1 - t0) * 1000
        self.segment_ms.append(seg_ms)
        return FrameResult(tuple(hyps), update, seg_ms, (time.perf_counter() - t0) * 1000)
