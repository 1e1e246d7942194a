"""Faces: detection (OpenCV Haar cascade), 128-d embeddings (dlib's ResNet), recognition.

Recognition is nearest neighbour over the enrolled embeddings of each identity (Euclidean
distance); above ``threshold`` (0.6, as dlib's model was tuned for) the face is "unknown".

Optional dependencies: ``dlib-bin`` (``import dlib``) and ``face-recognition-models`` (the
weights). The weights are located through the installed package's directory without importing
it (its ``__init__`` needs pkg_resources).
"""

from __future__ import annotations

import importlib.util
import math
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .colour import ImageBox
from .types import Identity, PeopleInputError

EMBEDDING_SIZE = 128
DEFAULT_THRESHOLD = 0.6
UNKNOWN = "unknown"
_FACE_HINT = "face recognition needs: pip install dlib-bin face-recognition-models"


class FaceModelsMissing(ImportError):
    """dlib or its model files are not installed."""


def face_model_paths() -> tuple[Path, Path]:
    """(5-landmark shape predictor, ResNet recognition model) from face-recognition-models."""
    spec = importlib.util.find_spec("face_recognition_models")
    if spec is None or not spec.submodule_search_locations:
        raise FaceModelsMissing(f"face-recognition-models is not installed; {_FACE_HINT}")
    models = Path(next(iter(spec.submodule_search_locations))) / "models"
    paths = (
        models / "shape_predictor_5_face_landmarks.dat",
        models / "dlib_face_recognition_resnet_model_v1.dat",
    )
    for p in paths:
        if not p.is_file():
            raise FaceModelsMissing(f"missing model file {p}; {_FACE_HINT}")
    return paths


def _check_rgb(rgb: object) -> npt.NDArray[np.uint8]:
    if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise PeopleInputError(
            f"expected an RGB uint8 (H, W, 3) image, got {getattr(rgb, 'dtype', type(rgb).__name__)} "
            f"{getattr(rgb, 'shape', '')}"
        )
    return np.ascontiguousarray(rgb)


class FaceDetector:
    """Frontal faces with OpenCV's Haar cascade (Viola-Jones). Boxes in pixels, label "face"."""

    @classmethod
    def for_robot_camera(cls) -> FaceDetector:
        """Settings for faces of 25-80 pixels in a robot's camera (the simulator's textured
        heads at 1.5-3 m in 640x480): the alt2 cascade, no equalisation, 3 neighbours."""
        return cls(
            cascade="haarcascade_frontalface_alt2.xml", equalize=False, min_neighbors=3, min_size_px=24
        )

    def __init__(
        self,
        *,
        scale_factor: float = 1.1,
        min_neighbors: int = 5,
        min_size_px: int = 40,
        cascade: str = "haarcascade_frontalface_default.xml",
        equalize: bool = True,
    ) -> None:
        """``cascade``: a file of ``cv2.data.haarcascades``; ``equalize``: histogram-equalise
        the whole image first (helps photographs, hurts small faces on flat backgrounds)."""
        import cv2

        self._cv2 = cv2
        self.equalize = equalize
        path = cv2.data.haarcascades + cascade  # type: ignore[attr-defined]
        self._cascade = cv2.CascadeClassifier(path)
        if self._cascade.empty():
            raise FaceModelsMissing(f"cannot load the Haar cascade {path}")
        self.scale_factor = scale_factor
        self.min_neighbors = min_neighbors
        self.min_size_px = min_size_px
        self._lock = threading.Lock()

    def detect(self, rgb: npt.NDArray[np.uint8]) -> list[ImageBox]:
        img = _check_rgb(rgb)
        gray = self._cv2.cvtColor(img, self._cv2.COLOR_RGB2GRAY)
        if self.equalize:
            gray = self._cv2.equalizeHist(gray)
        with self._lock:
            rects = self._cascade.detectMultiScale(
                gray,
                scaleFactor=self.scale_factor,
                minNeighbors=self.min_neighbors,
                minSize=(self.min_size_px, self.min_size_px),
            )
        return [
            ImageBox(u0=float(x), v0=float(y), u1=float(x + w), v1=float(y + h), score=1.0, label="face")
            for (x, y, w, h) in np.asarray(rects).reshape(-1, 4)
        ]


class FaceEmbedder:
    """128-d face descriptors from dlib's ResNet (aligned with the 5-point landmark model)."""

    def __init__(self) -> None:
        try:
            import dlib
        except ImportError as exc:
            raise FaceModelsMissing(f"dlib is not installed; {_FACE_HINT}") from exc
        shape_path, resnet_path = face_model_paths()
        self._dlib: Any = dlib
        self._shape = dlib.shape_predictor(str(shape_path))
        self._resnet = dlib.face_recognition_model_v1(str(resnet_path))
        self._lock = threading.Lock()

    def embed(
        self, rgb: npt.NDArray[np.uint8], box: ImageBox, *, jitters: int = 0
    ) -> npt.NDArray[np.float64]:
        """The (128,) descriptor of the face in ``box`` (pixels of ``rgb``)."""
        img = _check_rgb(rgb)
        h, w = img.shape[:2]
        u0, v0 = max(0, round(box.u0)), max(0, round(box.v0))
        u1, v1 = min(w, round(box.u1)), min(h, round(box.v1))
        if u1 - u0 < 8 or v1 - v0 < 8:
            raise PeopleInputError(f"face box too small or outside the image: {box}")
        rect = self._dlib.rectangle(u0, v0, u1, v1)
        with self._lock:
            shape = self._shape(img, rect)
            desc = self._resnet.compute_face_descriptor(img, shape, jitters)
        return np.asarray(desc, dtype=np.float64)


def _check_embedding(e: object) -> npt.NDArray[np.float64]:
    arr = np.asarray(e, dtype=np.float64)
    if arr.shape != (EMBEDDING_SIZE,) or not np.all(np.isfinite(arr)):
        raise PeopleInputError(
            f"a face embedding must be finite with shape ({EMBEDDING_SIZE},), got {arr.shape}"
        )
    return arr


@dataclass(frozen=True, kw_only=True)
class RecognisedFace:
    """A face found in an image: its box (pixels), embedding (128,) and identity."""

    box: ImageBox
    embedding: npt.NDArray[np.float64]
    identity: Identity


class FaceRecognizer:
    """Nearest enrolled identity within ``threshold`` (Euclidean distance of embeddings)."""

    def __init__(
        self, identities: Mapping[str, npt.ArrayLike] | None = None, *, threshold: float = DEFAULT_THRESHOLD
    ) -> None:
        if not 0 < threshold < 2:
            raise PeopleInputError(f"threshold must be in (0, 2), got {threshold}")
        self.threshold = threshold
        # One attribute, replaced whole: another thread may call set_identities while this
        # one identifies (the console enrols from its API thread).
        self._index: tuple[list[str], npt.NDArray[np.float64]] = ([], np.zeros((0, EMBEDDING_SIZE)))
        self.set_identities(identities or {})

    def set_identities(self, identities: Mapping[str, npt.ArrayLike]) -> None:
        """Replace the enrolled set: name -> (K, 128) embeddings."""
        names: list[str] = []
        rows: list[npt.NDArray[np.float64]] = []
        for name, embs in identities.items():
            if name == UNKNOWN or not name.strip():
                raise PeopleInputError(f"invalid identity name {name!r}")
            arr = np.asarray(embs, dtype=np.float64).reshape(-1, EMBEDDING_SIZE)
            for e in arr:
                rows.append(_check_embedding(e))
                names.append(name)
        self._index = (names, np.stack(rows) if rows else np.zeros((0, EMBEDDING_SIZE)))

    @property
    def names(self) -> list[str]:
        return sorted(set(self._index[0]))

    def identify(self, embedding: npt.ArrayLike, *, stamp_s: float = 0.0) -> Identity:
        """The nearest identity, or "unknown" when none is within the threshold.

        Confidence: 0.5 at the threshold, rising to 1 at distance 0 for a known face, and to 1 at
        twice the threshold for "unknown".
        """
        e = _check_embedding(embedding)
        names, matrix = self._index
        if not names:
            return Identity(name=UNKNOWN, confidence=1.0, distance=math.inf, stamp_s=stamp_s)
        d = np.linalg.norm(matrix - e, axis=1)
        i = int(np.argmin(d))
        dist = float(d[i])
        if dist <= self.threshold:
            conf = 0.5 + 0.5 * (self.threshold - dist) / self.threshold
            return Identity(name=names[i], confidence=float(conf), distance=dist, stamp_s=stamp_s)
        conf = min(1.0, 0.5 + 0.5 * (dist - self.threshold) / self.threshold)
        return Identity(name=UNKNOWN, confidence=float(conf), distance=dist, stamp_s=stamp_s)


class FacePipeline:
    """Detect, embed and identify every face in an RGB image."""

    def __init__(
        self,
        recognizer: FaceRecognizer,
        *,
        detector: FaceDetector | None = None,
        embedder: FaceEmbedder | None = None,
    ) -> None:
        self.recognizer = recognizer
        self.detector = detector or FaceDetector()
        self.embedder = embedder or FaceEmbedder()

    def recognise(self, rgb: npt.NDArray[np.uint8], *, stamp_s: float = 0.0) -> list[RecognisedFace]:
        out = []
        for box in self.detector.detect(rgb):
            emb = self.embedder.embed(rgb, box)
            out.append(
                RecognisedFace(
                    box=box, embedding=emb, identity=self.recognizer.identify(emb, stamp_s=stamp_s)
                )
            )
        return out
