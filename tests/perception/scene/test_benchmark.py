"""benchmarks/scene.py's report: accuracy rows without timings, then with them (--timing-only)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from typing import Any

BENCH = Path(__file__).resolve().parents[3] / "benchmarks" / "scene.py"


def _bench() -> Any:
    spec = importlib.util.spec_from_file_location("bench_scene", BENCH)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _report() -> dict[str, Any]:
    def row(name: str, parts: list[str], cv: float, test: float) -> dict[str, Any]:
        return {"name": name, "descriptors": parts, "combination": "dlc", "size": 10 * len(parts), "cv_accuracy": cv,
                "test_accuracy": test, "error_ratio_vs_best_single": (1 - test) / 0.2}  # fmt: skip

    return {"data": "/x/scene_sim", "held_out_sequences": ["seq05"], "n_train": 10, "n_test": 5, "classes": ["a", "b"],
            "baseline": "a", "best_combined": "dlc(a + b)", "svm_solver": "exact", "cpu_count_visible": 2,
            "accuracy_load_avg_at_end": [1.0, 1.0, 1.0],
            "configs": [row("a", ["a"], 0.8, 0.8), row("b", ["b"], 0.7, 0.7), row("dlc(a + b)", ["a", "b"], 0.9, 0.9)]}  # fmt: skip


def test_report_without_timings_says_how_to_add_them_and_with_them_judges_the_targets() -> None:
    bench = _bench()
    md = bench.markdown(_report())
    assert "--timing-only" in md and "| dlc(a + b) | 20 | 0.900 | 0.900 | 0.50 | - | - | - | - | - |" in md
    assert "error reduction vs the best single: 50%" in md
    timed = _report()
    for c, ms in zip(timed["configs"], (20.0, 10.0, 28.0), strict=True):
        c["ms"] = c["cpu_ms"] = {
            k: ms for k in ("320x240_1_core", "320x240_2_core", "640x480_1_core", "640x480_2_core")
        }
        c["time_ratio_vs_best_single"] = ms / 20.0
    timed["timing"] = {"data": "/x/scene_sim_r2", "frames_per_set": 20, "load_avg_at_start": [0.5] * 3,
                       "load_avg_at_end": [0.7] * 3}  # fmt: skip
    timed["targets"] = {"best_combined_ms_320x240_1_core": 28.0, "under_30_ms": True, "best_combined_cpu_ms_320x240_1_core": 28.0,
                        "under_30_cpu_ms": True, "error_reduction_vs_best_single": 0.5, "error_reduction_at_least_30pct": True}  # fmt: skip
    md = bench.markdown(timed)
    assert "Times: on scene_sim_r2" in md and "| 28.0 (28.0) " in md and "during the timing part 0.5" in md
    assert "Best combination under 30 ms (by CV): **dlc(a + b)**" in md


def test_timing_only_needs_the_accuracy_report(tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, str(BENCH), "--timing-only", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert res.returncode != 0 and "report.json: no report to time" in res.stderr
