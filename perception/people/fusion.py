"""Fuse people detections from several sensors into one set per time step (world frame).

Greedy: the most confident detection seeds a person; every other detection within
``radius_m`` on the floor plane joins it. A fused person's position is the confidence-weighted
mean; its confidence combines sources by noisy-OR over the best detection of each source
(two detectors agreeing are more convincing than one detector seeing the same thing twice).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .types import DetectionSource, PeopleInputError, PersonDetection


def fuse_detections(
    detections: Sequence[PersonDetection], *, radius_m: float = 0.5, stamp_s: float | None = None
) -> list[PersonDetection]:
    """Merge detections (from any sources, one time step) closer than ``radius_m``."""
    if radius_m <= 0:
        raise PeopleInputError(f"radius_m must be positive, got {radius_m}")
    dets = list(detections)
    if not dets:
        return []
    frames = {d.frame_id for d in dets}
    if len(frames) > 1:
        raise PeopleInputError(f"cannot fuse detections in different frames: {sorted(frames)}")
    xy = np.array([[d.x_m, d.y_m] for d in dets])
    conf = np.array([d.confidence for d in dets])
    order = np.argsort(-conf, kind="stable")
    used = np.zeros(len(dets), dtype=bool)
    out: list[PersonDetection] = []
    for seed in order:
        if used[seed]:
            continue
        near = (~used) & (np.hypot(*(xy - xy[seed]).T) <= radius_m)
        used |= near
        members = [dets[i] for i in np.flatnonzero(near)]
        w = np.maximum(conf[near], 1e-3)
        best: dict[DetectionSource, float] = {}
        for m in members:
            for s in m.sources:
                best[s] = max(best.get(s, 0.0), m.confidence)
        fused_conf = 1.0 - float(np.prod([1.0 - c for c in best.values()]))
        heights = [m.height_m for m in members if m.height_m is not None]
        out.append(
            PersonDetection(
                stamp_s=stamp_s if stamp_s is not None else max(m.stamp_s for m in members),
                x_m=float(xy[near, 0] @ w / w.sum()),
                y_m=float(xy[near, 1] @ w / w.sum()),
                z_m=float(np.array([m.z_m for m in members]) @ w / w.sum()),
                confidence=min(max(fused_conf, 0.0), 1.0),
                sources=tuple(sorted(best)),
                frame_id=members[0].frame_id,
                height_m=max(heights) if heights else None,
            )
        )
    return out
