"""Console features: one perception capability wired into the console end to end.

A feature bundles, all optional:
- a ``Worker`` that consumes observations off the UI thread (latest-wins: it always gets the
  newest observation of the kinds it asked for, never a backlog) and keeps its own results;
- ``status()``: a JSON-able dict merged into ``GET /api/status`` under the feature's name;
- ``router(require_token)``: extra FastAPI routes (commands must depend on ``require_token``);
- ``panel(server)``: viser GUI/scene displays with a ``refresh()`` the display loop calls;
- ``controls(gui)``: per-browser-tab GUI that commands the robot, built once the tab has
  entered the access token (as every command endpoint of the API needs it).

``build_features`` is the one explicit list of features; add yours there.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from dialogue.grounding import Entity
from robot_io.messages import Observation

if TYPE_CHECKING:
    import viser
    from fastapi import APIRouter

    from .runtime import ConsoleRuntime

log = logging.getLogger(__name__)


class Panel(Protocol):
    def refresh(self) -> None:
        """Called by the display loop (~2-30 Hz); must be quick and never raise for long."""


class Feature:
    """Base class; override what the feature needs."""

    name: str = "feature"
    #: observation types the worker wants; empty = no worker thread
    kinds: tuple[type, ...] = ()

    def process(self, observation: Observation) -> None:
        """Handle one observation (on the feature's own thread)."""

    def status(self) -> dict[str, Any] | None:
        return None

    def entities(self) -> Sequence[Entity]:
        """Things this feature knows about, for grounding commands ("the mug", "Annie")."""
        return ()

    def router(self, require_token: Callable[..., None]) -> APIRouter | None:
        return None

    def panel(self, server: viser.ViserServer) -> Panel | None:
        """Displays for everyone who sees the 3D view (nothing here may move the robot)."""
        return None

    def client_message(
        self, kind: str, message: dict[str, Any], session: dict[str, Any]
    ) -> dict[str, Any] | None:
        """Handle a message of type ``kind`` from an authenticated /api/events client
        (``session`` is that connection's scratch space); None = not mine. Runs off the
        event loop, may block briefly."""
        return None

    def controls(self, gui: viser.GuiApi) -> Panel | None:
        """Per-tab controls that command the robot; shown only after the tab entered the token."""
        return None

    def close(self) -> None:
        """Release resources at shutdown."""


class WorkerThread:
    """Runs one feature's ``process`` on its own thread from a latest-wins queue."""

    def __init__(self, feature: Feature, runtime: ConsoleRuntime) -> None:
        self.feature = feature
        self._runtime = runtime
        self._queue = runtime.backend.subscribe(kinds=feature.kinds, maxsize=1)
        self._running = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=f"feature-{feature.name}", daemon=True)
        self.processed = 0
        self.errors = 0
        self.last_ms: float | None = None

    def start(self) -> None:
        self._running.set()
        self._thread.start()

    def stop(self) -> None:
        self._running.clear()
        self._runtime.backend.unsubscribe(self._queue)
        self._thread.join(timeout=2.0)

    def _loop(self) -> None:
        while self._running.is_set():
            observation = self._queue.get(timeout_s=0.1)
            if observation is None:
                continue
            start = time.perf_counter()
            try:
                self.feature.process(observation)
                self.processed += 1
            except Exception as exc:  # a failing feature must not take the console down
                self.errors += 1
                if self.errors <= 3 or self.errors % 100 == 0:
                    log.warning(
                        "feature %s failed on %s: %s", self.feature.name, type(observation).__name__, exc
                    )
                    self._runtime.events.add("error", f"{self.feature.name}: {exc}")
            self.last_ms = (time.perf_counter() - start) * 1000.0


def build_features(runtime: ConsoleRuntime, options: Any) -> list[Feature]:
    """The console's features for this run (``options`` is the ConsoleOptions)."""
    from .auth import default_data_dir
    from .command_feature import CommandFeature
    from .replay_feature import issue8_features

    data_dir = Path(getattr(options, "data_dir", None) or default_data_dir())
    command = CommandFeature(
        runtime,
        asr_engine=getattr(options, "asr_engine", "pocketsphinx"),
        vosk_model=getattr(options, "vosk_model", None),
        nlu_model=getattr(options, "nlu_model", None),
        data_dir=data_dir,
        nlu_corpus=tuple(getattr(options, "nlu_corpus", ())),
        knowledge=getattr(options, "knowledge", "auto"),
    )
    features: list[Feature] = [command]
    from .scenarios import ScenarioFeature

    features.append(ScenarioFeature(runtime, command))  # the use case Granny Annie, scored
    features += issue8_features(runtime, options)  # replay controls, link, perception recording
    from .scene_feature import scene_features

    features += scene_features(options)  # the live room label (issue 4)
    from .map_feature import map_features

    mapping = map_features(runtime, options)  # semantic map, opt-in via HRI_MAP (issue 5)
    features += mapping
    if not mapping and getattr(options, "knowledge", "auto") == "map":
        log.warning("--knowledge map, but no semantic map is built (see above): the robot knows no objects")
    from .people_feature import people_features

    features += people_features(runtime, options)  # people tracks, faces, enrolment (issue 7)
    from .room_labels import RoomLabelFeature

    # the operator labels the camera's frames with the room they show, for `hri scene train`
    features.append(RoomLabelFeature(data_dir))
    from .registration_feature import RegistrationFeature

    features.append(RegistrationFeature())  # POST /api/register, models in the 3D view (issue 6)
    return features
