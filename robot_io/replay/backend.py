"""The replay backend: plays a recording or an RGB-D folder as if it were a robot.

One player thread walks the source in time order and publishes each observation when the
playback clock reaches it. Controls (thread-safe, from the console): :meth:`play`,
:meth:`pause`, :meth:`step` (the next camera frame, or the next observation when there are
none), :meth:`seek` (seconds from the start), :meth:`set_rate` (0.25x to 4x), ``loop``.
:meth:`timeline` tells position, duration, rate and state.

Published stamps are re-stamped to ``time.time()`` so the console's latency figures mean the
same as live (``restamp=False`` keeps them); the original stamp of the newest observation of
each kind is in :attr:`original_stamps`. Commands are accepted and dropped: a replay cannot
move. Problems (damaged files, unknown types, out-of-order stamps) go to :attr:`problems`
and the log with the file and the position; playback goes on.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections import deque
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..backend import RobotBackend
from ..messages import Command, Odometry, RgbdFrame, Stop, VelocityCommand
from .config import MAX_RATE, MIN_RATE, ReplayConfig, ReplayError, load_config_file
from .sources import Item, Source, open_source

log = logging.getLogger(__name__)


class ReplayBackend(RobotBackend):
    """See the module docstring. ``source`` is a file or folder; ``config`` a TOML/JSON file."""

    name = "replay"

    def __init__(
        self,
        source: str | Path | None = None,
        *,
        config: str | Path | ReplayConfig | None = None,
        loop: bool | None = None,
        rate: float | None = None,
        restamp: bool | None = None,
        start_paused: bool | None = None,
    ) -> None:
        super().__init__()
        if isinstance(config, ReplayConfig):
            cfg = config
        else:
            settings: dict[str, Any] = load_config_file(Path(config)) if config is not None else {}
            if source is None:
                raise ReplayError(
                    "the replay backend needs a source: --source PATH (a bag, MCAP file or RGB-D folder)"
                )
            settings["source"] = Path(source)
            for key, value in (
                ("loop", loop),
                ("rate", rate),
                ("restamp", restamp),
                ("start_paused", start_paused),
            ):
                if value is not None:
                    settings[key] = value
            cfg = ReplayConfig(**settings)
        self.config = cfg
        self.problems: deque[str] = deque(maxlen=200)
        self._lock = threading.Condition()
        self.source: Source = open_source(cfg, self._report)
        info = self.source.info
        print(info.describe(), flush=True)
        self.start_s, self.end_s = info.start_s, max(info.end_s, info.start_s)
        self.loop = cfg.loop
        self._rate = float(cfg.rate)
        self._playing = not cfg.start_paused
        self._position_s = self.start_s
        self._seek_to: float | None = None
        self._steps = 0
        self._finished = False
        self._anchor: tuple[float, float] = (time.monotonic(), self.start_s)  # (wall, source)
        self._thread: threading.Thread | None = None
        self._running = False
        self._latest_odometry: Odometry | None = None
        self.original_stamps: dict[str, float] = {}
        self.published = 0
        self.out_of_order = 0

    # --- RobotBackend ----------------------------------------------------------------------

    def connect(self) -> None:
        with self._lock:
            if self._running:
                return
            self._running = True
            self._anchor = (time.monotonic(), self._position_s)
        self._thread = threading.Thread(target=self._run, name="replay", daemon=True)
        self._thread.start()

    def disconnect(self) -> None:
        with self._lock:
            self._running = False
            self._lock.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None

    @property
    def is_connected(self) -> bool:
        return self._running

    def send(self, command: Command) -> Command:
        """A replay cannot move: motion commands are applied as "stand still"."""
        if isinstance(command, VelocityCommand) and not command.is_zero:
            return VelocityCommand(linear_mps=0.0, angular_radps=0.0)
        if isinstance(command, Stop | VelocityCommand):
            return command
        return Stop(reason="replay: commands are not executed")

    @property
    def latest_odometry(self) -> Odometry | None:
        return self._latest_odometry

    # --- controls ---------------------------------------------------------------------------

    def play(self) -> None:
        with self._lock:
            if self._finished:
                self._seek_to, self._finished = self.start_s, False
            self._playing = True
            self._anchor = (time.monotonic(), self._position_s)
            self._lock.notify_all()

    def pause(self) -> None:
        with self._lock:
            self._playing = False
            self._lock.notify_all()

    def step(self) -> None:
        """Publish up to the next camera frame (or the next observation) and stay paused."""
        with self._lock:
            self._playing = False
            if self._finished:
                return
            self._steps += 1
            self._lock.notify_all()

    def seek(self, t_s: float) -> None:
        """Go to ``t_s`` seconds from the start (clamped to the recording)."""
        with self._lock:
            target = min(max(self.start_s + float(t_s), self.start_s), self.end_s)
            self._seek_to, self._finished = target, False
            self._position_s = target
            self._anchor = (time.monotonic(), target)
            self._lock.notify_all()

    def set_rate(self, rate: float) -> None:
        if not MIN_RATE <= rate <= MAX_RATE:
            raise ReplayError(f"rate must be in [{MIN_RATE}, {MAX_RATE}], got {rate}")
        with self._lock:
            self._rate = float(rate)
            self._anchor = (time.monotonic(), self._position_s)
            self._lock.notify_all()

    def set_loop(self, loop: bool) -> None:
        with self._lock:
            self.loop = bool(loop)
            self._lock.notify_all()

    @property
    def rate(self) -> float:
        return self._rate

    def timeline(self) -> dict[str, Any]:
        """Position and state for the console (seconds from the start of the recording)."""
        with self._lock:
            info = self.source.info
            return {
                "source": str(info.path),
                "kind": info.kind,
                "position_s": round(self._position_s - self.start_s, 3),
                "duration_s": round(self.end_s - self.start_s, 3),
                "rate": self._rate,
                "playing": self._playing and not self._finished,
                "finished": self._finished,
                "loop": self.loop,
                "frames": info.frames,
                "published": self.published,
                "out_of_order": self.out_of_order,
                "problems": list(self.problems)[-5:],
            }

    # --- the player -------------------------------------------------------------------------

    def _report(self, text: str) -> None:
        log.warning("%s", text)
        self.problems.append(text)

    def _run(self) -> None:
        try:
            self._play_loop()
        except Exception as exc:  # the console must survive a source that breaks
            self._report(f"{self.config.source}: replay stopped: {type(exc).__name__}: {exc}")
            with self._lock:
                self._finished, self._playing = True, False

    def _play_loop(self) -> None:
        start = self.start_s
        while True:
            with self._lock:
                if not self._running:
                    return
                self._seek_to = None
            last_t: float | None = None
            items: Iterator[Item] = self.source.items(start, self._report)
            seeked = False
            for item in items:
                if not self._wait_for(item):
                    seeked = True
                    break
                if last_t is not None and item.t_s < last_t - 1e-3:
                    self.out_of_order += 1
                    if self.out_of_order <= 3:
                        self._report(
                            f"{item.where}: stamp {item.t_s:.3f} s is {last_t - item.t_s:.3f} s before the previous one "
                            "(out of order); published in file order"
                        )
                last_t = item.t_s if last_t is None else max(last_t, item.t_s)
                self._publish_item(item)
            with self._lock:
                if not self._running:
                    return
                if seeked or self._seek_to is not None:
                    start = self._seek_to if self._seek_to is not None else self._position_s
                    continue
                if self.loop:
                    start = self.start_s
                    self._position_s = start
                    self._anchor = (time.monotonic(), start)
                    continue
                self._finished = True
                self._steps = 0
                while self._running and self._finished and self._seek_to is None:
                    self._lock.wait(0.5)
                if not self._running:
                    return
                start = self._seek_to if self._seek_to is not None else self.start_s

    def _wait_for(self, item: Item) -> bool:
        """Block until ``item`` is due; False when a seek (or shutdown) interrupts."""
        with self._lock:
            while True:
                if not self._running or self._seek_to is not None:
                    return False
                if self._steps > 0:
                    if isinstance(item.observation, RgbdFrame) or self.source.info.frames == 0:
                        self._steps -= 1
                    return True
                if self._playing:
                    wall0, src0 = self._anchor
                    due = wall0 + (item.t_s - src0) / self._rate
                    delay = due - time.monotonic()
                    if delay <= 0:
                        return True
                    self._lock.wait(min(delay, 0.25))
                else:
                    self._lock.wait(0.25)

    def _publish_item(self, item: Item) -> None:
        obs = item.observation
        kind = type(obs).__name__
        self.original_stamps[kind] = obs.stamp_s
        if self.config.restamp:
            obs = dataclasses.replace(obs, stamp_s=time.time())
        with self._lock:
            self._position_s = max(self._position_s, item.t_s) if self._playing else item.t_s
        if isinstance(obs, Odometry):
            self._latest_odometry = obs
        self.published += 1
        self._publish(obs)
