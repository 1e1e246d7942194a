"""The live room label: scene classification of RGB-D frames as a console feature.

The feature's worker thread classifies the newest frame (latest-wins, at most ``rate_hz``
frames per second so it leaves CPU to the point cloud), smooths the calibrated probabilities
over the last ``smoothing_frames`` frames and keeps a timeline of labels. ``GET /api/status``
gets ``scene: {label, probabilities, ...}``; the 3D view gets a "Scene" panel with the label,
one bar per class and a colour strip of recent labels.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from robot_io.messages import Observation, RgbdFrame

from .features import Feature

if TYPE_CHECKING:
    import viser

    from perception.scene.model import SceneModel

log = logging.getLogger(__name__)

_PALETTE = np.array(
    [[66, 135, 245], [245, 166, 35], [80, 200, 120], [220, 80, 80], [160, 100, 220], [120, 120, 120]],
    np.uint8,
)


@dataclass(frozen=True)
class Segment:
    """A run of the same (smoothed) label: from ``start_s`` to ``end_s`` (frame stamps)."""

    label: str
    start_s: float
    end_s: float


class SceneFeature(Feature):
    """Room label of the robot's camera frames (see the module docstring)."""

    name = "scene"
    kinds = (RgbdFrame,)

    def __init__(
        self,
        model: SceneModel | None = None,
        *,
        model_path: Path | None = None,
        smoothing_frames: int = 5,
        rate_hz: float = 2.0,
        timeline_frames: int = 200,
    ) -> None:
        from perception.scene.model import SceneModel
        from perception.scene.shipped import default_model_path

        if smoothing_frames < 1 or rate_hz <= 0 or timeline_frames < 1:
            raise ValueError("need smoothing_frames >= 1, rate_hz > 0 and timeline_frames >= 1")
        self.model = model if model is not None else SceneModel.load(model_path or default_model_path())
        self._period_s = 1.0 / rate_hz
        self._lock = threading.Lock()
        self._recent: deque[npt.NDArray[np.float64]] = deque(maxlen=smoothing_frames)
        self._strip: deque[int] = deque(maxlen=timeline_frames)
        self._segments: deque[Segment] = deque(maxlen=50)
        self._last_run = -float("inf")
        self._label: str | None = None
        self._raw: str | None = None
        self._smoothed: npt.NDArray[np.float64] | None = None
        self.frames = 0
        self.last_ms: float | None = None

    def process(self, observation: Observation) -> None:
        if not isinstance(observation, RgbdFrame):
            return
        now = time.monotonic()
        if now - self._last_run < self._period_s:
            return  # rate limit: the newest frame will come again
        self._last_run = now
        start = time.perf_counter()
        frame = self._fit_size(observation)
        pred = self.model.predict(frame)
        p = np.array([pred.probabilities[c] for c in self.model.classes])
        ms = (time.perf_counter() - start) * 1000.0
        with self._lock:
            self._recent.append(p)
            smoothed = np.mean(self._recent, axis=0)
            label_i = int(np.argmax(smoothed))
            label = self.model.classes[label_i]
            stamp = observation.stamp_s
            if self._segments and self._segments[-1].label == label:
                last = self._segments[-1]
                self._segments[-1] = Segment(label, last.start_s, stamp)
            else:
                self._segments.append(Segment(label, stamp, stamp))
            self._strip.append(label_i)
            self._label, self._raw, self._smoothed = label, pred.label, smoothed
            self.frames += 1
            self.last_ms = ms

    def _fit_size(self, frame: RgbdFrame) -> Any:
        """Frames of another size than the model was trained on are resized to it."""
        from perception.scene.dataset import resize_frame

        size = self.model.info.get("image_size")
        if not size or (frame.intrinsics.width, frame.intrinsics.height) == tuple(size):
            return frame
        return resize_frame(frame, (int(size[0]), int(size[1])))

    def status(self) -> dict[str, Any]:
        with self._lock:
            probs = (
                None
                if self._smoothed is None
                else {c: round(float(v), 4) for c, v in zip(self.model.classes, self._smoothed, strict=True)}
            )
            return {
                "label": self._label, "probabilities": probs, "frame_label": self._raw, "frames": self.frames,
                "ms": None if self.last_ms is None else round(self.last_ms, 1), "model": self.model.name,
            }  # fmt: skip

    def timeline(self) -> list[Segment]:
        """The recent runs of labels, oldest first."""
        with self._lock:
            return list(self._segments)

    def strip_image(self, *, height: int = 12) -> npt.NDArray[np.uint8]:
        """(height, timeline_frames, 3) colours of the recent labels, newest on the right."""
        with self._lock:
            ids = np.array(self._strip, np.int64)
            width = self._strip.maxlen or 1
        img = np.full((height, width, 3), 235, np.uint8)
        if ids.size:
            img[:, width - ids.size :] = _PALETTE[ids % len(_PALETTE)][None, :, :]
        return img

    def panel(self, server: viser.ViserServer) -> ScenePanel:
        return ScenePanel(server.gui, self)


class ScenePanel:
    """Room label, smoothed probability bars and the label timeline in the viser GUI."""

    def __init__(self, gui: viser.GuiApi, feature: SceneFeature) -> None:
        self._feature = feature
        classes = feature.model.classes
        with gui.add_folder("Scene", order=2.5):
            self._label = gui.add_markdown("**Room:** –")
            self._bars = {}
            for i, c in enumerate(classes):
                colour = tuple(int(v) for v in _PALETTE[i % len(_PALETTE)])
                gui.add_markdown(c)
                self._bars[c] = gui.add_progress_bar(0.0, color=colour)  # type: ignore[arg-type]
            self._strip = gui.add_image(feature.strip_image(), label="timeline", format="png")
            legend = " ".join(
                f"<span style='color:rgb{tuple(int(v) for v in _PALETTE[i % len(_PALETTE)])}'>■</span> {c}"
                for i, c in enumerate(classes)
            )
            gui.add_html(f"<small>{legend}</small>")
            self._segments = gui.add_markdown("")
        self._seen = -1

    def refresh(self) -> None:
        f = self._feature
        if f.frames == self._seen:
            return
        self._seen = f.frames
        s = f.status()
        self._label.content = f"**Room:** {s['label'] or '–'}  \n<small>{s['ms'] or '–'} ms/frame</small>"
        for c, bar in self._bars.items():
            bar.value = 100.0 * float((s["probabilities"] or {}).get(c, 0.0))  # type: ignore[misc]
        self._strip.image = f.strip_image()
        segs = f.timeline()[-4:]
        self._segments.content = " → ".join(f"{g.label} ({g.end_s - g.start_s:.0f} s)" for g in segs)


def scene_features(options: Any) -> list[Feature]:
    """The scene feature with the shipped model, or nothing (with a warning) if it is missing
    or unreadable: the console runs without a room label rather than not at all."""
    from perception.scene.model import ModelFileError

    try:
        return [SceneFeature()]
    except ModelFileError as exc:
        log.warning("scene classification off: %s", exc)
        return []
