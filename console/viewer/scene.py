"""The 3D scene: floor plan, robot, camera frustum, point cloud and laser scan.

Scene paths form a tree: ``/world/floor_plan/...``, ``/world/robot`` (base_link) with its
body, ``/world/camera`` (the optical frame at the time of the shown frame, so the cloud and
the frustum line up with what was sensed) with ``/world/camera/points``, and
``/world/laser/scan``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import viser
import viser.transforms as vtf

from robot_io.messages import CameraIntrinsics, LaserScan, Odometry, RgbdFrame
from robot_io.world import DeviceState, FloorPlan

from .cloud import CloudEncoder, EncodedCloud

AREA_COLORS = [(255, 228, 181), (176, 224, 230), (216, 191, 216), (200, 230, 180), (240, 200, 200)]


@dataclass(frozen=True)
class PreparedCloud:
    cloud: EncodedCloud
    position: np.ndarray
    wxyz: tuple[float, float, float, float]
    intrinsics: CameraIntrinsics


def _wxyz(rotation: np.ndarray) -> tuple[float, float, float, float]:
    w, x, y, z = vtf.SO3.from_matrix(rotation).wxyz
    return float(w), float(x), float(y), float(z)


def _yaw_wxyz(yaw_rad: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw_rad / 2.0), 0.0, 0.0, math.sin(yaw_rad / 2.0))


class SceneView:
    """Owns the scene nodes it creates; update methods are cheap and thread-safe via viser."""

    def __init__(
        self,
        server: viser.ViserServer,
        floor_plan: FloorPlan | None,
        *,
        point_size_m: float = 0.012,
        max_points: int = 350_000,
    ) -> None:
        self._server = server
        self._scene = scene = server.scene
        self._encoder = CloudEncoder(max_points=max_points)
        self._point_size_m = point_size_m
        self._points: viser.PointCloudHandle | None = None
        self._camera: viser.FrameHandle | None = None
        self._frustum: viser.CameraFrustumHandle | None = None
        self._scan: viser.PointCloudHandle | None = None
        self.points_sent = 0
        self.frames_sent = 0
        # device name -> (whether it is on, its sphere, its label) as drawn
        self.devices_shown: dict[str, tuple[bool, viser.IcosphereHandle, viser.LabelHandle]] = {}
        scene.set_up_direction("+z")
        if floor_plan is not None:
            self._draw_floor_plan(floor_plan)
            x0, y0, x1, y1 = floor_plan.bounds_m()
            centre = ((x0 + x1) / 2.0, (y0 + y1) / 2.0, 0.0)
            # A bird's-eye view from the room's south side, the whole home in sight.
            server.initial_camera.up = (0.0, 0.0, 1.0)
            server.initial_camera.look_at = centre
            server.initial_camera.position = (centre[0], y0 - 0.6 * (y1 - y0), 1.3 * max(x1 - x0, y1 - y0))
        else:
            scene.add_grid("/world/grid", width=10.0, height=10.0, cell_size=0.5)
        self._robot = scene.add_frame("/world/robot", axes_length=0.3, axes_radius=0.01)
        scene.add_cylinder(
            "/world/robot/body",
            radius=0.25,
            height=1.0,
            color=(60, 90, 160),
            position=(0.0, 0.0, 0.5),
            opacity=0.6,
        )
        scene.add_label("/world/robot/label", "robot", position=(0.0, 0.0, 1.15))

    def _draw_floor_plan(self, plan: FloorPlan) -> None:
        x0, y0, x1, y1 = plan.bounds_m()
        self._scene.add_grid(
            "/world/floor_plan/grid",
            width=x1 - x0,
            height=y1 - y0,
            cell_size=0.5,
            position=((x0 + x1) / 2.0, (y0 + y1) / 2.0, 0.0),
        )
        for i, area in enumerate(plan.areas):
            poly = np.asarray(area.polygon_m, dtype=np.float32)
            vertices = np.column_stack([poly, np.full(len(poly), 0.002, dtype=np.float32)])
            faces = np.array([[0, j, j + 1] for j in range(1, len(poly) - 1)], dtype=np.uint32)
            color = AREA_COLORS[i % len(AREA_COLORS)]
            slug = area.name.replace(" ", "_")
            self._scene.add_mesh_simple(
                f"/world/floor_plan/areas/{slug}", vertices, faces, color=color, opacity=0.5, side="double"
            )
            cx, cy = poly.mean(axis=0)
            self._scene.add_label(f"/world/floor_plan/areas/{slug}/label", area.name, position=(cx, cy, 0.05))
        for i, ((ax, ay), (bx, by)) in enumerate(plan.walls):
            length = math.hypot(bx - ax, by - ay)
            self._scene.add_box(
                f"/world/floor_plan/walls/{i}",
                color=(225, 225, 220),
                dimensions=(length, 0.06, plan.wall_height_m),
                position=((ax + bx) / 2.0, (ay + by) / 2.0, plan.wall_height_m / 2.0),
                wxyz=_yaw_wxyz(math.atan2(by - ay, bx - ax)),
                opacity=0.35,
            )
        for box in plan.furniture:
            slug = box.name.replace(" ", "_")
            self._scene.add_box(
                f"/world/floor_plan/furniture/{slug}",
                color=box.color_rgb,
                dimensions=box.size_m,
                position=box.center_m,
                wxyz=_yaw_wxyz(box.yaw_rad),
                opacity=0.25,
                wireframe=False,
            )

    def update_devices(self, devices: Sequence[DeviceState]) -> None:
        """A sphere per device where it is, warm yellow when on and grey when off, labelled
        with its state; redrawn only when a state changed."""
        for device in devices:
            shown = self.devices_shown.get(device.name)
            if shown is not None and shown[0] is device.on:
                continue
            slug = device.name.replace(" ", "_")
            state = "on" if device.on else "off"
            sphere = self._scene.add_icosphere(
                f"/world/devices/{slug}",
                radius=0.09,
                color=(255, 214, 90) if device.on else (130, 130, 130),
                position=device.position_m,
                opacity=0.9,
            )
            label = self._scene.add_label(
                f"/world/devices/{slug}/label", f"{device.name}: {state}", position=(0.0, 0.0, 0.15)
            )
            self.devices_shown[device.name] = (device.on, sphere, label)

    def update_odometry(self, odom: Odometry) -> None:
        self._robot.position = (odom.pose.x_m, odom.pose.y_m, 0.0)
        self._robot.wxyz = _yaw_wxyz(odom.pose.yaw_rad)

    def update_rgbd(self, frame: RgbdFrame) -> int:
        """Show ``frame``'s coloured cloud; returns the number of points sent."""
        return self.show_cloud(self.prepare_rgbd(frame))

    def prepare_rgbd(self, frame: RgbdFrame) -> PreparedCloud:
        """The per-frame numpy work, kept outside ``server.atomic()`` so it never holds back
        viser's sender."""
        return PreparedCloud(
            cloud=self._encoder.encode(frame),
            position=frame.world_from_camera[:3, 3].copy(),
            wxyz=_wxyz(frame.world_from_camera[:3, :3]),
            intrinsics=frame.intrinsics,
        )

    def show_cloud(self, prepared: PreparedCloud) -> int:
        """Send a prepared cloud: pose and points change together in one atomic update."""
        cloud = prepared.cloud
        if self._camera is None:
            intr = prepared.intrinsics
            self._camera = self._scene.add_frame(
                "/world/camera", show_axes=False, position=prepared.position, wxyz=prepared.wxyz
            )
            self._frustum = self._scene.add_camera_frustum(
                "/world/camera/frustum",
                fov=2.0 * math.atan2(intr.height / 2.0, intr.fy),
                aspect=intr.width / intr.height,
                scale=0.25,
                color=(240, 120, 20),
            )
            self._points = self._scene.add_point_cloud(
                "/world/camera/points",
                points=cloud.points_in_camera,
                colors=cloud.colors,
                point_size=self._point_size_m,
                point_shape="square",
                precision="float16",
                point_shading="flat",
            )
        else:
            assert self._points is not None
            with self._server.atomic():
                self._camera.position = prepared.position
                self._camera.wxyz = prepared.wxyz
                self._points.points = cloud.points_in_camera
                self._points.colors = cloud.colors
        self.frames_sent += 1
        self.points_sent += len(cloud.points_in_camera)
        return len(cloud.points_in_camera)

    def update_scan(self, scan: LaserScan) -> None:
        points = scan.points_in_world().astype(np.float32)
        if points.size == 0:
            points = np.zeros((1, 3), dtype=np.float32)
        points[:, 2] = np.maximum(points[:, 2], 0.02)
        if self._scan is None:
            self._scan = self._scene.add_point_cloud(
                "/world/laser/scan",
                points=points,
                colors=(230, 30, 30),
                point_size=0.03,
                point_shape="circle",
                precision="float32",
            )
        else:
            self._scan.points = points
