"""Scene descriptors by name: what to compute from a frame, and how.

Names (``DescriptorSpec.parse`` / ``.name``):

- ``rgb-<f>-D<words>-L<level>-<scheme>``, ``depth-<f>-D..-L..-<scheme>``: BoVW + spatial
  pyramid on the colour image (grey) or the depth image rendered as grey; ``f`` in sift,
  dsift, orb, brisk; ``scheme`` in x, y, xy.
- ``cloud-<f>-<kp>-D<words>-L<level>-<scheme>``: 3DSP; ``f`` in fpfh, spin; ``kp`` in
  dense, iss; ``scheme`` over the bounding box: x, y, z, xy, ..., xyz.
- ``cloud-esf``, ``cloud-vfh``: global 3D baselines; ``rgb-cnn``: EfficientNet-Lite0
  penultimate features (needs the ONNX model, see :mod:`perception.scene.cnn`).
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
from .local2d import FEATURES_2D, LocalFeatures, dense_features, depth_to_image, to_grey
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
    """Dense grid on images (pixels) and the cloud processing."""

    step_px: int = 8
    size_px: float = 16.0
    cloud: CloudParams = field(default_factory=CloudParams)

    def __post_init__(self) -> None:
        if not (2 <= self.step_px <= 64 and 4 <= self.size_px <= 128):
            raise DescriptorError(
                f"need 2 <= step_px <= 64 and 4 <= size_px <= 128, got {self.step_px}, {self.size_px}"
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
        return self.feature in GLOBAL_FEATURES.get(self.source, ())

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

            return {"esf": ESF_SIZE, "vfh": VFH_SIZE, "cnn": 1280}[self.feature]
        return pyramid_size(self.words, self.level, self.scheme)

    @classmethod
    def parse(cls, text: str) -> DescriptorSpec:
        m = _NAME.match(text.strip().lower())
        if m is None:
            raise DescriptorError(
                f"not a descriptor name: {text!r} (e.g. rgb-dsift-D100-L1-xy, depth-orb-D50-L0-xy, "
                "cloud-fpfh-dense-D50-L1-xyz, cloud-esf, cloud-vfh, rgb-cnn)"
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
        return depth_to_image(self._depth())

    @cached_property
    def cloud(self) -> Cloud:
        return cloud_from_depth(self._depth(), self.frame.intrinsics, self.params.cloud)

    def local(self, spec: DescriptorSpec) -> LocalFeatures:
        key = spec.local_key
        if key not in self._local:
            p = self.params
            if spec.source == "rgb":
                self._local[key] = dense_features(
                    self.grey, spec.feature, step_px=p.step_px, size_px=p.size_px
                )
            elif spec.source == "depth":
                self._local[key] = dense_features(
                    self.depth_image, spec.feature, step_px=p.step_px, size_px=p.size_px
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
    if spec.feature == "cnn":
        from .cnn import cnn_features

        return cnn_features(view.frame.rgb)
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
