"""RGB-D folders as replay sources.

- TUM RGB-D: ``rgb.txt`` / ``depth.txt`` ("stamp path" lines), optional ``groundtruth.txt``
  ("stamp tx ty tz qx qy qz qw", world_from_camera); depth PNG 16-bit, 5000 units per metre.
- Redwood / Open3D: ``color/`` and ``depth/`` images (paired by ``rgbd.match`` or by sorted
  order), optional ``trajectory.log`` (per frame "i j k" then a 4x4 world_from_camera); depth in
  millimetres; intrinsics from an Open3D camera JSON (``camera_primesense.json``, ``camera.json``
  or ``intrinsic.json``, in the folder or its parent); ``fps`` frames per second.
- Organized PCD sequences: ``*.pcd`` files (or a ``pcd/`` subfolder) of W x H points in the
  camera frame with colour; stamps from names like ``frame_20121214T142255.814212.pcd``;
  intrinsics from PCL's ``pclzf/*.xml`` when present.

A frame that cannot be read is reported (file name) and skipped.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..messages import CameraIntrinsics, RgbdFrame
from ..ros_msgs import matrix_from_quat_xyzw
from .config import ReplayConfig, ReplayError
from .sources import Item, Report, Source, SourceInfo

KINECT = CameraIntrinsics(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480)
_CAMERA_JSON = ("camera_primesense.json", "camera.json", "intrinsic.json", "camera_intrinsic.json")


def _read_image(path: Path, *, depth: bool) -> npt.NDArray[Any]:
    import cv2

    flags = cv2.IMREAD_UNCHANGED if depth else cv2.IMREAD_COLOR
    img = cv2.imread(str(path), flags)
    if img is None:
        raise ReplayError(f"{path}: not a readable image")
    if depth:
        if img.ndim != 2:
            raise ReplayError(f"{path}: depth image must have one channel, got shape {img.shape}")
        return img
    return np.ascontiguousarray(img[:, :, ::-1])


def _scaled(k: CameraIntrinsics, width: int, height: int) -> CameraIntrinsics:
    if (k.width, k.height) == (width, height):
        return k
    sx, sy = width / k.width, height / k.height
    return CameraIntrinsics(
        fx=k.fx * sx, fy=k.fy * sy, cx=k.cx * sx, cy=k.cy * sy, width=width, height=height
    )


class _FrameList(Source):
    """A source of RGB-D frames given as (stamp, colour path, depth path, pose) rows."""

    depth_scale_m = 0.001

    def _setup(
        self,
        path: Path,
        kind: str,
        rows: list[tuple[float, Path | None, Path, npt.NDArray[np.float64] | None]],
        intrinsics: CameraIntrinsics,
        config: ReplayConfig,
    ) -> None:
        if not rows:
            raise ReplayError(f"{path}: no RGB-D frames found for the {kind} layout")
        self.rows = rows
        self.intrinsics = config.camera or intrinsics
        self.scale = config.depth_scale_m or self.depth_scale_m
        self.info = SourceInfo(path=path, kind=kind, start_s=rows[0][0], end_s=rows[-1][0], frames=len(rows))

    def load(self, index: int) -> RgbdFrame:
        stamp, color_path, depth_path, pose = self.rows[index]
        raw = _read_image(depth_path, depth=True)
        depth = (raw.astype(np.float32) * np.float32(self.scale)).astype(np.float32)
        h, w = depth.shape
        rgb: npt.NDArray[Any]
        if color_path is None:
            rgb = np.full((h, w, 3), 128, np.uint8)
        else:
            rgb = _read_image(color_path, depth=False)
            if rgb.shape[:2] != (h, w):
                import cv2

                rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
        return RgbdFrame(
            stamp_s=stamp,
            rgb=rgb.astype(np.uint8, copy=False),
            depth_m=depth,
            intrinsics=_scaled(self.intrinsics, w, h),
            world_from_camera=np.eye(4) if pose is None else pose,
        )

    def items(self, start_s: float, report: Report) -> Iterator[Item]:
        for i, row in enumerate(self.rows):
            if row[0] < start_s - 1e-9:
                continue
            try:
                frame = self.load(i)
            except (ReplayError, ValueError) as exc:
                report(f"{self.info.path}: frame {i} ({row[2].name}) skipped: {exc}")
                continue
            yield Item(t_s=row[0], observation=frame, where=f"{self.info.path} frame {i} ({row[2].name})")


def _read_list(path: Path) -> list[tuple[float, str]]:
    out = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        try:
            out.append((float(parts[0]), parts[1]))
        except (ValueError, IndexError):
            raise ReplayError(f"{path} line {n}: expected 'timestamp filename', got {line!r}") from None
    return out


class TumSource(_FrameList):
    depth_scale_m = 1.0 / 5000.0

    def __init__(self, path: Path, config: ReplayConfig, report: Report) -> None:
        rgb = _read_list(path / "rgb.txt")
        depth = _read_list(path / "depth.txt")
        poses: list[tuple[float, npt.NDArray[np.float64]]] = []
        gt = path / "groundtruth.txt"
        if gt.is_file():
            for n, line in enumerate(gt.read_text().splitlines(), 1):
                if not line.strip() or line.startswith("#"):
                    continue
                try:
                    t, tx, ty, tz, qx, qy, qz, qw = (float(v) for v in line.split()[:8])
                except ValueError:
                    report(f"{gt} line {n}: not 'stamp tx ty tz qx qy qz qw'; skipped")
                    continue
                gt_pose = np.eye(4)
                gt_pose[:3, :3] = matrix_from_quat_xyzw(qx, qy, qz, qw)
                gt_pose[:3, 3] = (tx, ty, tz)
                poses.append((t, gt_pose))
        rgb_t = np.array([t for t, _ in rgb]) if rgb else np.zeros(0)
        pose_t = np.array([t for t, _ in poses]) if poses else np.zeros(0)
        rows: list[tuple[float, Path | None, Path, npt.NDArray[np.float64] | None]] = []
        for t, name in depth:
            color = None
            if rgb_t.size:
                j = int(np.argmin(np.abs(rgb_t - t)))
                if abs(rgb_t[j] - t) <= 0.02:
                    color = path / rgb[j][1]
            pose: npt.NDArray[np.float64] | None = None
            if pose_t.size:
                j = int(np.argmin(np.abs(pose_t - t)))
                pose = poses[j][1] if abs(pose_t[j] - t) <= 0.05 else None
            rows.append((t, color, path / name, pose))
        self._setup(path, "TUM RGB-D folder", rows, KINECT, config)


def _camera_json(path: Path) -> CameraIntrinsics | None:
    for folder in (path, path.parent):
        for name in _CAMERA_JSON:
            file = folder / name
            if file.is_file():
                try:
                    data = json.loads(file.read_text())
                    m = data["intrinsic_matrix"]  # column-major 3x3 (Open3D)
                    return CameraIntrinsics(
                        fx=m[0],
                        fy=m[4],
                        cx=m[6],
                        cy=m[7],
                        width=int(data["width"]),
                        height=int(data["height"]),
                    )
                except (OSError, ValueError, KeyError, IndexError, TypeError) as exc:
                    raise ReplayError(f"{file}: not an Open3D camera intrinsic file: {exc}") from exc
    return None


def read_trajectory_log(path: Path, report: Report) -> dict[int, npt.NDArray[np.float64]]:
    """Frame index -> 4x4 pose from a Redwood ``trajectory.log`` (header line + 4 matrix rows)."""
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    poses: dict[int, npt.NDArray[np.float64]] = {}
    for start in range(0, len(lines) - 4, 5):
        try:
            index = int(lines[start].split()[0])
            pose = np.array([[float(v) for v in lines[start + r].split()] for r in range(1, 5)])
            if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
                raise ValueError("not a finite 4x4 matrix")
            pose[3] = (0.0, 0.0, 0.0, 1.0)
        except (ValueError, IndexError) as exc:
            report(f"{path} line {start + 1}: bad pose entry ({exc}); skipped")
            continue
        poses[index] = pose
    return poses


class RedwoodSource(_FrameList):
    depth_scale_m = 0.001

    def __init__(self, path: Path, config: ReplayConfig, report: Report) -> None:
        match = path / "rgbd.match"
        pairs: list[tuple[Path | None, Path]] = []
        if match.is_file():
            for n, line in enumerate(match.read_text().splitlines(), 1):
                parts = line.split()
                if len(parts) >= 2:
                    pairs.append((path / parts[1], path / parts[0]))
                elif line.strip():
                    report(f"{match} line {n}: expected 'depth colour'; skipped")
        else:
            depths = sorted((path / "depth").glob("*.png"))
            colors = sorted([*(path / "color").glob("*.jpg"), *(path / "color").glob("*.png")])
            if colors and len(colors) != len(depths):
                report(
                    f"{path}: {len(colors)} colour and {len(depths)} depth images; pairing the first {min(len(colors), len(depths))}"
                )
            pairs = [(colors[i] if i < len(colors) else None, d) for i, d in enumerate(depths)]
        poses = (
            read_trajectory_log(path / "trajectory.log", report)
            if (path / "trajectory.log").is_file()
            else {}
        )
        rows = [(i / config.fps, c, d, poses.get(i)) for i, (c, d) in enumerate(pairs)]
        self._setup(path, "Redwood/Open3D RGB-D folder", rows, _camera_json(path) or KINECT, config)


_PCD_STAMP = re.compile(r"(\d{8}T\d{6}(?:\.\d+)?)")


def _pcd_intrinsics(folder: Path) -> CameraIntrinsics | None:
    import xml.etree.ElementTree as ET

    for xml in sorted(folder.glob("pclzf/*.xml")) + sorted(folder.glob("*.xml")):
        try:
            # PCL writes two root elements (<rgb>, <depth>): wrap them to parse.
            root = ET.fromstring("<r>" + xml.read_text().split("?>", 1)[-1] + "</r>")
            node = root.find("depth")
            if node is None:
                node = root.find("rgb")
            if node is None:
                continue
            values = {c.tag: float(c.text or "nan") for c in node}
            # PCL's grabber files assume VGA; other sizes are scaled from 640x480.
            return CameraIntrinsics(
                fx=values["focal_length_x"],
                fy=values["focal_length_y"],
                cx=values["principal_point_x"],
                cy=values["principal_point_y"],
                width=640,
                height=480,
            )
        except (OSError, ET.ParseError, KeyError, ValueError):
            continue
    return None


class PcdSource(Source):
    """Organized PCD clouds (camera frame, metres) as RGB-D frames: depth = z."""

    def __init__(self, path: Path, config: ReplayConfig, report: Report) -> None:
        folder = path / "pcd" if (path / "pcd").is_dir() else path
        self.files = sorted(folder.glob("*.pcd"))
        if not self.files:
            raise ReplayError(f"{path}: no .pcd files")
        stamps = []
        for i, file in enumerate(self.files):
            m = _PCD_STAMP.search(file.stem)
            if m:
                stamps.append(
                    datetime.strptime(
                        m.group(1), "%Y%m%dT%H%M%S.%f" if "." in m.group(1) else "%Y%m%dT%H%M%S"
                    ).timestamp()
                )
            else:
                stamps.append((stamps[-1] + 1.0 / config.fps) if stamps else i / config.fps)
        if any(b < a for a, b in itertools.pairwise(stamps)):
            report(f"{folder}: file names are not in time order; playing them sorted by name")
        self.stamps = stamps
        self.intrinsics = config.camera or _pcd_intrinsics(path) or _pcd_intrinsics(path.parent)
        self.info = SourceInfo(
            path=path,
            kind="organized PCD sequence",
            start_s=stamps[0],
            end_s=stamps[-1],
            frames=len(self.files),
        )

    def load(self, index: int) -> RgbdFrame:
        try:
            import open3d as o3d
        except ImportError as exc:
            raise ReplayError("reading PCD files needs open3d") from exc
        file = self.files[index]
        cloud = o3d.io.read_point_cloud(file, remove_nan_points=False, remove_infinite_points=False)
        points = np.asarray(cloud.points)
        header = file.open("rb").read(1024).decode("ascii", "replace")
        w = int(re.search(r"^WIDTH (\d+)", header, re.M).group(1)) if "WIDTH" in header else 0  # type: ignore[union-attr]
        h = int(re.search(r"^HEIGHT (\d+)", header, re.M).group(1)) if "HEIGHT" in header else 0  # type: ignore[union-attr]
        if h <= 1 or w * h != len(points):
            raise ReplayError(f"{file}: not an organized cloud (WIDTH {w} HEIGHT {h}, {len(points)} points)")
        z = points[:, 2].reshape(h, w)
        depth = np.where(np.isfinite(z) & (z > 0), z, 0.0).astype(np.float32)
        if cloud.has_colors():
            rgb = (np.asarray(cloud.colors).reshape(h, w, 3) * 255.0 + 0.5).astype(np.uint8)
        else:
            rgb = np.full((h, w, 3), 128, np.uint8)
        k = self.intrinsics
        if k is None:
            k = CameraIntrinsics.from_fov(width=w, height=h, hfov_rad=math.radians(58.0))
        return RgbdFrame(
            stamp_s=self.stamps[index],
            rgb=rgb,
            depth_m=depth,
            intrinsics=_scaled(k, w, h),
            world_from_camera=np.eye(4),
        )

    def items(self, start_s: float, report: Report) -> Iterator[Item]:
        for i, t in enumerate(self.stamps):
            if t < start_s - 1e-9:
                continue
            try:
                frame = self.load(i)
            except (ReplayError, ValueError, RuntimeError) as exc:
                report(f"{self.files[i]}: skipped: {exc}")
                continue
            yield Item(t_s=t, observation=frame, where=f"{self.files[i]}")


def open_folder(path: Path, config: ReplayConfig, report: Report) -> Source:
    """The folder source whose layout ``path`` has."""
    if (path / "rgb.txt").is_file() and (path / "depth.txt").is_file():
        return TumSource(path, config, report)
    if (path / "depth").is_dir() and ((path / "color").is_dir() or (path / "trajectory.log").is_file()):
        return RedwoodSource(path, config, report)
    if list(path.glob("*.pcd")) or (path / "pcd").is_dir():
        return PcdSource(path, config, report)
    raise ReplayError(
        f"{path}: not a known RGB-D folder (TUM: rgb.txt + depth.txt; Redwood: color/ + depth/; "
        "or *.pcd files), nor a rosbag2 folder (metadata.yaml)"
    )
