"""Dense local 2D features on colour and depth images (OpenCV 4.x).

Keypoints lie on a regular grid (``step_px`` apart, ``size_px`` across, kept ``margin`` from
the border so that every detector's patch fits); SIFT (OpenCV's ``SIFT.compute`` at each grid point) and
``dsift`` (the same 4x4x8 gradient-orientation histogram computed densely with image filters,
as VLFeat's dense SIFT does: ~50x faster than per-keypoint SIFT, no keypoint orientation)
give float descriptors (128,), ORB and
BRISK binary ones, unpacked to bits (256,) / (512,) as float32 0/1 so that one Euclidean
k-means serves all of them (squared Euclidean distance between bit vectors is the Hamming
distance). Depth images are rendered as 8-bit images, as ImageCLEF RobotVision distributed
them: ``linear`` maps 0..``DEPTH_RANGE_M`` -> 0..255; ``log`` maps log depth between
``DEPTH_LOG_NEAR_M`` and ``DEPTH_LOG_FAR_M`` to 1..255, which keeps the far walls of a room
(beyond 5 m) apart and gives near and far surfaces similar gradient contrast (chosen by
block-fold CV on the simulated home's training sequences, see
benchmarks/results/scene/experiments.md). No return = 0 in both.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

Feature2D = Literal["sift", "dsift", "orb", "brisk"]
FEATURES_2D: tuple[str, ...] = ("sift", "dsift", "orb", "brisk")
DEPTH_RANGE_M = 5.0
DEPTH_LOG_NEAR_M = 0.3
DEPTH_LOG_FAR_M = 10.0
DepthEncoding = Literal["linear", "log"]
DEPTH_ENCODINGS: tuple[str, ...] = ("linear", "log")
_MARGIN_PX = {"sift": 0, "dsift": 8, "orb": 16, "brisk": 12}
_DIMS = {"sift": 128, "dsift": 128, "orb": 256, "brisk": 512}
_local = threading.local()
_LUT: dict[str, npt.NDArray[np.uint8]] = {}


@dataclass(frozen=True)
class LocalFeatures:
    """descriptors float32 (N, d); xy_norm float32 (N, 2): keypoint (x, y) / image (W, H) in [0, 1)."""

    descriptors: npt.NDArray[np.float32]
    xy_norm: npt.NDArray[np.float32]


def depth_to_image(
    depth_m: npt.NDArray[np.floating], *, encoding: DepthEncoding = "linear"
) -> npt.NDArray[np.uint8]:
    """Depth (H, W) metres -> grey uint8 (H, W) (see the module docstring); 0 / NaN / inf -> 0."""
    d = np.nan_to_num(np.asarray(depth_m, np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    if encoding == "linear":
        out: npt.NDArray[np.uint8] = np.clip(d * (255.0 / DEPTH_RANGE_M), 0, 255).astype(np.uint8)
        return out
    if encoding != "log":
        raise ValueError(f"depth encoding must be one of {', '.join(DEPTH_ENCODINGS)}, got {encoding!r}")
    # a look-up table over whole millimetres (the depth sensor's resolution): 0.3 ms instead of
    # 2 ms of float logs per 320x240 frame
    mm = np.clip(d * 1000.0 + 0.5, 0, 65535).astype(np.uint16)
    out = _log_lut()[mm]
    return out


def _log_lut() -> npt.NDArray[np.uint8]:
    lut: npt.NDArray[np.uint8] | None = _LUT.get("log")
    if lut is None:
        d = np.arange(65536, dtype=np.float64) / 1000.0
        scale = 254.0 / np.log(DEPTH_LOG_FAR_M / DEPTH_LOG_NEAR_M)
        v = 1.0 + np.log(np.maximum(d, DEPTH_LOG_NEAR_M) / DEPTH_LOG_NEAR_M) * scale
        lut = np.where(d > 0, np.clip(np.round(v), 1, 255), 0).astype(np.uint8)
        _LUT["log"] = lut
    return lut


def to_grey(rgb: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    import cv2

    grey = np.asarray(cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY), np.uint8)
    return grey


def _extractor(kind: str) -> object:
    import cv2

    cache: dict[str, object] = _local.__dict__.setdefault("extractors", {})
    if kind not in cache:
        if kind == "sift":
            cache[kind] = cv2.SIFT_create()  # type: ignore[attr-defined]
        elif kind == "orb":
            cache[kind] = cv2.ORB_create(edgeThreshold=15, patchSize=31)  # type: ignore[attr-defined]
        elif kind == "brisk":
            cache[kind] = cv2.BRISK_create()  # type: ignore[attr-defined]
        else:
            raise ValueError(f"unknown 2D feature {kind!r}; known: {', '.join(FEATURES_2D)}")
    return cache[kind]


def grid_keypoints(
    width: int, height: int, *, step_px: int, size_px: float, margin_px: int
) -> npt.NDArray[np.float32]:
    """Grid centres (N, 2) as (x, y) pixels, ``step_px`` apart, ``margin_px`` from the border."""
    m = max(margin_px, step_px // 2)
    xs = np.arange(m, width - m, step_px, dtype=np.float32)
    ys = np.arange(m, height - m, step_px, dtype=np.float32)
    if xs.size == 0 or ys.size == 0:
        raise ValueError(f"image {width}x{height} is too small for a {step_px}px grid with {m}px margin")
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


#: OpenCV SIFT's keypoint size that makes its 4x4 descriptor cells span a ``size_px`` patch:
#: a cell is 3 * size / 2 pixels wide (SIFT_DESCR_SCL_FCTR), so size = patch / 6
SIFT_PATCH_SCALE = 1.0 / 6.0


def dense_features(
    grey: npt.NDArray[np.uint8],
    kind: str,
    *,
    step_px: int = 8,
    size_px: float = 16.0,
    sift_scale: float = SIFT_PATCH_SCALE,
) -> LocalFeatures:
    """Dense ``kind`` descriptors on a grey uint8 image (H, W). OpenCV SIFT keypoints get the
    size ``size_px * sift_scale``: with the default its descriptor covers the same patch as
    dsift's (and costs ~7 ms per 320x240 frame); ``sift_scale=1`` (models made before the
    option) gives a 6x wider support (~0.15-1.6 s per frame)."""
    import cv2

    if kind == "dsift":
        return dense_sift(grey, step_px=step_px, size_px=size_px)
    h, w = grey.shape[:2]
    pts = grid_keypoints(w, h, step_px=step_px, size_px=size_px, margin_px=_MARGIN_PX.get(kind, 0))
    kp_size = size_px * sift_scale if kind == "sift" else size_px
    kps = [cv2.KeyPoint(float(x), float(y), float(kp_size), 0.0) for x, y in pts]
    extractor = _extractor(kind)
    kps_out, desc = extractor.compute(np.ascontiguousarray(grey), kps)  # type: ignore[attr-defined]
    if desc is None or len(kps_out) == 0:
        return LocalFeatures(np.zeros((0, _DIMS[kind]), np.float32), np.zeros((0, 2), np.float32))
    xy = np.array([k.pt for k in kps_out], np.float32)
    d = desc.astype(np.float32) if kind == "sift" else np.unpackbits(desc, axis=1).astype(np.float32)
    xy_norm = np.clip(xy / np.array([w, h], np.float32), 0.0, np.nextafter(np.float32(1.0), np.float32(0.0)))
    return LocalFeatures(d, xy_norm.astype(np.float32))


def dense_sift(grey: npt.NDArray[np.uint8], *, step_px: int = 8, size_px: float = 16.0) -> LocalFeatures:
    """SIFT-like descriptors (N, 128) on a grid: 4x4 spatial cells of ``size_px / 4`` pixels,
    8 orientation bins with linear interpolation, L2 -> clip 0.2 -> L2 (Lowe's normalisation).

    Cells are aligned to a block grid of the cell size, so the per-cell sums are one
    block-pooling of the 8 orientation channels; keypoints sit every ``step_px / cell`` blocks.
    """
    import cv2

    h, w = grey.shape[:2]
    cell = max(round(size_px / 4), 1)
    nby, nbx = h // cell, w // cell
    if nby < 4 or nbx < 4:
        raise ValueError(f"image {w}x{h} is too small for {size_px}px dense SIFT patches")
    img = grey[: nby * cell, : nbx * cell].astype(np.float32)
    gx = cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=1)
    gy = cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=1)
    mag, ang = cv2.cartToPolar(gx, gy)
    pos = (ang * np.float32(8.0 / (2.0 * np.pi))).ravel()
    fl = np.floor(pos)
    frac = pos - fl
    b0 = fl.astype(np.int32) % 8
    m = mag.ravel()
    n = m.size
    channels = np.zeros(n * 8, np.float32)  # (H, W, 8) interleaved
    ar8 = np.arange(n) * 8
    channels[ar8 + b0] = m * (1.0 - frac)
    channels[ar8 + (b0 + 1) % 8] += m * frac
    # block sums: INTER_AREA at an integer factor is the block mean
    pooled = np.asarray(
        cv2.resize(channels.reshape(nby * cell, nbx * cell, 8), (nbx, nby), interpolation=cv2.INTER_AREA),
        np.float32,
    )
    pooled = pooled.reshape(nby, nbx, 8)
    sb = max(round(step_px / cell), 1)
    by = np.arange(2, nby - 1, sb)
    bx = np.arange(2, nbx - 1, sb)
    offs = np.arange(-2, 2)
    cy = by[:, None] + offs[None, :]  # (ny, 4)
    cx = bx[:, None] + offs[None, :]  # (nx, 4)
    # (ny, 4y, nx, 4x, 8) -> (ny, nx, 4y, 4x, 8)
    d = pooled[cy[:, :, None, None], cx[None, None, :, :]].transpose(0, 2, 1, 3, 4)
    d = np.ascontiguousarray(d).reshape(len(by) * len(bx), 128)
    d /= np.linalg.norm(d, axis=1, keepdims=True) + 1e-7
    np.minimum(d, 0.2, out=d)
    d /= np.linalg.norm(d, axis=1, keepdims=True) + 1e-7
    gy_px, gx_px = np.meshgrid(by * cell, bx * cell, indexing="ij")
    xy_norm = np.stack([gx_px.ravel() / w, gy_px.ravel() / h], axis=1)
    return LocalFeatures((d * 512.0).astype(np.float32), np.clip(xy_norm, 0.0, 0.999999).astype(np.float32))
