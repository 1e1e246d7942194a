"""A trained scene classifier: descriptors (with dictionaries), a combination rule and
calibrated classifiers; saved as one ``.npz`` of plain arrays (no pickle) with a JSON header.

Combination of several descriptors:
- ``dlc`` (descriptor-level): each descriptor post-processed (Hellinger + L2), concatenated,
  one classifier.
- ``clc`` (classifier-level): one classifier per descriptor; probabilities combined by the
  product rule (mean of log-probabilities, renormalised).
A single descriptor is ``dlc`` of one.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from .bovw import VisualDictionary
from .classifier import CalibratedClassifier, ClassifierParams, block_groups, fit_classifier
from .dataset import SceneDataset, load_frame
from .descriptors import DescriptorSpec, ExtractParams, FittedDescriptor, FrameLike, FrameView, postprocess
from .local3d import CloudParams

FORMAT = "hri-scene-model"
FORMAT_VERSION = 1
Combination = Literal["dlc", "clc"]


class ModelFileError(ValueError):
    """A model file is missing, damaged or of another format version; names the file."""


@dataclass(frozen=True)
class Prediction:
    label: str
    probabilities: dict[str, float]


@dataclass(frozen=True, kw_only=True)
class SceneModel:
    descriptors: tuple[FittedDescriptor, ...]
    classifiers: tuple[CalibratedClassifier, ...]
    combination: Combination
    classes: tuple[str, ...]
    params: ExtractParams = field(default_factory=ExtractParams)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def needs_depth(self) -> bool:
        return any(d.spec.needs_depth for d in self.descriptors)

    @property
    def name(self) -> str:
        names = "+".join(d.spec.name for d in self.descriptors)
        return names if len(self.descriptors) == 1 else f"{self.combination}({names})"

    def vectors(self, frame: FrameLike) -> list[npt.NDArray[np.float32]]:
        view = FrameView(frame, self.params)
        return [postprocess(d.compute(view)) for d in self.descriptors]

    def proba_from_vectors(self, vectors: Sequence[npt.NDArray[np.float32]]) -> npt.NDArray[np.float64]:
        """(N, C) probabilities from per-descriptor vector stacks [(N, d_i)]."""
        if self.combination == "dlc":
            return self.classifiers[0].predict_proba(np.hstack([np.atleast_2d(v) for v in vectors]))
        logp = sum(
            np.log(np.clip(c.predict_proba(np.atleast_2d(v)), 1e-12, 1.0))
            for c, v in zip(self.classifiers, vectors, strict=True)
        )
        z = np.asarray(logp) / len(self.classifiers)
        z = np.exp(z - z.max(axis=1, keepdims=True))
        return z / z.sum(axis=1, keepdims=True)

    def predict(self, frame: FrameLike) -> Prediction:
        """Room label and calibrated probabilities for one frame."""
        p = self.proba_from_vectors(self.vectors(frame))[0]
        return Prediction(
            self.classes[int(np.argmax(p))], {c: float(v) for c, v in zip(self.classes, p, strict=True)}
        )

    # --- persistence -------------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        arrays: dict[str, npt.NDArray[Any]] = {}
        for i, d in enumerate(self.descriptors):
            if d.dictionary is not None:
                arrays[f"d{i}.centers"] = d.dictionary.centers
        for i, c in enumerate(self.classifiers):
            for k, v in c.arrays.items():
                arrays[f"c{i}.{k}"] = np.asarray(v, np.float32 if k == "train_x" else np.float64)
        cp = self.params.cloud
        header = {
            "format": FORMAT, "version": FORMAT_VERSION, "combination": self.combination,
            "classes": list(self.classes), "descriptors": [d.spec.name for d in self.descriptors],
            "classifiers": [{"kind": c.kind, "k": c.k} for c in self.classifiers],
            "params": {"step_px": self.params.step_px, "size_px": self.params.size_px,
                       "depth_size_px": self.params.depth_size_px, "depth_encoding": self.params.depth_encoding,
                       "sift_scale": self.params.sift_scale,
                       "cloud": {"voxel_m": cp.voxel_m, "keypoint_voxel_m": cp.keypoint_voxel_m,
                                 "radius_m": cp.radius_m, "max_points": cp.max_points}},
            "info": self.info,
        }  # fmt: skip
        arrays["header"] = np.frombuffer(json.dumps(header).encode(), np.uint8)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as f:
            np.savez_compressed(f, **arrays)  # type: ignore[arg-type]
        return path

    @classmethod
    def load(cls, path: str | Path) -> SceneModel:
        path = Path(path)
        if not path.is_file():
            raise ModelFileError(f"{path}: model file not found")
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
            header = json.loads(data.pop("header").tobytes().decode())
        except Exception as exc:  # zip, npz or JSON damage all mean the same to the user
            raise ModelFileError(f"{path}: not a scene model file ({type(exc).__name__}: {exc})") from exc
        if header.get("format") != FORMAT:
            raise ModelFileError(f"{path}: not a scene model file (format {header.get('format')!r})")
        if header.get("version") != FORMAT_VERSION:
            raise ModelFileError(
                f"{path}: scene model format version {header.get('version')!r}, this code reads version "
                f"{FORMAT_VERSION}; retrain it with `hri scene train`"
            )
        try:
            p = header["params"]
            params = ExtractParams(  # files from before the depth options: what they were made with
                step_px=p["step_px"], size_px=p["size_px"], depth_size_px=p.get("depth_size_px", p["size_px"]),
                depth_encoding=p.get("depth_encoding", "linear"), sift_scale=p.get("sift_scale", 1.0),
                cloud=CloudParams(**p["cloud"]),
            )  # fmt: skip
            descs = []
            for i, name in enumerate(header["descriptors"]):
                spec = DescriptorSpec.parse(name)
                centers = data.get(f"d{i}.centers")
                descs.append(
                    FittedDescriptor(
                        spec, None if centers is None else VisualDictionary(centers.astype(np.float32))
                    )
                )
            classes = tuple(header["classes"])
            clfs = []
            for i, c in enumerate(header["classifiers"]):
                prefix = f"c{i}."
                arr = {
                    k[len(prefix) :]: v.astype(np.float64) for k, v in data.items() if k.startswith(prefix)
                }
                clfs.append(CalibratedClassifier(kind=c["kind"], classes=classes, arrays=arr, k=int(c["k"])))
            return cls(
                descriptors=tuple(descs), classifiers=tuple(clfs), combination=header["combination"],
                classes=classes, params=params, info=header.get("info", {}),
            )  # fmt: skip
        except (KeyError, ValueError, TypeError) as exc:
            raise ModelFileError(f"{path}: damaged scene model ({exc})") from exc


def train_model(
    dataset: SceneDataset,
    specs: Sequence[DescriptorSpec],
    *,
    combination: Combination = "dlc",
    classifier: ClassifierParams | None = None,
    params: ExtractParams | None = None,
    seed: int = 0,
    dictionary_frames: int = 120,
    progress: Callable[[int, int], None] | None = None,
) -> SceneModel:
    """Fit dictionaries (k-means over the local features of at most ``dictionary_frames``
    frames, seeded) and classifiers on ``dataset``; the same protocol as the study."""
    from .study import build_bank, vectors_for

    if not specs:
        raise ValueError("no descriptors given")
    if any(s.needs_depth for s in specs) and not dataset.has_depth:
        from .dataset import SceneDataError

        need = ", ".join(s.name for s in specs if s.needs_depth)
        raise SceneDataError(f"{dataset.root}: some frames have no depth image, and {need} need depth")
    params = params or ExtractParams()
    clf = classifier or ClassifierParams(seed=seed)
    start = time.perf_counter()
    bank, dictionaries = build_bank(
        dataset, specs, np.arange(len(dataset)), params, dictionary_frames=dictionary_frames, seed=seed,
        progress=(lambda stage, d, t: progress(d, t) if stage == "features" else None) if progress else None,
    )  # fmt: skip
    fitted = [
        FittedDescriptor(s, None if s.is_global else dictionaries[(s.local_key, s.words)]) for s in specs
    ]
    vectors = [vectors_for(s, bank) for s in specs]
    labels = [s.label for s in dataset.samples]
    groups = block_groups([s.sequence for s in dataset.samples], [s.index for s in dataset.samples])
    classes = dataset.classes
    if combination == "dlc" or len(specs) == 1:
        clfs: tuple[CalibratedClassifier, ...] = (
            fit_classifier(np.hstack(vectors), labels, groups=groups, classes=classes, params=clf),
        )
        comb: Combination = "dlc"
    else:
        clfs = tuple(fit_classifier(v, labels, groups=groups, classes=classes, params=clf) for v in vectors)
        comb = "clc"
    first = load_frame(dataset.samples[0], with_depth=False).rgb
    info = {"image_size": [int(first.shape[1]), int(first.shape[0])], "frames": len(dataset),
            "train_s": round(time.perf_counter() - start, 1), "classifier": clf.kind, "seed": seed,
            "cv_accuracy": [c.cv_accuracy for c in clfs]}  # fmt: skip
    return SceneModel(
        descriptors=tuple(fitted),
        classifiers=clfs,
        combination=comb,
        classes=classes,
        params=params,
        info=info,
    )


def evaluate_model(
    model: SceneModel, dataset: SceneDataset, *, progress: Callable[[int, int], None] | None = None
) -> dict[str, Any]:
    """``accuracy``, ``per_class`` (recall per true class), ``confusion`` (rows true, columns
    predicted, in ``classes`` order), ``classes``, ``n`` and ``ms_per_frame``."""
    unknown = sorted({s.label for s in dataset.samples} - set(model.classes))
    if unknown:
        raise ValueError(f"dataset {dataset.root} has classes the model does not know: {unknown}")
    truth, pred = [], []
    start = time.perf_counter()
    for i, sample in enumerate(dataset.samples):
        frame = load_frame(sample, intrinsics=dataset.intrinsics, with_depth=model.needs_depth)
        if model.needs_depth and frame.depth_m is None:
            from .dataset import SceneDataError

            raise SceneDataError(f"{sample.rgb_path}: no depth image, and the model needs depth")
        pred.append(model.predict(frame).label)
        truth.append(sample.label)
        if progress is not None:
            progress(i + 1, len(dataset))
    elapsed = time.perf_counter() - start
    return scores_report(truth, pred, model.classes) | {
        "ms_per_frame": round(1000 * elapsed / max(len(truth), 1), 2)
    }


def scores_report(truth: Sequence[str], pred: Sequence[str], classes: Sequence[str]) -> dict[str, Any]:
    idx = {c: i for i, c in enumerate(classes)}
    conf = np.zeros((len(classes), len(classes)), np.int64)
    for t, p in zip(truth, pred, strict=True):
        conf[idx[t], idx[p]] += 1
    per_class = {
        c: (float(conf[i, i] / conf[i].sum()) if conf[i].sum() else None) for i, c in enumerate(classes)
    }
    n = int(conf.sum())
    return {"accuracy": float(np.trace(conf) / n) if n else 0.0, "per_class": per_class,
            "confusion": conf.tolist(), "classes": list(classes), "n": n}  # fmt: skip
