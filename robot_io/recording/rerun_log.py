"""Log a session for the Rerun viewer (``rerun session.rrd``).

Entity tree: ``world/robot`` (base pose from odometry), ``world/camera`` (pose, pinhole,
colour and depth images), ``world/points`` (the coloured depth cloud in the world frame,
subsampled), ``world/scan`` (laser points), ``scene/label`` and ``log/commands`` / ``log/dialogue``
(text), ``perception/<feature>`` (the feature's status as text), and from perception
snapshots ``world/map/objects`` (3D boxes labelled class and probability), ``world/people``
(labelled points), ``scene/probabilities/<room>`` (one plot per room) and ``scene/estimate``
(the classifier's label when it changes). Time is the ``stamp`` timeline
(seconds since the epoch). Needs the ``rerun-sdk`` package.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import numpy as np

from ..messages import Command, GoTo, LaserScan, Observation, Odometry, RgbdFrame, Say, Stop, VelocityCommand
from .mcap_io import RecordingError
from .perception import PerceptionSnapshot


class RerunSink:
    """A recorder sink writing an ``.rrd`` file; ``cloud_stride`` subsamples the cloud."""

    def __init__(
        self, path: str | Path, *, cloud_stride: int = 2, application_id: str = "hri_console"
    ) -> None:
        try:
            import rerun as rr
        except ImportError as exc:
            raise RecordingError("--rerun needs the rerun-sdk package: pip install rerun-sdk") from exc
        self._rr = rr
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = rr.RecordingStream(application_id)
        self._stream.save(str(self.path))
        self._stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._stride = max(1, int(cloud_stride))
        self._lock = threading.Lock()
        self._last_room: str | None = None  # ground truth
        self._last_estimate: str | None = None  # the scene classifier's

    def _time(self, stamp_s: float) -> None:
        self._stream.set_time("stamp", timestamp=stamp_s)

    def observation(self, observation: Observation) -> None:
        rr = self._rr
        with self._lock:
            self._time(observation.stamp_s)
            if isinstance(observation, RgbdFrame):
                self._frame(observation)
            elif isinstance(observation, LaserScan):
                self._stream.log(
                    "world/scan", rr.Points3D(observation.points_in_world(), radii=0.02, colors=[255, 80, 80])
                )
            elif isinstance(observation, Odometry):
                p = observation.pose
                self._stream.log(
                    "world/robot",
                    rr.Transform3D(
                        translation=[p.x_m, p.y_m, 0.0],
                        rotation=rr.RotationAxisAngle(axis=[0, 0, 1], radians=p.yaw_rad),
                    ),
                )

    def _frame(self, frame: RgbdFrame) -> None:
        rr = self._rr
        k = frame.intrinsics
        rot, t = frame.world_from_camera[:3, :3], frame.world_from_camera[:3, 3]
        self._stream.log("world/camera", rr.Transform3D(translation=t, mat3x3=rot))
        self._stream.log(
            "world/camera/image",
            rr.Pinhole(
                focal_length=[k.fx, k.fy], principal_point=[k.cx, k.cy], width=k.width, height=k.height
            ),
        )
        self._stream.log("world/camera/image/rgb", rr.Image(frame.rgb))
        self._stream.log("world/camera/image/depth", rr.DepthImage(frame.depth_m, meter=1.0))
        points, colors = depth_points(frame, stride=self._stride)
        self._stream.log("world/points", rr.Points3D(points, colors=colors, radii=0.01))
        if frame.ground_truth is not None and frame.ground_truth.room != self._last_room:
            self._last_room = frame.ground_truth.room
            self._stream.log("scene/label", rr.TextLog(f"room: {self._last_room}", level="INFO"))

    def command(self, command: Command, stamp_s: float) -> None:
        rr = self._rr
        with self._lock:
            self._time(stamp_s)
            if isinstance(command, Say):
                self._stream.log("log/dialogue", rr.TextLog(f"robot says: {command.text}", level="INFO"))
            elif isinstance(command, VelocityCommand):
                self._stream.log("log/cmd_vel/linear_mps", rr.Scalars(command.linear_mps))
                self._stream.log("log/cmd_vel/angular_radps", rr.Scalars(command.angular_radps))
            elif isinstance(command, GoTo):
                self._stream.log("log/commands", rr.TextLog(f"go to ({command.x_m:.2f}, {command.y_m:.2f})"))
                self._stream.log(
                    "world/goal",
                    rr.Points3D([[command.x_m, command.y_m, 0.0]], radii=0.08, colors=[60, 200, 60]),
                )
            elif isinstance(command, Stop):
                self._stream.log("log/commands", rr.TextLog(f"stop: {command.reason}", level="WARN"))

    def perception(self, feature: str, status: dict[str, Any], stamp_s: float) -> None:
        with self._lock:
            self._time(stamp_s)
            text = json.dumps(status, default=str)[:4000]
            self._stream.log(f"perception/{feature}", self._rr.TextLog(text))

    def snapshot(self, snapshot: PerceptionSnapshot) -> None:
        rr = self._rr
        with self._lock:
            self._time(snapshot.stamp_s)
            for room, p in (snapshot.scene_probabilities or {}).items():
                self._stream.log(
                    f"scene/probabilities/{rr.escape_entity_path_part(room)}", rr.Scalars(float(p))
                )
            if snapshot.scene_label is not None and snapshot.scene_label != self._last_estimate:
                self._last_estimate = snapshot.scene_label
                self._stream.log("scene/estimate", rr.TextLog(f"room: {snapshot.scene_label} (classifier)"))
            if snapshot.objects is not None:
                objects = snapshot.objects
                self._stream.log(
                    "world/map/objects",
                    rr.Boxes3D(
                        centers=[o.position_m for o in objects],
                        sizes=[o.extent_m for o in objects],
                        labels=[f"{o.semantic_class} {o.probability:.2f}" for o in objects],
                        colors=[
                            [60, int(120 + 135 * min(max(o.probability, 0.0), 1.0)), 60] for o in objects
                        ],
                    ),
                )
            if snapshot.people is not None:
                people = [p for p in snapshot.people if np.isfinite(p.position_m).all()]
                self._stream.log(
                    "world/people",
                    rr.Points3D(
                        [[*p.position_m, 1.0] for p in people] if people else np.zeros((0, 3)),
                        radii=0.2,
                        labels=[f"#{p.id} {p.name}" for p in people],
                        colors=[255, 140, 25],
                    ),
                )

    def close(self) -> None:
        with self._lock:
            self._stream.flush()
            self._stream.disconnect()


def depth_points(frame: RgbdFrame, *, stride: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Valid depth pixels (every ``stride``-th row and column) as world points (N, 3) and
    their colours (N, 3) uint8."""
    k = frame.intrinsics
    depth = frame.depth_m[::stride, ::stride]
    rgb = frame.rgb[::stride, ::stride]
    v, u = np.mgrid[0 : frame.depth_m.shape[0] : stride, 0 : frame.depth_m.shape[1] : stride]
    valid = np.isfinite(depth) & (depth > 0)
    z = depth[valid].astype(np.float64)
    x = (u[valid] - k.cx) / k.fx * z
    y = (v[valid] - k.cy) / k.fy * z
    cam = np.stack([x, y, z], axis=1)
    world = cam @ frame.world_from_camera[:3, :3].T + frame.world_from_camera[:3, 3]
    return world, rgb[valid]
