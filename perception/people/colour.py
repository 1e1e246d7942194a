"""People in the colour image: any 2D box detector, boxes lifted to 3D with the depth.

A box detector is anything with ``detect_boxes(rgb) -> list[ImageBox]`` (the
:class:`BoxDetector` protocol): OpenCV's HOG people detector here, a YOLO "person" class later.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from robot_io.messages import RgbdFrame

from ..geometry import transform_points
from .types import DetectionSource, PeopleInputError, PersonDetection


@dataclass(frozen=True, kw_only=True)
class ImageBox:
    """An axis-aligned box in pixels: columns [u0, u1), rows [v0, v1); ``score`` in [0, 1]."""

    u0: float
    v0: float
    u1: float
    v1: float
    score: float
    label: str = "person"

    def __post_init__(self) -> None:
        if not (self.u1 > self.u0 and self.v1 > self.v0):
            raise PeopleInputError(f"empty box: {self}")


class BoxDetector(Protocol):
    """A 2D detector of people boxes in an RGB uint8 (H, W, 3) image."""

    def detect_boxes(self, rgb: npt.NDArray[np.uint8]) -> list[ImageBox]: ...


def _check_rgb(rgb: object) -> npt.NDArray[np.uint8]:
    if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise PeopleInputError(
            f"expected an RGB uint8 (H, W, 3) image, got {getattr(rgb, 'dtype', type(rgb))} {getattr(rgb, 'shape', '')}"
        )
    return rgb


class HogPeopleDetector:
    """OpenCV's HOG + linear SVM pedestrian detector (Dalal & Triggs; 64x128 window).

    Whole, upright people at least ~128 px tall / ``upscale``. The SVM margin is mapped to a
    score with a logistic, ``1 / (1 + exp(-margin))``.
    """

    def __init__(self, *, upscale: float = 1.0, min_score: float = 0.5, win_stride: int = 8) -> None:
        import cv2

        self._cv2 = cv2
        self._hog = cv2.HOGDescriptor()
        self._hog.setSVMDetector(np.asarray(cv2.HOGDescriptor.getDefaultPeopleDetector(), dtype=np.float32))
        self.upscale = upscale
        self.min_score = min_score
        self.win_stride = win_stride

    def detect_boxes(self, rgb: npt.NDArray[np.uint8]) -> list[ImageBox]:
        img = _check_rgb(rgb)
        cv2 = self._cv2
        if self.upscale != 1.0:
            img = cv2.resize(img, None, fx=self.upscale, fy=self.upscale, interpolation=cv2.INTER_LINEAR)
        gray = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2GRAY)
        if gray.shape[0] < 128 or gray.shape[1] < 64:
            return []
        rects, weights = self._hog.detectMultiScale(
            gray, winStride=(self.win_stride, self.win_stride), padding=(8, 8), scale=1.05
        )
        boxes = []
        s = 1.0 / self.upscale
        for (x, y, w, h), margin in zip(rects, np.asarray(weights).reshape(-1), strict=True):
            score = float(1.0 / (1.0 + np.exp(-float(margin))))
            if score >= self.min_score:
                boxes.append(ImageBox(u0=x * s, v0=y * s, u1=(x + w) * s, v1=(y + h) * s, score=score))
        return boxes


class YoloPersonBoxes:
    """The "person" boxes of the semantic map's COCO YOLOv3-tiny
    (:class:`perception.objects.detectors.YoloV3Tiny`, or anything with its ``detect_image``).

    About 130 ms per frame at input 320 on one core, so the console runs it only on request
    (``PeopleFeatureConfig.colour_detectors``). The simulator's people (cylinders with a
    sphere head) are seldom taken for people by it or by HOG; on real camera images both are.
    """

    def __init__(
        self, detector: object | None = None, *, input_size: int = 320, min_score: float = 0.3
    ) -> None:
        if detector is None:
            from ..objects.detectors import YoloV3Tiny

            detector = YoloV3Tiny(input_size=input_size, score_threshold=min_score)
        self.detector = detector
        self.min_score = min_score

    def detect_boxes(self, rgb: npt.NDArray[np.uint8]) -> list[ImageBox]:
        img = _check_rgb(rgb)
        return [
            ImageBox(u0=d.x0, v0=d.y0, u1=d.x1, v1=d.y1, score=float(d.score))
            for d in self.detector.detect_image(img)  # type: ignore[attr-defined]
            if d.label == "person" and d.score >= self.min_score
        ]


def box_to_person(
    frame: RgbdFrame, box: ImageBox, *, source: DetectionSource = "colour", centre_fraction: float = 0.4
) -> PersonDetection | None:
    """Lift a person box to the world: the median valid depth of the box's central region
    (``centre_fraction`` of its width and height) along the ray through the box centre.
    Returns None when the region has no depth."""
    k = frame.intrinsics
    cu, cv = 0.5 * (box.u0 + box.u1), 0.5 * (box.v0 + box.v1)
    hw, hh = 0.5 * centre_fraction * (box.u1 - box.u0), 0.5 * centre_fraction * (box.v1 - box.v0)
    u0, u1 = int(max(0, np.floor(cu - hw))), int(min(k.width, np.ceil(cu + hw)))
    v0, v1 = int(max(0, np.floor(cv - hh))), int(min(k.height, np.ceil(cv + hh)))
    if u1 <= u0 or v1 <= v0:
        return None
    region = frame.depth_m[v0:v1, u0:u1]
    z = region[np.isfinite(region) & (region > 0)]
    if z.size == 0:
        return None
    d = float(np.median(z))
    p_cam = np.array([[(cu - k.cx) / k.fx * d, (cv - k.cy) / k.fy * d, d]])
    p = np.asarray(transform_points(frame.world_from_camera, p_cam))[0]
    return PersonDetection(
        stamp_s=frame.stamp_s,
        x_m=float(p[0]),
        y_m=float(p[1]),
        z_m=float(p[2]),
        confidence=float(np.clip(box.score, 0.0, 1.0)),
        sources=(source,),
    )


class ColourPeopleDetector:
    """Run a :class:`BoxDetector` on the frame's colour image and lift its boxes to 3D."""

    def __init__(
        self, box_detector: BoxDetector | None = None, *, labels: tuple[str, ...] = ("person",)
    ) -> None:
        self.box_detector: BoxDetector = box_detector if box_detector is not None else HogPeopleDetector()
        self.labels = labels

    def detect(self, frame: RgbdFrame) -> list[PersonDetection]:
        if not isinstance(frame, RgbdFrame):
            raise PeopleInputError(f"expected a robot_io RgbdFrame, got {type(frame).__name__}")
        out = []
        for box in self.box_detector.detect_boxes(frame.rgb):
            if box.label in self.labels:
                det = box_to_person(frame, box)
                if det is not None:
                    out.append(det)
        return out
