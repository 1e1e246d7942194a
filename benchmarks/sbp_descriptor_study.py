"""Learning the 16-byte SBP layout: which 128 of the descriptor's candidate bits to keep.

The study behind DescriptorConfig.compact (perception/keypoints/descriptor.py):
1. Training data from seven YCB meshes that the keypoint benchmark does NOT use (banana, foam
   brick, gelatin box, master chef can, potted meat can, scissors, tomato soup can), built
   exactly as the benchmark builds its sets (Retrieval scenes and ray-cast Random Views,
   noise 0.1/0.3/0.5 mr, SBP keypoints at 9 mr, descriptor radius 18 mr), one set per seed.
2. For every candidate bit of the pool (descriptor.POOL_FAMILIES, 1088 bits): how often it
   differs between corresponding keypoints (a model keypoint and the scene keypoint within
   eps = 2 mr of its ground-truth position) and between non-corresponding ones (3 random
   scene keypoints farther than 3 eps per model keypoint).
3. Greedy decorrelated selection (bit_selection.select_bits); the correlation cap is chosen
   by 3-fold cross-validation over the training seeds (train on four sets, mean
   precision-recall AUC on the other two), then the selection is learned on all six.
4. Evaluation on the benchmark's own meshes and seeds (0 and 1: never used for any choice):
   mean PR AUC of the shipped 32-byte layout, the learned 16-byte one and the earlier
   hand-made 16-byte layout (8 x 8 x 1 occupancy + height bits), with the same protocol as
   benchmarks/keypoints.py (FPFH's AUC on the same keypoints is in that benchmark's report).

    python benchmarks/sbp_descriptor_study.py [--write] [--out DIR]

--write stores the selection in perception/keypoints/sbp16_bits.json (what ships).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
import keypoints as bench  # benchmarks/ is not a package

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "benchmarks" / "results" / "keypoints"
YCB = "ycb/pybullet_object_models/ycb_objects/{}/textured_simple_reoriented.obj"
TRAIN_MODEL_FILES = {
    name: YCB.format(folder)
    for name, folder in {
        "banana": "YcbBanana",
        "brick": "YcbFoamBrick",
        "gelatin": "YcbGelatinBox",
        "chef_can": "YcbMasterChefCan",
        "meat_can": "YcbPottedMeatCan",
        "scissors": "YcbScissors",
        "soup_can": "YcbTomatoSoupCan",
    }.items()
}
TRAIN_SEEDS = (5, 6, 7, 8, 9, 10)
TEST_SEEDS = (0, 1)
MAX_CORR_GRID = (0.5, 0.6, 0.65, 0.7, 0.75, 0.8)
N_BITS = 128
#: the benchmark's mesh resolution (mm) for its 0.2 m models at 6000 points: radii in metres
#: are the same for both mesh sets
MR_M = 1.67e-3
SCALE_MR = 9.0


@dataclass
class Patches:
    """SBP keypoints of a cloud, their candidate bits (K, POOL_BITS), and which keypoints had
    enough neighbours for a frame (the others' bits are all 0)."""

    keypoints_m: np.ndarray
    bits: np.ndarray
    valid: np.ndarray


def patches(points_m: np.ndarray, radius_m: float) -> Patches:
    from perception.keypoints import SbpConfig, detect_keypoints
    from perception.keypoints._cloud import radius_neighbours
    from perception.keypoints.descriptor import pool_bits
    from perception.keypoints.lrf import local_frames, neighbour_offsets, to_local

    kp = detect_keypoints(points_m, SbpConfig(radius_m=radius_m)).points_m
    d_radius = 2.0 * radius_m
    nb = radius_neighbours(kp, cKDTree(points_m), d_radius)
    diff = neighbour_offsets(kp, points_m, nb)
    frames = local_frames(kp, points_m, nb, d_radius, min_neighbours=5, diff=diff)
    bits = pool_bits(to_local(diff, nb, frames.rotation) / d_radius, nb.query, len(kp), 0.5)
    bits[~frames.valid] = False
    return Patches(kp, bits, frames.valid)


def build_sets(
    models: tuple[str, ...], files: dict[str, str], seed: int, *, n_scenes: int = 8, n_views: int = 8
) -> dict[str, Any]:
    """Model patches and, per dataset and noise level, the scenes' patches and instances."""
    cfg = bench.BenchConfig(models=models, seed=seed, n_scenes=n_scenes, n_views=n_views)
    rng = np.random.default_rng(seed)
    meshes = bench.load_meshes(cfg, bench.shared_data_dir(), files)
    clouds = {
        n: bench.sample_surface(m, cfg.model_points, 1000 + i) for i, (n, m) in enumerate(meshes.items())
    }
    base = {
        "Retrieval": bench.make_retrieval(meshes, cfg, rng),
        "RandomViews": bench.make_views(meshes, cfg, rng, MR_M),
    }
    radius = SCALE_MR * MR_M
    sets: dict[str, list[tuple[Patches, list[tuple[str, np.ndarray]]]]] = {}
    for dataset, scenes in base.items():
        for noise in cfg.noise_mr:
            items = sets.setdefault(f"{dataset}|{noise:g}", [])
            for scene in scenes:
                noisy = scene.points_m + rng.normal(0.0, noise * MR_M, scene.points_m.shape)
                p = patches(noisy, radius)
                if len(p.keypoints_m):
                    items.append((p, scene.instances))
    return {"models": {n: patches(c, radius) for n, c in clouds.items()}, "sets": sets}


def _instances(data: dict[str, Any]) -> Iterator[tuple[str, Patches, Patches, np.ndarray]]:
    """(set name, model patches, scene patches, ground-truth model keypoints in the scene)."""
    for name, items in data["sets"].items():
        for scene, instances in items:
            for model, pose in instances:
                mp = data["models"][model]
                if len(mp.keypoints_m):
                    yield name, mp, scene, mp.keypoints_m @ pose[:3, :3].T + pose[:3, 3]


def pair_bits(
    data: dict[str, Any], rng: np.random.Generator, negatives: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """Bit differences of corresponding and of random non-corresponding keypoint pairs."""
    eps = 2.0 * MR_M
    pos, neg = [], []
    for _, mp, scene, moved in _instances(data):
        dist, j = cKDTree(scene.keypoints_m).query(moved)
        ok = dist < eps
        pos.append(mp.bits[ok] != scene.bits[j[ok]])
        jn = rng.integers(0, len(scene.keypoints_m), (len(moved), negatives))
        for c in range(negatives):
            far = np.linalg.norm(scene.keypoints_m[jn[:, c]] - moved, axis=1) > 3 * eps
            neg.append(mp.bits[far] != scene.bits[jn[far, c]])
    return np.concatenate(pos), np.concatenate(neg)


def mean_auc(data: dict[str, Any], select: np.ndarray | None) -> dict[str, float]:
    """Precision-recall AUC per set (benchmarks/keypoints.py's protocol) of the layout made of
    the `select`ed pool bits, or of the default 32-byte layout when None; and their mean."""
    from perception.keypoints.matching import match_hamming, pack_bits

    layout = _default_layout() if select is None else select
    eps = 2.0 * MR_M
    rows: dict[str, list[np.ndarray]] = {}
    positives: dict[str, int] = {}
    for name, mp, scene, moved in _instances(data):
        positives[name] = positives.get(name, 0) + int(
            (cKDTree(scene.keypoints_m).query(moved)[0] < eps).sum()
        )
        m = match_hamming(pack_bits(mp.bits[:, layout]), pack_bits(scene.bits[:, layout]), max_ratio=None)
        correct = np.linalg.norm(scene.keypoints_m[m.train] - moved[m.query], axis=1) < eps
        rows.setdefault(name, []).append(np.stack([m.ratio, correct], axis=1))
    out = {}
    for name, parts in rows.items():
        a = np.concatenate(parts)
        out[name] = float(bench.pr_curve(a[:, 0], a[:, 1].astype(bool), positives[name])["auc"])
    out["mean"] = float(np.mean(list(out.values())))
    return out


def _default_layout() -> np.ndarray:
    """Pool indices that make up the 32-byte grid layout: 8x8x3 occupancy then the height bits
    (height > 0 on the 8 x 8 columns), the same bits as DescriptorConfig's default."""
    from perception.keypoints.descriptor import pool_indices

    return np.concatenate([pool_indices("occupancy", 8, 8, 3), pool_indices("height", 8, 8)])


def _old_compact_layout() -> np.ndarray:
    """Pool indices of the earlier hand-made 16-byte layout: 8x8 column occupancy + height bits."""
    from perception.keypoints.descriptor import pool_indices

    return np.concatenate([pool_indices("column", 8, 8), pool_indices("height", 8, 8)])


def learn(train: list[dict[str, Any]], max_corr: float, seed: int = 0) -> np.ndarray:
    from perception.keypoints.bit_selection import select_bits

    rng = np.random.default_rng(seed)
    pn = [pair_bits(d, rng) for d in train]
    samples = np.concatenate([p.bits[p.valid] for d in train for p in d["models"].values()])
    sel = select_bits(
        np.concatenate([p for p, _ in pn]),
        np.concatenate([n for _, n in pn]),
        samples,
        N_BITS,
        max_corr=max_corr,
    )
    return sel.bits


def run(out_dir: Path, *, write: bool, log: Any = print) -> dict[str, Any]:
    from perception.keypoints.descriptor import COMPACT_BITS_FILE, POOL_BITS, pool_fingerprint

    t0 = time.perf_counter()
    load_start = os.getloadavg()[0]
    train_models = tuple(TRAIN_MODEL_FILES)
    train = [build_sets(train_models, TRAIN_MODEL_FILES, s) for s in TRAIN_SEEDS]
    log(f"built {len(train)} training sets from {train_models}")
    folds = [list(range(2 * f, 2 * f + 2)) for f in range(len(train) // 2)]
    cv: dict[str, float] = {}
    for mc in MAX_CORR_GRID:
        scores = []
        for held in folds:
            bits = learn([d for i, d in enumerate(train) if i not in held], mc)
            scores += [mean_auc(train[i], bits)["mean"] for i in held]
        cv[f"{mc:g}"] = float(np.mean(scores))
        log(f"max_corr {mc:g}: cross-validated mean AUC {cv[f'{mc:g}']:.4f}")
    best = max(MAX_CORR_GRID, key=lambda mc: cv[f"{mc:g}"])
    bits = learn(train, best)
    train_auc = {
        "SBP 32 B": float(np.mean([mean_auc(d, None)["mean"] for d in train])),
        "SBP-16 old": float(np.mean([mean_auc(d, _old_compact_layout())["mean"] for d in train])),
    }
    test: dict[str, dict[str, dict[str, float]]] = {}
    for s in TEST_SEEDS:
        data = build_sets(tuple(bench.MODEL_FILES), bench.MODEL_FILES, s)
        test[str(s)] = {
            "SBP 32 B": mean_auc(data, None),
            "SBP-16 learned": mean_auc(data, bits),
            "SBP-16 old": mean_auc(data, _old_compact_layout()),
        }
        log(f"seed {s}: " + "  ".join(f"{k} {v['mean']:.4f}" for k, v in test[str(s)].items()))
    report = {
        "train_models": list(train_models),
        "train_seeds": list(TRAIN_SEEDS),
        "test_models": list(bench.MODEL_FILES),
        "test_seeds": list(TEST_SEEDS),
        "pool_bits": POOL_BITS,
        "n_bits": N_BITS,
        "cv_mean_auc_by_max_corr": cv,
        "max_corr": best,
        "train_mean_auc": train_auc,
        "test_auc": test,
        "bits": [int(b) for b in bits],
        "wall_s": time.perf_counter() - t0,
        "load_average": {"start": load_start, "end": os.getloadavg()[0], "cpus": os.cpu_count()},
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "descriptor_study.json").write_text(json.dumps(report, indent=1))
    (out_dir / "descriptor_study.md").write_text(_markdown(report))
    if write:
        shipped = {
            k: report[k] for k in ("pool_bits", "n_bits", "max_corr", "train_models", "train_seeds", "bits")
        }
        shipped["pool"] = pool_fingerprint()
        shipped["made_by"] = "benchmarks/sbp_descriptor_study.py --write"
        COMPACT_BITS_FILE.write_text(json.dumps(shipped) + "\n")
        log(f"wrote {COMPACT_BITS_FILE}")
    log(f"wrote {out_dir / 'descriptor_study.md'} in {report['wall_s']:.0f} s")
    return report


def _markdown(r: dict[str, Any]) -> str:
    lines = [
        "# Learning the 16-byte SBP layout",
        "",
        f"Training: {len(r['train_models'])} YCB meshes the keypoint benchmark does not use "
        f"({', '.join(r['train_models'])}), seeds {r['train_seeds']}. Test: the benchmark's meshes "
        f"({', '.join(r['test_models'])}), seeds {r['test_seeds']}, used for no choice. SBP keypoints at "
        f"{SCALE_MR:g} mr, descriptor radius {2 * SCALE_MR:g} mr; {r['n_bits']} bits chosen from {r['pool_bits']}. "
        f"Wall {r['wall_s']:.0f} s, load average {r['load_average']['start']:.1f} at the start.",
        "",
        "Correlation cap by 3-fold cross-validation on the training seeds (mean precision-recall AUC):",
        "",
        "| max_corr | " + " | ".join(r["cv_mean_auc_by_max_corr"]) + " |",
        "|---|" + "---|" * len(r["cv_mean_auc_by_max_corr"]),
        "| AUC | " + " | ".join(f"{v:.4f}" for v in r["cv_mean_auc_by_max_corr"].values()) + " |",
        "",
        f"Chosen: {r['max_corr']:g}. On the training sets (in-sample for the learned layout, so not shown): "
        + ", ".join(f"{k} {v:.4f}" for k, v in r["train_mean_auc"].items())
        + ".",
        "",
        "Test, mean AUC over the six sets (Retrieval and RandomViews x noise 0.1/0.3/0.5):",
        "",
        "| seed | SBP 32 B | SBP-16 learned | SBP-16 old (8x8x1+h) | learned / 32 B |",
        "|---|---|---|---|---|",
    ]
    for s, t in r["test_auc"].items():
        a, b, c = t["SBP 32 B"]["mean"], t["SBP-16 learned"]["mean"], t["SBP-16 old"]["mean"]
        lines.append(f"| {s} | {a:.4f} | {b:.4f} | {c:.4f} | {b / max(a, 1e-12):.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    parser.add_argument(
        "--write", action="store_true", help="store the selection in perception/keypoints/sbp16_bits.json"
    )
    args = parser.parse_args(argv)
    run(args.out, write=args.write)


if __name__ == "__main__":
    main()
