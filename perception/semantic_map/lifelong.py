"""The lifelong semantic map: short-term validation and long-term per-class candidates.

- :class:`ShortTermValidator`: a hypothesis becomes a map object only after it is seen
  ``confirm_count`` times within ``confirm_window_s`` seconds, each within ``gate_m`` of the
  running position; single spurious detections never reach the map.
- :class:`SemanticMap`: per class a set of candidate locations with a probability. A
  detection matching a candidate (same class, within ``merge_m``) raises it
  (``p += hit_gain * (1 - p)``) and pulls its position; a candidate whose spot the camera
  sees (inside the image, in range, and the depth image reaches it: not occluded) without
  detecting it is lowered (``p *= miss_factor``, or its odds with ``miss_on_odds``), at most
  once per ``miss_interval_s`` (frames a moment apart from one pose are not independent
  evidence) and only when its box projects to at least ``min_miss_size_fraction`` of the
  image height (a detector cannot be blamed for missing what is a few pixels across). Below
  ``forget_below`` it is forgotten.
  So a moved object fades at its old spot and is validated anew at the new one.

Every update is written to the optional :class:`MapStore` in one transaction, and the map is
restored from it at start. Thread-safe.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
from dataclasses import dataclass, field

import numpy as np

from perception.geometry import project_points, transform_points
from perception.objects.types import ObjectHypothesis
from robot_io.messages import RgbdFrame

from .store import MapStore
from .types import HistoryEvent, MapObject, MapUpdate

log = logging.getLogger(__name__)

#: the 8 corners of a unit box centred at the origin, as sign patterns (8, 3)
_BOX_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float64)


@dataclass(frozen=True, kw_only=True)
class MapConfig:
    """Tuning of the map; units in the names."""

    confirm_count: int = 3
    confirm_window_s: float = 5.0
    gate_m: float = 0.15
    merge_m: float = 0.25
    initial_probability: float = 0.6
    hit_gain: float = 0.35
    miss_factor: float = 0.6
    forget_below: float = 0.05
    position_alpha: float = 0.3  # weight of a new detection in the candidate's position
    visible_range_m: tuple[float, float] = (0.5, 3.0)
    visible_margin_px: int = 6
    min_in_view_fraction: float = 0.6  # of the object's projected box, for negative evidence
    occlusion_margin_m: float = 0.12
    miss_interval_s: float = 0.5  # an object is lowered at most once per interval
    min_miss_size_fraction: float = 0.1  # projected box's larger side / image height, for a miss
    max_probability: float = 0.99
    """Hits raise p towards this, never to 1: at p = 1 (odds infinite) no miss could lower it
    again, and an object that moved would stay at its old spot forever. (A p above it, from a
    map stored before the cap, is lowered to it when the map is restored.)"""
    miss_on_odds: bool = False
    """Lower the odds p / (1 - p) by ``miss_factor`` instead of p: for a detector that often
    misses what it sees (a miss is weak evidence), so one miss does not undo many hits."""

    def __post_init__(self) -> None:
        if self.confirm_count < 1 or self.confirm_window_s <= 0:
            raise ValueError("confirm_count must be >= 1 and confirm_window_s > 0")
        if not (self.gate_m > 0 and self.merge_m > 0):
            raise ValueError("gate_m and merge_m must be positive")
        for name in ("initial_probability", "hit_gain", "miss_factor", "forget_below", "position_alpha",
                     "min_in_view_fraction", "min_miss_size_fraction"):  # fmt: skip
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not self.miss_interval_s >= 0:
            raise ValueError(f"miss_interval_s must be >= 0, got {self.miss_interval_s}")
        if not (self.initial_probability <= self.max_probability < 1.0):
            raise ValueError(
                f"max_probability must be in [initial_probability, 1), got {self.max_probability}"
            )
        lo, hi = self.visible_range_m
        if not 0 <= lo < hi:
            raise ValueError(
                f"visible_range_m must be (near, far) with near < far, got {self.visible_range_m}"
            )


@dataclass(eq=False)
class _Pending:
    semantic_class: str
    position: np.ndarray
    extent: np.ndarray
    stamps: list[float] = field(default_factory=list)
    probabilities: list[float] = field(default_factory=list)


class ShortTermValidator:
    """N sightings within T seconds inside a position gate -> confirmed."""

    def __init__(self, config: MapConfig) -> None:
        self.config = config
        self._pending: list[_Pending] = []

    def __len__(self) -> int:
        return len(self._pending)

    def add(self, h: ObjectHypothesis, stamp_s: float) -> _Pending | None:
        """Record a sighting; returns the track when it just got confirmed (and drops it)."""
        cfg = self.config
        self.expire(stamp_s)
        pos = np.asarray(h.centroid_m, np.float64)
        best, best_d = None, cfg.gate_m
        for p in self._pending:
            d = float(np.linalg.norm(p.position - pos))
            if p.semantic_class == h.semantic_class and d <= best_d:
                best, best_d = p, d
        if best is None:
            best = _Pending(h.semantic_class, pos, np.asarray(h.extent_m, np.float64))
            self._pending.append(best)
        else:
            n = len(best.stamps)
            best.position = (best.position * n + pos) / (n + 1)
            best.extent = np.maximum(best.extent, np.asarray(h.extent_m))
        best.stamps.append(stamp_s)
        best.probabilities.append(h.probability)
        if len(best.stamps) >= cfg.confirm_count:
            self._pending.remove(best)
            return best
        return None

    def expire(self, now_s: float) -> None:
        w = self.config.confirm_window_s
        for p in self._pending:
            keep = [i for i, t in enumerate(p.stamps) if now_s - t <= w]
            p.stamps = [p.stamps[i] for i in keep]
            p.probabilities = [p.probabilities[i] for i in keep]
        self._pending = [p for p in self._pending if p.stamps]


def _finite(h: ObjectHypothesis) -> bool:
    return all(math.isfinite(v) for v in (*h.centroid_m, *h.extent_m, h.probability))


class SemanticMap:
    """Lifelong object map (see the module docstring)."""

    def __init__(self, config: MapConfig | None = None, *, store: MapStore | None = None) -> None:
        self.config = config or MapConfig()
        self.store = store
        self._lock = threading.RLock()
        self._objects: dict[int, MapObject] = {}
        self._validator = ShortTermValidator(self.config)
        self._next_id = 1
        self._history: dict[int, list[HistoryEvent]] = {}
        self._last_miss_s: dict[int, float] = {}
        self.last_frame_s: float | None = None
        """The stamp of the newest frame folded in ("now" for the objects' ``last_seen_s``)."""
        if store is not None:
            cap = self.config.max_probability
            for o in store.load():
                # a map stored before the cap may hold p = 1, which no miss could lower
                self._objects[o.id] = o if o.probability <= cap else dataclasses.replace(o, probability=cap)
            self._next_id = store.max_id() + 1
            log.info("semantic map: restored %d objects from %s", len(self._objects), store.path)

    # --- queries -------------------------------------------------------------------------

    def objects(self, *, min_probability: float = 0.0) -> list[MapObject]:
        with self._lock:
            return sorted(
                (o for o in self._objects.values() if o.probability >= min_probability), key=lambda o: o.id
            )

    def get(self, object_id: int) -> MapObject | None:
        with self._lock:
            return self._objects.get(object_id)

    def history(self, object_id: int) -> list[HistoryEvent]:
        if self.store is not None:
            return self.store.history(object_id)
        with self._lock:
            return list(self._history.get(object_id, []))

    def where_is(self, semantic_class: str) -> list[MapObject]:
        """Passive search: the class's candidate locations, most probable first."""
        with self._lock:
            c = [o for o in self._objects.values() if o.semantic_class == semantic_class]
        return sorted(c, key=lambda o: (-o.probability, -o.last_seen_s))

    def classes(self) -> list[str]:
        with self._lock:
            return sorted({o.semantic_class for o in self._objects.values()})

    @property
    def pending(self) -> int:
        return len(self._validator)

    # --- updates -------------------------------------------------------------------------

    def update(self, frame: RgbdFrame, hypotheses: list[ObjectHypothesis]) -> MapUpdate:
        """Fold one frame's hypotheses (world frame) into the map, with negative evidence
        from the frame's depth image; persisted before returning."""
        cfg = self.config
        now = frame.stamp_s
        self.last_frame_s = now if self.last_frame_s is None else max(self.last_frame_s, now)
        bad = [h for h in hypotheses if not _finite(h)]
        if bad:
            log.warning("semantic map: dropped %d hypotheses with non-finite fields", len(bad))
        hyps = [h for h in hypotheses if _finite(h)]
        with self._lock:
            objs = dict(self._objects)
            events: list[HistoryEvent] = []
            created, seen = [], set()
            for h in sorted(hyps, key=lambda h: -h.probability):
                pos = np.asarray(h.centroid_m)
                # an object the operator relabelled is still found by what the detector calls it
                cands = [o for o in objs.values() if h.semantic_class in (o.semantic_class, o.detected_as)]
                best = min(
                    cands, key=lambda o: float(np.linalg.norm(np.asarray(o.position_m) - pos)), default=None
                )
                if (
                    best is not None
                    and float(np.linalg.norm(np.asarray(best.position_m) - pos)) <= cfg.merge_m
                ):
                    if best.id in seen:
                        continue  # one raise per object per frame
                    a = cfg.position_alpha
                    new_pos = tuple(float(v) for v in (1 - a) * np.asarray(best.position_m) + a * pos)
                    new_ext = tuple(
                        float(v) for v in (1 - a) * np.asarray(best.extent_m) + a * np.asarray(h.extent_m)
                    )
                    p = best.probability + cfg.hit_gain * h.probability * (
                        cfg.max_probability - best.probability
                    )
                    objs[best.id] = dataclasses.replace(best, position_m=new_pos, extent_m=new_ext, probability=p,  # type: ignore[arg-type]
                                                        last_seen_s=now, n_seen=best.n_seen + 1)  # fmt: skip
                    seen.add(best.id)
                    events.append(HistoryEvent(best.id, now, "seen", p, new_pos))  # type: ignore[arg-type]
                    continue
                track = self._validator.add(h, now)
                if track is not None:
                    oid = self._next_id
                    self._next_id += 1
                    p0 = cfg.initial_probability
                    pos3 = tuple(float(v) for v in track.position)
                    objs[oid] = MapObject(oid, track.semantic_class, pos3, tuple(float(v) for v in track.extent), p0,  # type: ignore[arg-type]
                                          float(track.stamps[0]), now, len(track.stamps))  # fmt: skip
                    created.append(oid)
                    seen.add(oid)
                    events.append(HistoryEvent(oid, now, "created", p0, pos3))  # type: ignore[arg-type]
            self._validator.expire(now)
            missed, forgotten = [], []
            # Only objects whose last miss is old enough can miss again: test just those.
            due = [
                o
                for o in objs.values()
                if o.id not in seen and now - self._last_miss_s.get(o.id, -math.inf) >= cfg.miss_interval_s
            ]
            for oid in self.visible_ids(frame, due):
                o = objs[oid]
                p = o.probability * cfg.miss_factor
                if cfg.miss_on_odds:  # 0.99 -> 0.98 rather than 0.59 with miss_factor 0.6
                    p = p / (p + 1.0 - o.probability)  # p <= max_probability < 1: finite odds
                if p < cfg.forget_below:
                    del objs[oid]
                    forgotten.append(oid)
                    events.append(HistoryEvent(oid, now, "forgotten", p, o.position_m))
                else:
                    objs[oid] = dataclasses.replace(o, probability=p)
                    missed.append(oid)
                    events.append(HistoryEvent(oid, now, "missed", p, o.position_m))
            changed = [objs[i] for i in (*created, *seen, *missed) if i in objs]
            if self.store is not None and (changed or forgotten):
                self.store.write(changed, events, forgotten)  # raises before the map changes
            self._last_miss_s.update((oid, now) for oid in (*missed, *forgotten))
            self._objects = objs
            if self.store is None:
                for e in events:
                    self._history.setdefault(e.object_id, []).append(e)
            return MapUpdate(tuple(created), tuple(sorted(seen - set(created))), tuple(missed), tuple(forgotten),
                             pending=len(self._validator))  # fmt: skip

    def visible_ids(self, frame: RgbdFrame, objects: list[MapObject]) -> list[int]:
        """Ids of ``objects`` whose spot this frame observes: the centroid projects inside
        the image (with a margin), lies within ``visible_range_m``, and the depth image
        around it is valid and not in front of it by more than ``occlusion_margin_m``; and at
        least ``min_in_view_fraction`` of the rectangle that the object's box (position +-
        extent / 2) projects to lies inside the image: a detector cannot be blamed for
        missing an object that the image edge cuts in half."""
        if not objects:
            return []
        cfg = self.config
        k = frame.intrinsics
        camera_from_world = np.linalg.inv(frame.world_from_camera)
        pts = np.array([o.position_m for o in objects], np.float64)
        cam = transform_points(camera_from_world, pts)
        uv, inside = project_points(cam, k)
        depth = np.nan_to_num(frame.depth_m, nan=0.0)
        out = []
        m = cfg.visible_margin_px
        for o, (u, v), z, ok in zip(objects, uv, cam[:, 2], inside, strict=True):
            if not ok or not cfg.visible_range_m[0] <= z <= cfg.visible_range_m[1]:
                continue
            ui, vi = round(u), round(v)
            if not (m <= ui < k.width - m and m <= vi < k.height - m):
                continue
            in_view, size_px = self._box_in_view(o, camera_from_world, frame)
            if in_view < cfg.min_in_view_fraction or size_px < cfg.min_miss_size_fraction * k.height:
                continue
            patch = depth[vi - 2 : vi + 3, ui - 2 : ui + 3]
            valid = patch[patch > 0]
            if valid.size < 5:
                continue  # no return there: cannot tell
            if float(np.median(valid)) >= z - cfg.occlusion_margin_m - 0.5 * max(o.extent_m[:2], default=0.0):
                out.append(o.id)
        return out

    def _box_in_view(
        self, o: MapObject, camera_from_world: np.ndarray, frame: RgbdFrame
    ) -> tuple[float, float]:
        """The fraction of the object's projected box rectangle inside the image, and the
        rectangle's larger side in pixels."""
        k = frame.intrinsics
        half = 0.5 * np.asarray(o.extent_m, np.float64)
        cam = transform_points(camera_from_world, np.asarray(o.position_m, np.float64) + _BOX_CORNERS * half)
        if not np.all(cam[:, 2] > 1e-3):
            return 0.0, 0.0
        uv, _ = project_points(cam, k)
        (u0, v0), (u1, v1) = uv.min(axis=0), uv.max(axis=0)
        inside_w = np.clip(min(u1, k.width) - max(u0, 0.0), 0.0, None)
        inside_h = np.clip(min(v1, k.height) - max(v0, 0.0), 0.0, None)
        return float(inside_w * inside_h / (max(u1 - u0, 1e-6) * max(v1 - v0, 1e-6))), float(
            max(u1 - u0, v1 - v0)
        )

    def relabel(self, object_id: int, semantic_class: str, stamp_s: float) -> MapObject | None:
        """The operator's class for a map object (None if there is no such object). The
        detector's class is kept as ``detected_as``, so that its detections go on raising this
        object instead of validating a new one of that class at the same spot; persisted."""
        cls = semantic_class.strip().lower()
        if not cls:
            raise ValueError("the class must not be empty")
        with self._lock:
            o = self._objects.get(object_id)
            if o is None:
                return None
            detected = o.detected_as if o.detected_as is not None else o.semantic_class
            new = dataclasses.replace(
                o, semantic_class=cls, detected_as=None if detected == cls else detected
            )
            event = HistoryEvent(o.id, stamp_s, "labelled", new.probability, new.position_m)
            if self.store is not None:
                self.store.write([new], [event], [])
            else:
                self._history.setdefault(o.id, []).append(event)
            self._objects[o.id] = new
            return new

    def clear(self) -> None:
        """Forget everything (not persisted objects' history)."""
        with self._lock:
            gone = list(self._objects)
            if self.store is not None and gone:
                self.store.write([], [], gone)
            self._objects.clear()
            self._validator = ShortTermValidator(self.config)
