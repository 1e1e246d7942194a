"""Calibrated classifiers (linear SVM, k-NN) stored as plain arrays, and block CV folds.

Scores: a linear SVM's decision values (one-vs-rest, the problem of scikit-learn's default
``LinearSVC``: squared hinge loss, L2 penalty, the intercept as a regularised constant feature;
solved exactly, see :func:`linear_svm`) or k-NN's smoothed log vote fractions. Probabilities: a multinomial logistic regression on those scores,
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
SvmSolver = Literal["exact", "liblinear"]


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
    #: "exact": the SVM problem solved to optimality by Newton steps on the N x N linear kernel
    #: (:func:`linear_svm`; 0.1-10 s per calibrated fit for 1260 frames at any size up to 42,500
    #: values). "liblinear": scikit-learn's ``LinearSVC`` on the same problem with the iteration
    #: cap and formulation below ("auto": dual when features outnumber frames), what models
    #: before this option used: on standardised pyramids it took 20-330 s per fit above ~300
    #: values and often stopped at the cap, unconverged
    solver: SvmSolver = "exact"
    max_iter: int = 2000
    dual: bool | str = "auto"

    def __post_init__(self) -> None:
        if self.kind not in ("svm", "knn"):
            raise ValueError(f"classifier must be 'svm' or 'knn', got {self.kind!r}")
        if not (self.c > 0 and self.k >= 1 and self.calibration_folds >= 2):
            raise ValueError("need c > 0, k >= 1 and calibration_folds >= 2")
        if self.solver not in ("exact", "liblinear"):
            raise ValueError(f"SVM solver must be 'exact' or 'liblinear', got {self.solver!r}")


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
        present, coef, icpt = (
            linear_svm(z, y, c=params.c) if params.solver == "exact" else _liblinear(z, y, params)
        )
        if len(present) != n_classes:  # a training fold lacked a class: it never wins
            full_c = np.zeros((n_classes, z.shape[1]))
            full_i = np.full(n_classes, -10.0)
            rows = present if coef.shape[0] > 1 else present[1:]
            full_c[rows], full_i[rows] = coef, icpt
            if coef.shape[0] == 1:
                full_c[present[0]], full_i[present[0]] = -coef[0], -icpt[0]
            coef, icpt = full_c, full_i
        out.update({"coef": coef, "intercept": icpt})
    else:
        out.update({"train_x": z, "train_y": y.astype(np.float64)})
    return out


def _liblinear(
    z: npt.NDArray[np.float64], y: npt.NDArray[np.int64], params: ClassifierParams
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    from sklearn.svm import LinearSVC

    svm = LinearSVC(C=params.c, random_state=params.seed, max_iter=params.max_iter, dual=params.dual)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ConvergenceWarning on separable data is harmless here
        svm.fit(z, y)
    return svm.classes_.astype(np.int64), svm.coef_.astype(np.float64), svm.intercept_.astype(np.float64)


def linear_svm(
    z: npt.NDArray[np.float64], y: npt.NDArray[np.int64], *, c: float = 1.0, intercept_scaling: float = 1.0
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """One-vs-rest linear SVMs, exact: per class, the minimiser of
    ``1/2 |[w, b/s]|^2 + c * sum_i max(0, 1 - y_i (w.z_i + b))^2`` (y_i = +-1, s =
    ``intercept_scaling``), the problem scikit-learn's default ``LinearSVC`` solves
    approximately. Returns (classes present, coef (K, d), intercept (K,)), with K = 1 (class
    ``classes[1]`` positive) for two classes, as ``LinearSVC`` does.

    How: on the set of frames inside the margin the objective is a ridge regression, so a
    Newton step is one linear solve (Chapelle, "Training a support vector machine in the
    primal", 2007); with an exact line search the steps end, after a handful, when the margin
    set no longer changes, which is the optimum. Above N/2 values the solves are on the N x N
    kernel Z Z^T + s^2 (w = Z^T beta; computed once for all classes), so the dimension d only
    enters once (N^2 d); below, on the (d+1) x (d+1) normal equations (N d^2 per step)."""
    classes = np.unique(y)
    if len(classes) < 2:
        raise ValueError(f"need at least 2 classes to train, got {len(classes)}")
    targets = [classes[1]] if len(classes) == 2 else list(classes)
    signs = [np.where(y == t, 1.0, -1.0) for t in targets]
    n, d = z.shape
    if 2 * (d + 1) <= n:
        design = np.hstack([z, np.full((n, 1), intercept_scaling)])
        ws = np.stack([_squared_hinge_newton(design, yb, c, kernel=False) for yb in signs])
        return classes, ws[:, :d], intercept_scaling * ws[:, d]
    gram = z @ z.T + intercept_scaling**2
    betas = np.stack([_squared_hinge_newton(gram, yb, c, kernel=True) for yb in signs])
    return classes, betas @ z, intercept_scaling**2 * betas.sum(axis=1)


def _squared_hinge_newton(
    a: npt.NDArray[np.float64], yb: npt.NDArray[np.float64], c: float, *, kernel: bool, max_steps: int = 200
) -> npt.NDArray[np.float64]:
    """Minimise ``1/2 |u|^2 + c sum max(0, 1 - y (A u))^2`` over u (``a`` = A, the design with
    its constant column) or, ``kernel``, ``1/2 beta.K.beta + c sum max(0, 1 - y (K beta))^2``
    over beta (``a`` = K); see :func:`linear_svm`. f below is the decision value per frame."""
    from scipy.linalg import LinAlgError, solve

    n = len(yb)
    u, f = np.zeros(a.shape[1]), np.zeros(n)
    active = np.ones(n, bool)
    ridge = 1.0 / (2.0 * c)
    last = c * n  # the objective at u = 0
    for _ in range(max_steps):
        idx = np.flatnonzero(active)
        target = np.zeros_like(u)
        if len(idx):  # the ridge regression on the frames inside the margin
            if kernel:
                lhs, rhs = a[np.ix_(idx, idx)], yb[idx]
            else:
                ai = a[idx]
                lhs, rhs = ai.T @ ai, ai.T @ yb[idx]
            lhs[np.diag_indices_from(lhs)] += ridge
            try:
                sol = solve(lhs, rhs, assume_a="pos", check_finite=False)
            except LinAlgError:  # numerically semi-definite: a symmetric solve still works
                sol = solve(lhs, rhs, assume_a="sym", check_finite=False)
            if kernel:
                target[idx] = sol
            else:
                target = sol
        du = target - u
        df = (a[:, idx] @ target[idx] if kernel else a @ target) - f
        # the regulariser along the step is 1/2 |u + t du|^2 (with f = K beta, beta.K.du = beta.df)
        r0, r1 = (float(u @ df), float(du @ df)) if kernel else (float(u @ du), float(du @ du))
        t = _line_search(r0, r1, 1.0 - yb * f, -yb * df, c)
        u, f = u + t * du, f + t * df
        now = yb * f < 1.0
        value = 0.5 * float(u @ f if kernel else u @ u) + c * float(
            np.sum(np.maximum(0.0, 1.0 - yb * f) ** 2)
        )
        if abs(t - 1.0) < 1e-9 and np.array_equal(now, active):
            return u  # the margin set is the one the step assumed: the optimum
        if last - value <= 1e-13 * abs(value):
            return u  # frames on the margin flip by rounding: nothing left to gain
        active, last = now, value
    return u


def _line_search(
    r0: float, r1: float, m: npt.NDArray[np.float64], dm: npt.NDArray[np.float64], c: float
) -> float:
    """argmin over t >= 0 of ``r0 t + r1 t^2 / 2 + c sum max(0, m + t dm)^2`` (the objective
    along a step: the regulariser's derivative is r0 + t r1, m + t dm the margin slacks). Its
    derivative is increasing and piecewise linear in t, with kinks where a frame crosses the
    margin: walk the pieces from t = 1 (the Newton step) inside a bracket, exactly."""

    def slope(t: float) -> tuple[float, float, float]:
        on = m + t * dm > 0
        g0 = r0 + 2 * c * float(m[on] @ dm[on])
        g1 = r1 + 2 * c * float(dm[on] @ dm[on])
        return g0 + t * g1, g0, g1

    lo, hi = 0.0, np.inf
    t = 1.0
    for _ in range(100):
        g, g0, g1 = slope(t)
        if g == 0.0:
            return t
        if g < 0:
            lo = t
        else:
            hi = t
        nxt = -g0 / g1 if g1 > 0 else np.inf  # the root of this piece
        if not lo < nxt < hi:
            nxt = 2 * lo + 1 if hi == np.inf else 0.5 * (lo + hi)
        if abs(nxt - t) <= 1e-12 * max(1.0, t):
            return nxt
        t = nxt
    return t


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
        # a fold that holds out every frame of a class cannot score it: its out-of-fold scores
        # would teach the calibration that the right class is never the best one (on a dataset
        # of one block per class, as one labelled range per room gives, every class was then
        # predicted as another: 0% on its own training frames)
        if len(np.unique(y[train])) < 2 or not set(np.unique(y[test])) <= set(np.unique(y[train])):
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
