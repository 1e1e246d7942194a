"""`hri run`: wire the backend, the safety gate, the API server and the 3D view together."""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from robot_io.backend import BackendError, create_backend

from .auth import InsecureBindError, default_data_dir, load_token
from .features import build_features
from .runtime import ConsoleRuntime

log = logging.getLogger(__name__)


VISITOR_CAMERA_PITCH_DEG = -8.0
"""Simulator camera pitch (degrees down) when people walk in it: tilted 8 deg up, as a
PeopleBot-style pan-tilt camera at 1 m looks at visitors, so that faces (at 1.6 m) are in view
from 1 m away; the default 15 deg down never shows a face closer than the depth range (4.5 m)."""
VISITOR_IMAGE_SIZE = (640, 480)
"""Simulator image size when people walk in it: faces are 45-65 px at 1.5-2.3 m (at 320x240
they are under the Haar cascade's 24 px minimum beyond 1.8 m)."""


@dataclass(frozen=True, kw_only=True)
class ConsoleOptions:
    backend: str = "sim"
    host: str = "127.0.0.1"
    port: int = 8080
    viser_port: int | None = None
    headless: bool = False
    duration_s: float | None = None
    image_size: tuple[int, int] | None = None
    """None: 320x240, or :data:`VISITOR_IMAGE_SIZE` with ``people``."""
    camera_pitch_deg: float | None = None
    """Simulator camera pitch, degrees down; None: the simulator's 15, or
    :data:`VISITOR_CAMERA_PITCH_DEG` with ``people`` (the Welcoming-visitors use case)."""
    camera_rate_hz: float = 15.0
    people: int = 0
    seed: int = 0
    data_dir: Path | None = None
    map_method: Literal["detector", "rgs", "cpc", "sliding"] | None = None
    knowledge: Literal["auto", "truth", "map"] = "auto"
    """What the robot knows of the objects: the simulator's truth or its semantic map ("auto":
    the map where ``map_method`` builds one); see :mod:`console.world_model`."""
    max_points: int = 350_000  # points per cloud sent to the 3D view; more are decimated
    # recording, replay and the network link (issue 8)
    record: Path | None = None
    rerun: Path | None = None
    source: Path | None = None
    replay_config: Path | None = None
    loop: bool = False
    rate: float = 1.0
    connect: str | None = None
    namespace: str = "robot1"
    # speech understanding (issue 3): the push-to-talk recogniser and the frame parser's model
    asr_engine: str = "pocketsphinx"
    vosk_model: Path | None = None
    nlu_model: Path | None = None
    nlu_corpus: tuple[Path, ...] = ()  # what POST /api/nlu/retrain trains on, with the labels

    def __post_init__(self) -> None:
        if not 0 < self.port < 65536:
            raise ValueError(f"port must be in 1..65535, got {self.port}")
        if self.max_points < 1000:
            raise ValueError(f"max_points must be at least 1000, got {self.max_points}")
        if self.map_method not in (None, "detector", "rgs", "cpc", "sliding"):
            raise ValueError(f"--map must be detector, rgs, cpc or sliding, got {self.map_method!r}")
        if self.knowledge not in ("auto", "truth", "map"):
            raise ValueError(f"--knowledge must be auto, truth or map, got {self.knowledge!r}")
        if self.knowledge == "map" and self.map_method is None and not os.environ.get("HRI_MAP"):
            raise ValueError(
                "--knowledge map needs a semantic map: add --map detector (or rgs, cpc, sliding)"
            )
        if self.duration_s is not None and self.duration_s <= 0:
            raise ValueError(f"duration_s must be positive, got {self.duration_s}")
        self._check_speech()

    def _check_speech(self) -> None:
        """The speech options, checked before anything starts: a typo must not surface only when
        the operator first holds Talk. Loading the engine itself waits for that first use."""
        from dialogue.asr.base import AsrUnavailable
        from dialogue.asr.registry import ENGINES
        from dialogue.asr.vosk_engine import check_model_dir

        if self.asr_engine not in ENGINES:
            raise ValueError(f"--asr-engine must be one of {', '.join(ENGINES)}, got {self.asr_engine!r}")
        if self.asr_engine == "vosk" and self.vosk_model is None:
            raise ValueError(
                "--asr-engine vosk needs --vosk-model DIR (an unpacked Vosk model such as "
                "vosk-model-small-en-us-0.15; see docs/speech.md)"
            )
        if self.vosk_model is not None:
            try:
                check_model_dir(self.vosk_model)
            except AsrUnavailable as exc:
                raise ValueError(f"--vosk-model: {exc}") from None
        missing = [str(c) for c in self.nlu_corpus if not c.exists()]
        if missing:
            raise ValueError(f"--nlu-corpus: no such HuRIC directory or JSONL file: {', '.join(missing)}")
        if self.nlu_model is not None and not (self.nlu_model / "model.json").is_file():
            raise ValueError(
                f"--nlu-model {self.nlu_model}: not a frame-parser model directory (no model.json; "
                "'hri nlu train --out DIR' writes one)"
            )

    def backend_options(self) -> dict[str, Any]:
        if self.backend == "sim":
            visitors = self.people > 0
            opts: dict[str, Any] = {
                "image_size": self.image_size or (VISITOR_IMAGE_SIZE if visitors else (320, 240)),
                "camera_rate_hz": self.camera_rate_hz,
                "people": self.people,
                "seed": self.seed,
            }
            pitch = self.camera_pitch_deg
            if pitch is None and visitors:
                pitch = VISITOR_CAMERA_PITCH_DEG
            if pitch is not None:
                opts["camera_pitch_deg"] = pitch
            return opts
        if self.backend == "replay":
            return {"source": self.source, "config": self.replay_config, "loop": self.loop, "rate": self.rate}
        if self.backend == "zenoh":
            return {"connect": self.connect or "tcp/127.0.0.1:7447", "namespace": self.namespace}
        return {}


class ApiServer:
    """uvicorn on a background thread, so the main thread stays free for signals."""

    def __init__(self, app: Any, *, host: str, port: int) -> None:
        import uvicorn

        config = uvicorn.Config(
            app, host=host, port=port, log_level="warning", lifespan="off", ws="websockets-sansio"
        )
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, name="api", daemon=True)

    def start(self, timeout_s: float = 10.0) -> None:
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the HTTP server did not start (see the log above)")
            time.sleep(0.02)

    def stop(self) -> None:
        self._server.should_exit = True
        self._thread.join(timeout=5.0)


def _check_port_free(host: str, port: int) -> None:
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            raise RuntimeError(f"cannot listen on {host}:{port}: {exc.strerror} (use --port)") from None


def _prepare_models() -> None:
    """Convert the features' models before the robot can move (see ensure_efficientnet_lite0):
    a conversion on a feature thread holds the GIL long enough to delay the teleop watchdog.
    A missing model is not fatal here; the feature that needs it reports it."""
    from perception.objects.efficientnet import ModelError, ensure_efficientnet_lite0

    try:
        ensure_efficientnet_lite0()
    except (ModelError, ImportError, OSError) as exc:
        log.warning("EfficientNet-Lite0 not prepared: %s", exc)


def run_console(options: ConsoleOptions) -> int:
    """Run until Ctrl-C / SIGTERM or ``duration_s``; returns the process exit code."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    data_dir = options.data_dir or default_data_dir()
    viser_port = options.viser_port or options.port + 1
    try:
        token = load_token(data_dir, host=options.host)
        _check_port_free(options.host, options.port)
        if not options.headless:
            _check_port_free(options.host, viser_port)
        backend = create_backend(options.backend, **options.backend_options())
        if options.record is not None or options.rerun is not None:
            from robot_io.recording import recording_backend

            backend = recording_backend(backend, mcap_path=options.record, rerun_path=options.rerun)
        runtime = ConsoleRuntime(backend, backend_name=options.backend)
        for feature in build_features(runtime, options):
            runtime.add_feature(feature)
    except (InsecureBindError, BackendError, RuntimeError, ValueError) as exc:
        print(f"hri run: {exc}", file=sys.stderr)
        return 2

    from .api import create_api

    viewer = None
    api = ApiServer(
        create_api(runtime, token=token, viser_port=None if options.headless else viser_port),
        host=options.host,
        port=options.port,
    )
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    _prepare_models()
    started = time.monotonic()
    try:
        runtime.start()
        if not options.headless:
            from .viewer import ViewerApp

            viewer = ViewerApp(
                runtime, token=token, host=options.host, port=viser_port, max_points=options.max_points
            )
            viewer.start()
        api.start()
        started = time.monotonic()
        shown_host = "127.0.0.1" if options.host in ("0.0.0.0", "::") else options.host
        print(f"HRI console on backend '{options.backend}'", flush=True)
        print(f"  operator page: http://{shown_host}:{options.port}/?token={token}", flush=True)
        if viewer is not None:
            print(f"  3D view:       http://{shown_host}:{viser_port}/", flush=True)
        print(f"  API docs:      http://{shown_host}:{options.port}/docs", flush=True)
        print(f"  access token:  {token}", flush=True)
        stop.wait(options.duration_s)
    except (BackendError, RuntimeError) as exc:
        print(f"hri run: {exc}", file=sys.stderr)
        return 1
    finally:
        elapsed = time.monotonic() - started
        if viewer is not None:
            viewer.stop()
        api.stop()
        runtime.stop()
    if options.duration_s is not None:
        print(json.dumps(runtime.summary(elapsed)), flush=True)
    return 0
