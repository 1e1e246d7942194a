"""Labelled scene datasets: the simulated-home layout, a folder per class, ImageCLEF lists.

Layouts read by :func:`load_dataset`:

- a **list file** (ImageCLEF RobotVision style): one ``frame,label`` line per frame, in time
  order; ``frame`` is the colour image's path relative to the list file. Optional extra
  columns ``sequence`` and ``depth`` (depth image path). A header line ``frame,label,...``
  is allowed. The list's name is the sequence unless a ``sequence`` column says otherwise.
- a **folder holding ``labels.csv``** (what ``hri scene dataset`` writes): that list file.
- a **folder per class**: ``DIR/<class>/<name>.png|jpg``; the class folder is one sequence in
  name order.

Depth, when present, is a 16-bit PNG in millimetres: the ``depth`` column, or
``<stem>_depth.png`` beside the colour image. Intrinsics come from ``intrinsics.json``
(``fx, fy, cx, cy, width, height``) in the dataset folder, else a 58 deg horizontal field of
view (ASUS Xtion) at the image's size.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from robot_io.messages import CameraIntrinsics

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".ppm", ".bmp")
DEFAULT_HFOV_RAD = math.radians(58.0)


class SceneDataError(ValueError):
    """A dataset file is missing, unreadable or inconsistent; the message names the file."""


@dataclass(frozen=True, kw_only=True)
class SceneSample:
    """One labelled frame: colour image path, optional depth path, label, and where it sits
    in time (``sequence`` name, ``index`` within it)."""

    rgb_path: Path
    depth_path: Path | None
    label: str
    sequence: str
    index: int


@dataclass(frozen=True, kw_only=True)
class SceneDataset:
    samples: tuple[SceneSample, ...]
    classes: tuple[str, ...]
    root: Path
    intrinsics: CameraIntrinsics | None = None

    def __len__(self) -> int:
        return len(self.samples)

    @property
    def labels(self) -> npt.NDArray[np.str_]:
        return np.array([s.label for s in self.samples])

    @property
    def has_depth(self) -> bool:
        return bool(self.samples) and all(s.depth_path is not None for s in self.samples)

    def subset(self, indices: npt.ArrayLike) -> SceneDataset:
        idx = np.asarray(indices, int)
        return SceneDataset(
            samples=tuple(self.samples[i] for i in idx),
            classes=self.classes,
            root=self.root,
            intrinsics=self.intrinsics,
        )


@dataclass(frozen=True, kw_only=True)
class LoadedFrame:
    """rgb uint8 (H, W, 3); depth_m float32 (H, W) in metres (0 = no return) or None."""

    rgb: npt.NDArray[np.uint8]
    depth_m: npt.NDArray[np.float32] | None
    intrinsics: CameraIntrinsics


def read_rgb(path: Path) -> npt.NDArray[np.uint8]:
    """A colour image as RGB uint8 (H, W, 3); grey images are expanded."""
    import cv2

    if not path.is_file():
        raise SceneDataError(f"{path}: image file not found")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise SceneDataError(f"{path}: not a readable image")
    return np.ascontiguousarray(img[:, :, ::-1])


def read_depth_mm(path: Path, *, shape: tuple[int, int] | None = None) -> npt.NDArray[np.float32]:
    """A 16-bit depth PNG in millimetres as metres float32 (H, W); ``shape`` (H, W) is checked."""
    import cv2

    if not path.is_file():
        raise SceneDataError(f"{path}: depth file not found")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise SceneDataError(f"{path}: not a readable depth image")
    if img.ndim != 2 or img.dtype != np.uint16:
        raise SceneDataError(
            f"{path}: depth must be a single-channel 16-bit PNG in mm, got {img.dtype} {img.shape}"
        )
    if shape is not None and img.shape != shape:
        raise SceneDataError(
            f"{path}: depth is {img.shape[1]}x{img.shape[0]} but its colour image is {shape[1]}x{shape[0]}"
        )
    return (img.astype(np.float32) / 1000.0).astype(np.float32)


def write_rgbd(
    rgb_path: Path,
    depth_path: Path | None,
    rgb: npt.NDArray[np.uint8],
    depth_m: npt.NDArray[np.float32] | None,
) -> None:
    """Write colour PNG and 16-bit depth PNG (mm; 0 = no return)."""
    import cv2

    if not cv2.imwrite(str(rgb_path), np.ascontiguousarray(rgb[:, :, ::-1])):
        raise SceneDataError(f"{rgb_path}: could not write")
    if depth_path is not None and depth_m is not None:
        d = np.nan_to_num(np.asarray(depth_m, np.float64), nan=0.0, posinf=0.0, neginf=0.0)
        mm = np.clip(np.round(d * 1000.0), 0, 65535).astype(np.uint16)
        if not cv2.imwrite(str(depth_path), mm):
            raise SceneDataError(f"{depth_path}: could not write")


def read_intrinsics(path: Path) -> CameraIntrinsics:
    try:
        raw = json.loads(path.read_text())
        return CameraIntrinsics(**{k: raw[k] for k in ("fx", "fy", "cx", "cy", "width", "height")})
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SceneDataError(f"{path}: not a valid intrinsics file ({exc})") from exc


def intrinsics_json(k: CameraIntrinsics) -> str:
    """The text of an ``intrinsics.json``."""
    return json.dumps(
        {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width, "height": k.height}, indent=1
    )


def write_intrinsics(path: Path, k: CameraIntrinsics) -> None:
    path.write_text(intrinsics_json(k))


def intrinsics_for(width: int, height: int, given: CameraIntrinsics | None) -> CameraIntrinsics:
    """The dataset's intrinsics if they match the image size, else the default FOV model."""
    if given is not None and (given.width, given.height) == (width, height):
        return given
    if given is not None:
        sx, sy = width / given.width, height / given.height
        return CameraIntrinsics(
            fx=given.fx * sx, fy=given.fy * sy, cx=given.cx * sx, cy=given.cy * sy, width=width, height=height
        )
    return CameraIntrinsics.from_fov(width=width, height=height, hfov_rad=DEFAULT_HFOV_RAD)


def load_frame(
    sample: SceneSample, *, intrinsics: CameraIntrinsics | None = None, with_depth: bool = True
) -> LoadedFrame:
    """Read one sample's images, checking that depth matches the colour image's size."""
    rgb = read_rgb(sample.rgb_path)
    depth = None
    if with_depth and sample.depth_path is not None:
        depth = read_depth_mm(sample.depth_path, shape=rgb.shape[:2])
    return LoadedFrame(
        rgb=rgb, depth_m=depth, intrinsics=intrinsics_for(rgb.shape[1], rgb.shape[0], intrinsics)
    )


def _depth_beside(rgb_path: Path) -> Path | None:
    cand = rgb_path.with_name(rgb_path.stem + "_depth.png")
    return cand if cand.is_file() else None


def _is_colour_image(p: Path) -> bool:
    return p.suffix.lower() in IMAGE_SUFFIXES and not p.stem.endswith("_depth")


def _load_intrinsics_in(folder: Path) -> CameraIntrinsics | None:
    f = folder / "intrinsics.json"
    return read_intrinsics(f) if f.is_file() else None


def load_list(path: Path) -> SceneDataset:
    """An ImageCLEF-style ``frame,label[,sequence][,depth]`` list (see the module docstring)."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneDataError(f"{path}: cannot read the frame list ({exc})") from exc
    rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].startswith("#")]
    header = ["frame", "label"]
    if rows and [c.strip().lower() for c in rows[0][:2]] == header:
        header = [c.strip().lower() for c in rows[0]]
        rows = rows[1:]
    if not rows:
        raise SceneDataError(f"{path}: the frame list is empty")
    samples: list[SceneSample] = []
    counters: dict[str, int] = {}
    for lineno, row in enumerate(rows, start=1):
        if len(row) < 2 or not row[0].strip() or not row[1].strip():
            raise SceneDataError(f"{path}: line {lineno}: expected 'frame,label', got {','.join(row)!r}")
        fields = dict(zip(header, (c.strip() for c in row), strict=False))
        rgb_path = (path.parent / fields["frame"]).resolve()
        depth_path = (
            (path.parent / fields["depth"]).resolve() if fields.get("depth") else _depth_beside(rgb_path)
        )
        seq = fields.get("sequence") or path.stem
        samples.append(
            SceneSample(
                rgb_path=rgb_path,
                depth_path=depth_path,
                label=fields["label"],
                sequence=seq,
                index=counters.get(seq, 0),
            )
        )
        counters[seq] = counters.get(seq, 0) + 1
    classes = tuple(sorted({s.label for s in samples}))
    return SceneDataset(
        samples=tuple(samples), classes=classes, root=path.parent, intrinsics=_load_intrinsics_in(path.parent)
    )


def load_class_folders(root: Path) -> SceneDataset:
    """``root/<class>/*.png|jpg`` (``*_depth.png`` beside a colour image is its depth)."""
    class_dirs = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not class_dirs:
        raise SceneDataError(f"{root}: no class folders (expected {root}/<class>/<image>.png)")
    samples: list[SceneSample] = []
    for d in class_dirs:
        images = sorted(p for p in d.iterdir() if p.is_file() and _is_colour_image(p))
        if not images:
            raise SceneDataError(f"{d}: empty class folder (no colour images)")
        for i, p in enumerate(images):
            samples.append(
                SceneSample(rgb_path=p, depth_path=_depth_beside(p), label=d.name, sequence=d.name, index=i)
            )
    return SceneDataset(
        samples=tuple(samples),
        classes=tuple(d.name for d in class_dirs),
        root=root,
        intrinsics=_load_intrinsics_in(root),
    )


def load_dataset(path: str | Path) -> SceneDataset:
    """Any of the layouts in the module docstring."""
    p = Path(path)
    if p.is_file():
        return load_list(p)
    if not p.is_dir():
        raise SceneDataError(f"{p}: no such dataset file or folder")
    if (p / "labels.csv").is_file():
        return load_list(p / "labels.csv")
    return load_class_folders(p)


def resize_frame(frame: Any, size: tuple[int, int]) -> LoadedFrame:
    """A frame (``rgb``, ``depth_m``, ``intrinsics``) resized to ``size`` (width, height):
    colour by area averaging, depth by nearest neighbour (no mixing across edges)."""
    import cv2

    w, h = size
    k = frame.intrinsics
    sx, sy = w / k.width, h / k.height
    rgb = cv2.resize(frame.rgb, (w, h), interpolation=cv2.INTER_AREA)
    depth = (
        None if frame.depth_m is None else cv2.resize(frame.depth_m, (w, h), interpolation=cv2.INTER_NEAREST)
    )
    kk = CameraIntrinsics(
        fx=k.fx * sx, fy=k.fy * sy, cx=(k.cx + 0.5) * sx - 0.5, cy=(k.cy + 0.5) * sy - 0.5, width=w, height=h
    )
    return LoadedFrame(rgb=np.ascontiguousarray(rgb), depth_m=depth, intrinsics=kk)
