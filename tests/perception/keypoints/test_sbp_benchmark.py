"""Smoke run of benchmarks/keypoints.py on a tiny configuration."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[3] / "benchmarks" / "keypoints.py"


def test_benchmark_tiny_run(tmp_path: Path, shared_data: Path) -> None:
    spec = importlib.util.spec_from_file_location("bench_keypoints", BENCH)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = bench
    spec.loader.exec_module(bench)
    cfg = bench.BenchConfig(
        models=("bunny", "teapot"), model_points=800, scales_mr=(8.0,), noise_mr=(0.3,),
        n_scenes=1, n_views=1, models_per_scene=2, pr_scale_mr=8.0, sbp_grids=(((8, 8, 2), True),),
    )  # fmt: skip
    report = bench.run(cfg, tmp_path, log=lambda *_: None)
    saved = json.loads((tmp_path / "report.json").read_text())
    assert set(saved["detector_us_per_point"]) == {"SBP", "SBP-noLRF", "ISS"}
    assert "iss_over_sbp_time_per_point" in report["ratios"]
    for protocol in ("pairs", "pooled"):
        corr = saved["matching_us_per_correspondence"][protocol]
        assert all(corr[k] > 0 for k in ("SBP", "SBP-16", "SBP-numpy", "FPFH", "FPFH-flat"))
    pairs, pooled = (saved["matching_us_per_correspondence"][k] for k in ("pairs", "pooled"))
    # Pooled is one call over everything the pairs' calls cover.
    assert pooled["SBP_queries"] == pairs["SBP_queries"] and pooled["SBP_calls"] == 1 < pairs["SBP_calls"]
    pr = next(iter(saved["precision_recall"].values()))
    assert set(pr) == {"SBP", "SBP-16", "FPFH", "SBP 8x8x2+h"}
    sizes = saved["descriptor_bytes"]
    assert (sizes["SBP 8x8x2+h"], sizes["SBP"], sizes["SBP-16"]) == (24, 32, 16)
    assert set(saved["ratios"]["mean_pr_auc"]) == {"SBP", "SBP-16", "FPFH"}
    assert "compact_matching_5x_faster_than_fpfh" in saved["targets"]
    for name in ("report.md", "repeatability.png", "precision_recall.png", "time_per_point.png"):
        assert (tmp_path / name).stat().st_size > 0
