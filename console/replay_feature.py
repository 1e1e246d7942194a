"""Console features for issue 8: replay controls, the network link, recording perception.

- :class:`ReplayFeature` (backend ``replay``): ``POST /api/replay`` with
  ``{"action": "play" | "pause" | "step" | "seek" | "rate" | "loop", "t_s": .., "rate": .., "loop": ..}``
  (token required), the timeline in ``GET /api/status`` under ``replay``, and a viser panel with
  play/pause/step buttons, a rate dropdown and a timeline slider.
- :class:`LinkFeature` (backend ``zenoh``): link state and the control lease in the status
  under ``link``; ``POST /api/link {"action": "acquire" | "release"}``.
- :class:`PerceptionRecorder` (``--record``): writes the other features' status (people,
  map objects, scene label, ...) into the recording as JSON channels at ``rate_hz``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal

from fastapi import APIRouter, Depends, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from robot_io.messages import Observation, RgbdFrame

from .features import Feature

if TYPE_CHECKING:
    import viser

    from robot_io.recording.perception import PerceptionSnapshot

    from .runtime import ConsoleRuntime

RATES = ("0.25", "0.5", "1", "2", "4")


class ReplayRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    action: Literal["play", "pause", "step", "seek", "rate", "loop"]
    t_s: float | None = Field(
        default=None, ge=0.0, allow_inf_nan=False, description="seek target, s from start"
    )
    rate: float | None = Field(default=None, ge=0.25, le=4.0, allow_inf_nan=False)
    loop: bool | None = None


def _backend(runtime: ConsoleRuntime) -> Any:
    backend = runtime.backend
    return getattr(backend, "inner", backend)


class ReplayFeature(Feature):
    """Controls of a :class:`robot_io.replay.ReplayBackend` (see the module docstring)."""

    name = "replay"

    def __init__(self, runtime: ConsoleRuntime) -> None:
        self.runtime = runtime
        self.player = _backend(runtime)

    def status(self) -> dict[str, Any]:
        timeline: dict[str, Any] = self.player.timeline()
        return timeline

    def apply(self, body: ReplayRequest) -> dict[str, Any]:
        p = self.player
        if body.action == "play":
            p.play()
        elif body.action == "pause":
            p.pause()
        elif body.action == "step":
            p.step()
        elif body.action == "seek":
            if body.t_s is None:
                raise HTTPException(status_code=422, detail="seek needs t_s (seconds from the start)")
            p.seek(body.t_s)
        elif body.action == "rate":
            if body.rate is None:
                raise HTTPException(status_code=422, detail="rate needs rate (0.25 to 4)")
            p.set_rate(body.rate)
        elif body.action == "loop":
            p.set_loop(bool(body.loop))
        self.runtime.events.add("replay", f"{body.action}")
        return self.status()

    def router(self, require_token: Callable[..., None]) -> APIRouter:
        router = APIRouter()

        @router.post("/api/replay", dependencies=[Depends(require_token)])
        def control(body: ReplayRequest) -> dict[str, Any]:
            return self.apply(body)

        return router

    def controls(self, gui: viser.GuiApi) -> ReplayPanel:
        """Per-tab playback controls (shown once the tab has the token)."""
        return ReplayPanel(gui, self)


class ReplayPanel:
    """Play / pause / step, rate and a timeline slider in the 3D view."""

    def __init__(self, gui: viser.GuiApi, feature: ReplayFeature) -> None:
        self._feature = feature
        timeline = feature.status()
        duration = max(float(timeline["duration_s"]), 0.01)
        with gui.add_folder("Replay", order=5):
            self.text = gui.add_markdown("")
            self.play = gui.add_button("Play")
            self.pause = gui.add_button("Pause")
            self.step = gui.add_button("Step")
            self.rate = gui.add_dropdown("Rate", options=RATES, initial_value="1")
            self.loop = gui.add_checkbox("Loop", initial_value=bool(timeline["loop"]))
            self.slider = gui.add_slider(
                "Time (s)", min=0.0, max=duration, step=duration / 500, initial_value=0.0
            )
        player = feature.player
        self.play.on_click(lambda _e: player.play())
        self.pause.on_click(lambda _e: player.pause())
        self.step.on_click(lambda _e: player.step())
        self.rate.on_update(lambda _e: player.set_rate(float(self.rate.value)))
        self.loop.on_update(lambda _e: player.set_loop(bool(self.loop.value)))
        self._setting = False
        self.slider.on_update(self._seek)

    def _seek(self, _event: object) -> None:
        if not self._setting:
            self._feature.player.seek(float(self.slider.value))

    def refresh(self) -> None:
        t = self._feature.status()
        state = "finished" if t["finished"] else ("playing" if t["playing"] else "paused")
        self.text.content = (
            f"**{state}** {t['position_s']:.1f} / {t['duration_s']:.1f} s at {t['rate']}x  \n`{t['kind']}`"
        )
        self._setting = True
        try:
            self.slider.value = min(float(t["position_s"]), self.slider.max)  # type: ignore[misc]
        finally:
            self._setting = False


class LinkRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    action: Literal["acquire", "release"]


class LinkFeature(Feature):
    """The Zenoh link's state and the control lease (see the module docstring)."""

    name = "link"

    def __init__(self, runtime: ConsoleRuntime) -> None:
        self.runtime = runtime
        self.link = _backend(runtime)
        self._was_up: bool | None = None

    def status(self) -> dict[str, Any]:
        state: dict[str, Any] = self.link.link_status()
        up = bool(state.get("link_up"))
        if self._was_up is not None and up != self._was_up:
            self.runtime.events.add("link", "robot link up" if up else "robot link DOWN")
        self._was_up = up
        return state

    def router(self, require_token: Callable[..., None]) -> APIRouter:
        router = APIRouter()

        @router.post("/api/link", dependencies=[Depends(require_token)])
        def control(body: LinkRequest) -> dict[str, Any]:
            if body.action == "acquire":
                self.link.acquire_control()
            else:
                self.link.release_control()
            return self.status()

        return router


class PerceptionRecorder(Feature):
    """Samples the other features' status into the recording (JSON channels)."""

    name = "recording"
    kinds = (RgbdFrame,)

    def __init__(self, runtime: ConsoleRuntime, *, rate_hz: float = 2.0) -> None:
        self.runtime = runtime
        self.period_s = 1.0 / rate_hz
        self._last = -math.inf  # the first observation is sampled, however early after boot
        self.written = 0

    def process(self, observation: Observation) -> None:
        now = time.monotonic()
        if now - self._last < self.period_s:
            return
        self._last = now
        record = getattr(self.runtime.backend, "record_perception", None)
        if record is None:
            return
        statuses: dict[str, dict[str, Any] | None] = {}
        for feature in self.runtime.features:
            if feature is self or feature.name in ("replay", "link"):
                continue
            status = statuses[feature.name] = feature.status()
            if status:
                record(feature.name, status)
                self.written += 1
        record_snapshot = getattr(self.runtime.backend, "record_snapshot", None)
        if record_snapshot is not None:
            snapshot = perception_snapshot(self.runtime.features, statuses.get("scene"), time.time())
            record_snapshot(snapshot)
            self.written += 1

    def status(self) -> dict[str, Any]:
        backend = self.runtime.backend
        return {
            "recorded": getattr(backend, "recorded", 0),
            "dropped": getattr(backend, "dropped", 0),
            "perception_messages": self.written,
        }


def perception_snapshot(
    features: Sequence[Feature], scene_status: dict[str, Any] | None, stamp_s: float
) -> PerceptionSnapshot:
    """What the scene (its ``status()``, already taken), map and people features know now, in
    recordable form."""
    from robot_io.recording.perception import MapObjectRecord, PerceptionSnapshot, PersonRecord

    by_name = {f.name: f for f in features}
    scene = scene_status or {}
    objects = people = None
    semantic_map = getattr(by_name.get("semantic_map"), "map", None)
    if semantic_map is not None:
        objects = tuple(
            MapObjectRecord(o.id, o.semantic_class, round(float(o.probability), 4),
                            _rounded(o.position_m), _rounded(o.extent_m))
            for o in semantic_map.objects()
        )  # fmt: skip
    tracks = getattr(by_name.get("people"), "tracks", None)
    if tracks is not None:
        people = tuple(
            PersonRecord(
                t.track_id,
                t.identity.name if t.identity is not None and t.identity.known else "unknown",
                (round(float(t.x_m), 3), round(float(t.y_m), 3)),
                (round(float(t.vx_mps), 3), round(float(t.vy_mps), 3)),
                round(float(t.confidence), 3),
            )
            for t in tracks
        )
    return PerceptionSnapshot(
        stamp_s=stamp_s,
        scene_label=scene.get("label"),
        scene_probabilities=scene.get("probabilities"),
        scene_model=str(scene.get("model") or ""),
        objects=objects,
        people=people,
    )


def _rounded(v: Sequence[float]) -> tuple[float, float, float]:
    return (round(float(v[0]), 4), round(float(v[1]), 4), round(float(v[2]), 4))


def issue8_features(runtime: ConsoleRuntime, options: Any) -> list[Feature]:
    """The features this run needs (for ``build_features``)."""
    features: list[Feature] = []
    if getattr(options, "backend", None) == "replay":
        features.append(ReplayFeature(runtime))
    if getattr(options, "backend", None) == "zenoh":
        features.append(LinkFeature(runtime))
    if getattr(options, "record", None) is not None:
        features.append(PerceptionRecorder(runtime))
    return features
