"""The parameter study (``hri scene sweep``): accuracy against descriptor size for every
configuration, the best descriptor per size interval, and DLC / CLC combinations of pairs.

Protocol: train on the training sequences, test on held-out sequences (for the simulated home:
other trajectories under other lighting). Choices (best per interval, which pairs to combine,
"the best single" and "the best combined") are made on the block-fold cross-validation
accuracy of the training set (out-of-fold predictions of the calibration folds), never on the
test set; test accuracy is reported beside it.

Local features are extracted twice per frame kind: once on a sample of training frames to fit
every dictionary size, then for all frames, keeping only word ids and positions (memory stays
small for any grid).
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .bovw import VisualDictionary, fit_dictionary, spatial_pyramid
from .classifier import CalibratedClassifier, ClassifierParams, block_groups, fit_classifier
from .dataset import SceneDataset, load_frame
from .descriptors import DescriptorSpec, ExtractParams, FrameView, global_descriptor, postprocess
from .model import scores_report

SIZE_INTERVALS = ((0, 100), (100, 1000), (1000, 10_000), (10_000, 10**9))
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
    #: if given, exactly these descriptors (names) instead of the grid, and these pairs
    explicit: tuple[str, ...] = ()
    pairs: tuple[tuple[str, str], ...] = ()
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
        """What benchmarks/results/scene/study holds, sized for a shared 2-core machine: dsift and
        ORB at |D| 10, 50, 200, 500 and L 0-2 (XY), X and Y at |D| 200, L 1-2; BRISK at |D| 50,
        200, L 0-1; 3DSP (FPFH, spin; dense, ISS) at |D| 10, 50 and L 0-1; ESF, VFH. L 3 and
        |D| 20, 100 are left to ``hri scene sweep`` with a bigger budget; OpenCV's per-keypoint
        SIFT (~10x dsift's time) and the CNN are compared in the benchmark."""
        return cls(
            features_2d=("dsift", "orb"), words=(10, 50, 200, 500), levels=(0, 1, 2), schemes_2d=("xy",),
            limited_features_2d=("brisk",), limited_words=(50, 200), limited_levels=(0, 1),
            features_3d=("fpfh", "spin"), keypoints_3d=("dense", "iss"), words_3d=(10, 50), levels_3d=(0, 1),
            scheme_variants=((200,), (1, 2)),
        )  # fmt: skip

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
        out += [
            DescriptorSpec.parse(g)
            for g in self.globals_
            if g.split("-")[0] in self.sources or g == "rgb-cnn"
        ]
        return out


@dataclass
class FeatureBank:
    """Word ids per (local key, |D|) and positions per local key, per frame; global vectors."""

    words: dict[tuple[str, int], list[npt.NDArray[np.int16]]] = field(default_factory=dict)
    positions: dict[str, list[npt.NDArray[np.float32]]] = field(default_factory=dict)
    globals_: dict[str, npt.NDArray[np.float32]] = field(default_factory=dict)
    extract_ms: dict[str, float] = field(default_factory=dict)


def build_bank(
    dataset: SceneDataset, specs: Sequence[DescriptorSpec], train_idx: npt.NDArray[np.int64],
    params: ExtractParams, *, dictionary_frames: int, seed: int, progress: Progress | None = None,
) -> tuple[FeatureBank, dict[tuple[str, int], VisualDictionary]]:  # fmt: skip
    bank = FeatureBank()
    rng = np.random.default_rng(seed)
    dict_frames = np.sort(rng.choice(train_idx, min(dictionary_frames, len(train_idx)), replace=False))
    local_specs = {s.local_key: s for s in specs if not s.is_global}
    sizes: dict[str, set[int]] = {}
    for s in specs:
        if not s.is_global:
            sizes.setdefault(s.local_key, set()).add(s.words)
    need_depth = any(s.needs_depth for s in specs)

    def frames(idx: npt.NDArray[np.int64]) -> Any:
        for i in idx:
            yield FrameView(
                load_frame(dataset.samples[i], intrinsics=dataset.intrinsics, with_depth=need_depth), params
            )

    # pass 1: dictionaries
    pool: dict[str, list[npt.NDArray[np.float32]]] = {k: [] for k in local_specs}
    for n, view in enumerate(frames(dict_frames)):
        for k, s in local_specs.items():
            pool[k].append(view.local(s).descriptors)
        if progress:
            progress("dictionary features", n + 1, len(dict_frames))
    dictionaries: dict[tuple[str, int], VisualDictionary] = {}
    jobs = [(k, d) for k in local_specs for d in sorted(sizes[k])]
    for n, (k, d) in enumerate(jobs):
        dictionaries[(k, d)] = fit_dictionary(np.vstack(pool[k]), d, seed=seed)
        if progress:
            progress("k-means", n + 1, len(jobs))
    del pool
    # pass 2: words for every frame
    for key in local_specs:
        bank.positions[key] = []
        bank.extract_ms[key] = 0.0
        for d in sizes[key]:
            bank.words[(key, d)] = []
    glob = [s for s in specs if s.is_global]
    gl: dict[str, list[npt.NDArray[np.float32]]] = {s.name: [] for s in glob}
    all_idx = np.arange(len(dataset))
    for n, view in enumerate(frames(all_idx)):
        for key, s in local_specs.items():
            t0 = time.perf_counter()
            lf = view.local(s)
            bank.extract_ms[key] += (time.perf_counter() - t0) * 1000
            bank.positions[key].append(lf.xy_norm)
            for d in sizes[key]:
                bank.words[(key, d)].append(dictionaries[(key, d)].assign(lf.descriptors).astype(np.int16))
        for s in glob:
            t0 = time.perf_counter()
            gl[s.name].append(global_descriptor(s, view))
            bank.extract_ms[s.name] = bank.extract_ms.get(s.name, 0.0) + (time.perf_counter() - t0) * 1000
        if progress:
            progress("features", n + 1, len(dataset))
    bank.globals_ = {k: np.stack(v) for k, v in gl.items()}
    bank.extract_ms = {k: v / max(len(dataset), 1) for k, v in bank.extract_ms.items()}
    return bank, dictionaries


def vectors_for(spec: DescriptorSpec, bank: FeatureBank) -> npt.NDArray[np.float32]:
    """Post-processed descriptor matrix (N, size) for every frame of the bank."""
    if spec.is_global:
        return postprocess(bank.globals_[spec.name])
    words = bank.words[(spec.local_key, spec.words)]
    pos = bank.positions[spec.local_key]
    raw = [spatial_pyramid(w.astype(np.int64), p, dictionary_size=spec.words, level=spec.level, scheme=spec.scheme)
           for w, p in zip(words, pos, strict=True)]  # fmt: skip
    return postprocess(np.stack(raw))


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


def _fit_eval(
    x_parts: Sequence[npt.NDArray[np.float32]], split: Split, kind: str, combination: str, seed: int
) -> dict[str, Any]:
    y = split.labels
    ytr = [y[i] for i in split.train]
    yte = [y[i] for i in split.test]
    params = ClassifierParams(kind=kind, seed=seed)  # type: ignore[arg-type]
    g = split.groups[split.train]
    t0 = time.perf_counter()
    if combination == "dlc":
        x = np.hstack(x_parts) if len(x_parts) > 1 else x_parts[0]
        clf = fit_classifier(x[split.train], ytr, groups=g, classes=split.classes, params=params)
        proba = clf.predict_proba(x[split.test])
        cv = clf.cv_accuracy
    else:
        clfs: list[CalibratedClassifier] = [
            fit_classifier(x[split.train], ytr, groups=g, classes=split.classes, params=params)
            for x in x_parts
        ]
        logp = sum(
            np.log(np.clip(c.predict_proba(x[split.test]), 1e-12, 1))
            for c, x in zip(clfs, x_parts, strict=True)
        )
        proba = np.asarray(logp)
        oof = sum(np.log(np.clip(c.oof_proba, 1e-12, 1)) for c in clfs if c.oof_proba is not None)
        idx = {c: i for i, c in enumerate(split.classes)}
        ytr_i = np.array([idx[v] for v in ytr])
        cv = (
            float(np.mean(np.argmax(np.asarray(oof), axis=1) == ytr_i))
            if all(c.oof_proba is not None for c in clfs)
            else None
        )
    pred = [split.classes[i] for i in np.argmax(proba, axis=1)]
    rep = scores_report(yte, pred, split.classes)
    return {"test_accuracy": rep["accuracy"], "cv_accuracy": cv, "confusion": rep["confusion"],
            "per_class": rep["per_class"], "fit_s": round(time.perf_counter() - t0, 2)}  # fmt: skip


def run_study(
    dataset: SceneDataset,
    config: StudyConfig,
    *,
    split: Split | None = None,
    progress: Progress | None = None,
    checkpoint: Path | None = None,
) -> dict[str, Any]:
    """The whole study; returns a JSON-able dict (see ``write_study``). With ``checkpoint``,
    the rows so far are written there (JSON) after every configuration."""
    split = split or split_by_sequence(dataset)
    specs = config.specs()
    if not dataset.has_depth:
        specs = [s for s in specs if not s.needs_depth]
    bank, _ = build_bank(dataset, specs, split.train, config.params, dictionary_frames=config.dictionary_frames,
                         seed=config.seed, progress=progress)  # fmt: skip
    rows: list[dict[str, Any]] = []
    cache: dict[str, npt.NDArray[np.float32]] = {}
    jobs = [(s, k) for s in specs for k in config.classifiers]
    for n, (spec, kind) in enumerate(jobs):
        if spec.name not in cache:
            cache.clear()  # keep one descriptor matrix in memory
            cache[spec.name] = vectors_for(spec, bank)
        r = _fit_eval([cache[spec.name]], split, kind, "dlc", config.seed)
        rows.append({"descriptor": spec.name, "source": spec.source, "feature": spec.feature,
                     "keypoints": spec.keypoints, "words": spec.words, "level": spec.level, "scheme": spec.scheme,
                     "size": spec.size, "classifier": kind, **r})  # fmt: skip
        if checkpoint is not None:
            checkpoint.write_text(json.dumps(rows))
        if progress:
            progress("descriptors", n + 1, len(jobs))
    cache.clear()
    selection = select_per_interval(rows)
    combos = combine_pairs(rows, bank, split, config, progress=progress)
    return summarise(rows, selection, combos, bank, split, config)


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
                        **{
                            k: best[k]
                            for k in ("descriptor", "classifier", "size", "cv_accuracy", "test_accuracy")
                        },
                    }
                )
    return out


def combine_pairs(
    rows: Sequence[dict[str, Any]],
    bank: FeatureBank,
    split: Split,
    config: StudyConfig,
    *,
    progress: Progress | None = None,
) -> list[dict[str, Any]]:
    """DLC and CLC of pairs of the best descriptors (same source and different sources)."""
    svm_rows = [r for r in rows if r["classifier"] == "svm"] or list(rows)
    top: list[dict[str, Any]] = []
    for src in sorted({r["source"] for r in svm_rows}):
        cand = sorted((r for r in svm_rows if r["source"] == src), key=_cv, reverse=True)
        seen: set[str] = set()
        for r in cand:  # different local features first: pairs of near-identical configs teach little
            key = r["feature"] + r["keypoints"]
            if key not in seen:
                top.append(r)
                seen.add(key)
            if len([t for t in top if t["source"] == src]) >= config.top_pairs:
                break
    pairs = list(itertools.combinations(top, 2))
    if config.pairs:
        by_name = {r["descriptor"]: r for r in svm_rows}
        pairs = [(by_name[a], by_name[b]) for a, b in config.pairs]
    out: list[dict[str, Any]] = []
    for n, (a, b) in enumerate(pairs):
        sa, sb = DescriptorSpec.parse(a["descriptor"]), DescriptorSpec.parse(b["descriptor"])
        xa, xb = vectors_for(sa, bank), vectors_for(sb, bank)
        for comb in ("dlc", "clc"):
            r = _fit_eval([xa, xb], split, "svm", comb, config.seed)
            out.append({"descriptors": [a["descriptor"], b["descriptor"]], "combination": comb,
                        "pair": "same-source" if a["source"] == b["source"] else "different-source",
                        "size": a["size"] + b["size"], "single_cv": [a["cv_accuracy"], b["cv_accuracy"]],
                        "single_test": [a["test_accuracy"], b["test_accuracy"]], **r})  # fmt: skip
        if progress:
            progress("combinations", n + 1, len(pairs))
    return out


def summarise(rows: list[dict[str, Any]], selection: list[dict[str, Any]], combos: list[dict[str, Any]],
              bank: FeatureBank, split: Split, config: StudyConfig) -> dict[str, Any]:  # fmt: skip
    best_single = max(rows, key=_cv)
    best_combo = max(combos, key=_cv) if combos else None
    summary: dict[str, Any] = {"best_single": best_single, "best_combined": best_combo}
    if best_combo is not None:
        e1, e2 = 1 - best_single["test_accuracy"], 1 - best_combo["test_accuracy"]
        summary["error_reduction"] = (e1 - e2) / e1 if e1 > 0 else None
    return {"classes": list(split.classes), "n_train": len(split.train), "n_test": len(split.test),
            "rows": rows, "selection": selection, "combinations": combos, "summary": summary,
            "extract_ms_per_frame": bank.extract_ms,
            "config": {"words": list(config.words), "levels": list(config.levels), "seed": config.seed}}  # fmt: skip


def write_study(result: dict[str, Any], out: Path) -> list[Path]:
    """results.json, report.md, accuracy_vs_size_<source>.png and confusion PNGs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    written = [out / "results.json"]
    (out / "results.json").write_text(json.dumps(result, indent=1))
    rows = result["rows"]
    for src in sorted({r["source"] for r in rows}):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        sub = [r for r in rows if r["source"] == src]
        for (feat, kp, sc, clf), grp in itertools.groupby(
            sorted(
                sub, key=lambda r: (r["feature"], r["keypoints"], r["scheme"], r["classifier"], r["size"])
            ),
            key=lambda r: (r["feature"], r["keypoints"], r["scheme"], r["classifier"]),
        ):
            g = list(grp)
            label = "-".join(v for v in (feat, kp if src == "cloud" else "", sc, clf) if v)
            ax.scatter([r["size"] for r in g], [r["test_accuracy"] for r in g], s=14, label=label,
                       marker="o" if clf == "svm" else "x")  # fmt: skip
        ax.set_xscale("log")
        ax.set_xlabel("descriptor size")
        ax.set_ylabel("accuracy (held-out sequences)")
        ax.set_title(f"{src}: accuracy vs descriptor size")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, ncol=2)
        fig.tight_layout()
        p = out / f"accuracy_vs_size_{src}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    summary = result["summary"]
    for tag in ("best_single", "best_combined"):
        r = summary.get(tag)
        if r is None:
            continue
        p = out / f"confusion_{tag}.png"
        save_confusion(
            np.array(r["confusion"]),
            result["classes"],
            p,
            title=r.get("descriptor") or f"{r['combination']}({' + '.join(r['descriptors'])})",
        )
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
    lines = [f"# Scene classification study\n\nTrain {result['n_train']} frames, test {result['n_test']} "
             f"frames of held-out sequences; classes {', '.join(result['classes'])}. Choices by block-fold CV "
             "accuracy on the training set.\n",
             "## Best per size interval\n", "| source | size interval | descriptor | classifier | size | CV acc | test acc |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for s in result["selection"]:
        lines.append(f"| {s['source']} | [{s['interval'][0]}, {s['interval'][1]}) | {s['descriptor']} | {s['classifier']} "
                     f"| {s['size']} | {_f(s['cv_accuracy'])} | {_f(s['test_accuracy'])} |")  # fmt: skip
    lines += [
        "\n## Combinations (SVM)\n",
        "| pair | kind | descriptors | size | CV acc | test acc | singles (test) |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in result["combinations"]:
        lines.append(f"| {c['pair']} | {c['combination']} | {' + '.join(c['descriptors'])} | {c['size']} | {_f(c['cv_accuracy'])} "
                     f"| {_f(c['test_accuracy'])} | {', '.join(_f(v) for v in c['single_test'])} |")  # fmt: skip
    s = result["summary"]
    lines.append(
        f"\nBest single (by CV): {s['best_single']['descriptor']} ({s['best_single']['classifier']}), test accuracy {_f(s['best_single']['test_accuracy'])}."
    )
    if s.get("best_combined"):
        bc = s["best_combined"]
        lines.append(f"Best combined (by CV): {bc['combination']}({' + '.join(bc['descriptors'])}), test accuracy {_f(bc['test_accuracy'])}; "
                     f"error reduction vs the best single: {_f(s.get('error_reduction'))}.")  # fmt: skip
    lines.append("\nFeature extraction, ms per frame (this run, whole dataset): " +
                 ", ".join(f"{k} {v:.1f}" for k, v in sorted(result["extract_ms_per_frame"].items())))  # fmt: skip
    return "\n".join(lines) + "\n"


def _f(v: object) -> str:
    return f"{v:.3f}" if isinstance(v, float) else str(v)
