"""Block CV folds, calibrated linear SVM and k-NN."""

import numpy as np
import pytest

from perception.scene.classifier import ClassifierParams, block_folds, block_groups, fit_classifier


def test_blocks_of_consecutive_frames_never_straddle_a_split() -> None:
    seqs = ["a"] * 95 + ["b"] * 40
    idx = list(range(95)) + list(range(40))
    g = block_groups(seqs, idx, block=30)
    assert len(np.unique(g)) == 4 + 2
    folds = block_folds(g, n_splits=3, seed=0)
    covered = np.concatenate([test for _, test in folds])
    assert sorted(covered.tolist()) == list(range(135))
    for train, test in folds:
        assert not set(g[train]) & set(g[test])
    with pytest.raises(ValueError, match=r"at least 2 blocks"):
        block_folds(np.zeros(10, np.int64))


def blobs(n: int, seed: int, sep: float = 3.0) -> tuple[np.ndarray, list[str]]:
    rng = np.random.default_rng(seed)
    y = rng.integers(0, 3, n)
    centres = np.array([[0, 0, 0, 0], [sep, 0, 0, 0], [0, sep, 0, 0]], float)
    return centres[y] + rng.normal(size=(n, 4)), [("a", "b", "c")[i] for i in y]


@pytest.mark.parametrize("kind", ["svm", "knn"])
def test_calibrated_classifier_learns_and_gives_probabilities(kind: str) -> None:
    x, y = blobs(300, 0)
    groups = np.arange(300) // 30
    clf = fit_classifier(x, y, groups=groups, params=ClassifierParams(kind=kind))  # type: ignore[arg-type]
    xt, yt = blobs(300, 1)
    p = clf.predict_proba(xt)
    assert p.shape == (300, 3) and np.allclose(p.sum(axis=1), 1.0)
    acc = np.mean(np.array(clf.predict(xt)) == np.array(yt))
    assert acc > 0.85
    assert clf.cv_accuracy is not None and abs(clf.cv_accuracy - acc) < 0.1
    # calibration: confident predictions are right about as often as they claim
    conf = p.max(axis=1)
    right = np.array(clf.predict(xt)) == np.array(yt)
    assert abs(conf.mean() - right.mean()) < 0.08


def test_one_block_per_class_calibrates_on_the_training_scores_not_against_them() -> None:
    """One labelled range per room (the console's room labels) is one CV block per class: no
    fold can score a class it held out entirely, so the calibration must not learn from such
    folds. It did, and every class came out as another (0% on its own training frames)."""
    x, y = blobs(90, 3)
    order = np.argsort(y, kind="stable")
    x, y = x[order], [y[i] for i in order]
    groups = np.unique(y, return_inverse=True)[1]  # the blocks are the classes
    clf = fit_classifier(x, y, groups=groups)
    xt, yt = blobs(90, 4)
    assert np.mean(np.array(clf.predict(x)) == np.array(y)) > 0.9
    assert np.mean(np.array(clf.predict(xt)) == np.array(yt)) > 0.75  # chance: 0.33
    assert clf.cv_accuracy is None  # no honest cross-validation was possible


def test_missing_class_in_training_and_single_class_error() -> None:
    x, y = blobs(120, 2)
    clf = fit_classifier(x, y, groups=np.arange(120) // 30, classes=("a", "b", "c", "d"))
    assert clf.predict_proba(x).shape == (120, 4)
    assert (np.array(clf.predict(x)) != "d").all()
    with pytest.raises(ValueError, match=r"2 classes"):
        fit_classifier(x, ["a"] * 120, groups=np.arange(120) // 30)


@pytest.mark.parametrize(("n", "d", "k"), [(160, 6, 3), (60, 200, 3), (80, 10, 2)])
def test_exact_svm_solves_the_liblinear_problem_to_optimality(n: int, d: int, k: int) -> None:
    """The same squared-hinge problem as LinearSVC (normal equations for few values, the
    kernel for many): no worse objective than liblinear run to a tight tolerance, same model."""
    import warnings

    from sklearn.svm import LinearSVC

    from perception.scene.classifier import linear_svm

    rng = np.random.default_rng(n + d)
    y = rng.integers(0, k, n)
    x = rng.normal(size=(n, d)) + y[:, None] * 0.4 * rng.normal(size=d)
    classes, coef, icpt = linear_svm(x, y, c=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = LinearSVC(C=1.0, tol=1e-10, max_iter=100_000, dual=True).fit(x, y)
    assert classes.tolist() == ref.classes_.tolist() and coef.shape == ref.coef_.shape == (
        1 if k == 2 else k,
        d,
    )

    def objective(w: np.ndarray, b: np.ndarray) -> np.ndarray:
        signs = [np.where(y == t, 1.0, -1.0) for t in ([classes[1]] if k == 2 else classes)]
        return np.array([0.5 * (w[i] @ w[i] + b[i] ** 2) + np.sum(np.maximum(0, 1 - s * (x @ w[i] + b[i])) ** 2)
                         for i, s in enumerate(signs)])  # fmt: skip

    ours, theirs = objective(coef, icpt), objective(ref.coef_, ref.intercept_)
    assert np.all(ours <= theirs * (1 + 1e-9))
    np.testing.assert_allclose(coef, ref.coef_, atol=1e-2)
    np.testing.assert_allclose(icpt, ref.intercept_, atol=1e-2)


def test_liblinear_solver_is_still_available() -> None:
    x, y = blobs(150, 3)
    groups = np.arange(150) // 30
    exact = fit_classifier(x, y, groups=groups)
    old = fit_classifier(x, y, groups=groups, params=ClassifierParams(solver="liblinear"))
    assert np.mean(np.array(exact.predict(x)) == np.array(old.predict(x))) > 0.97
    with pytest.raises(ValueError, match="solver"):
        ClassifierParams(solver="newton")  # type: ignore[arg-type]
