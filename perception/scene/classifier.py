"""Calibrated classifiers (linear SVM, k-NN) stored as plain arrays, and block CV folds.

Scores: a linear SVM's decision values (scikit-learn ``LinearSVC``, one-vs-rest) or k-NN's
smoothed log vote fractions. Probabilities: a multinomial logistic regression on those scores,
fitted on out-of-fold scores from block folds (so the calibration never sees the scores of
frames its SVM was trained on). Everything the prediction needs is numpy arrays, which
:mod:`perception.scene.model` saves without pickle.

Cross-validation folds are built from blocks of ``block`` consecutive frames of a sequence,
so neighbouring (near-duplicate) frames never sit on both sides of a split.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

ClassifierKind = Literal["svm", "knn"]


def block_groups(
    sequences: Sequence[str], indices: Sequence[int], *, block: int = 30
) -> npt.NDArray[np.int64]:
    """A group id per frame: (sequence, index // block)."""
    keys = [f"{s}\x00{i // block}" for s, i in zip(sequences, indices, strict=True)]
    _, ids = np.unique(np.array(keys), return_inverse=True)
    return ids.astype(np.int64)


def block_folds(
    groups: npt.NDArray[np.int64], *, n_splits: int = 5, seed: int = 0
) -> list[tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]]:
    """(train, test) index pairs; each group lands in one test fold (groups shuffled, seeded)."""
    uniq = np.unique(groups)
    if len(uniq) < 2:
        raise ValueError(f"need at least 2 blocks of frames for cross-validation, got {len(uniq)}")
    k = min(n_splits, len(uniq))
    perm = np.random.default_rng(seed).permutation(uniq)
    fold_of = {int(g): i % k for i, g in enumerate(perm)}
    f = np.array([fold_of[int(g)] for g in groups])
    return [(np.flatnonzero(f != i), np.flatnonzero(f == i)) for i in range(k)]


@dataclass(frozen=True, kw_only=True)
class ClassifierParams:
    kind: ClassifierKind = "svm"
    c: float = 1.0  # SVM regularisation
    #: scale every feature to unit variance first (on the sim study: 0.70 vs 0.38-0.73 held-out
    #: accuracy without, depending on C); off, the SVM sees the Hellinger + L2 vectors as they are
    standardise: bool = True
    k: int = 7  # neighbours for k-NN
    calibration_folds: int = 3
    seed: int = 0
    #: liblinear's iteration cap and formulation ("auto": dual when features outnumber frames).
    #: On standardised pyramids the primal solver takes 20-180 s per fit at ~300-1260 values
    #: (1260 frames) and the dual one reaches the cap: the study uses (200, True), see
    #: :meth:`perception.scene.study.StudyConfig.standard`
    max_iter: int = 2000
    dual: bool | str = "auto"

    def __post_init__(self) -> None:
        if self.kind not in ("svm", "knn"):
            raise ValueError(f"classifier must be 'svm' or 'knn', got {self.kind!r}")
        if not (self.c > 0 and self.k >= 1 and self.calibration_folds >= 2):
            raise ValueError("need c > 0, k >= 1 and calibration_folds >= 2")


@dataclass(frozen=True, kw_only=True)
class CalibratedClassifier:
    """``arrays``: mean/scale (standardisation), svm coef/intercept or knn train_x/train_y,
    calib_coef (C, C) / calib_intercept (C,)."""

    kind: ClassifierKind
    classes: tuple[str, ...]
    arrays: dict[str, npt.NDArray[np.float64]] = field(repr=False)
    k: int = 7
    #: from training only (not saved): out-of-fold calibrated probabilities (N, C) of the
    #: training frames and their accuracy, the block-fold CV estimate; None without folds
    oof_proba: npt.NDArray[np.float64] | None = field(default=None, repr=False)
    cv_accuracy: float | None = None

    def _standardise(self, x: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
        return (np.asarray(x, np.float64) - self.arrays["mean"]) / self.arrays["scale"]

    def scores(self, x: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
        """(N, C) uncalibrated scores."""
        z = self._standardise(np.atleast_2d(x))
        if self.kind == "svm":
            s = z @ self.arrays["coef"].T + self.arrays["intercept"]
            return s if s.shape[1] > 1 else np.hstack([-s, s])
        return _knn_scores(
            z, self.arrays["train_x"], self.arrays["train_y"].astype(np.int64), self.k, len(self.classes)
        )

    def predict_proba(self, x: npt.NDArray[np.floating]) -> npt.NDArray[np.float64]:
        """(N, C) calibrated probabilities, columns in ``classes`` order."""
        s = self.scores(x)
        logits = s @ self.arrays["calib_coef"].T + self.arrays["calib_intercept"]
        return _softmax(logits)

    def predict(self, x: npt.NDArray[np.floating]) -> list[str]:
        return [self.classes[i] for i in np.argmax(self.predict_proba(x), axis=1)]


def _softmax(z: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    z = z - z.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def _knn_scores(
    z: npt.NDArray[np.float64],
    train: npt.NDArray[np.float64],
    labels: npt.NDArray[np.int64],
    k: int,
    n_classes: int,
) -> npt.NDArray[np.float64]:
    d = np.einsum("ij,ij->i", z, z)[:, None] - 2 * z @ train.T + np.einsum("ij,ij->i", train, train)[None, :]
    kk = min(k, train.shape[0])
    nearest = np.argpartition(d, kk - 1, axis=1)[:, :kk]
    votes = np.zeros((len(z), n_classes))
    np.add.at(votes, (np.repeat(np.arange(len(z)), kk), labels[nearest].ravel()), 1.0)
    return np.log((votes + 0.5) / (kk + 0.5 * n_classes))


def _fit_raw(
    x: npt.NDArray[np.float64], y: npt.NDArray[np.int64], n_classes: int, params: ClassifierParams
) -> dict[str, npt.NDArray[np.float64]]:
    if params.standardise:
        mean = x.mean(axis=0)
        scale = x.std(axis=0)
        scale[scale < 1e-8] = 1.0
    else:
        mean, scale = np.zeros(x.shape[1]), np.ones(x.shape[1])
    z = (x - mean) / scale
    out = {"mean": mean, "scale": scale}
    if params.kind == "svm":
        from sklearn.svm import LinearSVC

        svm = LinearSVC(C=params.c, random_state=params.seed, max_iter=params.max_iter, dual=params.dual)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # ConvergenceWarning on separable data is harmless here
            svm.fit(z, y)
        coef, icpt = svm.coef_.astype(np.float64), svm.intercept_.astype(np.float64)
        if len(svm.classes_) != n_classes:  # a training fold lacked a class: it never wins
            full_c = np.zeros((n_classes, z.shape[1]))
            full_i = np.full(n_classes, -10.0)
            rows = svm.classes_ if coef.shape[0] > 1 else svm.classes_[1:]
            full_c[rows], full_i[rows] = coef, icpt
            if coef.shape[0] == 1:
                full_c[svm.classes_[0]], full_i[svm.classes_[0]] = -coef[0], -icpt[0]
            coef, icpt = full_c, full_i
        out.update({"coef": coef, "intercept": icpt})
    else:
        out.update({"train_x": z, "train_y": y.astype(np.float64)})
    return out


def fit_classifier(
    x: npt.NDArray[np.floating],
    labels: Sequence[str],
    *,
    groups: npt.NDArray[np.int64],
    classes: Sequence[str] | None = None,
    params: ClassifierParams | None = None,
) -> CalibratedClassifier:
    """Train on descriptors (N, d) with string labels; ``groups`` (N,) are CV blocks."""
    from sklearn.linear_model import LogisticRegression

    p = params or ClassifierParams()
    cls = tuple(classes) if classes is not None else tuple(sorted(set(labels)))
    index = {c: i for i, c in enumerate(cls)}
    y = np.array([index[s] for s in labels], np.int64)
    xf = np.asarray(x, np.float64)
    if len(np.unique(y)) < 2:
        raise ValueError(f"need at least 2 classes to train, got {sorted(set(labels))}")
    final = CalibratedClassifier(kind=p.kind, classes=cls, arrays=_fit_raw(xf, y, len(cls), p), k=p.k)
    # out-of-fold scores for the calibration
    oof = np.zeros((len(y), len(cls)))
    try:
        folds = block_folds(groups, n_splits=p.calibration_folds, seed=p.seed)
    except ValueError:
        folds = []
    for train, test in folds:
        if len(np.unique(y[train])) < 2:
            folds = []
            break
        raw = _fit_raw(xf[train], y[train], len(cls), p)
        part = CalibratedClassifier(kind=p.kind, classes=cls, arrays=raw, k=p.k)
        oof[test] = part.scores(xf[test])
    have_cv = bool(folds)
    if not folds:  # too few blocks: calibrate on the training scores (over-confident)
        oof = final.scores(xf)
    lr = LogisticRegression(C=1.0, max_iter=1000)
    lr.fit(oof, y)
    coef = np.zeros((len(cls), len(cls)))
    icpt = np.zeros(len(cls))
    if lr.coef_.shape[0] == 1:  # binary: sklearn gives one row for class 1
        coef[lr.classes_[1]], icpt[lr.classes_[1]] = lr.coef_[0], lr.intercept_[0]
    else:
        coef[lr.classes_], icpt[lr.classes_] = lr.coef_, lr.intercept_
    arrays = dict(final.arrays)
    arrays.update({"calib_coef": coef, "calib_intercept": icpt})
    oof_proba = _softmax(oof @ coef.T + icpt) if have_cv else None
    cv = float(np.mean(np.argmax(oof_proba, axis=1) == y)) if oof_proba is not None else None
    return CalibratedClassifier(
        kind=p.kind, classes=cls, arrays=arrays, k=p.k, oof_proba=oof_proba, cv_accuracy=cv
    )
