"""Point-cloud helpers shared by the segmentation methods: a frame's cloud with pixel
indices, sparse voxel connected components, horizontal-support removal, crops."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from perception.geometry import depth_to_points, transform_points
from robot_io.messages import RgbdFrame

from .types import Detection2D

IntArray = npt.NDArray[np.int64]
F32 = npt.NDArray[np.float32]


class FrameSkipped(ValueError):
    """A frame cannot be used (no depth, all NaN, ...); the message says why."""


@dataclass(frozen=True)
class FrameCloud:
    """A frame's valid depth as points: ``pixels`` flat indices (row-major) into the image,
    ``points_in_camera`` / ``points_in_world`` float32 (N, 3) in the same order."""

    frame: RgbdFrame
    pixels: IntArray
    points_in_camera: F32
    points_in_world: F32

    @staticmethod
    def of(frame: RgbdFrame, *, max_range_m: float = 4.5, step: int = 1) -> FrameCloud:
        """The cloud of ``frame`` (every ``step``-th pixel in u and v, depth in (0, max_range_m])."""
        pts, valid = depth_to_points(frame.depth_m, frame.intrinsics)
        valid &= pts[:, 2] <= max_range_m
        if step > 1:
            h, w = frame.depth_m.shape
            grid = np.zeros((h, w), bool)
            grid[::step, ::step] = True
            valid &= grid.ravel()
        pix = np.flatnonzero(valid)
        if len(pix) < 50:
            raise FrameSkipped(f"frame at {frame.stamp_s:.3f} s has only {len(pix)} valid depth pixels")
        cam = pts[pix]
        world = transform_points(frame.world_from_camera, cam).astype(np.float32)
        return FrameCloud(frame, pix.astype(np.int64), cam, world)

    def in_box(self, box: Detection2D, *, shrink: float = 0.0) -> IntArray:
        """Indices (into this cloud) of the points whose pixel lies in ``box``."""
        w = self.frame.intrinsics.width
        u, v = self.pixels % w, self.pixels // w
        dx, dy = shrink * (box.x1 - box.x0) / 2, shrink * (box.y1 - box.y0) / 2
        m = (u >= box.x0 + dx) & (u < box.x1 - dx) & (v >= box.y0 + dy) & (v < box.y1 - dy)
        return np.flatnonzero(m)

    def box_of(self, idx: IntArray, *, label: str = "", score: float = 1.0) -> Detection2D:
        """The pixel bounding box of points ``idx``."""
        w = self.frame.intrinsics.width
        u, v = self.pixels[idx] % w, self.pixels[idx] // w
        return Detection2D(
            float(u.min()), float(v.min()), float(u.max() + 1), float(v.max() + 1), label, score
        )


def crop(
    rgb: npt.NDArray[np.uint8], box: Detection2D, *, pad: float = 0.15, min_px: int = 16
) -> npt.NDArray[np.uint8]:
    """The sub-image of ``box`` grown by ``pad`` of its size each side (at least ``min_px``
    pixels square), clipped to the image."""
    h, w = rgb.shape[:2]
    bw, bh = box.x1 - box.x0, box.y1 - box.y0
    side = max(bw, bh, float(min_px))
    cx, cy = (box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2
    half_w, half_h = max(bw, side * 0.75) / 2 + pad * side, max(bh, side * 0.75) / 2 + pad * side
    x0, x1 = int(max(cx - half_w, 0)), int(min(cx + half_w, w))
    y0, y1 = int(max(cy - half_h, 0)), int(min(cy + half_h, h))
    return np.ascontiguousarray(rgb[y0 : max(y1, y0 + 2), x0 : max(x1, x0 + 2)])


_OFFSETS = np.array(
    [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1) if (dx, dy, dz) > (0, 0, 0)],
    np.int64,
)


def voxel_components(points: npt.NDArray[np.floating], voxel_m: float) -> IntArray:
    """Label (N,) of each point's 26-connected component of occupied ``voxel_m`` voxels."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    p = np.asarray(points, np.float64)
    if len(p) == 0:
        return np.zeros(0, np.int64)
    q = np.floor((p - p.min(axis=0)) / voxel_m).astype(np.int64) + 1
    dims = q.max(axis=0) + 2
    keys = (q[:, 0] * dims[1] + q[:, 1]) * dims[2] + q[:, 2]
    uniq, inv = np.unique(keys, return_inverse=True)
    rows, cols = [], []
    for off in _OFFSETS:
        nk = uniq + (off[0] * dims[1] + off[1]) * dims[2] + off[2]
        pos = np.searchsorted(uniq, nk)
        pos[pos >= len(uniq)] = 0
        hit = uniq[pos] == nk
        rows.append(np.flatnonzero(hit))
        cols.append(pos[hit])
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(r), np.int8), (r, c)), shape=(len(uniq), len(uniq)))
    _, lab = connected_components(graph, directed=False)
    return lab[inv].astype(np.int64)


def remove_horizontal_supports(
    points_in_world: npt.NDArray[np.floating], *, bin_m: float = 0.01
) -> npt.NDArray[np.bool_]:
    """Mask (N,) of points kept after dropping horizontal planes (table tops, shelf boards,
    floor): 1 cm height bins holding a peak of at least 10 % of the points and three times
    the median occupied bin, +- one bin."""
    z = np.asarray(points_in_world, np.float64)[:, 2]
    keep = np.ones(len(z), bool)
    if len(z) < 20:
        return keep
    b = np.floor((z - z.min()) / bin_m).astype(np.int64)
    counts = np.bincount(b)
    occupied = counts[counts > 0]
    thr = max(0.1 * len(z), 3.0 * float(np.median(occupied)), 8.0)
    for peak in np.flatnonzero(counts >= thr):
        keep &= np.abs(b - peak) > 1
    return keep


def dominant_cluster(
    cloud: FrameCloud, idx: IntArray, box: Detection2D, *, voxel_m: float = 0.025, min_points: int = 15
) -> IntArray | None:
    """Thesis Fig. 4.3: of the points ``idx`` in ``box``, drop horizontal supports, split into
    connected voxel clusters and keep the dominant one — most points, weighted towards the
    box centre. None when nothing sizeable is left."""
    if len(idx) < min_points:
        return None
    pw = cloud.points_in_world[idx]
    keep = remove_horizontal_supports(pw)
    idx, pw = idx[keep], pw[keep]
    if len(idx) < min_points:
        return None
    lab = voxel_components(pw, voxel_m)
    w = cloud.frame.intrinsics.width
    u, v = (cloud.pixels[idx] % w).astype(np.float64), (cloud.pixels[idx] // w).astype(np.float64)
    cx, cy = (box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2
    diag = max(np.hypot(box.x1 - box.x0, box.y1 - box.y0), 1.0)
    best, best_score = -1, 0.0
    for k in np.unique(lab):
        m = lab == k
        n = int(m.sum())
        if n < min_points:
            continue
        off = np.hypot(u[m].mean() - cx, v[m].mean() - cy) / diag
        score = n / (1.0 + 4.0 * off)
        if score > best_score:
            best, best_score = int(k), score
    return None if best < 0 else idx[lab == best]
