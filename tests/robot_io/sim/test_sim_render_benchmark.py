"""Smoke run of benchmarks/sim_render.py on a tiny configuration: it writes its report."""

import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[3] / "benchmarks" / "sim_render.py"


def test_the_render_benchmark_writes_both_reports(tmp_path: Path) -> None:
    args = [
        sys.executable,
        str(BENCH),
        "--sizes",
        "32x24",
        "--poses",
        "2",
        "--repeats",
        "1",
        "--out",
        str(tmp_path),
    ]
    done = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    (row,) = json.loads((tmp_path / "report.json").read_text())["rows"]
    assert row["size"] == "32x24" and row["all_off_ms"] > 0 and row["all_on_ms"] > 0
    assert abs(row["ratio_on_to_off"] - row["all_on_ms"] / row["all_off_ms"]) < 0.05  # of unrounded times
    assert "| 32x24 |" in (tmp_path / "report.md").read_text()
