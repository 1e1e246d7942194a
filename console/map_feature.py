"""The semantic map as a console feature: recognition + lifelong map off the UI thread.

The worker thread runs one segmentation method on the newest RGB-D frame (latest-wins, at
most ``rate_hz``), folds the hypotheses into the :class:`~perception.semantic_map.SemanticMap`
persisted in ``<data dir>/semantic_map.sqlite`` (restored at start). It serves
``GET /api/map/objects`` (class, position, extent, probability, last_seen_s, ...),
``GET /api/map/where?cls=mug`` (passive search) and ``GET /api/map/objects/{id}/history``;
``POST /api/map/clear`` (token) forgets everything. In the 3D view each object is a box at
``/world/map/objects/<id>`` whose opacity is its probability, with a label; clicking it shows
class, probability and history in the "Semantic map" panel, which also lists each class's
best location. Map objects are entities for grounding spoken commands ("where is the mug?").

The operator corrects an object's class: click it, then **Relabel** in the 3D view's "Map
labels" controls (a tab that has the token), or ``POST /api/map/objects/{id}/class {"class"}``
(token). The map keeps the detector's class too (``detected_as``), so the detector's next
sightings raise the corrected object rather than validating a new one at the same spot.

Opt-in (it costs more than 30 ms per frame with real models): ``HRI_MAP=detector|rgs|cpc|
sliding`` (or a ``map_method`` field of the console options); ``HRI_MAP_DETECTOR=yolo|
ground-truth`` picks the detector method's boxes (ground truth: sim oracle).
"""

from __future__ import annotations

import logging
import os
import re
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, Field

from robot_io.messages import Observation, RgbdFrame

from .features import Feature

if TYPE_CHECKING:
    import viser
    from fastapi import APIRouter

    from dialogue.grounding import Entity
    from perception.semantic_map import MapPipeline

log = logging.getLogger(__name__)

#: an object class as an operator types it: a few words ("mug", "coffee can", "t-shirt")
_CLASS = re.compile(r"^[a-z0-9][a-z0-9 \-]{0,39}$")

MAP_ENV = "HRI_MAP"
DETECTOR_ENV = "HRI_MAP_DETECTOR"
BOXES_ENV = "HRI_MAP_BOXES"  # detector method: "verify" (--verify-boxes) or "relabel" (--relabel-boxes)
DB_NAME = "semantic_map.sqlite"


class ClassBody(BaseModel):
    """``POST /api/map/objects/{id}/class``: the operator's class for the object."""

    semantic_class: str = Field(alias="class", max_length=200)


class MapFeature(Feature):
    """Semantic mapping of the robot's RGB-D frames (see the module docstring)."""

    name = "semantic_map"
    kinds = (RgbdFrame,)

    def __init__(self, pipeline: MapPipeline, *, rate_hz: float = 3.0, method: str = "") -> None:
        if rate_hz <= 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.pipeline = pipeline
        self.map = pipeline.map
        self.method = method or getattr(pipeline.segmenter, "name", "?")
        self._period_s = 1.0 / rate_hz
        self._last_run = -float("inf")
        self._lock = threading.Lock()
        self.frames = 0
        self.last_ms: float | None = None
        self.last_hypotheses = 0
        self.version = 0  # bumped whenever the map changed
        self.now_s = 0.0
        self.selected_id: int | None = None  # the object last clicked in the 3D view

    def process(self, observation: Observation) -> None:
        if not isinstance(observation, RgbdFrame):
            return
        now = time.monotonic()
        if now - self._last_run < self._period_s:
            return
        self._last_run = now
        r = self.pipeline.process(observation)
        u = r.update
        with self._lock:
            self.frames += 1
            self.last_ms = r.total_ms
            self.last_hypotheses = len(r.hypotheses)
            self.now_s = observation.stamp_s
            if u.created or u.seen or u.missed or u.forgotten:
                self.version += 1

    def objects_json(self) -> list[dict[str, Any]]:
        return [o.as_json(self.now_s) for o in self.map.objects()]

    def best_locations(self) -> dict[str, dict[str, Any]]:
        """Per class its most probable location."""
        out = {}
        for cls in self.map.classes():
            best = self.map.where_is(cls)[0]
            out[cls] = {"id": best.id, "position": [round(v, 2) for v in best.position_m],
                        "probability": round(best.probability, 3)}  # fmt: skip
        return out

    def status(self) -> dict[str, Any]:
        with self._lock:
            return {
                "method": self.method,
                "objects": len(self.map.objects()),
                "pending": self.map.pending,
                "frames": self.frames,
                "skipped": self.pipeline.skipped,
                "skip_reason": self.pipeline.last_skip_reason,
                "ms": None if self.last_ms is None else round(self.last_ms, 1),
                "hypotheses": self.last_hypotheses,
            }

    def entities(self) -> Sequence[Entity]:
        from dialogue.grounding import Entity

        return [
            Entity(f"map:{o.id}", o.semantic_class, (o.semantic_class,), o.position_m)
            for o in self.map.objects(min_probability=0.3)
        ]

    def router(self, require_token: Callable[..., None]) -> APIRouter:
        from fastapi import APIRouter, Depends, HTTPException

        router = APIRouter()

        @router.get("/api/map/objects")
        def objects() -> dict[str, Any]:
            return {"method": self.method, "objects": self.objects_json()}

        @router.get("/api/map/where")
        def where(cls: str) -> dict[str, Any]:
            from perception.semantic_map import where_is

            return {"class": cls, "locations": [loc.__dict__ for loc in where_is(self.map, cls)]}

        @router.get("/api/map/objects/{object_id}/history")
        def history(object_id: int) -> dict[str, Any]:
            events = self.map.history(object_id)
            if not events and self.map.get(object_id) is None:
                raise HTTPException(404, f"no map object {object_id}")
            return {"id": object_id, "history": [e.__dict__ for e in events]}

        @router.post("/api/map/objects/{object_id}/class", dependencies=[Depends(require_token)])
        def relabel(object_id: int, body: ClassBody) -> dict[str, Any]:
            """The operator's class for a map object; the detector's is kept as detected_as."""
            try:
                return self.relabel(object_id, body.semantic_class)
            except KeyError:
                raise HTTPException(404, f"no map object {object_id}") from None
            except ValueError as exc:
                raise HTTPException(422, str(exc)) from None

        @router.post("/api/map/clear", dependencies=[Depends(require_token)])
        def clear() -> dict[str, Any]:
            self.map.clear()
            with self._lock:
                self.version += 1
            return self.status()

        return router

    def relabel(self, object_id: int, semantic_class: str) -> dict[str, Any]:
        """Give map object `object_id` the operator's class; its JSON. KeyError if there is no
        such object, ValueError for a class that is not a few words."""
        cls = " ".join(semantic_class.split()).lower()
        if not _CLASS.match(cls):
            raise ValueError(
                f"a class is 1-40 letters, digits, spaces or - (for example 'mug'), got {semantic_class[:60]!r}"
            )
        with self._lock:
            now = self.now_s
        obj = self.map.relabel(object_id, cls, now)
        if obj is None:
            raise KeyError(object_id)
        with self._lock:
            self.version += 1
        log.info("semantic map: object %d labelled %r by the operator", object_id, cls)
        return obj.as_json(now)

    def panel(self, server: viser.ViserServer) -> MapPanel:
        return MapPanel(server, self)

    def controls(self, gui: viser.GuiApi) -> MapLabelControls:
        return MapLabelControls(gui, self)

    def close(self) -> None:
        if self.map.store is not None:
            self.map.store.close()


_COLOURS = [(230, 80, 60), (60, 140, 230), (90, 190, 90), (240, 180, 40), (170, 90, 210), (40, 190, 190),
            (220, 110, 170), (140, 140, 60), (120, 120, 120)]  # fmt: skip


class MapPanel:
    """Map objects in the 3D scene (opacity = probability, clickable) and the class list."""

    def __init__(self, server: viser.ViserServer, feature: MapFeature) -> None:
        self._scene = server.scene
        self._feature = feature
        self._nodes: dict[int, tuple[Any, Any, float]] = {}
        self._seen = -1
        gui = server.gui
        with gui.add_folder("Semantic map", order=3.0):
            self.summary = gui.add_markdown("**Map:** –")
            self.classes = gui.add_markdown("")
            self.selected = gui.add_markdown("<small>click an object in the 3D view</small>")

    def _colour(self, cls: str) -> tuple[int, int, int]:
        return _COLOURS[sum(map(ord, cls)) % len(_COLOURS)]

    def show(self, object_id: int) -> None:
        self._feature.selected_id = object_id
        o = self._feature.map.get(object_id)
        if o is None:
            self.selected.content = f"object {object_id} is gone"
            return
        hist = self._feature.map.history(object_id)[-6:]
        lines = [f"{e.event} p={e.probability:.2f} @ {e.stamp_s:.1f} s" for e in hist]
        x, y, z = o.position_m
        detected = f" (detected as {o.detected_as})" if o.detected_as else ""
        self.selected.content = (
            f"**{o.semantic_class}**{detected} #{o.id}: p = {o.probability:.2f}, at ({x:.2f}, {y:.2f}, {z:.2f}), "
            f"seen {o.n_seen}x  \n<small>" + "<br>".join(lines) + "</small>"
        )

    def _add(self, o: Any) -> None:
        name = f"/world/map/objects/{o.id}"
        ext = tuple(max(float(v), 0.03) for v in o.extent_m[:3])
        box = self._scene.add_box(name, color=self._colour(o.semantic_class), dimensions=ext,  # type: ignore[arg-type]
                                  position=o.position_m, opacity=float(max(min(o.probability, 1.0), 0.05)))  # fmt: skip
        label = self._scene.add_label(f"{name}/label", f"{o.semantic_class} {o.probability:.2f}",
                                      position=(0.0, 0.0, ext[2] / 2 + 0.08))  # fmt: skip
        oid = o.id
        box.on_click(lambda _event: self.show(oid))
        self._nodes[o.id] = (box, label, o.probability)

    def refresh(self) -> None:
        f = self._feature
        if f.version == self._seen:
            return
        self._seen = f.version
        objs = {o.id: o for o in f.map.objects()}
        for oid in list(self._nodes):
            if oid not in objs:
                box, label, _ = self._nodes.pop(oid)
                label.remove()
                box.remove()
        for oid, o in objs.items():
            node = self._nodes.get(oid)
            if node is None or abs(node[2] - o.probability) > 0.02 or tuple(node[0].position) != o.position_m:
                if node is not None:
                    node[1].remove()
                    node[0].remove()
                self._add(o)
        s = f.status()
        self.summary.content = (
            f"**Map** ({s['method']}): {s['objects']} objects, {s['pending']} pending, {s['ms'] or '–'} ms"
        )
        best = f.best_locations()
        self.classes.content = (
            "  \n".join(
                f"{c}: ({b['position'][0]:.2f}, {b['position'][1]:.2f}) p={b['probability']:.2f}"
                for c, b in best.items()
            )
            or "<small>no objects yet</small>"
        )


class MapLabelControls:
    """Per unlocked tab: correct the class of the map object last clicked in the 3D view."""

    def __init__(self, gui: viser.GuiApi, feature: MapFeature) -> None:
        self._feature = feature
        with gui.add_folder("Map labels", order=3.5):
            self.cls = gui.add_text("Class", initial_value="")
            self.button = gui.add_button("Relabel the selected object")
            self.state = gui.add_markdown("<small>click an object, type its class, Relabel</small>")
        self.button.on_click(lambda _event: self.apply())

    def apply(self) -> None:
        oid = self._feature.selected_id
        if oid is None:
            self.state.content = "click an object in the 3D view first"
            return
        try:
            obj = self._feature.relabel(oid, self.cls.value)
        except KeyError:
            self.state.content = f"object {oid} is gone"
        except ValueError as exc:
            self.state.content = str(exc)
        else:
            was = f" (detected as {obj['detected_as']})" if "detected_as" in obj else ""
            self.state.content = f"#{oid} is a **{obj['class']}**{was}"

    def refresh(self) -> None:
        pass


def map_features(runtime: Any, options: Any) -> list[Feature]:
    """The map feature when enabled (``HRI_MAP`` or ``options.map_method``); models that are
    missing disable it with a warning instead of stopping the console."""
    method = getattr(options, "map_method", None) or os.environ.get(MAP_ENV, "")
    if not method or method == "off":
        return []
    from perception.objects.efficientnet import ModelError
    from perception.objects.factory import RecognitionOptions, build_segmenter
    from perception.semantic_map import MapPipeline, MapStore, MapStoreError, SemanticMap, map_config_for

    from .auth import default_data_dir

    detector = os.environ.get(DETECTOR_ENV, "yolo")
    boxes = os.environ.get(BOXES_ENV, "")
    data_dir = Path(getattr(options, "data_dir", None) or default_data_dir())
    try:
        if boxes not in ("", "verify", "relabel"):
            raise ValueError(f"{BOXES_ENV}={boxes!r}: choose verify or relabel (or leave it unset)")
        if boxes and method != "detector":
            log.warning("%s=%s applies to the detector method only; ignored for %s", BOXES_ENV, boxes, method)
            boxes = ""
        opts = RecognitionOptions(
            detector=detector,  # type: ignore[arg-type]
            verify_boxes=boxes == "verify",
            relabel_boxes=boxes == "relabel",
        )
        seg = build_segmenter(method, opts)  # type: ignore[arg-type]
        store = MapStore(data_dir / DB_NAME)
    except (ModelError, MapStoreError, ValueError) as exc:
        log.warning("semantic map off: %s", exc)
        return []
    return [MapFeature(MapPipeline(seg, SemanticMap(map_config_for(seg), store=store)), method=method)]
