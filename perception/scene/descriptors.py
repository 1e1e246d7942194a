"""Scene descriptors by name: what to compute from a frame, and how.

Names (``DescriptorSpec.parse`` / ``.name``):

- ``rgb-<f>-D<words>-L<level>-<scheme>``, ``depth-<f>-D..-L..-<scheme>``: BoVW + spatial
  pyramid on the colour image (grey) or the depth image rendered as grey; ``f`` in sift,
  dsift, orb, brisk; ``scheme`` in x, y, xy.
- ``cloud-<f>-<kp>-D<words>-L<level>-<scheme>``: 3DSP; ``f`` in fpfh, spin; ``kp`` in
  dense, iss; ``scheme`` over the bounding box: x, y, z, xy, ..., xyz.
- ``cloud-esf``, ``cloud-vfh``: global 3D baselines; ``rgb-cnn``: EfficientNet-Lite0
  penultimate features at 224 px input, ``rgb-cnn<S>`` at S px (S a multiple of 32 in
  [96, 448], e.g. ``rgb-cnn160``; needs the ONNX model, see :mod:`perception.scene.cnn`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol

import numpy as np
import numpy.typing as npt

from robot_io.messages import CameraIntrinsics

from .bovw import SCHEMES, VisualDictionary, pyramid_size, spatial_pyramid
from .local2d import (
    DEPTH_ENCODINGS,
    FEATURES_2D,
    SIFT_PATCH_SCALE,
    DepthEncoding,
    LocalFeatures,
    dense_features,
    depth_to_image,
    to_grey,
)
from .local3d import (
    FEATURES_3D,
    KEYPOINTS_3D,
    Cloud,
    CloudParams,
    cloud_from_depth,
    keypoint_indices,
    local_3d,
)

SOURCES = ("rgb", "depth", "cloud")
GLOBAL_FEATURES = {"cloud": ("esf", "vfh"), "rgb": ("cnn",)}
WORDS = (10, 20, 50, 100, 200, 500)
LEVELS = (0, 1, 2, 3)
_NAME = re.compile(
    r"^(?P<source>rgb|depth|cloud)-(?P<feature>[a-z0-9]+)(?:-(?P<kp>dense|iss))?"
    r"(?:-d(?P<words>\d+)-l(?P<level>\d+)-(?P<scheme>[xyz]+))?$"
)


_CNN = re.compile(r"^cnn(\d+)?$")
CNN_DEFAULT_PX = 224
CNN_FEATURES = 1280


class DescriptorError(ValueError):
    """A descriptor name or its parameters are not valid."""


class FrameLike(Protocol):
    """What a descriptor reads: an :class:`robot_io.messages.RgbdFrame` or a loaded sample."""

    @property
    def rgb(self) -> npt.NDArray[np.uint8]: ...
    @property
    def depth_m(self) -> npt.NDArray[np.float32] | None: ...
    @property
    def intrinsics(self) -> CameraIntrinsics: ...


@dataclass(frozen=True, kw_only=True)
class ExtractParams:
    """Dense grid on images (pixels), the depth image rendering and the cloud processing.

        ``size_px`` is the patch of colour-image features, ``depth_size_px`` that of depth-image
        features: the depth image is smooth, and wider patches see its edges (simulated home,
        block-fold CV on the training sequences: 32 px 0.80 vs 16 px 0.74; the log encoding
        beat the linear one; benchmarks/results/scene/experiments.md). Model files written before
        these options existed read as ``depth_size_px = size_px`` and ``linear``, and those from
    before ``sift_scale`` as ``sift_scale = 1`` (OpenCV SIFT keypoints of the patch's size, whose
    descriptor spans 6x the patch).
    """

    step_px: int = 8
    size_px: float = 16.0
    depth_size_px: float = 32.0
    depth_encoding: DepthEncoding = "log"
    #: OpenCV SIFT keypoint size / patch size (see :func:`~perception.scene.local2d.dense_features`)
    sift_scale: float = SIFT_PATCH_SCALE
    cloud: CloudParams = field(default_factory=CloudParams)

    def __post_init__(self) -> None:
        if not (2 <= self.step_px <= 64 and 4 <= self.size_px <= 128 and 4 <= self.depth_size_px <= 128):
            raise DescriptorError(
                "need 2 <= step_px <= 64 and 4 <= size_px, depth_size_px <= 128, got "
                f"{self.step_px}, {self.size_px}, {self.depth_size_px}"
            )
        if not 0 < self.sift_scale <= 1:
            raise DescriptorError(f"sift_scale must be in (0, 1], got {self.sift_scale}")
        if self.depth_encoding not in DEPTH_ENCODINGS:
            raise DescriptorError(
                f"depth encoding must be one of {', '.join(DEPTH_ENCODINGS)}, got {self.depth_encoding!r}"
            )


@dataclass(frozen=True, kw_only=True)
class DescriptorSpec:
    source: str
    feature: str
    keypoints: str = "grid"
    words: int = 0
    level: int = 0
    scheme: str = ""

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise DescriptorError(f"unknown source {self.source!r}; known: {', '.join(SOURCES)}")
        m = _CNN.match(self.feature) if self.source == "rgb" else None
        if m is not None and m.group(1):
            px = int(m.group(1))
            if not (96 <= px <= 448 and px % 32 == 0):
                raise DescriptorError(f"CNN input size must be a multiple of 32 in [96, 448], got {px}")
        if self.is_global:
            if self.words or self.scheme:
                raise DescriptorError(f"{self.source}-{self.feature} is global: no dictionary or pyramid")
            return
        feats = FEATURES_3D if self.source == "cloud" else FEATURES_2D
        if self.feature not in feats:
            known = ", ".join(feats) + (
                ", " + ", ".join(GLOBAL_FEATURES.get(self.source, ()))
                if self.source in GLOBAL_FEATURES
                else ""
            )
            raise DescriptorError(f"unknown {self.source} feature {self.feature!r}; known: {known}")
        if self.source == "cloud" and self.keypoints not in KEYPOINTS_3D:
            raise DescriptorError(
                f"3D keypoints must be one of {', '.join(KEYPOINTS_3D)}, got {self.keypoints!r}"
            )
        if self.source != "cloud" and self.keypoints != "grid":
            raise DescriptorError("image descriptors use the dense grid; no keypoint option")
        if not 2 <= self.words <= 4096:
            raise DescriptorError(f"dictionary size must be in [2, 4096], got {self.words}")
        if not 0 <= self.level <= 4:
            raise DescriptorError(f"pyramid level must be in [0, 4], got {self.level}")
        allowed = SCHEMES if self.source == "cloud" else ("x", "y", "xy")
        if self.scheme not in allowed:
            raise DescriptorError(f"pyramid scheme must be one of {', '.join(allowed)}, got {self.scheme!r}")

    @property
    def is_global(self) -> bool:
        if self.source == "rgb" and _CNN.match(self.feature):
            return True
        return self.feature in GLOBAL_FEATURES.get(self.source, ())

    @property
    def cnn_input_px(self) -> int:
        """The CNN's square input size (``rgb-cnn``: 224, ``rgb-cnn160``: 160); 0 if no CNN."""
        m = _CNN.match(self.feature) if self.source == "rgb" else None
        if m is None:
            return 0
        return int(m.group(1)) if m.group(1) else CNN_DEFAULT_PX

    @property
    def needs_depth(self) -> bool:
        return self.source in ("depth", "cloud")

    @property
    def local_key(self) -> str:
        """What the local features depend on (shared across words, levels and schemes)."""
        return f"{self.source}-{self.feature}" + (f"-{self.keypoints}" if self.source == "cloud" else "")

    @property
    def name(self) -> str:
        if self.is_global:
            return f"{self.source}-{self.feature}"
        return f"{self.local_key}-D{self.words}-L{self.level}-{self.scheme}"

    @property
    def size(self) -> int:
        if self.is_global:
            from .global3d import ESF_SIZE, VFH_SIZE

            if self.cnn_input_px:
                return CNN_FEATURES
            return {"esf": ESF_SIZE, "vfh": VFH_SIZE}[self.feature]
        return pyramid_size(self.words, self.level, self.scheme)

    @classmethod
    def parse(cls, text: str) -> DescriptorSpec:
        m = _NAME.match(text.strip().lower())
        if m is None:
            raise DescriptorError(
                f"not a descriptor name: {text!r} (e.g. rgb-dsift-D100-L1-xy, depth-orb-D50-L0-xy, "
                "cloud-fpfh-dense-D50-L1-xyz, cloud-esf, cloud-vfh, rgb-cnn, rgb-cnn160)"
            )
        g = m.groupdict()
        kp = g["kp"] or ("dense" if g["source"] == "cloud" and g["words"] else "grid")
        if g["source"] == "cloud" and not g["words"]:
            kp = "grid"
        try:
            return cls(
                source=g["source"], feature=g["feature"], keypoints=kp, words=int(g["words"] or 0),
                level=int(g["level"] or 0), scheme=g["scheme"] or "",
            )  # fmt: skip
        except DescriptorError as exc:
            raise DescriptorError(f"descriptor {text!r}: {exc}") from exc


class FrameView:
    """Lazily computed, cached per-frame inputs (grey image, depth image, cloud)."""

    def __init__(self, frame: FrameLike, params: ExtractParams) -> None:
        self.frame = frame
        self.params = params
        self._local: dict[str, LocalFeatures] = {}
        self._kp3d: dict[str, npt.NDArray[np.int64]] = {}

    @cached_property
    def grey(self) -> npt.NDArray[np.uint8]:
        return to_grey(self.frame.rgb)

    def _depth(self) -> npt.NDArray[np.float32]:
        if self.frame.depth_m is None:
            raise DescriptorError("this descriptor needs depth, and the frame has none")
        return self.frame.depth_m

    @cached_property
    def depth_image(self) -> npt.NDArray[np.uint8]:
        return depth_to_image(self._depth(), encoding=self.params.depth_encoding)

    @cached_property
    def cloud(self) -> Cloud:
        return cloud_from_depth(self._depth(), self.frame.intrinsics, self.params.cloud)

    def local(self, spec: DescriptorSpec) -> LocalFeatures:
        key = spec.local_key
        if key not in self._local:
            p = self.params
            if spec.source == "rgb":
                self._local[key] = dense_features(
                    self.grey, spec.feature, step_px=p.step_px, size_px=p.size_px, sift_scale=p.sift_scale
                )
            elif spec.source == "depth":
                self._local[key] = dense_features(
                    self.depth_image,
                    spec.feature,
                    step_px=p.step_px,
                    size_px=p.depth_size_px,
                    sift_scale=p.sift_scale,
                )
            else:
                if spec.keypoints not in self._kp3d:
                    self._kp3d[spec.keypoints] = keypoint_indices(self.cloud, spec.keypoints, p.cloud)
                idx = self._kp3d[spec.keypoints]
                d, pos = local_3d(
                    self.cloud, feature=spec.feature, keypoints=spec.keypoints, params=p.cloud, indices=idx
                )
                self._local[key] = LocalFeatures(d, pos)
        return self._local[key]


def global_descriptor(spec: DescriptorSpec, view: FrameView) -> npt.NDArray[np.float32]:
    from .global3d import esf, vfh

    if spec.feature == "esf":
        return esf(view.cloud)
    if spec.feature == "vfh":
        return vfh(view.cloud)
    if spec.cnn_input_px:
        from .cnn import cnn_features

        return cnn_features(view.frame.rgb, input_size=spec.cnn_input_px)
    raise DescriptorError(f"unknown global descriptor {spec.name}")


def encode(
    spec: DescriptorSpec,
    dictionary: VisualDictionary,
    local: LocalFeatures,
    words: npt.NDArray[np.int64] | None = None,
) -> npt.NDArray[np.float32]:
    """The pyramid vector of one frame's local features (word ids may be given, precomputed)."""
    w = dictionary.assign(local.descriptors) if words is None else words
    return spatial_pyramid(
        w, local.xy_norm, dictionary_size=dictionary.size, level=spec.level, scheme=spec.scheme
    )


@dataclass(frozen=True)
class FittedDescriptor:
    """A descriptor ready to compute: its spec and, for BoVW, its dictionary."""

    spec: DescriptorSpec
    dictionary: VisualDictionary | None

    def compute(self, view: FrameView) -> npt.NDArray[np.float32]:
        if self.spec.is_global:
            return global_descriptor(self.spec, view)
        assert self.dictionary is not None
        return encode(self.spec, self.dictionary, view.local(self.spec))


def postprocess(x: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """Hellinger map (signed square root) then L2 normalisation, per row (N, d) or vector."""
    y = np.sign(x) * np.sqrt(np.abs(x))
    n = np.linalg.norm(y, axis=-1, keepdims=True)
    return np.divide(y, n, out=np.zeros_like(y), where=n > 0).astype(np.float32)
