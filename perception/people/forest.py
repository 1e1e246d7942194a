"""A random forest stored as plain arrays (gzipped JSON), evaluated with numpy.

Trained with scikit-learn (only the training needs it); shipped without pickle, so loading a
model file runs no code. A SHA-256 of the model file is stored beside it in a small JSON
metadata file and checked at load time.
"""

from __future__ import annotations

import gzip
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .types import PeopleInputError

FORMAT = "hri-forest-v1"


class ModelFileError(PeopleInputError):
    """A model file is missing, corrupt, or does not match its recorded checksum."""


@dataclass(frozen=True)
class _Tree:
    feature: npt.NDArray[np.int64]  # (nodes,), -1 at leaves
    threshold: npt.NDArray[np.float64]
    left: npt.NDArray[np.int64]
    right: npt.NDArray[np.int64]
    p_positive: npt.NDArray[np.float64]  # (nodes,), fraction of positive samples at a leaf


@dataclass(frozen=True, eq=False)
class Forest:
    """Binary random forest: ``predict_proba(X)`` averages the trees' leaf probabilities,
    exactly as scikit-learn's RandomForestClassifier does."""

    trees: tuple[_Tree, ...]
    n_features: int
    feature_names: tuple[str, ...]
    threshold: float
    """Decision threshold on the probability (chosen at training time)."""
    _feature: npt.NDArray[np.int64] = field(init=False, repr=False)
    _threshold: npt.NDArray[np.float64] = field(init=False, repr=False)
    _left: npt.NDArray[np.int64] = field(init=False, repr=False)
    _right: npt.NDArray[np.int64] = field(init=False, repr=False)
    _p: npt.NDArray[np.float64] = field(init=False, repr=False)
    _roots: npt.NDArray[np.int64] = field(init=False, repr=False)
    _depth: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # All trees in one flat node table so that every sample walks every tree at once.
        offsets = np.cumsum([0] + [t.feature.size for t in self.trees[:-1]])
        feature = np.concatenate([t.feature for t in self.trees])
        left = np.concatenate(
            [np.where(t.left >= 0, t.left + o, -1) for t, o in zip(self.trees, offsets, strict=True)]
        )
        right = np.concatenate(
            [np.where(t.right >= 0, t.right + o, -1) for t, o in zip(self.trees, offsets, strict=True)]
        )
        leaf = feature < 0
        # Leaves point to themselves, so extra iterations are no-ops.
        idx = np.arange(feature.size)
        object.__setattr__(self, "_feature", np.where(leaf, 0, feature))
        object.__setattr__(self, "_threshold", np.concatenate([t.threshold for t in self.trees]))
        object.__setattr__(self, "_left", np.where(leaf, idx, left))
        object.__setattr__(self, "_right", np.where(leaf, idx, right))
        object.__setattr__(self, "_p", np.concatenate([t.p_positive for t in self.trees]))
        object.__setattr__(self, "_roots", offsets.astype(np.int64))
        object.__setattr__(self, "_depth", max(_depth(t) for t in self.trees) if self.trees else 0)

    def predict_proba(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Probability of the positive class for each row of ``x`` (N, n_features)."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_features:
            raise PeopleInputError(f"expected features of shape (N, {self.n_features}), got {x.shape}")
        if x.shape[0] == 0 or not self.trees:
            return np.zeros(x.shape[0])
        # scikit-learn compares float32 features against float64 thresholds.
        x = x.astype(np.float32).astype(np.float64)
        node = np.broadcast_to(self._roots, (x.shape[0], self._roots.size)).copy()
        rows = np.arange(x.shape[0])[:, None]
        for _ in range(self._depth):
            go_left = x[rows, self._feature[node]] <= self._threshold[node]
            node = np.where(go_left, self._left[node], self._right[node])
        return np.asarray(self._p[node].mean(axis=1), dtype=np.float64)

    def predict(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        return self.predict_proba(x) >= self.threshold


def _depth(tree: _Tree) -> int:
    depth = np.zeros(tree.feature.size, dtype=np.int64)
    for i in range(tree.feature.size):  # children always follow their parent
        for child in (tree.left[i], tree.right[i]):
            if child >= 0:
                depth[child] = depth[i] + 1
    return int(depth.max())


def forest_from_sklearn(model: Any, *, feature_names: tuple[str, ...], threshold: float) -> Forest:
    """Convert a fitted binary ``sklearn.ensemble.RandomForestClassifier``."""
    if list(model.classes_) != [0, 1] and list(model.classes_) != [False, True]:
        raise ValueError(f"expected classes [0, 1], got {model.classes_}")
    trees = []
    for est in model.estimators_:
        t = est.tree_
        value = t.value[:, 0, :].astype(np.float64)
        p = value[:, 1] / np.maximum(value.sum(axis=1), 1e-300)
        trees.append(
            _Tree(
                feature=t.feature.astype(np.int64),
                threshold=t.threshold.astype(np.float64),
                left=t.children_left.astype(np.int64),
                right=t.children_right.astype(np.int64),
                p_positive=p,
            )
        )
    return Forest(tuple(trees), len(feature_names), feature_names, float(threshold))


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def meta_path_for(path: Path) -> Path:
    """``leg_forest.json.gz`` -> ``leg_forest.meta.json``."""
    return path.with_name(path.name.split(".")[0] + ".meta.json")


def save_forest(forest: Forest, path: Path, *, meta: dict[str, Any]) -> str:
    """Write the forest to ``path`` (gzipped JSON) and metadata with its SHA-256 beside it.

    Returns the SHA-256. The gzip header carries no timestamp, so equal forests give
    byte-identical files.
    """
    doc = {
        "format": FORMAT,
        "n_features": forest.n_features,
        "feature_names": list(forest.feature_names),
        "threshold": forest.threshold,
        "trees": [
            {
                "feature": t.feature.tolist(),
                # Thresholds in full precision: rounding could flip decisions near a split.
                "threshold": np.where(t.feature >= 0, t.threshold, 0.0).tolist(),
                "left": t.left.tolist(),
                "right": t.right.tolist(),
                "p": [round(v, 6) for v in t.p_positive.tolist()],
            }
            for t in forest.trees
        ],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    raw = json.dumps(doc, separators=(",", ":")).encode()
    with path.open("wb") as fh, gzip.GzipFile(fileobj=fh, mode="wb", mtime=0, filename="") as gz:
        gz.write(raw)
    digest = _sha256(path)
    meta_path_for(path).write_text(
        json.dumps({**meta, "model_file": path.name, "sha256": digest}, indent=2) + "\n"
    )
    return digest


def load_forest(path: Path, *, check_sha256: bool = True) -> tuple[Forest, dict[str, Any]]:
    """Load a forest written by :func:`save_forest`, verifying the SHA-256 in its metadata."""
    if not path.is_file():
        raise ModelFileError(f"model file not found: {path} (rebuild it with `hri people train-laser`)")
    meta_file = meta_path_for(path)
    meta: dict[str, Any] = json.loads(meta_file.read_text()) if meta_file.is_file() else {}
    if check_sha256:
        if "sha256" not in meta:
            raise ModelFileError(f"no checksum for {path.name}: expected {meta_file.name} beside it")
        digest = _sha256(path)
        if digest != meta["sha256"]:
            raise ModelFileError(f"{path.name} does not match its SHA-256 in {meta_file.name}")
    try:
        doc = json.loads(gzip.decompress(path.read_bytes()))
    except (OSError, ValueError) as exc:
        raise ModelFileError(f"cannot read model file {path}: {exc}") from exc
    if doc.get("format") != FORMAT:
        raise ModelFileError(f"{path.name}: unknown format {doc.get('format')!r}, expected {FORMAT}")
    trees = tuple(
        _Tree(
            feature=np.asarray(t["feature"], dtype=np.int64),
            threshold=np.asarray(t["threshold"], dtype=np.float64),
            left=np.asarray(t["left"], dtype=np.int64),
            right=np.asarray(t["right"], dtype=np.int64),
            p_positive=np.asarray(t["p"], dtype=np.float64),
        )
        for t in doc["trees"]
    )
    return Forest(trees, int(doc["n_features"]), tuple(doc["feature_names"]), float(doc["threshold"])), meta
