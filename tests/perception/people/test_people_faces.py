"""Faces on real photographs: Haar detection, dlib embeddings, recognition, the SQLite store.

Real, licence-clear faces available offline: NASA's portrait of astronaut Eileen Collins
(public domain, shipped in scikit-image as ``data.astronaut()``) and the US Navy portrait of
Grace Hopper (public domain, shipped in matplotlib's sample data). With one photo per person,
"recognition" here means: augmented views of the same photo (flip, crop, scale, brightness,
blur, noise) match their identity, and the other person's photo does not. It does not show
robustness to a different photo, pose or age of the same person.
"""

import sqlite3
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dlib", reason="optional extra: pip install dlib-bin face-recognition-models")
skimage_data = pytest.importorskip("skimage.data", reason="test images: pip install scikit-image")

import cv2  # noqa: E402

from perception.people.colour import ImageBox  # noqa: E402
from perception.people.face_store import FaceStore, FaceStoreError  # noqa: E402
from perception.people.faces import (  # noqa: E402
    FaceDetector,
    FaceEmbedder,
    FacePipeline,
    FaceRecognizer,
    face_model_paths,
)
from perception.people.types import PeopleInputError  # noqa: E402


@pytest.fixture(scope="module")
def photos() -> dict[str, np.ndarray]:
    cbook = pytest.importorskip("matplotlib.cbook", reason="Grace Hopper's portrait ships with matplotlib")
    bgr = cv2.imread(str(cbook.get_sample_data("grace_hopper.jpg", asfileobj=False)))
    assert bgr is not None
    return {"eileen": np.asarray(skimage_data.astronaut()), "grace": cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)}


@pytest.fixture(scope="module")
def embedder() -> FaceEmbedder:
    return FaceEmbedder()


def _augment(img: np.ndarray, kind: str, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    h, w = img.shape[:2]
    if kind == "flip":
        return np.ascontiguousarray(img[:, ::-1])
    if kind == "crop_scale":
        crop = img[h // 12 : h - h // 10, w // 10 : w - w // 14]
        return cv2.resize(crop, (int(crop.shape[1] * 0.8), int(crop.shape[0] * 0.8)))
    if kind == "bright":
        return np.clip(img.astype(np.float32) * 1.25 + 10, 0, 255).astype(np.uint8)
    if kind == "dark_blur":
        return cv2.GaussianBlur((img.astype(np.float32) * 0.7).astype(np.uint8), (5, 5), 1.5)
    if kind == "noise":
        return np.clip(img + rng.normal(0, 8, img.shape), 0, 255).astype(np.uint8)
    raise ValueError(kind)


def _embed_all(det: FaceDetector, emb: FaceEmbedder, img: np.ndarray) -> list[np.ndarray]:
    """The embedding of the largest detected face (what enrolment uses: Haar occasionally adds a
    small false face in the background of an augmented view)."""
    boxes = det.detect(img)
    if not boxes:
        return []
    box = max(boxes, key=lambda b: (b.u1 - b.u0) * (b.v1 - b.v0))
    return [emb.embed(img, box)]


def test_model_files_are_found_without_importing_the_package() -> None:
    import sys

    shape, resnet = face_model_paths()
    assert shape.name == "shape_predictor_5_face_landmarks.dat" and resnet.is_file()
    assert "face_recognition_models" not in sys.modules


def test_haar_finds_one_face_per_portrait(photos: dict[str, np.ndarray]) -> None:
    det = FaceDetector()
    for name, img in photos.items():
        boxes = det.detect(img)
        assert len(boxes) == 1, (name, boxes)
        assert boxes[0].u1 - boxes[0].u0 > 60
    assert det.detect(np.full((200, 200, 3), 127, dtype=np.uint8)) == []
    with pytest.raises(PeopleInputError, match="RGB uint8"):
        det.detect(np.zeros((10, 10), dtype=np.float32))


def test_enrol_recognise_and_unknown(
    photos: dict[str, np.ndarray], embedder: FaceEmbedder, tmp_path: Path
) -> None:
    det = FaceDetector()
    enrol_views = ("flip", "crop_scale", "bright")
    probe_views = ("dark_blur", "noise")
    store = FaceStore(tmp_path / "faces.db")
    for name, img in photos.items():
        embs = [e for v in enrol_views for e in _embed_all(det, embedder, _augment(img, v))]
        assert len(embs) == 3 and all(e.shape == (128,) for e in embs)
        store.enroll(name, embs)
    rec = FaceRecognizer(store.embeddings())
    assert rec.names == ["eileen", "grace"]
    for name, img in photos.items():
        for view in probe_views:
            (e,) = _embed_all(det, embedder, _augment(img, view, seed=3))
            ident = rec.identify(e, stamp_s=1.0)
            assert ident.name == name and ident.distance < 0.4 and ident.confidence > 0.6, (name, view, ident)
    # Grace is unknown to a recogniser that only enrolled Eileen (measured distance ~0.69).
    only_eileen = FaceRecognizer({"eileen": store.embeddings()["eileen"]})
    (e,) = _embed_all(det, embedder, photos["grace"])
    ident = only_eileen.identify(e)
    assert ident.name == "unknown" and not ident.known and ident.distance > 0.6
    assert FaceRecognizer().identify(e).name == "unknown"
    # The whole pipeline on the original photo.
    (face,) = FacePipeline(rec, detector=det, embedder=embedder).recognise(photos["eileen"])
    assert face.identity.name == "eileen"
    store.close()


def test_embedder_bad_input(embedder: FaceEmbedder) -> None:
    img = np.zeros((100, 100, 3), dtype=np.uint8)
    with pytest.raises(PeopleInputError, match="too small"):
        embedder.embed(img, ImageBox(u0=200, v0=200, u1=300, v1=300, score=1.0))
    with pytest.raises(PeopleInputError, match="128"):
        FaceRecognizer().identify(np.zeros(64))
    with pytest.raises(PeopleInputError, match="128"):
        FaceRecognizer({"a": np.full(128, np.nan)})


def test_store_survives_reopen_rename_delete(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "faces.db"
    rng = np.random.default_rng(0)
    e1, e2, e3 = rng.normal(size=(3, 128))
    with FaceStore(path) as store:
        store.enroll("postman", [e1, e2])
        store.enroll("doctor", [e3])
        store.enroll("postman", [e3])
        assert [(i.name, i.n_embeddings) for i in store.list()] == [("doctor", 1), ("postman", 3)]
    assert path.stat().st_mode & 0o077 == 0  # biometric data: owner only
    with FaceStore(path) as store:  # reopen: everything is still there
        embs = store.embeddings()
        assert np.allclose(embs["postman"][0], e1, atol=1e-6) and embs["postman"].shape == (3, 128)
        store.rename("postman", "deli man")
        with pytest.raises(FaceStoreError, match="already exists"):
            store.rename("deli man", "doctor")
        with pytest.raises(FaceStoreError, match="no enrolled"):
            store.rename("nobody", "x")
        store.delete("doctor")
        with pytest.raises(FaceStoreError, match="no enrolled"):
            store.delete("doctor")
        with pytest.raises(FaceStoreError, match="invalid"):
            store.enroll("unknown", [e1])
        with pytest.raises(FaceStoreError, match="shape"):
            store.enroll("x", [np.zeros(5)])
    with FaceStore(path) as store:
        assert [(i.name, i.n_embeddings) for i in store.list()] == [("deli man", 3)]
    con = sqlite3.connect(path)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert con.execute("SELECT COUNT(*) FROM embeddings").fetchone()[0] == 3  # cascade deleted
    con.close()
