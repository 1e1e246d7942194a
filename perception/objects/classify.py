"""Region classifiers: image crops -> (map class or None, probability, model label).

- :class:`ImageNetRegionClassifier`: EfficientNet-Lite0 softmax, summed over the ImageNet
  synsets that the semantic table maps to each class.
- :class:`FeatureHeadClassifier`: a linear softmax head on EfficientNet's penultimate
  features, trained on labelled crops (``fit_linear_head``); its classes are map classes
  plus ``"background"``. This is how the CNN is adapted to a new domain such as the
  simulator's untextured renders (the ImageNet head does not recognise them).
- :class:`OnnxClassifier`: any ONNX classifier, input ``(N, 3, S, S)`` float32 RGB in
  [0, 1], output ``(N, C)`` logits, labels from a file; labels go through the semantic
  table (or are map classes themselves).
"""

from __future__ import annotations

import gzip
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import numpy.typing as npt

from .efficientnet import EfficientNetLite0, ModelError
from .labels import SemanticTable, imagenet_labels
from .onnx_plugin import open_onnx_plugin

BACKGROUND = "background"
Crop = npt.NDArray[np.uint8]


@dataclass(frozen=True)
class RegionLabel:
    """The class a crop shows: ``semantic_class`` None = nothing the map knows."""

    semantic_class: str | None
    probability: float
    label: str


class RegionClassifier(Protocol):
    name: str

    def classify(self, crops: list[Crop]) -> list[RegionLabel]:
        """One label per RGB uint8 crop."""
        ...


def _softmax(z: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
    z = np.asarray(z, np.float64)
    e = np.exp(z - z.max(axis=1, keepdims=True))
    out: npt.NDArray[np.float64] = e / e.sum(axis=1, keepdims=True)
    return out


class ImageNetRegionClassifier:
    """ImageNet probabilities pooled per map class; below ``min_probability`` -> None."""

    name = "imagenet"

    def __init__(self, net: EfficientNetLite0, table: SemanticTable, *, min_probability: float = 0.2) -> None:
        self.net, self.table, self.min_probability = net, table, min_probability
        self._index = table.imagenet_indices()
        self._names = imagenet_labels()[1]

    def classify(self, crops: list[Crop]) -> list[RegionLabel]:
        if not crops:
            return []
        p = self.net.probabilities(crops)
        out = []
        for row in p:
            scores = {c: float(row[idx].sum()) for c, idx in self._index.items() if idx}
            best = max(scores, key=lambda c: scores[c])
            label = self._names[int(np.argmax(row))]
            ok = scores[best] >= self.min_probability
            out.append(RegionLabel(best if ok else None, scores[best], label))
        return out


@dataclass(frozen=True)
class LinearHead:
    """Softmax regression on standardised features: ``p = softmax(((f - mean) / std) @ W + b)``.
    W float32 (D, C), b (C,), ``classes`` C names (``"background"`` allowed)."""

    classes: tuple[str, ...]
    weights: npt.NDArray[np.float32]
    bias: npt.NDArray[np.float32]
    mean: npt.NDArray[np.float32]
    std: npt.NDArray[np.float32]
    meta: dict[str, object]

    def probabilities(self, features: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
        x = (np.asarray(features, np.float32) - self.mean) / self.std
        return _softmax(x @ self.weights + self.bias)

    def save(self, path: str | Path) -> Path:
        p = Path(path)
        doc = {
            "classes": list(self.classes),
            "weights": np.round(self.weights, 5).tolist(),
            "bias": np.round(self.bias, 5).tolist(),
            "mean": np.round(self.mean, 5).tolist(),
            "std": np.round(self.std, 5).tolist(),
            "meta": self.meta,
        }
        with gzip.open(p, "wt", encoding="utf-8") as f:
            json.dump(doc, f, separators=(",", ":"))
        return p

    @classmethod
    def load(cls, path: str | Path) -> LinearHead:
        p = Path(path)
        try:
            with gzip.open(p, "rt", encoding="utf-8") as f:
                d = json.load(f)
            head = cls(
                tuple(d["classes"]),
                np.asarray(d["weights"], np.float32),
                np.asarray(d["bias"], np.float32),
                np.asarray(d["mean"], np.float32),
                np.asarray(d["std"], np.float32),
                dict(d.get("meta", {})),
            )
        except (OSError, ValueError, KeyError, TypeError, EOFError) as exc:
            raise ModelError(f"cannot read the classifier head {p}: {exc}") from exc
        c = len(head.classes)
        if head.weights.ndim != 2 or head.weights.shape[1] != c or head.bias.shape != (c,):
            raise ModelError(f"{p}: inconsistent head shapes {head.weights.shape} / {head.bias.shape}")
        return head


def fit_linear_head(
    features: npt.NDArray[np.floating],
    labels: list[str],
    *,
    l2: float = 1e-3,
    iterations: int = 400,
    learning_rate: float = 0.05,
    seed: int = 0,
) -> LinearHead:
    """Train a :class:`LinearHead` by full-batch Adam on cross-entropy + ``l2`` weight decay;
    classes are weighted inversely to their frequency. Deterministic for a given ``seed``."""
    x = np.asarray(features, np.float64)
    if x.ndim != 2 or len(x) != len(labels) or len(x) < 2:
        raise ValueError(f"need (N, D) features and N labels, got {x.shape} and {len(labels)}")
    classes = tuple(sorted(set(labels)))
    y = np.array([classes.index(s) for s in labels])
    mean, std = x.mean(axis=0), x.std(axis=0) + 1e-3
    xs = (x - mean) / std
    n, d = xs.shape
    c = len(classes)
    counts = np.bincount(y, minlength=c).astype(np.float64)
    sample_w = (n / (c * counts))[y]
    rng = np.random.default_rng(seed)
    w = rng.normal(0, 0.01, (d, c))
    b = np.zeros(c)
    onehot = np.eye(c)[y]
    m_w, v_w, m_b, v_b = np.zeros_like(w), np.zeros_like(w), np.zeros_like(b), np.zeros_like(b)
    for t in range(1, iterations + 1):
        p = _softmax(xs @ w + b)
        g = (p - onehot) * sample_w[:, None] / n
        gw, gb = xs.T @ g + l2 * w, g.sum(axis=0)
        for param, grad, m, v in ((w, gw, m_w, v_w), (b, gb, m_b, v_b)):
            m *= 0.9
            m += 0.1 * grad
            v *= 0.999
            v += 0.001 * grad**2
            param -= learning_rate * (m / (1 - 0.9**t)) / (np.sqrt(v / (1 - 0.999**t)) + 1e-8)
    acc = float((np.argmax(xs @ w + b, axis=1) == y).mean())
    return LinearHead(
        classes,
        w.astype(np.float32),
        b.astype(np.float32),
        mean.astype(np.float32),
        std.astype(np.float32),
        {
            "train_accuracy": acc,
            "n_train": int(n),
            "per_class": {k: int(v) for k, v in zip(classes, counts, strict=True)},
        },
    )


class FeatureHeadClassifier:
    """EfficientNet features + a :class:`LinearHead`; ``"background"`` or a probability
    below ``min_probability`` -> None."""

    name = "efficientnet+head"

    def __init__(self, net: EfficientNetLite0, head: LinearHead, *, min_probability: float = 0.5) -> None:
        self.net, self.head, self.min_probability = net, head, min_probability

    def classify(self, crops: list[Crop]) -> list[RegionLabel]:
        if not crops:
            return []
        p = self.head.probabilities(self.net.features(list(crops)))
        out = []
        for row in p:
            k = int(np.argmax(row))
            cls = self.head.classes[k]
            ok = cls != BACKGROUND and row[k] >= self.min_probability
            out.append(RegionLabel(cls if ok else None, float(row[k]), cls))
        return out


class OnnxClassifier:
    """A plug-in ONNX classifier (see the module docstring)."""

    def __init__(
        self,
        path: str | Path,
        labels: list[str] | tuple[str, ...] | str | Path,
        table: SemanticTable,
        *,
        min_probability: float = 0.3,
        threads: int = 1,
    ) -> None:
        self.path = Path(path)
        self.name = f"onnx:{self.path.name}"
        plugin = open_onnx_plugin(self.path, labels, kind="classifier", threads=threads)
        self.labels, self._session, self._input = plugin.labels, plugin.session, plugin.input_name
        self.input_hw = plugin.input_hw
        mapping = {**table.imagenet, **table.coco}
        self._to_class = [mapping.get(lab, lab if lab in table.classes else None) for lab in self.labels]
        self.min_probability = min_probability

    def classify(self, crops: list[Crop]) -> list[RegionLabel]:
        import cv2

        if not crops:
            return []
        h, w = self.input_hw
        x = np.stack([cv2.resize(c, (w, h)).astype(np.float32).transpose(2, 0, 1) / 255.0 for c in crops])
        (logits,) = self._session.run(None, {self._input: x})
        p = _softmax(np.asarray(logits))
        if p.shape[1] != len(self.labels):
            raise ModelError(f"{self.path}: {p.shape[1]} outputs but {len(self.labels)} labels")
        out = []
        for row in p:
            k = int(np.argmax(row))
            cls = self._to_class[k]
            ok = cls is not None and row[k] >= self.min_probability
            out.append(RegionLabel(cls if ok else None, float(row[k]), self.labels[k]))
        return out
