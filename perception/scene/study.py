"""The parameter study (``hri scene sweep``): accuracy against descriptor size for every
configuration, the best descriptor per size interval, and DLC / CLC combinations of pairs.

Protocol: train on the training sequences, test on held-out sequences (for the simulated home:
other trajectories under other lighting). Choices (best per interval, which pairs to combine,
"the best single" and "the best combined") are made on the block-fold cross-validation
accuracy of the training set (out-of-fold predictions of the calibration folds), never on the
test set; test accuracy is reported beside it.

Cost: every frame is read once and each local feature extracted once; only word ids (for
every |D|) and positions are kept, and one word map per (feature, |D|, scheme) gives the
pyramids of all levels for all frames at once (:func:`pyramid_levels`). CLC pairs reuse
their parts' stored probabilities. With a cache folder, features and every result are
stored as they come, so a stopped study resumes and a larger grid computes only what is new.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import os
import re
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .bovw import VisualDictionary, fit_dictionary, pyramid_from_levels, pyramid_level_histograms
from .classifier import ClassifierParams, SvmSolver, _softmax, block_groups, fit_classifier
from .dataset import SceneDataset, load_frame
from .descriptors import DescriptorSpec, ExtractParams, FrameView, global_descriptor, postprocess
from .model import scores_report

SIZE_INTERVALS = ((0, 100), (100, 1000), (1000, 10_000), (10_000, 10**9))
CACHE_VERSION = 1
Progress = Callable[[str, int, int], None]


@dataclass(frozen=True, kw_only=True)
class StudyConfig:
    sources: tuple[str, ...] = ("rgb", "depth", "cloud")
    features_2d: tuple[str, ...] = ("dsift", "sift", "orb", "brisk")
    features_3d: tuple[str, ...] = ("fpfh", "spin")
    keypoints_3d: tuple[str, ...] = ("dense", "iss")
    words: tuple[int, ...] = (10, 20, 50, 100, 200, 500)
    levels: tuple[int, ...] = (0, 1, 2, 3)
    schemes_2d: tuple[str, ...] = ("x", "y", "xy")
    schemes_3d: tuple[str, ...] = ("xyz",)
    levels_3d: tuple[int, ...] = (0, 1, 2)
    words_3d: tuple[int, ...] | None = None  # None: the same as ``words``
    #: (|D| values, L values) at which the X and Y schemes are added to ``schemes_2d``
    scheme_variants: tuple[tuple[int, ...], tuple[int, ...]] = ((), ())
    #: 2D features studied on a smaller grid (words x levels, xy only): the slow ones
    limited_features_2d: tuple[str, ...] = ()
    limited_words: tuple[int, ...] = (50, 200)
    limited_levels: tuple[int, ...] = (0, 1, 2)
    globals_: tuple[str, ...] = ("cloud-esf", "cloud-vfh")
    classifiers: tuple[str, ...] = ("svm", "knn")
    dictionary_frames: int = 120
    top_pairs: int = 3  # per source: the best this many by CV accuracy enter the pairs
    #: pairs are made of descriptors up to this size (the DLC classifier's cost grows with it)
    pair_max_size: int = 10_000
    #: if given, exactly these descriptors (names) instead of the grid, and these pairs
    explicit: tuple[str, ...] = ()
    pairs: tuple[tuple[str, str], ...] = ()
    #: pairs studied besides the candidates' (e.g. the shipped model's)
    extra_pairs: tuple[tuple[str, str], ...] = ()
    #: only descriptors of at most this size (None: all)
    max_size: int | None = None
    #: the linear SVM's solver (ClassifierParams): "exact" (what benchmarks/scene.py and
    #: ``hri scene train`` use) or "liblinear" with this iteration cap and formulation
    svm_solver: SvmSolver = "exact"
    svm_max_iter: int = 2000
    svm_dual: bool | str = "auto"
    seed: int = 0
    params: ExtractParams = field(default_factory=ExtractParams)

    @classmethod
    def quick(cls) -> StudyConfig:
        return cls(
            features_2d=("dsift", "orb"), features_3d=("fpfh",), keypoints_3d=("dense",), words=(10, 50),
            levels=(0, 1), schemes_2d=("x", "xy"), levels_3d=(0, 1), classifiers=("svm",), top_pairs=2,
        )  # fmt: skip

    @classmethod
    def standard(cls) -> StudyConfig:
        """What benchmarks/results/scene/study holds: the whole grid. 2D (colour and depth
        images): dsift, OpenCV SIFT, ORB, BRISK x |D| 10-500 x L 0-3 x schemes X, Y, XY; 3DSP:
        FPFH, spin images x dense, ISS keypoints x |D| 10-500 x L 0-2 (XYZ; at L 3 the 512 cells
        hold ~100-200 keypoints of a cloud); ESF, VFH; the CNN at 224, 192 and 160 px; SVM and
        k-NN; pairs of the best 3 per source (different features, size <= 10,000) plus the
        shipped model's pair. The SVM is the benchmark's, solved exactly at every size."""
        return cls(
            globals_=("cloud-esf", "cloud-vfh", "rgb-cnn", "rgb-cnn192", "rgb-cnn160"),
            extra_pairs=(("rgb-cnn192", "depth-dsift-D200-L1-xy"),),
        )

    def classifier_params(self, kind: str) -> ClassifierParams:
        """The classifier of every row of this study with ``kind`` ("svm" or "knn")."""
        return ClassifierParams(kind=kind, seed=self.seed, solver=self.svm_solver,  # type: ignore[arg-type]
                                max_iter=self.svm_max_iter, dual=self.svm_dual)  # fmt: skip

    def describe(self) -> dict[str, Any]:
        """The grid, JSON-able (for the study's results.json)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = repr(v) if f.name == "params" else v
        out["n_descriptors"] = len(self.specs())
        return out

    def specs(self) -> list[DescriptorSpec]:
        if self.explicit:
            return [DescriptorSpec.parse(n) for n in self.explicit]
        out: list[DescriptorSpec] = []
        for src in self.sources:
            if src in ("rgb", "depth"):
                for f, d, lv, sc in itertools.product(
                    self.features_2d, self.words, self.levels, self.schemes_2d
                ):
                    if lv == 0 and sc != self.schemes_2d[-1]:
                        continue  # level 0 is the same for every scheme
                    out.append(DescriptorSpec(source=src, feature=f, words=d, level=lv, scheme=sc))
                for f, d, lv in itertools.product(self.features_2d, *self.scheme_variants):
                    for sc in ("x", "y"):
                        if sc not in self.schemes_2d:
                            out.append(DescriptorSpec(source=src, feature=f, words=d, level=lv, scheme=sc))
                for f, d, lv in itertools.product(
                    self.limited_features_2d, self.limited_words, self.limited_levels
                ):
                    out.append(DescriptorSpec(source=src, feature=f, words=d, level=lv, scheme="xy"))
            else:
                for f, kp, d, lv, sc in itertools.product(
                    self.features_3d,
                    self.keypoints_3d,
                    self.words_3d or self.words,
                    self.levels_3d,
                    self.schemes_3d,
                ):
                    out.append(
                        DescriptorSpec(source=src, feature=f, keypoints=kp, words=d, level=lv, scheme=sc)
                    )
        out += [DescriptorSpec.parse(g) for g in self.globals_ if g.split("-")[0] in self.sources]
        return out if self.max_size is None else [s for s in out if s.size <= self.max_size]


@dataclass
class FeatureBank:
    """Per local key: features per frame (``counts``), their positions and word ids per |D|,
    all frames concatenated in order; global vectors per name; extraction ms per frame."""

    counts: dict[str, npt.NDArray[np.int64]] = field(default_factory=dict)
    positions: dict[str, npt.NDArray[np.float32]] = field(default_factory=dict)
    words: dict[tuple[str, int], npt.NDArray[np.int16]] = field(default_factory=dict)
    globals_: dict[str, npt.NDArray[np.float32]] = field(default_factory=dict)
    extract_ms: dict[str, float] = field(default_factory=dict)


def _savez(path: Path, **arrays: npt.NDArray[Any]) -> None:
    np.savez(path, **arrays)  # type: ignore[arg-type]


def _safe_name(key: str) -> str:
    return re.sub(r"[^a-z0-9_.-]", "_", key.lower())


def _digest(obj: object) -> str:
    return hashlib.sha1(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _check_fingerprint(cache: Path, what: dict[str, Any]) -> None:
    """A cache folder serves one (dataset, frames, parameters) setting; refuse another's."""
    cache.mkdir(parents=True, exist_ok=True)
    f = cache / "fingerprint.json"
    fp = {"version": CACHE_VERSION, **what}
    if f.is_file():
        old = json.loads(f.read_text())
        if old != json.loads(json.dumps(fp, default=str)):
            diff = sorted(
                k for k in set(old) | set(fp) if old.get(k) != json.loads(json.dumps(fp, default=str)).get(k)
            )
            raise ValueError(f"{cache}: this cache was made for other inputs ({', '.join(diff)} differ); "
                             "give another cache folder or delete it")  # fmt: skip
    else:
        f.write_text(json.dumps(fp, indent=1, default=str))


def build_bank(
    dataset: SceneDataset, specs: Sequence[DescriptorSpec], train_idx: npt.NDArray[np.int64],
    params: ExtractParams, *, dictionary_frames: int, seed: int, progress: Progress | None = None,
    cache: Path | None = None, chunk: int = 120,
) -> tuple[FeatureBank, dict[tuple[str, int], VisualDictionary]]:  # fmt: skip
    """Dictionaries from the local features of ``dictionary_frames`` training frames (seeded),
    then word ids (every |D|) and positions of every frame, and the global descriptors: each
    frame is read and each local feature extracted once (the dictionary frames' features are
    kept for the second pass). With ``cache`` (a folder), dictionaries and per-chunk results
    are stored per local key / global descriptor and reused by later runs, so a stopped run
    resumes and a run with more descriptors computes only the new ones."""
    bank = FeatureBank()
    rng = np.random.default_rng(seed)
    dict_frames = np.sort(rng.choice(train_idx, min(dictionary_frames, len(train_idx)), replace=False))
    local_specs = {s.local_key: s for s in specs if not s.is_global}
    sizes: dict[str, list[int]] = {}
    for s in specs:
        if not s.is_global:
            sizes.setdefault(s.local_key, [])
            if s.words not in sizes[s.local_key]:
                sizes[s.local_key].append(s.words)
    glob = {s.name: s for s in specs if s.is_global}
    if cache is not None:
        _check_fingerprint(cache, {"frames": _digest([str(x.rgb_path) for x in dataset.samples]),
                                   "dictionary_frames": dict_frames.tolist(), "seed": seed,
                                   "params": repr(params), "chunk": chunk})  # fmt: skip

    def load(i: int, depth: bool) -> FrameView:
        return FrameView(
            load_frame(dataset.samples[i], intrinsics=dataset.intrinsics, with_depth=depth), params
        )

    def key_dir(key: str) -> Path:
        assert cache is not None
        return cache / _safe_name(key)

    dictionaries: dict[tuple[str, int], VisualDictionary] = {}
    need_dict: list[str] = []
    for k in local_specs:
        f = key_dir(k) / "dictionaries.npz" if cache is not None else None
        if f is not None and f.is_file():
            with np.load(f) as z:
                if all(f"D{d}" in z.files for d in sizes[k]):
                    dictionaries.update({(k, d): VisualDictionary(z[f"D{d}"]) for d in sizes[k]})
                    continue
        if cache is not None and key_dir(k).exists():
            shutil.rmtree(key_dir(k))  # other dictionary sizes: its word ids are stale
        need_dict.append(k)
    # pass 1: dictionaries (the features are kept for pass 2)
    kept: dict[tuple[int, str], tuple[Any, float]] = {}
    if need_dict:
        pool: dict[str, list[npt.NDArray[np.float32]]] = {k: [] for k in need_dict}
        depth = any(local_specs[k].needs_depth for k in need_dict)
        for n, i in enumerate(dict_frames):
            dview = load(int(i), depth)
            for k in need_dict:
                t0 = time.perf_counter()
                lf = dview.local(local_specs[k])
                kept[(int(i), k)] = (lf, (time.perf_counter() - t0) * 1000)
                pool[k].append(lf.descriptors)
            if progress:
                progress("dictionary features", n + 1, len(dict_frames))
        jobs = [(k, d) for k in need_dict for d in sizes[k]]
        for n, (k, d) in enumerate(jobs):
            dictionaries[(k, d)] = fit_dictionary(np.vstack(pool[k]), d, seed=seed)
            if progress:
                progress("k-means", n + 1, len(jobs))
        del pool
        if cache is not None:
            for k in need_dict:
                key_dir(k).mkdir(parents=True, exist_ok=True)
                _savez(
                    key_dir(k) / "dictionaries.npz",
                    **{f"D{d}": dictionaries[(k, d)].centers for d in sizes[k]},
                )
    # pass 2: word ids and positions of every frame, global descriptors; chunk by chunk
    parts: dict[str, list[dict[str, npt.NDArray[Any]]]] = {k: [] for k in [*local_specs, *glob]}
    n_frames = len(dataset)
    for start in range(0, n_frames, chunk):
        idx = range(start, min(start + chunk, n_frames))
        todo: list[str] = []
        for k in parts:
            f = key_dir(k) / f"c{start:06d}.npz" if cache is not None else None
            if f is not None and f.is_file():
                with np.load(f) as z:
                    parts[k].append({name: z[name] for name in z.files})
            else:
                todo.append(k)
        if todo:
            depth = any((local_specs.get(k) or glob[k]).needs_depth for k in todo)
            acc: dict[str, dict[str, list[Any]]] = {k: {} for k in todo}
            for i in idx:
                view: FrameView | None = None
                for k in todo:
                    a = acc[k]
                    if k in local_specs:
                        if (i, k) in kept:
                            lf, ms = kept.pop((i, k))
                        else:
                            view = view or load(i, depth)
                            t0 = time.perf_counter()
                            lf = view.local(local_specs[k])
                            ms = (time.perf_counter() - t0) * 1000
                        a.setdefault("pos", []).append(lf.xy_norm)
                        a.setdefault("counts", []).append(len(lf.descriptors))
                        for d in sizes[k]:
                            a.setdefault(f"w{d}", []).append(
                                dictionaries[(k, d)].assign(lf.descriptors).astype(np.int16)
                            )
                    else:
                        view = view or load(i, depth)
                        t0 = time.perf_counter()
                        a.setdefault("x", []).append(global_descriptor(glob[k], view))
                        ms = (time.perf_counter() - t0) * 1000
                    a.setdefault("ms", []).append(ms)
                if progress:
                    progress("features", i + 1, n_frames)
            for k in todo:
                a = acc[k]
                part = {name: (np.stack(v) if name == "x" else np.concatenate(v) if name in ("pos",) or name.startswith("w")
                               else np.asarray(v)) for name, v in a.items()}  # fmt: skip
                if "pos" in part and part["pos"].ndim == 1:
                    part["pos"] = part["pos"].reshape(0, 2)
                parts[k].append(part)
                if cache is not None:
                    key_dir(k).mkdir(parents=True, exist_ok=True)
                    tmp = key_dir(k) / f"c{start:06d}.tmp.npz"
                    _savez(tmp, **part)
                    tmp.replace(key_dir(k) / f"c{start:06d}.npz")
        elif progress:
            progress("features", idx[-1] + 1, n_frames)
    for k, ps in parts.items():
        bank.extract_ms[k] = float(np.mean(np.concatenate([p["ms"] for p in ps]))) if ps else 0.0
        if k in local_specs:
            bank.counts[k] = np.concatenate([p["counts"] for p in ps]).astype(np.int64)
            bank.positions[k] = np.concatenate([p["pos"] for p in ps]).astype(np.float32)
            for d in sizes[k]:
                bank.words[(k, d)] = np.concatenate([p[f"w{d}"] for p in ps]).astype(np.int16)
        else:
            bank.globals_[k] = np.concatenate([p["x"] for p in ps]).astype(np.float32)
    return bank, dictionaries


def pyramid_levels(spec: DescriptorSpec, bank: FeatureBank, max_level: int) -> list[npt.NDArray[np.float32]]:
    """Cell histograms of every level 0..``max_level`` for ``spec``'s (local key, |D|, scheme),
    all frames at once: every level's pyramid is then :func:`pyramid_from_levels`."""
    key = spec.local_key
    return pyramid_level_histograms(bank.words[(key, spec.words)], bank.positions[key], bank.counts[key],
                                    dictionary_size=spec.words, max_level=max_level, scheme=spec.scheme)  # fmt: skip


def vectors_for(
    spec: DescriptorSpec, bank: FeatureBank, levels: list[npt.NDArray[np.float32]] | None = None
) -> npt.NDArray[np.float32]:
    """Post-processed descriptor matrix (N, size) for every frame of the bank (``levels``:
    precomputed :func:`pyramid_levels` of this spec's key, |D| and scheme, to at least its level)."""
    if spec.is_global:
        return postprocess(bank.globals_[spec.name])
    lv = levels if levels is not None else pyramid_levels(spec, bank, spec.level)
    return postprocess(pyramid_from_levels(lv, spec.level))


@dataclass
class Split:
    train: npt.NDArray[np.int64]
    test: npt.NDArray[np.int64]
    labels: list[str]
    groups: npt.NDArray[np.int64]
    classes: tuple[str, ...]


def split_by_sequence(
    dataset: SceneDataset, test_sequences: Sequence[str] | None = None, *, test_fraction: float = 0.34
) -> Split:
    """Hold out whole sequences (default: the last third of them, by name)."""
    seqs = sorted({s.sequence for s in dataset.samples})
    if test_sequences is None:
        if len(seqs) < 2:
            raise ValueError(f"{dataset.root}: need at least 2 sequences to hold some out, found {seqs}")
        n_test = max(1, round(len(seqs) * test_fraction))
        test_sequences = seqs[-n_test:]
    held = set(test_sequences)
    is_test = np.array([s.sequence in held for s in dataset.samples])
    return Split(
        train=np.flatnonzero(~is_test), test=np.flatnonzero(is_test), labels=[s.label for s in dataset.samples],
        groups=block_groups([s.sequence for s in dataset.samples], [s.index for s in dataset.samples]),
        classes=dataset.classes,
    )  # fmt: skip


def benchmark_split(
    dataset: SceneDataset, test_sequences: Sequence[str], *, train_stride: int = 2
) -> tuple[SceneDataset, Split]:
    """benchmarks/scene.py's protocol: every ``train_stride``-th frame (by its index in the
    sequence) of the training sequences, every frame of ``test_sequences``."""
    seqs = {s.sequence for s in dataset.samples}
    missing = sorted(set(test_sequences) - seqs)
    if missing:
        raise ValueError(
            f"{dataset.root}: no test sequence(s) {', '.join(missing)}; it has {', '.join(sorted(seqs))}"
        )
    if train_stride < 1:
        raise ValueError(f"train_stride must be >= 1, got {train_stride}")
    held = set(test_sequences)
    keep = [i for i, s in enumerate(dataset.samples) if s.sequence in held or s.index % train_stride == 0]
    ds = dataset.subset(np.array(keep))
    return ds, split_by_sequence(ds, list(test_sequences))


Probas = dict[str, npt.NDArray[np.float64]]


def _labels_idx(split: Split, idx: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    pos = {c: i for i, c in enumerate(split.classes)}
    return np.array([pos[split.labels[i]] for i in idx], np.int64)


def _scores(
    split: Split, test_proba: npt.NDArray[np.float64], oof: npt.NDArray[np.float64] | None
) -> dict[str, Any]:
    yte = [split.labels[i] for i in split.test]
    pred = [split.classes[i] for i in np.argmax(test_proba, axis=1)]
    rep = scores_report(yte, pred, split.classes)
    cv = (
        float(np.mean(np.argmax(oof, axis=1) == _labels_idx(split, split.train))) if oof is not None else None
    )
    return {"test_accuracy": rep["accuracy"], "cv_accuracy": cv, "confusion": rep["confusion"], "per_class": rep["per_class"]}  # fmt: skip


def _fit_eval(
    x_parts: Sequence[npt.NDArray[np.float32]], split: Split, kind: str, combination: str, seed: int,
    *, stored: Sequence[Probas | None] = (), params: ClassifierParams | None = None,
) -> tuple[dict[str, Any], Probas]:  # fmt: skip
    """Fit on the training frames, score the test frames. DLC: one classifier on the
    concatenation. CLC: the product of the parts' calibrated probabilities (sum of logs), on
    the test frames and on the out-of-fold training frames (the CV estimate); ``stored``
    gives parts' probabilities already computed (``oof``, ``test``) so they are not refitted."""
    ytr = [split.labels[i] for i in split.train]
    params = params or ClassifierParams(kind=kind, seed=seed)  # type: ignore[arg-type]
    g = split.groups[split.train]
    t0 = time.perf_counter()

    def fit_probas(x: Any) -> Probas:
        """Test probabilities (and out-of-fold ones, when the fit has them) of one classifier."""
        clf = fit_classifier(x[split.train], ytr, groups=g, classes=split.classes, params=params)
        out: Probas = {"test": clf.predict_proba(x[split.test])}
        if clf.oof_proba is not None:
            out["oof"] = clf.oof_proba
        return out

    if combination == "dlc":
        x = np.hstack(x_parts) if len(x_parts) > 1 else x_parts[0]
        probas = fit_probas(x)
    else:
        parts: list[Probas] = []
        for i in range(max(len(x_parts), len(stored))):
            have = stored[i] if i < len(stored) else None
            if have is None:
                have = fit_probas(x_parts[i])
            parts.append(have)
        probas = {"test": _product_of_probas([p["test"] for p in parts])}
        if all("oof" in p for p in parts):
            probas["oof"] = _product_of_probas([p["oof"] for p in parts])
    r = _scores(split, probas["test"], probas.get("oof"))
    r["fit_s"] = round(time.perf_counter() - t0, 2)
    return r, probas


def _product_of_probas(parts: Sequence[npt.NDArray[np.float64]]) -> npt.NDArray[np.float64]:
    """CLC: the normalised product of the parts' probabilities (a softmax of their summed logs)."""
    return _softmax(np.asarray(sum(np.log(np.clip(p, 1e-12, 1)) for p in parts), np.float64))


class RowStore:
    """Results per configuration id, with their probabilities; with a folder, appended to
    ``rows.jsonl`` (+ ``proba/<id>.npz``) as they come, so a stopped study resumes."""

    def __init__(self, folder: Path | None, fingerprint: dict[str, Any] | None = None) -> None:
        self.folder = folder
        self.rows: dict[str, dict[str, Any]] = {}
        self.probas: dict[str, Probas] = {}
        if folder is None:
            return
        if fingerprint is not None:  # None: read what is there (e.g. to inspect it)
            _check_fingerprint(folder, fingerprint)
        f = folder / "rows.jsonl"
        if f.is_file():
            for line in f.read_text().splitlines():
                if not line.strip():
                    continue
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a line cut by a stop
                pf = folder / "proba" / f"{_safe_name(row['id'])}.npz"
                if pf.is_file():
                    with np.load(pf) as z:
                        self.probas[row["id"]] = {k: z[k] for k in z.files}
                    self.rows[row["id"]] = row

    def get(self, rid: str) -> dict[str, Any] | None:
        return self.rows.get(rid)

    def put(self, row: dict[str, Any], probas: Probas) -> None:
        rid = row["id"]
        self.rows[rid] = row
        self.probas[rid] = probas
        if self.folder is None:
            return
        (self.folder / "proba").mkdir(parents=True, exist_ok=True)
        _savez(self.folder / "proba" / f"{_safe_name(rid)}.npz", **probas)
        with (self.folder / "rows.jsonl").open("a") as f:
            f.write(json.dumps(row) + "\n")


def _groups(specs: Sequence[DescriptorSpec]) -> list[list[DescriptorSpec]]:
    """Specs sharing (local key, |D|, scheme) together: one word map gives all their levels.
    Level-0 pyramids are the same for every scheme; they join their xy group."""
    out: dict[tuple[str, int, str], list[DescriptorSpec]] = {}
    for s in specs:
        out.setdefault((s.name, 0, "") if s.is_global else (s.local_key, s.words, s.scheme), []).append(s)
    return list(out.values())


def _single_row(spec: DescriptorSpec, kind: str, r: dict[str, Any]) -> dict[str, Any]:
    return {"id": f"{spec.name}|{kind}", "descriptor": spec.name, "source": spec.source, "feature": spec.feature,
            "keypoints": spec.keypoints, "words": spec.words, "level": spec.level, "scheme": spec.scheme,
            "size": spec.size, "classifier": kind, **r}  # fmt: skip


def _solver_tag(p: ClassifierParams) -> str:
    """Each row's classifier setting, stored with it: "knn", "svm-exact", or liblinear's
    "svm-<dual|primal|auto>-<iterations>"."""
    if p.kind != "svm":
        return p.kind
    if p.solver == "exact":
        return "svm-exact"
    return f"svm-{p.dual if isinstance(p.dual, str) else 'dual' if p.dual else 'primal'}-{p.max_iter}"


def _fresh(row: dict[str, Any] | None, want: ClassifierParams) -> bool:
    """A stored row made with the classifier settings wanted now (rows without a tag were
    made by the first studies' setting, liblinear with 20 dual epochs)."""
    if row is None:
        return False
    return row.get("solver", "svm-dual-20" if want.kind == "svm" else want.kind) == _solver_tag(want)


def _shared_classifier_settings(p: ClassifierParams) -> dict[str, Any]:
    """What every row of a results cache shares (a cache's fingerprint); the SVM's solver is
    not in it: each row carries its own (``_solver_tag``), and rows of another are refitted."""
    return {k: v for k, v in dataclasses.asdict(p).items() if k not in ("solver", "max_iter", "dual")}


def run_grid(
    specs: Sequence[DescriptorSpec], kind: str, bank: FeatureBank, split: Split, store: RowStore, seed: int,
    *, progress: Progress | None = None, deadline: float | None = None,
    params: ClassifierParams | None = None,
) -> list[dict[str, Any]]:  # fmt: skip
    """Every spec with classifier ``kind`` (rows already in ``store`` made with ``params`` are
    reused), groups of smaller descriptors first; after ``deadline`` (``time.monotonic()``) no
    new fit starts and the rows not done are left out."""
    want = params or ClassifierParams(kind=kind, seed=seed)  # type: ignore[arg-type]
    rows: list[dict[str, Any]] = []
    done = 0
    stage = f"descriptors ({kind})"
    for group in sorted(_groups(specs), key=lambda g: max(s.size for s in g)):
        late = deadline is not None and time.monotonic() > deadline
        todo = [] if late else [s for s in group if not _fresh(store.get(f"{s.name}|{kind}"), want)]
        levels = (
            pyramid_levels(group[0], bank, max(s.level for s in todo))
            if todo and not group[0].is_global
            else None
        )
        for spec in group:
            have = store.get(f"{spec.name}|{kind}")
            if not _fresh(have, want) and (deadline is None or time.monotonic() <= deadline):
                r, probas = _fit_eval(
                    [vectors_for(spec, bank, levels)], split, kind, "dlc", seed, params=want
                )
                have = {**_single_row(spec, kind, r), "solver": _solver_tag(want)}
                store.put(have, probas)
            if _fresh(have, want):  # rows of another solver left by the time limit stay out
                rows.append(have)  # type: ignore[arg-type]
            done += 1
            if progress:
                progress(stage, done, len(specs))
        del levels
    return rows


def run_study(
    dataset: SceneDataset,
    config: StudyConfig,
    *,
    split: Split | None = None,
    progress: Progress | None = None,
    cache: Path | None = None,
    on_phase: Callable[[dict[str, Any]], object] | None = None,
    time_limit_s: float | None = None,
) -> dict[str, Any]:
    """The whole study; returns a JSON-able dict (see ``write_study``). Order: the grid with
    the first classifier (SVM), the DLC / CLC pairs, then the grid with the others (k-NN);
    ``on_phase`` gets the result so far after each. With ``cache`` (a folder) features, word
    ids and every result are kept there, and a rerun continues where a stopped one ended.
    ``time_limit_s``: no classifier fit starts after that many seconds from the start (0: only
    what the cache holds); ``result["not_done"]`` counts what was left out."""
    split = split or split_by_sequence(dataset)
    specs = config.specs()
    if not dataset.has_depth:
        specs = [s for s in specs if not s.needs_depth]
    t_start = time.perf_counter()
    bank, _ = build_bank(dataset, specs, split.train, config.params, dictionary_frames=config.dictionary_frames,
                         seed=config.seed, progress=progress, cache=cache / "features" if cache else None)  # fmt: skip
    fingerprint = {"frames": _digest([str(s.rgb_path) for s in dataset.samples]), "labels": _digest(split.labels),
                   "train": _digest(split.train.tolist()), "test": _digest(split.test.tolist()),
                   "groups": _digest(split.groups.tolist()), "seed": config.seed, "params": repr(config.params),
                   "dictionary_frames": config.dictionary_frames,
                   "classifier": [_shared_classifier_settings(config.classifier_params(k)) for k in ("svm", "knn")]}  # fmt: skip
    store = RowStore(cache / "results" if cache else None, fingerprint)
    t_features = time.perf_counter() - t_start
    rows: list[dict[str, Any]] = []
    combos: list[dict[str, Any]] = []
    kinds = list(config.classifiers)
    result: dict[str, Any] = {}
    deadline = (
        None if time_limit_s is None else time.monotonic() - (time.perf_counter() - t_start) + time_limit_s
    )
    not_done: dict[str, int] = {}
    for n, kind in enumerate(kinds):
        got = run_grid(specs, kind, bank, split, store, config.seed, progress=progress, deadline=deadline,
                       params=config.classifier_params(kind))  # fmt: skip
        not_done[kind] = len(specs) - len(got)
        rows += got
        if n == 0:
            combos = combine_pairs(
                rows, bank, split, config, progress=progress, store=store, deadline=deadline
            )
            not_done["pairs"] = 2 * len(_pairs_for(rows, config)) - len(combos)
        result = summarise(rows, select_per_interval(rows), combos, bank, split, config)
        result["timing_s"] = {"features": round(t_features, 1), "total": round(time.perf_counter() - t_start, 1),
                              "fits": round(sum(r.get("fit_s", 0.0) for r in [*rows, *combos]), 1)}  # fmt: skip
        result["phases_done"] = kinds[: n + 1]
        result["load_avg"] = [round(v, 2) for v in os.getloadavg()]
        result["not_done"] = dict(not_done)
        if on_phase is not None:
            on_phase(result)
    return result


def _cv(r: dict[str, Any]) -> float:
    return float(r["cv_accuracy"]) if r["cv_accuracy"] is not None else -1.0


def select_per_interval(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per source and size interval, the configuration with the best CV accuracy."""
    out = []
    for src in sorted({r["source"] for r in rows}):
        for lo, hi in SIZE_INTERVALS:
            cand = [r for r in rows if r["source"] == src and lo <= r["size"] < hi]
            if cand:
                best = max(cand, key=_cv)
                out.append(
                    {
                        "source": src,
                        "interval": [lo, hi],
                        "candidates": len(cand),
                        **{
                            k: best[k]
                            for k in ("descriptor", "classifier", "size", "cv_accuracy", "test_accuracy")
                        },
                    }
                )
    return out


def _family(r: dict[str, Any]) -> str:
    """Local feature (and 3D keypoints) without a size suffix: rgb-cnn160 is a cnn."""
    return f"{r['source']}-{re.sub(r'[0-9]+$', '', r['feature'])}-{r['keypoints']}"


def pair_candidates(rows: Sequence[dict[str, Any]], top: int, max_size: int) -> list[dict[str, Any]]:
    """Per source, the best ``top`` rows by CV of different feature families, of size <= ``max_size``."""
    out: list[dict[str, Any]] = []
    for src in sorted({r["source"] for r in rows}):
        seen: set[str] = set()
        for r in sorted(
            (r for r in rows if r["source"] == src and r["size"] <= max_size), key=_cv, reverse=True
        ):
            if _family(r) not in seen:
                out.append(r)
                seen.add(_family(r))
            if len(seen) >= top:
                break
    return out


def _pair_kind(rows: Sequence[dict[str, Any]]) -> str:
    return "svm" if any(r["classifier"] == "svm" for r in rows) else str(rows[0]["classifier"])


def _pairs_for(
    rows: Sequence[dict[str, Any]], config: StudyConfig
) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    kind = _pair_kind(rows)
    by_name = {r["descriptor"]: r for r in rows if r["classifier"] == kind}
    if config.pairs:
        return [(by_name[a], by_name[b]) for a, b in config.pairs if a in by_name and b in by_name]
    top = pair_candidates(list(by_name.values()), config.top_pairs, config.pair_max_size)
    pairs = list(itertools.combinations(top, 2))
    have = {frozenset((a["descriptor"], b["descriptor"])) for a, b in pairs}
    for na, nb in config.extra_pairs:
        if frozenset((na, nb)) not in have and na in by_name and nb in by_name:
            pairs.append((by_name[na], by_name[nb]))
            have.add(frozenset((na, nb)))
    return pairs


def combine_pairs(
    rows: Sequence[dict[str, Any]],
    bank: FeatureBank,
    split: Split,
    config: StudyConfig,
    *,
    progress: Progress | None = None,
    store: RowStore | None = None,
    deadline: float | None = None,
) -> list[dict[str, Any]]:
    """DLC and CLC of pairs of the best descriptors (same source and different sources):
    every pair of :func:`pair_candidates` (``config.top_pairs`` per source, of size at most
    ``config.pair_max_size``) plus ``config.extra_pairs``; ``config.pairs`` replaces them."""
    store = store or RowStore(None)
    kind = _pair_kind(rows)
    want = config.classifier_params(kind)
    pairs = _pairs_for(rows, config)
    out: list[dict[str, Any]] = []
    for n, (a, b) in enumerate(pairs):
        sa, sb = DescriptorSpec.parse(a["descriptor"]), DescriptorSpec.parse(b["descriptor"])
        xs: list[npt.NDArray[np.float32]] | None = None
        for comb in ("dlc", "clc"):
            rid = f"{comb}({a['descriptor']} + {b['descriptor']})|{kind}"
            row = store.get(rid)
            if not _fresh(row, want) and deadline is not None and time.monotonic() > deadline:
                continue
            if row is None or not _fresh(row, want):  # (None is not fresh; the check narrows the type)
                stored = [store.probas.get(f"{x['descriptor']}|{kind}") for x in (a, b)]
                if comb == "dlc" or any(p is None for p in stored):
                    xs = xs or [vectors_for(sa, bank), vectors_for(sb, bank)]
                r, probas = _fit_eval(
                    xs or [], split, kind, comb, config.seed, stored=stored if comb == "clc" else (),
                    params=want,
                )  # fmt: skip
                row = {"id": rid, "solver": _solver_tag(want), "descriptors": [a["descriptor"], b["descriptor"]], "combination": comb,
                       "pair": "same-source" if a["source"] == b["source"] else "different-source",
                       "size": a["size"] + b["size"], "single_cv": [a["cv_accuracy"], b["cv_accuracy"]],
                       "single_test": [a["test_accuracy"], b["test_accuracy"]], **r}  # fmt: skip
                store.put(row, probas)
            out.append(row)
        if progress:
            progress("combinations", n + 1, len(pairs))
    return out


def best_pairs(combos: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The best combination by CV per (same-/different-source, DLC/CLC)."""
    out = []
    for pair in ("same-source", "different-source"):
        for comb in ("dlc", "clc"):
            cand = [c for c in combos if c["pair"] == pair and c["combination"] == comb]
            if cand:
                out.append(max(cand, key=_cv))
    return out


def summarise(rows: list[dict[str, Any]], selection: list[dict[str, Any]], combos: list[dict[str, Any]],
              bank: FeatureBank, split: Split, config: StudyConfig) -> dict[str, Any]:  # fmt: skip
    if not rows:
        raise ValueError("no descriptor results yet (a time limit of 0 reports only what the cache holds)")
    best_single = max(rows, key=_cv)
    best_combo = max(combos, key=_cv) if combos else None
    summary: dict[str, Any] = {"best_single": best_single, "best_combined": best_combo,
                               "best_per_source": {src: max((r for r in rows if r["source"] == src), key=_cv)
                                                   for src in sorted({r["source"] for r in rows})},
                               "best_pairs": best_pairs(combos)}  # fmt: skip
    if best_combo is not None:
        e1, e2 = 1 - best_single["test_accuracy"], 1 - best_combo["test_accuracy"]
        summary["error_reduction"] = (e1 - e2) / e1 if e1 > 0 else None
    return {"classes": list(split.classes), "n_train": len(split.train), "n_test": len(split.test),
            "rows": rows, "selection": selection, "combinations": combos, "summary": summary,
            "extract_ms_per_frame": bank.extract_ms, "config": config.describe()}  # fmt: skip


_SCHEME_COLOURS = {"x": "tab:blue", "y": "tab:orange", "xy": "tab:green", "xyz": "tab:purple", "": "tab:red"}
_LEVEL_MARKERS = {0: "o", 1: "s", 2: "^", 3: "D"}


def _panel_key(r: dict[str, Any]) -> str:
    if r["scheme"] == "":
        return "global"
    return r["feature"] + (f"-{r['keypoints']}" if r["source"] == "cloud" else "")


def _combo_name(c: dict[str, Any]) -> str:
    return f"{c['combination']}({' + '.join(c['descriptors'])})"


def write_study(result: dict[str, Any], out: Path) -> list[Path]:
    """results.json, rows.csv, report.md, accuracy_vs_size_<source>.png (one panel per
    local feature: colour = pyramid scheme, marker = level, filled = SVM, hollow = k-NN; stars
    = the best per size interval by CV), accuracy_vs_size_best.png (the best per interval
    per source and the pairs) and confusion_<what>.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    written = [out / "results.json", out / "rows.csv"]
    (out / "results.json").write_text(json.dumps(result, indent=1))
    rows = result["rows"]
    cols = ("descriptor", "source", "feature", "keypoints", "words", "level", "scheme", "size", "classifier",
            "cv_accuracy", "test_accuracy", "fit_s")  # fmt: skip
    (out / "rows.csv").write_text(
        "\n".join([",".join(cols)] + [",".join(str(r.get(c, "")) for c in cols) for r in rows]) + "\n"
    )
    picked = {(s["descriptor"], s["classifier"]) for s in result["selection"]}
    for src in sorted({r["source"] for r in rows}):
        sub = [r for r in rows if r["source"] == src]
        panels = sorted({_panel_key(r) for r in sub}, key=lambda k: (k == "global", k))
        ncol = min(len(panels), 3)
        nrow = -(-len(panels) // ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.6 * nrow), squeeze=False, sharey=True)
        for ax, panel in zip(axes.ravel(), panels, strict=False):
            grp = [r for r in sub if _panel_key(r) == panel]
            series: dict[tuple[str, int, str], list[dict[str, Any]]] = {}
            for r in grp:
                series.setdefault((r["scheme"], r["level"], r["classifier"]), []).append(r)
            for (sc, lv, clf), g in sorted(series.items()):
                g = sorted(g, key=lambda r: r["size"])
                colour = _SCHEME_COLOURS.get(sc, "k")
                ax.plot([r["size"] for r in g], [r["test_accuracy"] for r in g], color=colour, alpha=0.35 if clf == "svm" else 0.15,
                        lw=0.8, ls="-" if clf == "svm" else ":")  # fmt: skip
                ax.scatter([r["size"] for r in g], [r["test_accuracy"] for r in g], s=16, marker=_LEVEL_MARKERS.get(lv, "o"),
                           facecolors=colour if clf == "svm" else "none", edgecolors=colour, linewidths=0.8)  # fmt: skip
            for r in grp:
                if (r["descriptor"], r["classifier"]) in picked:
                    ax.scatter([r["size"]], [r["test_accuracy"]], s=110, marker="*", color="k", zorder=5)
            if panel == "global":
                for r in grp:
                    ax.annotate(
                        f"{r['descriptor']} ({r['classifier']})", (r["size"], r["test_accuracy"]), fontsize=5
                    )
            ax.set_xscale("log")
            ax.set_title(f"{src}: {panel}", fontsize=9)
            ax.grid(alpha=0.3)
            ax.set_xlabel("descriptor size", fontsize=8)
        for ax in axes.ravel()[len(panels) :]:
            ax.axis("off")
        for ax in axes[:, 0]:
            ax.set_ylabel("test accuracy (held-out seqs)", fontsize=8)
        from matplotlib.lines import Line2D

        handles = [Line2D([], [], color=c, marker="o", ls="", label=f"scheme {k}") for k, c in _SCHEME_COLOURS.items()
                   if k and any(r["scheme"] == k for r in sub)]  # fmt: skip
        handles += [Line2D([], [], color="grey", marker=m, ls="", label=f"L{lv}") for lv, m in _LEVEL_MARKERS.items()
                    if any(r["level"] == lv and r["scheme"] for r in sub)]  # fmt: skip
        handles += [Line2D([], [], color="grey", marker="o", ls="", mfc="none", label="k-NN (hollow)"),
                    Line2D([], [], color="k", marker="*", ls="", ms=10, label="best per size interval (CV)")]  # fmt: skip
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7, frameon=False)
        fig.tight_layout(rect=(0, 0.05, 1, 1))
        p = out / f"accuracy_vs_size_{src}.png"
        fig.savefig(p, dpi=100)
        plt.close(fig)
        written.append(p)
    # the best per interval per source and the combinations (thesis Fig. 3.6 style)
    fig, ax = plt.subplots(figsize=(8, 5))
    for src, colour in zip(
        sorted({r["source"] for r in rows}), ("tab:blue", "tab:green", "tab:red"), strict=False
    ):
        sel = sorted((s for s in result["selection"] if s["source"] == src), key=lambda s: s["size"])
        ax.plot(
            [s["size"] for s in sel],
            [s["test_accuracy"] for s in sel],
            "-o",
            color=colour,
            label=f"{src}: best per interval (test)",
        )
        ax.plot([s["size"] for s in sel], [s["cv_accuracy"] for s in sel], "--", color=colour, alpha=0.6, label=f"{src}: same, CV")  # fmt: skip
    for c in result["combinations"]:
        m = {"dlc": "P", "clc": "X"}[c["combination"]]
        colour = "k" if c["pair"] == "different-source" else "tab:gray"
        ax.scatter([c["size"]], [c["test_accuracy"]], marker=m, color=colour, s=30)
    ax.scatter([], [], marker="P", color="k", label="DLC different-source")
    ax.scatter([], [], marker="X", color="k", label="CLC different-source")
    ax.scatter([], [], marker="P", color="tab:gray", label="DLC same-source")
    ax.scatter([], [], marker="X", color="tab:gray", label="CLC same-source")
    ax.set_xscale("log")
    ax.set_xlabel("descriptor size")
    ax.set_ylabel("accuracy")
    ax.set_title("best descriptor per size interval and pairs")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    p = out / "accuracy_vs_size_best.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    written.append(p)
    summary = result["summary"]
    shows: list[tuple[str, dict[str, Any]]] = [
        (tag, summary[tag]) for tag in ("best_single", "best_combined") if summary.get(tag) is not None
    ]
    shows += [(f"best_{src}", r) for src, r in summary.get("best_per_source", {}).items()]
    shows += [
        (f"best_{c['pair'].replace('-', '_')}_{c['combination']}", c) for c in summary.get("best_pairs", [])
    ]
    for tag, r in shows:
        p = out / f"confusion_{tag}.png"
        title = r.get("descriptor") or _combo_name(r)
        save_confusion(np.array(r["confusion"]), result["classes"], p,
                       title=f"{title} ({r.get('classifier', 'svm')}): test {r['test_accuracy']:.3f}")  # fmt: skip
        written.append(p)
    (out / "report.md").write_text(study_markdown(result))
    written.append(out / "report.md")
    return written


def save_confusion(conf: npt.NDArray[np.int64], classes: Sequence[str], path: Path, *, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.8, 4.2))
    ax.imshow(conf, cmap="Blues")
    ax.set_xticks(range(len(classes)), classes, rotation=30)
    ax.set_yticks(range(len(classes)), classes)
    for i in range(conf.shape[0]):
        for j in range(conf.shape[1]):
            ax.text(j, i, str(conf[i, j]), ha="center", va="center", fontsize=9)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def study_markdown(result: dict[str, Any]) -> str:
    rows, combos, s = result["rows"], result["combinations"], result["summary"]
    cfg = result.get("config", {})
    lines = [f"# Scene classification study\n\nTrain {result['n_train']} frames, test {result['n_test']} "
             f"frames of held-out sequences; classes {', '.join(result['classes'])}. Choices by block-fold CV "
             "accuracy on the training set (out-of-fold predictions of the calibration folds); test accuracy beside it. "
             f"{len(rows)} descriptor x classifier rows ({len({r['descriptor'] for r in rows})} descriptors, "
             f"classifiers {', '.join(sorted({r['classifier'] for r in rows}))}), {len(combos)} combinations.\n"]  # fmt: skip
    if "timing_s" in result:
        t = result["timing_s"]
        n_frames = result["n_train"] + result["n_test"]
        extract_min = sum(result["extract_ms_per_frame"].values()) * n_frames / 60_000
        lines.append(f"Compute: feature extraction {extract_min:.1f} min (per-frame ms x {n_frames} frames), classifier "
                     f"fits {t['fits'] / 60:.1f} min (sum over rows, resumed ones included); this invocation's wall time "
                     f"{t['total'] / 60:.1f} min.\n")  # fmt: skip
    lines += [
        "## Grid\n",
        "| source | feature | dictionary sizes | L | schemes | descriptors |",
        "|---|---|---|---|---|---|",
    ]
    fam: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        if r["classifier"] == rows[0]["classifier"]:
            fam.setdefault((r["source"], _panel_key(r)), []).append(r)
    for (src, feat), g in sorted(fam.items()):
        if feat == "global":
            lines.append(
                f"| {src} | global: {', '.join(sorted(r['descriptor'] for r in g))} | - | - | - | {len(g)} |"
            )
            continue
        lines.append(f"| {src} | {feat} | {', '.join(str(v) for v in sorted({r['words'] for r in g}))} "
                     f"| {', '.join(str(v) for v in sorted({r['level'] for r in g}))} "
                     f"| {', '.join(sorted({r['scheme'] for r in g}))} | {len(g)} |")  # fmt: skip
    if cfg:
        lines.append(f"\nPairs: the best {cfg.get('top_pairs')} per source by CV (SVM; one per feature family, size <= "
                     f"{cfg.get('pair_max_size')}), every pair of them, plus {', '.join(' + '.join(p) for p in cfg.get('extra_pairs', ())) or 'none'}.")  # fmt: skip
    lines += ["\n## Best per size interval (by CV)\n",
              "| source | size interval | candidates | descriptor | classifier | size | CV acc | test acc |",
              "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for x in result["selection"]:
        lines.append(f"| {x['source']} | [{x['interval'][0]}, {x['interval'][1]}) | {x.get('candidates', '')} | {x['descriptor']} "
                     f"| {x['classifier']} | {x['size']} | {_f(x['cv_accuracy'])} | {_f(x['test_accuracy'])} |")  # fmt: skip
    lines += ["\n## Best per local feature (by CV)\n", "| source | feature | descriptor | classifier | size | CV acc | test acc |",
              "|---|---|---|---|---|---|---|"]  # fmt: skip
    for (src, feat), _ in sorted(fam.items()):
        cand = [r for r in rows if r["source"] == src and _panel_key(r) == feat]
        b = max(cand, key=_cv)
        lines.append(f"| {src} | {feat} | {b['descriptor']} | {b['classifier']} | {b['size']} | {_f(b['cv_accuracy'])} | {_f(b['test_accuracy'])} |")  # fmt: skip
    lines += ["\n## Best pairs (by CV)\n", "| pair | kind | descriptors | size | CV acc | test acc | singles (CV) | singles (test) |",
              "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for c in s.get("best_pairs", []):
        lines.append(_combo_line(c))
    lines += ["\n## All combinations (SVM)\n", "| pair | kind | descriptors | size | CV acc | test acc | singles (CV) | singles (test) |",
              "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for c in sorted(combos, key=lambda c: -_cv(c)):
        lines.append(_combo_line(c))
    bs = s["best_single"]
    lines.append(f"\nBest single (by CV): {bs['descriptor']} ({bs['classifier']}), CV {_f(bs['cv_accuracy'])}, test accuracy {_f(bs['test_accuracy'])}.")  # fmt: skip
    if s.get("best_combined"):
        bc = s["best_combined"]
        lines.append(f"Best combined (by CV): {_combo_name(bc)}, CV {_f(bc['cv_accuracy'])}, test accuracy {_f(bc['test_accuracy'])}; "
                     f"error reduction vs the best single: {_f(s.get('error_reduction'))}.")  # fmt: skip
    lines.append("\nFeature extraction, ms per frame (this run's machine, whole dataset; the 3D key that comes first "
                 "also pays for the cloud): " + ", ".join(f"{k} {v:.1f}" for k, v in sorted(result["extract_ms_per_frame"].items())))  # fmt: skip
    if result.get("load_avg"):
        lines.append(f"\nMachine load average (1, 5, 15 min) when this report was written: "
                     f"{', '.join(str(v) for v in result['load_avg'])}.")  # fmt: skip
    if result.get("phases_done"):
        lines.append(f"\nClassifier phases done: {', '.join(result['phases_done'])}.")
    return "\n".join(lines) + "\n"


def _combo_line(c: dict[str, Any]) -> str:
    return (f"| {c['pair']} | {c['combination']} | {' + '.join(c['descriptors'])} | {c['size']} | {_f(c['cv_accuracy'])} "
            f"| {_f(c['test_accuracy'])} | {', '.join(_f(v) for v in c['single_cv'])} | {', '.join(_f(v) for v in c['single_test'])} |")  # fmt: skip


def _f(v: object) -> str:
    return f"{v:.3f}" if isinstance(v, float) else str(v)
